//! Per-cell value ranges: the data-only half of the emptiness test.
//!
//! Cell `(i, j, k)` is the box between voxels `(i..=i+1, j..=j+1, k..=k+1)`; a trilinear sample
//! inside it stays between the smallest and largest of its 8 corners. Storing those extremes as
//! lookup-table bins makes "can this cell produce any opacity under this transfer function" one
//! prefix-count query, exact for the renderer's own classification.

use rayon::prelude::*;
use vge_transfer::Lut;

/// Lowest and highest table bin over the 8 corners of every cell.
#[derive(Clone, Debug, PartialEq)]
pub struct CellRanges {
    /// Cells along x, y, z (one less than the voxels, at least 1).
    pub dims: [usize; 3],
    /// Per cell (x fastest): the lowest corner bin.
    pub lo: Vec<u16>,
    /// Per cell: the highest corner bin.
    pub hi: Vec<u16>,
}

/// Number of cells along each axis for a grid of `voxels`.
pub fn cell_dims(voxels: [usize; 3]) -> [usize; 3] {
    voxels.map(|n| n.saturating_sub(1).max(1))
}

impl CellRanges {
    /// Computes the ranges from per-voxel bins (x fastest), `voxels` the grid dims.
    pub fn from_voxel_bins(bins: &[u16], voxels: [usize; 3]) -> CellRanges {
        let [nx, ny, nz] = voxels;
        assert_eq!(bins.len(), nx * ny * nz, "one bin per voxel");
        let dims = cell_dims(voxels);
        let [cx, cy, cz] = dims;
        let n = cx * cy * cz;
        let mut lo = vec![0u16; n];
        let mut hi = vec![0u16; n];
        // Neighbours clamp at the border so one-voxel-thin grids still have a cell.
        let step = |i: usize, n: usize| if i + 1 < n { 1 } else { 0 };
        lo.par_chunks_mut(cx * cy)
            .zip(hi.par_chunks_mut(cx * cy))
            .enumerate()
            .for_each(|(z, (lo, hi))| {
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
                        let i = x + cx * y;
                        lo[i] = *c.iter().min().expect("8 corners");
                        hi[i] = *c.iter().max().expect("8 corners");
                    }
                }
            });
        CellRanges { dims, lo, hi }
    }

    /// Per cell: can it produce a sample with positive opacity under `lut`? One bin of margin on
    /// each side keeps the test conservative against float rounding in the interpolation.
    pub fn visible_mask(&self, lut: &Lut) -> Vec<bool> {
        let last = lut.domain.bins - 1;
        self.lo
            .par_iter()
            .zip(self.hi.par_iter())
            .map(|(&l, &h)| {
                let l = (l as usize).saturating_sub(1);
                let h = (h as usize + 1).min(last);
                lut.any_visible(l, h)
            })
            .collect()
    }

    /// Per cell: does the isosurface at bin `iso` pass through it (with one bin of margin)?
    pub fn iso_mask(&self, iso: usize) -> Vec<bool> {
        self.lo
            .par_iter()
            .zip(self.hi.par_iter())
            .map(|(&l, &h)| (l as usize).saturating_sub(1) <= iso && iso <= h as usize + 1)
            .collect()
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
        assert_eq!((r.lo[0], r.hi[0]), (0, 10));
        assert_eq!((r.lo[1], r.hi[1]), (1, 11));
    }

    #[test]
    fn thin_grids_still_have_cells() {
        let r = CellRanges::from_voxel_bins(&[4, 9], [2, 1, 1]);
        assert_eq!(r.dims, [1, 1, 1]);
        assert_eq!((r.lo[0], r.hi[0]), (4, 9));
    }
}
