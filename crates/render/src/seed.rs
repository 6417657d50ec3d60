//! A transfer function's per-cell maps, made from the bricked grid's own words: per cell (x
//! fastest), a function of the lowest and highest of its 8 corners' table bins. The emptiness
//! seed is one (0 where `test(lowest, highest)` says the cell may be visible, 255 elsewhere:
//! the distance map's seed, `vge_accel::DistanceMap::from_seed`), the refinement's potential
//! another (potential.rs).
//!
//! A brick stores its cells' corners with their one-voxel apron, clamped at the volume's
//! border, so each brick's cells are made from its own 17³ words: per row of 16 cells, the
//! corner values' minimum and maximum over the row's two z slices and two y rows, then over x
//! pairs, and the bins of those two values (the bin is monotone in the value, so the bins of
//! the extremes are the extremes of the bins). The bins come from a table of every value the
//! words can hold (256 for 8-bit words, 65536 for 16-bit), so a TF change reads each word
//! about twice and converts nothing (for 8-bit words the function of every pair of values is
//! tabulated too).

use rayon::prelude::*;
use vge_transfer::Domain;

use crate::grid::{
    APRON, BRICK, BRICK_CELLS, BRICK_WORDS, Bricked, Layout, Packed16, SampleGrid, Word,
};

/// A word type whose value is a small integer: the seed tabulates the bins of all of them.
pub(crate) trait IntValue: Word {
    /// The lowest value a word holds.
    const LOWEST: i32;
    /// How many values a word can hold.
    const VALUES: usize;
    /// The word's value.
    fn value(self) -> i32;
}

impl IntValue for [i8; 4] {
    const LOWEST: i32 = i8::MIN as i32;
    const VALUES: usize = 256;
    #[inline(always)]
    fn value(self) -> i32 {
        self[0] as i32
    }
}

impl IntValue for Packed16 {
    const LOWEST: i32 = i16::MIN as i32;
    const VALUES: usize = 65536;
    #[inline(always)]
    fn value(self) -> i32 {
        i16::from_le_bytes([self.0[0], self.0[1]]) as i32
    }
}

/// `f(lowest bin, highest bin)` of every cell of `grid`, cells x fastest; `domain` maps the
/// grid's sample values to table bins.
pub(crate) fn cell_map<W: IntValue, T: Copy + Default + Send + Sync>(
    grid: &SampleGrid<W, Bricked>,
    domain: &Domain,
    f: impl Fn(usize, usize) -> T + Sync,
) -> Vec<T> {
    cell_maps(grid, domain, |l, h| (f(l, h), ()), false).0
}

/// Two maps of every cell of `grid` in one pass, `f(lowest bin, highest bin)` giving a cell's
/// entry in each: the first cells x fastest, the second in the bricked layout's cell order
/// (`Bricked::base_and_cell`; padding cells `U::default()`), as the walk reads it.
pub(crate) fn cell_map_pair<W: IntValue, T, U>(
    grid: &SampleGrid<W, Bricked>,
    domain: &Domain,
    f: impl Fn(usize, usize) -> (T, U) + Sync,
) -> (Vec<T>, Vec<U>)
where
    T: Copy + Default + Send + Sync,
    U: Copy + Default + Send + Sync,
{
    cell_maps(grid, domain, f, true)
}

/// [`cell_map`] and [`cell_map_pair`]: the second map only `with_bricked` (else empty).
fn cell_maps<W: IntValue, T, U>(
    grid: &SampleGrid<W, Bricked>,
    domain: &Domain,
    f: impl Fn(usize, usize) -> (T, U) + Sync,
    with_bricked: bool,
) -> (Vec<T>, Vec<U>)
where
    T: Copy + Default + Send + Sync,
    U: Copy + Default + Send + Sync,
{
    // The bin of every value a word can hold, the same conversion as `Domain::bin` of the
    // sample value (`Word::unpack`'s lane 0).
    let bins: Vec<u16> = (0..W::VALUES)
        .map(|i| domain.bin((i as i32 + W::LOWEST) as f32) as u16)
        .collect();
    // For 8-bit words, `f` itself of every (lowest, highest) pair of values: 64 K entries, and
    // a cell is one lookup.
    let pairs: Option<Vec<(T, U)>> = (W::VALUES == 256).then(|| {
        (0..256 * 256)
            .map(|i| f(bins[i / 256] as usize, bins[i % 256] as usize))
            .collect()
    });
    let cells = grid.cells();
    let [cx, cy, cz] = cells;
    let bricks = grid.layout().bricks().expect("a bricked layout has bricks");
    let words = grid.words();
    let mut out = vec![T::default(); cx * cy * cz];
    // The bricked map: a slab of bricks is one run of it too (one dummy entry per slab without).
    let slab_cells = bricks[0] * bricks[1] * BRICK_CELLS;
    let (n2, run2) = if with_bricked {
        (grid.layout().cell_count(), slab_cells)
    } else {
        (bricks[2], 1)
    };
    let mut out2 = vec![U::default(); n2];
    let of = |l: i32, m: i32| {
        let (l, m) = ((l - W::LOWEST) as usize, (m - W::LOWEST) as usize);
        match &pairs {
            Some(p) => p[l * 256 + m],
            None => f(bins[l] as usize, bins[m] as usize),
        }
    };
    // A slab of bricks (16 cell slices) per task: its cells are one run of the output.
    out.par_chunks_mut(cx * cy * BRICK)
        .zip(out2.par_chunks_mut(run2))
        .enumerate()
        .for_each(|(bz, (slab, slab2))| {
            let slices = slab.len() / (cx * cy);
            for by in 0..bricks[1] {
                for bx in 0..bricks[0] {
                    let b = bx + bricks[0] * (by + bricks[1] * bz);
                    let brick = &words[b * BRICK_WORDS..][..BRICK_WORDS];
                    let (x0, y0) = (bx * BRICK, by * BRICK);
                    let (w, h) = (BRICK.min(cx - x0), BRICK.min(cy - y0));
                    for lz in 0..slices {
                        // Per voxel row y of the cell slice: the extremes over its two z slices.
                        let mut lo = [[0i32; APRON]; APRON];
                        let mut hi = [[0i32; APRON]; APRON];
                        for ly in 0..=h {
                            let r0 = &brick[APRON * (ly + APRON * lz)..][..APRON];
                            let r1 = &brick[APRON * (ly + APRON * (lz + 1))..][..APRON];
                            for ((l, h), (a, c)) in
                                lo[ly].iter_mut().zip(&mut hi[ly]).zip(r0.iter().zip(r1))
                            {
                                let (a, c) = (a.value(), c.value());
                                *l = a.min(c);
                                *h = a.max(c);
                            }
                        }
                        for ly in 0..h {
                            // Then over the row's two y rows, then over x pairs.
                            let mut l = [0i32; APRON];
                            let mut m = [0i32; APRON];
                            for x in 0..APRON {
                                l[x] = lo[ly][x].min(lo[ly + 1][x]);
                                m[x] = hi[ly][x].max(hi[ly + 1][x]);
                            }
                            let row = &mut slab[x0 + cx * (y0 + ly + cy * lz)..][..w];
                            if with_bricked {
                                let at = (b % (bricks[0] * bricks[1])) * BRICK_CELLS
                                    + BRICK * (ly + BRICK * lz);
                                let row2 = &mut slab2[at..][..w];
                                for (x, (o, o2)) in row.iter_mut().zip(row2).enumerate() {
                                    (*o, *o2) = of(l[x].min(l[x + 1]), m[x].max(m[x + 1]));
                                }
                            } else {
                                for (x, o) in row.iter_mut().enumerate() {
                                    *o = of(l[x].min(l[x + 1]), m[x].max(m[x + 1])).0;
                                }
                            }
                        }
                    }
                }
            }
        });
    if !with_bricked {
        out2.clear();
    }
    (out, out2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::AnyGrid;
    use vge_volume::{Geometry, Volume, VoxelData};

    /// The seed from the bricks equals the one from voxel slices of bins (the walk's definition
    /// of a cell's corners, clamped at the border), for both word types, odd sizes and thin
    /// grids.
    #[test]
    fn brick_seeds_equal_the_slice_seeds() {
        for dims in [
            [37, 20, 19],
            [17, 33, 1],
            [1, 1, 1],
            [16, 16, 16],
            [40, 1, 3],
        ] {
            let n: usize = dims.iter().product();
            let mut s = 7u64;
            let mut next = || {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                s
            };
            let bytes: Vec<u8> = (0..n).map(|_| (next() % 200) as u8 + 20).collect();
            let shorts: Vec<u16> = (0..n).map(|_| (next() % 4000) as u16).collect();
            for data in [VoxelData::U8(bytes.clone()), VoxelData::U16(shorts.clone())] {
                let v = Volume::new(Geometry::new(dims, [1.0; 3]), data).unwrap();
                let (grid, domain) = AnyGrid::<Bricked>::new(&v, v.range());
                // A test that depends on both ends, so that every corner matters.
                let test = |l: usize, h: usize| (l / 7 + h / 5).is_multiple_of(3);
                let want = vge_accel::seed_from_slices(
                    grid.dims(),
                    |z, out| grid.slice_bins(&domain, z, out),
                    test,
                );
                let seed = |l, h| if test(l, h) { 0 } else { u8::MAX };
                let got = match &grid {
                    AnyGrid::I8(g) => cell_map(g, &domain, seed),
                    AnyGrid::I16(g) => cell_map(g, &domain, seed),
                    AnyGrid::F32(_) => unreachable!("integer data"),
                };
                assert_eq!(got, want, "{dims:?}");
                // The same map in the bricked cell order, made in the same pass.
                let pair = |l, h| (seed(l, h), seed(l, h));
                let (a, b, ordered) = match &grid {
                    AnyGrid::I8(g) => {
                        let (a, b) = cell_map_pair(g, &domain, pair);
                        (a, b, g.cell_order(want.clone(), 0))
                    }
                    AnyGrid::I16(g) => {
                        let (a, b) = cell_map_pair(g, &domain, pair);
                        (a, b, g.cell_order(want.clone(), 0))
                    }
                    AnyGrid::F32(_) => unreachable!("integer data"),
                };
                assert_eq!(a, want, "{dims:?}");
                assert_eq!(b, ordered, "{dims:?}: the bricked order");
            }
        }
    }
}
