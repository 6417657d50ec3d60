//! The renderer's copy of the volume: per voxel one word holding the value and its central-
//! difference gradient, so a trilinear sample of both is one 2x2x2 fetch (the paper's cube), laid
//! out in bricks of 16³ cells with a one-voxel apron so that every cube lies inside one brick.

mod build;
mod layout;
mod sample;
mod word;

pub(crate) use layout::{APRON, BRICK_CELLS, BRICK_SHIFT, BRICK_WORDS};
pub use layout::{BRICK, Bricked, Layout, Linear};
pub(crate) use word::PACKED_GRADIENT_MAX;
pub use word::{Format, Packed16, Word};

use build::{build, shift_of};
use vge_transfer::{Domain, Values};
use vge_volume::VoxelSlice;

/// Value and gradient words of a volume in layout `L`.
pub struct SampleGrid<W: Word, L: Layout> {
    words: Vec<W>,
    layout: L,
    dims: [usize; 3],
    /// Upper bound for a cell index along each axis (cells - 1).
    max_cell: [usize; 3],
    max_cell_f: [f32; 3],
    /// What one gradient unit of a [`Format::scaled`] word is in sample units (1 otherwise).
    unit: f32,
}

/// A volume's words, for the three storage types.
pub enum AnyGrid<L: Layout> {
    /// 8-bit data (u8 shifted to signed, i8).
    I8(SampleGrid<[i8; 4], L>),
    /// 16-bit data (u16 shifted to signed, i16), in [`Packed16`] words.
    I16(SampleGrid<Packed16, L>),
    /// Everything else, as f32.
    F32(SampleGrid<[f32; 4], L>),
}

impl<W: Word, L: Layout> SampleGrid<W, L> {
    /// Voxels along x, y, z.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// The words, in the layout's order.
    pub(crate) fn words(&self) -> &[W] {
        &self.words
    }

    /// The largest cell index along each axis, as f32 (the clamp of [`Self::locate`]).
    pub(crate) fn max_cell_f(&self) -> [f32; 3] {
        self.max_cell_f
    }

    /// Cells along x, y, z.
    pub fn cells(&self) -> [usize; 3] {
        self.max_cell.map(|m| m + 1)
    }

    /// The layout.
    pub fn layout(&self) -> &L {
        &self.layout
    }

    /// A per-cell map (x-fastest over [`Self::cells`]) reordered into the layout's cell order,
    /// so a ray reads it from the same brick as its cube. Padding cells get `fill`.
    pub fn cell_order(&self, map: Vec<u8>, fill: u8) -> Vec<u8> {
        let cells = self.cells();
        assert_eq!(
            map.len(),
            cells.iter().product::<usize>(),
            "one entry per cell"
        );
        self.layout.order_cells(map, cells, fill)
    }
}

impl<L: Layout> AnyGrid<L> {
    /// The grid of `volume` (the tests' shorthand of [`AnyGrid::from_voxels`]).
    #[cfg(test)]
    pub fn new(volume: &vge_volume::Volume, range: (f64, f64)) -> (AnyGrid<L>, Domain) {
        Self::from_voxels(volume.dims(), volume.data().as_slice(), range)
    }

    /// Builds the grid of borrowed voxels of dims `dims` (x fastest; `voxels.len()` must be
    /// their product) and the table domain of sample values over `range` (the voxels' own, or a
    /// whole volume's for a brick of it).
    pub fn from_voxels(
        dims: [usize; 3],
        voxels: VoxelSlice<'_>,
        range: (f64, f64),
    ) -> (AnyGrid<L>, Domain) {
        let dtype = voxels.dtype();
        let shift = shift_of(dtype);
        let (lo, hi) = range;
        let values = if dtype.is_float() {
            Values::Reals
        } else {
            Values::Integers
        };
        let domain = Domain::new(
            lo - shift as f64,
            hi - shift as f64,
            values,
            1.0,
            shift as f64,
        );
        let grid = match voxels {
            VoxelSlice::U8(v) => AnyGrid::I8(build(v, dims, shift, range)),
            VoxelSlice::I8(v) => AnyGrid::I8(build(v, dims, shift, range)),
            VoxelSlice::U16(v) => AnyGrid::I16(build(v, dims, shift, range)),
            VoxelSlice::I16(v) => AnyGrid::I16(build(v, dims, shift, range)),
            d => vge_volume::with_slice!(d, v => AnyGrid::F32(build(v, dims, shift, range))),
        };
        (grid, domain)
    }

    /// How the words are stored.
    #[cfg(test)]
    pub fn format(&self) -> Format {
        match self {
            AnyGrid::I8(_) => Format::I8,
            AnyGrid::I16(_) => Format::Packed16,
            AnyGrid::F32(_) => Format::F32,
        }
    }

    /// The stored voxels along x, y, z.
    pub fn dims(&self) -> [usize; 3] {
        match self {
            AnyGrid::I8(g) => g.dims(),
            AnyGrid::I16(g) => g.dims(),
            AnyGrid::F32(g) => g.dims(),
        }
    }

    /// The table bins of the voxels of slice `z` (x fastest) into `out`: the cell ranges are
    /// built from them a few slices at a time.
    pub fn slice_bins(&self, domain: &Domain, z: usize, out: &mut [u16]) {
        fn bins<W: Word, L: Layout>(g: &SampleGrid<W, L>, d: &Domain, z: usize, out: &mut [u16]) {
            let [nx, ny, _] = g.dims;
            for y in 0..ny {
                for x in 0..nx {
                    out[x + nx * y] = d.bin(g.voxel(x, y, z)) as u16;
                }
            }
        }
        match self {
            AnyGrid::I8(g) => bins(g, domain, z, out),
            AnyGrid::I16(g) => bins(g, domain, z, out),
            AnyGrid::F32(g) => bins(g, domain, z, out),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vge_volume::{DType, Geometry, Volume, VoxelData};

    fn ramp(dims: [usize; 3]) -> Volume {
        let n = dims[0] * dims[1] * dims[2];
        let data: Vec<u8> = (0..n)
            .map(|i| {
                let (x, y, z) = (
                    i % dims[0],
                    (i / dims[0]) % dims[1],
                    i / (dims[0] * dims[1]),
                );
                (x + 2 * y + 3 * z) as u8
            })
            .collect();
        Volume::new(Geometry::new(dims, [1.0; 3]), VoxelData::U8(data)).unwrap()
    }

    #[test]
    fn trilinear_reproduces_linear_fields_in_both_layouts() {
        let v = ramp([19, 11, 10]);
        let (AnyGrid::I8(lin), _) = AnyGrid::<Linear>::new(&v, v.range()) else {
            panic!()
        };
        let (AnyGrid::I8(bri), _) = AnyGrid::<Bricked>::new(&v, v.range()) else {
            panic!()
        };
        for p in [
            [0.0, 0.0, 0.0],
            [3.25, 7.5, 2.75],
            [17.9, 9.99, 8.5],
            [8.0, 8.0, 8.0],
            [18.0, 10.0, 9.0],
        ] {
            let want = p[0] + 2.0 * p[1] + 3.0 * p[2] - 128.0;
            for a in [lin.sample(p), bri.sample(p)] {
                assert!((a[0] - want).abs() < 1e-4, "{p:?}: {a:?}");
                // Interior gradient of x + 2y + 3z.
                if p[0] > 1.0 && p[0] < 17.0 && p[1] > 1.0 && p[1] < 9.0 && p[2] > 1.0 && p[2] < 8.0
                {
                    assert_eq!(&a[1..], &[1.0, 2.0, 3.0]);
                }
            }
        }
    }

    #[test]
    fn sixteen_bit_grids_sample_their_gradient_in_sample_units() {
        // A u16 ramp 40x + 7y - 300z over a 4000-wide range: the unit is 4000 / 8064, the
        // decoded gradient within the largest component's 7 bits of the true one.
        let dims = [20, 18, 17];
        let n = dims.iter().product::<usize>();
        let data: Vec<u16> = (0..n)
            .map(|i| {
                let (x, y, z) = (i % 20, (i / 20) % 18, i / 360);
                (6000 + 40 * x + 7 * y - 300 * z) as u16
            })
            .collect();
        let v = Volume::new(Geometry::new(dims, [1.0; 3]), VoxelData::U16(data)).unwrap();
        let (AnyGrid::I16(g), _) = AnyGrid::<Bricked>::new(&v, v.range()) else {
            panic!()
        };
        let s = g.sample([9.5, 8.25, 7.75]);
        let want = 6000.0 + 40.0 * 9.5 + 7.0 * 8.25 - 300.0 * 7.75 - 32768.0;
        assert!((s[0] - want).abs() < 1e-2, "{s:?}");
        for (got, want) in s[1..].iter().zip([40.0, 7.0, -300.0]) {
            assert!((got - want).abs() <= 300.0 / 32.0, "{s:?}");
        }
    }

    #[test]
    fn every_type_is_stored_in_the_format_it_names() {
        for dtype in DType::ALL {
            let data = VoxelData::from_bytes(
                dtype,
                &vec![0; 8 * dtype.size()],
                vge_volume::Endian::Little,
            );
            let (g, _) = AnyGrid::<Linear>::from_voxels([2, 2, 2], data.as_slice(), (0.0, 1.0));
            assert_eq!(g.format(), Format::of(dtype), "{dtype:?}");
            let words = match &g {
                AnyGrid::I8(s) => std::mem::size_of_val(s.words()),
                AnyGrid::I16(s) => std::mem::size_of_val(s.words()),
                AnyGrid::F32(s) => std::mem::size_of_val(s.words()),
            };
            assert_eq!(words, 8 * Format::of(dtype).word_bytes(), "{dtype:?}");
        }
    }

    #[test]
    fn bins_follow_the_domain() {
        let v = ramp([4, 4, 4]);
        let (g, d) = AnyGrid::<Bricked>::new(&v, v.range());
        let mut b = [0u16; 16];
        g.slice_bins(&d, 0, &mut b);
        assert_eq!(b[0], 0);
        g.slice_bins(&d, 3, &mut b);
        assert_eq!(b[15] as usize, d.bin(3.0 + 6.0 + 9.0 - 128.0));
        assert_eq!(d.physical(b[15] as usize), 18.0);
    }
}
