//! Per-cell value ranges: the data-only half of the emptiness test.
//!
//! Cell `(i, j, k)` is the box between voxels `(i..=i+1, j..=j+1, k..=k+1)`; a trilinear sample
//! inside it stays between the smallest and largest of its 8 corners. Storing those extremes as
//! lookup-table bins makes "can this cell produce any opacity under this transfer function" one
//! prefix-count query, exact for the renderer's own classification.

use rayon::prelude::*;
use vge_transfer::Lut;

/// Lowest and highest table bin over the 8 corners of every cell, as one pair per cell: a byte
/// each when every bin is a multiple of a common unit at most 255 units high (8-bit data, whose
/// table has up to four bins per stored step: half the memory), else 16 bits each.
#[derive(Clone, Debug, PartialEq)]
pub struct CellRanges {
    /// Cells along x, y, z (one less than the voxels, at least 1).
    pub dims: [usize; 3],
    pairs: Pairs,
}

/// Per cell (x fastest): the lowest and the highest corner bin (in units of `unit` bins when
/// narrow).
#[derive(Clone, Debug, PartialEq)]
enum Pairs {
    Narrow(Vec<[u8; 2]>, u16),
    Wide(Vec<[u16; 2]>),
}

fn gcd(a: u16, b: u16) -> u16 {
    if b == 0 { a } else { gcd(b, a % b) }
}

/// Number of cells along each axis for a grid of `voxels`.
pub fn cell_dims(voxels: [usize; 3]) -> [usize; 3] {
    voxels.map(|n| n.saturating_sub(1).max(1))
}

/// The lowest and highest of each cell's 8 corner bins over `unit`, as `T` (which holds every
/// bin over `unit`; `unit` divides every bin); `slice(z, out)` writes the bins of voxel slice z.
fn pairs<T: Copy + Send + Sync + From<u8> + TryFrom<u16>>(
    slice: &(impl Fn(usize, &mut [u16]) + Sync),
    voxels: [usize; 3],
    dims: [usize; 3],
    unit: u16,
) -> Vec<[T; 2]> {
    let narrow = |b: u16| {
        T::try_from(b / unit)
            .ok()
            .expect("the caller checked that every bin fits")
    };
    per_cell(slice, voxels, dims, [T::from(0u8); 2], |lo, hi| {
        [narrow(lo), narrow(hi)]
    })
}

/// `f(lowest, highest)` of each cell's 8 corner bins, cells x fastest, a cell slab (two voxel
/// slices from `slice`) at a time.
fn per_cell<T: Copy + Send + Sync>(
    slice: &(impl Fn(usize, &mut [u16]) + Sync),
    voxels: [usize; 3],
    dims: [usize; 3],
    zero: T,
    f: impl Fn(u16, u16) -> T + Sync,
) -> Vec<T> {
    let [nx, ny, nz] = voxels;
    let [cx, cy, cz] = dims;
    let mut out = vec![zero; cx * cy * cz];
    // Neighbours clamp at the border so one-voxel-thin grids still have a cell.
    let step = |i: usize, n: usize| if i + 1 < n { 1 } else { 0 };
    // SLABS cell slabs a task: their SLABS + 1 voxel slices are made once each (a slab at a
    // time would make every inner slice twice).
    const SLABS: usize = 4;
    let m = nx * ny;
    out.par_chunks_mut(cx * cy * SLABS)
        .enumerate()
        .for_each(|(t, chunk)| {
            let z0 = t * SLABS;
            let n = chunk.len() / (cx * cy);
            let mut bins = vec![0u16; (n + 1) * m];
            for (k, s) in bins.chunks_mut(m).enumerate() {
                // The slab's far slice is the same as its near one on a one-slice grid.
                let z = (z0 + k).min(nz - 1);
                slice(z, s);
            }
            for (j, sl) in chunk.chunks_mut(cx * cy).enumerate() {
                let z = z0 + j;
                let dz = step(z, nz) * m;
                let base = j * m;
                for y in 0..cy {
                    let dy = step(y, ny) * nx;
                    for x in 0..cx {
                        let dx = step(x, nx);
                        let b = base + x + nx * y;
                        let c = [
                            bins[b],
                            bins[b + dx],
                            bins[b + dy],
                            bins[b + dx + dy],
                            bins[b + dz],
                            bins[b + dz + dx],
                            bins[b + dz + dy],
                            bins[b + dz + dx + dy],
                        ];
                        let lo = *c.iter().min().expect("8 corners");
                        let hi = *c.iter().max().expect("8 corners");
                        sl[x + cx * y] = f(lo, hi);
                    }
                }
            }
        });
    out
}

/// A distance map's seed straight from a grid's bins, without the cell ranges: 0 where
/// `test(lowest, highest)` of the cell's corner bins, 255 elsewhere (the seeds
/// [`CellRanges::visible_seed`] and [`CellRanges::iso_seed`] make, from two voxel slices of
/// bins at a time).
pub fn seed_from_slices(
    voxels: [usize; 3],
    slice: impl Fn(usize, &mut [u16]) + Sync,
    test: impl Fn(usize, usize) -> bool + Sync,
) -> Vec<u8> {
    cell_map_from_slices(
        voxels,
        slice,
        |lo, hi| {
            if test(lo, hi) { 0 } else { u8::MAX }
        },
    )
}

/// `f(lowest, highest)` of every cell's corner bins (cells x fastest), straight from a grid's
/// bins: `slice(z, out)` writes the bins of voxel slice z, two slices per cell slab are held at
/// a time.
pub fn cell_map_from_slices<T: Copy + Default + Send + Sync>(
    voxels: [usize; 3],
    slice: impl Fn(usize, &mut [u16]) + Sync,
    f: impl Fn(usize, usize) -> T + Sync,
) -> Vec<T> {
    let dims = cell_dims(voxels);
    per_cell(&slice, voxels, dims, T::default(), |lo, hi| {
        f(lo as usize, hi as usize)
    })
}

/// [`CellRanges::visible_seed`]'s test: a cell whose bins (one bin of margin each side) hold a
/// visible bin of `lut`.
pub fn visible_test(lut: &Lut) -> impl Fn(usize, usize) -> bool + Sync + '_ {
    let last = lut.domain.bins - 1;
    move |l, h| lut.any_visible(l.saturating_sub(1), (h + 1).min(last))
}

/// [`CellRanges::iso_seed`]'s test: a cell whose bins (one bin of margin) reach `iso`.
pub fn iso_test(iso: usize) -> impl Fn(usize, usize) -> bool + Sync {
    move |l, h| l.saturating_sub(1) <= iso && iso <= h + 1
}

impl CellRanges {
    /// Computes the ranges from per-voxel bins (x fastest), `voxels` the grid dims.
    pub fn from_voxel_bins(bins: &[u16], voxels: [usize; 3]) -> CellRanges {
        let [nx, ny, nz] = voxels;
        assert_eq!(bins.len(), nx * ny * nz, "one bin per voxel");
        let n = nx * ny;
        Self::from_slices(voxels, |z, out| out.copy_from_slice(&bins[n * z..][..n]))
    }

    /// Computes the ranges of a grid of `voxels`, `slice(z, out)` writing the bins of voxel
    /// slice z (x fastest) into `out`: two slices per cell slab are held at a time, never a bin
    /// per voxel.
    pub fn from_slices(voxels: [usize; 3], slice: impl Fn(usize, &mut [u16]) + Sync) -> CellRanges {
        let [nx, ny, nz] = voxels;
        let dims = cell_dims(voxels);
        // The highest bin and the common unit of all bins, a slice at a time.
        let (top, unit) = (0..nz)
            .into_par_iter()
            .map(|z| {
                let mut b = vec![0u16; nx * ny];
                slice(z, &mut b);
                b.iter().fold((0, 0), |(t, u), &v| (t.max(v), gcd(u, v)))
            })
            .reduce(|| (0, 0), |a, b| (a.0.max(b.0), gcd(a.1, b.1)));
        let unit = unit.max(1);
        let pairs = if top / unit <= u8::MAX as u16 {
            Pairs::Narrow(pairs(&slice, voxels, dims, unit), unit)
        } else {
            Pairs::Wide(pairs(&slice, voxels, dims, 1))
        };
        CellRanges { dims, pairs }
    }

    /// Cell `i`'s lowest and highest corner bin.
    pub fn range(&self, i: usize) -> (usize, usize) {
        match &self.pairs {
            Pairs::Narrow(p, u) => (
                p[i][0] as usize * *u as usize,
                p[i][1] as usize * *u as usize,
            ),
            Pairs::Wide(p) => (p[i][0] as usize, p[i][1] as usize),
        }
    }

    /// Bytes held per cell (2 or 4).
    pub fn bytes_per_cell(&self) -> usize {
        match &self.pairs {
            Pairs::Narrow(..) => 2,
            Pairs::Wide(_) => 4,
        }
    }

    /// `test(lo, hi)` of every cell, in parallel.
    fn mask(&self, test: impl Fn(usize, usize) -> bool + Sync) -> Vec<bool> {
        match &self.pairs {
            Pairs::Narrow(p, u) => {
                let u = *u as usize;
                p.par_iter()
                    .map(|&[l, h]| test(l as usize * u, h as usize * u))
                    .collect()
            }
            Pairs::Wide(p) => p
                .par_iter()
                .map(|&[l, h]| test(l as usize, h as usize))
                .collect(),
        }
    }

    /// Per cell: can it produce a sample with positive opacity under `lut`? One bin of margin on
    /// each side keeps the test conservative against float rounding in the interpolation.
    pub fn visible_mask(&self, lut: &Lut) -> Vec<bool> {
        let last = lut.domain.bins - 1;
        self.mask(|l, h| lut.any_visible(l.saturating_sub(1), (h + 1).min(last)))
    }

    /// Per cell: does the isosurface at bin `iso` pass through it (with one bin of margin)?
    pub fn iso_mask(&self, iso: usize) -> Vec<bool> {
        self.mask(|l, h| l.saturating_sub(1) <= iso && iso <= h + 1)
    }

    /// [`CellRanges::visible_mask`] as a distance map's seed: 0 where visible, 255 elsewhere
    /// (`DistanceMap::from_seed`).
    pub fn visible_seed(&self, lut: &Lut) -> Vec<u8> {
        self.seed(visible_test(lut))
    }

    /// [`CellRanges::iso_mask`] as a distance map's seed.
    pub fn iso_seed(&self, iso: usize) -> Vec<u8> {
        self.seed(iso_test(iso))
    }

    /// 0 where `test(lo, hi)`, 255 elsewhere, for every cell in parallel.
    fn seed(&self, test: impl Fn(usize, usize) -> bool + Sync) -> Vec<u8> {
        let s = |v: bool| if v { 0 } else { u8::MAX };
        match &self.pairs {
            Pairs::Narrow(p, u) => {
                let u = *u as usize;
                p.par_iter()
                    .map(|&[l, h]| s(test(l as usize * u, h as usize * u)))
                    .collect()
            }
            Pairs::Wide(p) => p
                .par_iter()
                .map(|&[l, h]| s(test(l as usize, h as usize)))
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_cover_the_eight_corners() {
        // 3x2x2 voxels, values = linear index.
        let bins: Vec<u16> = (0..12).collect();
        let r = CellRanges::from_voxel_bins(&bins, [3, 2, 2]);
        assert_eq!(r.dims, [2, 1, 1]);
        assert_eq!(r.range(0), (0, 10));
        assert_eq!(r.range(1), (1, 11));
        assert_eq!(r.bytes_per_cell(), 2);
        // Bins past a byte in a common unit (four bins a stored step): still a byte each.
        let four: Vec<u16> = (0..12).map(|b| b * 100).collect();
        let n = CellRanges::from_voxel_bins(&four, [3, 2, 2]);
        assert_eq!((n.range(0), n.range(1)), ((0, 1000), (100, 1100)));
        assert_eq!(n.bytes_per_cell(), 2);
        // Past a byte without one: 16 bits a bin, the same ranges.
        let wide: Vec<u16> = (0..12).map(|b| b * 100 + (b % 2)).collect();
        let w = CellRanges::from_voxel_bins(&wide, [3, 2, 2]);
        assert_eq!((w.range(0), w.range(1)), ((0, 1000), (101, 1101)));
        assert_eq!(w.bytes_per_cell(), 4);
    }

    /// The seed made straight from the bins is the one the ranges make, for grids thin and
    /// thick, bins narrow and wide.
    #[test]
    fn seeds_from_slices_equal_the_ranges_seeds() {
        for (dims, scale) in [
            ([7, 5, 4], 1u16),
            ([9, 1, 3], 300),
            ([1, 6, 1], 7),
            ([4, 4, 4], 41),
        ] {
            let n = dims[0] * dims[1] * dims[2];
            let bins: Vec<u16> = (0..n)
                .map(|i| ((i * 7919 + 13) % 23) as u16 * scale)
                .collect();
            let r = CellRanges::from_voxel_bins(&bins, dims);
            let slice = |z: usize, out: &mut [u16]| {
                let m = dims[0] * dims[1];
                out.copy_from_slice(&bins[m * z..][..m]);
            };
            for iso in [0, 5 * scale as usize, 11 * scale as usize] {
                let want = r.iso_seed(iso);
                assert_eq!(
                    seed_from_slices(dims, slice, iso_test(iso)),
                    want,
                    "{dims:?} {iso}"
                );
            }
            let band = |l: usize, h: usize| l <= 9 * scale as usize && h >= 4 * scale as usize;
            let want = r.seed(band);
            assert_eq!(seed_from_slices(dims, slice, band), want, "{dims:?}");
        }
    }

    #[test]
    fn thin_grids_still_have_cells() {
        let r = CellRanges::from_voxel_bins(&[4, 9], [2, 1, 1]);
        assert_eq!(r.dims, [1, 1, 1]);
        assert_eq!(r.range(0), (4, 9));
    }
}
