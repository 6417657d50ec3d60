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
/// bin over `unit`; `unit` divides every bin).
fn pairs<T: Copy + Send + From<u8> + TryFrom<u16>>(
    bins: &[u16],
    voxels: [usize; 3],
    dims: [usize; 3],
    unit: u16,
) -> Vec<[T; 2]> {
    let [nx, ny, nz] = voxels;
    let [cx, cy, cz] = dims;
    let mut out = vec![[T::from(0u8); 2]; cx * cy * cz];
    // Neighbours clamp at the border so one-voxel-thin grids still have a cell.
    let step = |i: usize, n: usize| if i + 1 < n { 1 } else { 0 };
    let narrow = |b: u16| {
        T::try_from(b / unit)
            .ok()
            .expect("the caller checked that every bin fits")
    };
    out.par_chunks_mut(cx * cy).enumerate().for_each(|(z, sl)| {
        let dz = step(z, nz) * nx * ny;
        for y in 0..cy {
            let dy = step(y, ny) * nx;
            for x in 0..cx {
                let dx = step(x, nx);
                let b = x + nx * (y + ny * z);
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
                sl[x + cx * y] = [narrow(lo), narrow(hi)];
            }
        }
    });
    out
}

impl CellRanges {
    /// Computes the ranges from per-voxel bins (x fastest), `voxels` the grid dims.
    pub fn from_voxel_bins(bins: &[u16], voxels: [usize; 3]) -> CellRanges {
        let [nx, ny, nz] = voxels;
        assert_eq!(bins.len(), nx * ny * nz, "one bin per voxel");
        let dims = cell_dims(voxels);
        let top = bins.par_iter().copied().max().unwrap_or(0);
        let unit = bins.par_iter().copied().reduce(|| 0, gcd).max(1);
        let pairs = if top / unit <= u8::MAX as u16 {
            Pairs::Narrow(pairs(bins, voxels, dims, unit), unit)
        } else {
            Pairs::Wide(pairs(bins, voxels, dims, 1))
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

    #[test]
    fn thin_grids_still_have_cells() {
        let r = CellRanges::from_voxel_bins(&[4, 9], [2, 1, 1]);
        assert_eq!(r.dims, [1, 1, 1]);
        assert_eq!(r.range(0), (4, 9));
    }
}
