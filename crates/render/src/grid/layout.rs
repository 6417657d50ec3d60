//! Where a cell's cube of words sits in memory: x-fastest (`Linear`) or in bricks of 16³ cells
//! with a one-voxel apron (`Bricked`), and the cell maps reordered to match.

use rayon::prelude::*;

/// Where a cell's 2x2x2 cube sits in memory.
pub trait Layout: Send + Sync + 'static {
    /// Builds the layout for a grid of `dims` voxels.
    fn new(dims: [usize; 3]) -> Self;
    /// Number of words stored.
    fn word_count(&self) -> usize;
    /// The word index of voxel `(x, y, z)` when it is the lowest corner of a cube, and the
    /// 8 corner offsets from it.
    fn base(&self, c: [u32; 3]) -> usize;
    /// Offsets of the 8 corners (x fastest) from `base`.
    fn corners(&self) -> &[usize; 8];
    /// Every stored word's voxel, in storage order (for filling).
    fn voxel_of(&self, index: usize) -> [usize; 3];
    /// The word base of cell `c` (as [`Layout::base`]) and the cell's index in the layout's cell
    /// order (for per-cell maps such as the distance map, stored in the same bricks).
    ///
    /// The walk reads per-cell maps unchecked on this contract: for every cell `c` of the grid
    /// (`c[a] < cells[a]`), the index is below [`Layout::cell_count`]. The trait is the crate's
    /// own (not exported), implemented only by [`Linear`] and [`Bricked`], and a test checks the
    /// contract for both.
    fn base_and_cell(&self, c: [u32; 3]) -> (usize, usize);
    /// Number of cells in the layout's cell order (padding included).
    fn cell_count(&self) -> usize;
    /// The cell of index `i` in the layout's cell order, `None` for padding.
    fn cell_of(&self, i: usize) -> Option<[usize; 3]>;
    /// Bricks along x, y, z when the layout is [`Bricked`] (the packet walk's index arithmetic).
    fn bricks(&self) -> Option<[usize; 3]> {
        None
    }
    /// A per-cell map (x fastest over `cells`) in the layout's cell order, padding set to `fill`;
    /// the map's own buffer may be reused.
    fn order_cells(&self, map: Vec<u8>, cells: [usize; 3], fill: u8) -> Vec<u8> {
        let [cx, cy, _] = cells;
        let mut out = vec![fill; self.cell_count()];
        out.par_chunks_mut(4096).enumerate().for_each(|(chunk, o)| {
            for (j, v) in o.iter_mut().enumerate() {
                if let Some(c) = self.cell_of(chunk * 4096 + j) {
                    *v = map[c[0] + cx * (c[1] + cy * c[2])];
                }
            }
        });
        out
    }
}

/// x fastest, then y, then z: the file's order.
#[derive(Clone, Debug)]
pub struct Linear {
    dims: [usize; 3],
    corners: [usize; 8],
}

impl Layout for Linear {
    fn new(dims: [usize; 3]) -> Self {
        let (sy, sz) = (dims[0], dims[0] * dims[1]);
        Linear {
            dims,
            corners: [0, 1, sy, sy + 1, sz, sz + 1, sz + sy, sz + sy + 1],
        }
    }
    fn word_count(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }
    #[inline(always)]
    fn base(&self, c: [u32; 3]) -> usize {
        c[0] as usize + self.dims[0] * (c[1] as usize + self.dims[1] * c[2] as usize)
    }
    #[inline(always)]
    fn corners(&self) -> &[usize; 8] {
        &self.corners
    }
    fn voxel_of(&self, i: usize) -> [usize; 3] {
        let [nx, ny, _] = self.dims;
        [i % nx, (i / nx) % ny, i / (nx * ny)]
    }
    #[inline(always)]
    fn base_and_cell(&self, c: [u32; 3]) -> (usize, usize) {
        let (cx, cy) = (self.dims[0] - 1, self.dims[1] - 1);
        let cell = c[0] as usize + cx * (c[1] as usize + cy * c[2] as usize);
        (self.base(c), cell)
    }
    fn cell_count(&self) -> usize {
        self.dims.iter().map(|n| n - 1).product()
    }
    fn cell_of(&self, i: usize) -> Option<[usize; 3]> {
        let (cx, cy) = (self.dims[0] - 1, self.dims[1] - 1);
        Some([i % cx, (i / cx) % cy, i / (cx * cy)])
    }
    fn order_cells(&self, map: Vec<u8>, _cells: [usize; 3], _fill: u8) -> Vec<u8> {
        // The linear cell order is the map's own.
        map
    }
}

/// Cells per brick edge.
pub const BRICK: usize = 16;
/// `log2(BRICK)`: a cell coordinate's brick is `c >> BRICK_SHIFT`.
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
pub(crate) const BRICK_SHIFT: u32 = BRICK.trailing_zeros();
pub(crate) const APRON: usize = BRICK + 1;
pub(crate) const BRICK_WORDS: usize = APRON * APRON * APRON;
pub(crate) const BRICK_CELLS: usize = BRICK * BRICK * BRICK;

/// Bricks of 16³ cells, each storing its 17³ voxels (the shared faces are duplicated), bricks in
/// x-fastest order. A cube never straddles two bricks.
#[derive(Clone, Debug)]
pub struct Bricked {
    dims: [usize; 3],
    bricks: [usize; 3],
    corners: [usize; 8],
}

impl Layout for Bricked {
    fn bricks(&self) -> Option<[usize; 3]> {
        Some(self.bricks)
    }
    fn new(dims: [usize; 3]) -> Self {
        let cells = dims.map(|n| n.saturating_sub(1).max(1));
        let (sy, sz) = (APRON, APRON * APRON);
        Bricked {
            dims,
            bricks: cells.map(|c| c.div_ceil(BRICK)),
            corners: [0, 1, sy, sy + 1, sz, sz + 1, sz + sy, sz + sy + 1],
        }
    }
    fn word_count(&self) -> usize {
        self.bricks[0] * self.bricks[1] * self.bricks[2] * BRICK_WORDS
    }
    #[inline(always)]
    fn base(&self, c: [u32; 3]) -> usize {
        let c = c.map(|x| x as usize);
        let b =
            (c[0] / BRICK) + self.bricks[0] * ((c[1] / BRICK) + self.bricks[1] * (c[2] / BRICK));
        let l = (c[0] % BRICK) + APRON * ((c[1] % BRICK) + APRON * (c[2] % BRICK));
        b * BRICK_WORDS + l
    }
    #[inline(always)]
    fn corners(&self) -> &[usize; 8] {
        &self.corners
    }
    fn voxel_of(&self, i: usize) -> [usize; 3] {
        let (b, l) = (i / BRICK_WORDS, i % BRICK_WORDS);
        let [bx, by, _] = self.bricks;
        let bc = [b % bx, (b / bx) % by, b / (bx * by)];
        let lc = [l % APRON, (l / APRON) % APRON, l / (APRON * APRON)];
        [0, 1, 2].map(|a| (bc[a] * BRICK + lc[a]).min(self.dims[a] - 1))
    }
    #[inline(always)]
    fn base_and_cell(&self, c: [u32; 3]) -> (usize, usize) {
        let c = c.map(|x| x as usize);
        let b =
            (c[0] / BRICK) + self.bricks[0] * ((c[1] / BRICK) + self.bricks[1] * (c[2] / BRICK));
        let (lx, ly, lz) = (c[0] % BRICK, c[1] % BRICK, c[2] % BRICK);
        let word = b * BRICK_WORDS + lx + APRON * (ly + APRON * lz);
        let cell = b * BRICK_CELLS + lx + BRICK * (ly + BRICK * lz);
        (word, cell)
    }
    fn cell_count(&self) -> usize {
        self.bricks[0] * self.bricks[1] * self.bricks[2] * BRICK_CELLS
    }
    fn cell_of(&self, i: usize) -> Option<[usize; 3]> {
        let (b, l) = (i / BRICK_CELLS, i % BRICK_CELLS);
        let [bx, by, _] = self.bricks;
        let bc = [b % bx, (b / bx) % by, b / (bx * by)];
        let lc = [l % BRICK, (l / BRICK) % BRICK, l / (BRICK * BRICK)];
        let c = [0, 1, 2].map(|a| bc[a] * BRICK + lc[a]);
        (0..3).all(|a| c[a] < self.dims[a] - 1).then_some(c)
    }
    fn order_cells(&self, mut map: Vec<u8>, cells: [usize; 3], fill: u8) -> Vec<u8> {
        // In the map's own buffer, a slab of bricks at a time from the last: slab s's cells are
        // the map's cell slices 16s..16s+16 (copied aside first), and its bricks go at
        // s * (bricks of a slab) * BRICK_CELLS, never before where those slices were, so no
        // slab still to be moved is overwritten. A slab of scratch, never a second map.
        let [cx, cy, cz] = cells;
        let [bx, by, bz] = self.bricks;
        let (slab_in, slab_out) = (cx * cy * BRICK, bx * by * BRICK_CELLS);
        let n = cx * cy * cz;
        // Exactly the padding more: a plain resize would double the buffer.
        let total = self.cell_count().max(n);
        map.reserve_exact(total - map.len());
        map.resize(total, fill);
        let mut scratch = vec![0u8; slab_in.min(n)];
        for s in (0..bz).rev() {
            let (r0, r1) = (s * slab_in, ((s + 1) * slab_in).min(n));
            scratch[..r1 - r0].copy_from_slice(&map[r0..r1]);
            let src = &scratch[..r1 - r0];
            let slices = (r1 - r0) / (cx * cy);
            map[s * slab_out..(s + 1) * slab_out]
                .par_chunks_mut(BRICK_CELLS)
                .enumerate()
                .for_each(|(b, o)| {
                    let (x0, y0) = ((b % bx) * BRICK, (b / bx) * BRICK);
                    o.fill(fill);
                    if x0 >= cx || y0 >= cy {
                        return;
                    }
                    let w = BRICK.min(cx - x0);
                    for lz in 0..slices {
                        for ly in 0..BRICK.min(cy - y0) {
                            let from = x0 + cx * (y0 + ly + cy * lz);
                            let to = BRICK * (ly + BRICK * lz);
                            o[to..to + w].copy_from_slice(&src[from..from + w]);
                        }
                    }
                });
        }
        map.truncate(self.cell_count());
        map
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_cell_reordering_matches_the_definition() {
        // One slab of bricks, several (the reordering in place, from the last), a thin grid.
        for dims in [[21, 12, 10], [37, 20, 50], [18, 2, 35], [2, 2, 2]] {
            let b = Bricked::new(dims);
            let cells = dims.map(|n| n - 1);
            let n = cells.iter().product::<usize>();
            let map: Vec<u8> = (0..n).map(|i| (i % 251) as u8).collect();
            let fast = b.order_cells(map.clone(), cells, 7);
            assert_eq!(fast.len(), b.cell_count());
            for (i, &v) in fast.iter().enumerate() {
                match b.cell_of(i) {
                    Some(c) => assert_eq!(
                        v,
                        map[c[0] + cells[0] * (c[1] + cells[1] * c[2])],
                        "{dims:?} cell {c:?}"
                    ),
                    None => assert_eq!(v, 7, "{dims:?} padding {i}"),
                }
            }
        }
    }
}
