//! The distance map for space leaping (Zuiderveld et al. 1992): per cell, the chessboard (L∞)
//! distance in cells to the nearest cell that can produce opacity, clamped to 255.
//!
//! A ray at a point in cell `c` with `D(c) = n ≥ 2` may advance `(n - 1) / ‖u‖∞` (u the ray
//! direction in cell units) without passing any cell that can be visible: every cell within
//! chessboard distance `n - 1` of `c` is empty.
//!
//! Two exact algorithms: the classic two-pass raster sweep with the 26-neighbourhood
//! (Rosenfeld-Pfaltz; the paper's era), and a separable lower-envelope transform per line (Meijster,
//! Roerdink and Hesselink 2000, with the L∞ `f` and `Sep`), parallel over lines. No crate offers
//! either for 3D masks, so both are written here; a test proves they agree.

use rayon::prelude::*;

/// The largest stored distance.
pub const MAX_DISTANCE: u8 = 255;

/// Chessboard distance per cell (x fastest), 0 on visible cells.
#[derive(Clone, Debug, PartialEq)]
pub struct DistanceMap {
    /// Cells along x, y, z.
    pub dims: [usize; 3],
    /// Distance per cell.
    pub d: Vec<u8>,
}

/// Which algorithm builds the map.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Algorithm {
    /// Forward and backward raster sweeps over the 26-neighbourhood (sequential).
    TwoPass,
    /// Three separable 1D passes (x, z, y), each parallel over lines.
    Separable,
}

impl DistanceMap {
    /// Builds the map of `mask` (true = visible cell) over `dims` cells.
    pub fn build(mask: &[bool], dims: [usize; 3], algorithm: Algorithm) -> DistanceMap {
        assert_eq!(
            mask.len(),
            dims[0] * dims[1] * dims[2],
            "one mask entry per cell"
        );
        let d = match algorithm {
            Algorithm::TwoPass => two_pass(mask, dims),
            Algorithm::Separable => separable(mask, dims),
        };
        DistanceMap { dims, d }
    }

    /// [`DistanceMap::build`] by the separable transform, in the seed's own buffer: `seed` is 0
    /// where a cell is visible and [`MAX_DISTANCE`] elsewhere, so a map costs one byte a cell
    /// (and a few slabs of scratch) from mask to result.
    pub fn from_seed(mut seed: Vec<u8>, dims: [usize; 3]) -> DistanceMap {
        assert_eq!(
            seed.len(),
            dims[0] * dims[1] * dims[2],
            "one seed entry per cell"
        );
        chamfer(&mut seed, dims);
        DistanceMap { dims, d: seed }
    }

    /// [`DistanceMap::from_seed`] by the separable transform (parallel over lines, but several
    /// times the work of the sweeps): kept to check the sweeps against.
    pub fn from_seed_separable(mut seed: Vec<u8>, dims: [usize; 3]) -> DistanceMap {
        assert_eq!(
            seed.len(),
            dims[0] * dims[1] * dims[2],
            "one seed entry per cell"
        );
        // Pass 1 in place: after the forward sweep a cell is 0 exactly where it is visible (the
        // distance restarts only there), which the backward sweep reads.
        seed.par_chunks_mut(dims[0]).for_each(|row| {
            let mut d = MAX_DISTANCE;
            for r in row.iter_mut() {
                d = if *r == 0 { 0 } else { d.saturating_add(1) };
                *r = d;
            }
            let mut d = MAX_DISTANCE;
            for r in row.iter_mut().rev() {
                d = if *r == 0 { 0 } else { d.saturating_add(1) };
                *r = (*r).min(d);
            }
        });
        DistanceMap {
            dims,
            d: across_y_and_z(seed, dims),
        }
    }

    /// The distance at cell `(x, y, z)`.
    #[inline(always)]
    pub fn get(&self, x: usize, y: usize, z: usize) -> u8 {
        self.d[x + self.dims[0] * (y + self.dims[1] * z)]
    }

    /// The map of blocks of `block`³ cells: a block is visible if any of its cells is. Its
    /// distance in blocks, times `block`, bounds the distance in cells from anywhere in the block
    /// from below: `D_cells(c) >= block * (D_block(b) - 1)` for every cell c of block b.
    pub fn coarse(
        mask: &[bool],
        dims: [usize; 3],
        block: usize,
        algorithm: Algorithm,
    ) -> DistanceMap {
        Self::coarse_by(mask, |&m| m, dims, block, algorithm)
    }

    /// [`DistanceMap::coarse`] of a seed ([`DistanceMap::from_seed`]: 0 where visible).
    pub fn coarse_of_seed(seed: &[u8], dims: [usize; 3], block: usize) -> DistanceMap {
        Self::coarse_by(seed, |&s| s == 0, dims, block, Algorithm::Separable)
    }

    /// The coarse map of cells that are visible where `visible` says so.
    fn coarse_by<T: Sync>(
        mask: &[T],
        visible: impl Fn(&T) -> bool + Sync,
        dims: [usize; 3],
        block: usize,
        algorithm: Algorithm,
    ) -> DistanceMap {
        let bd = dims.map(|n| n.div_ceil(block));
        // One slab of blocks (block z) per task: its cells are z slices bz*block.. of the mask.
        let mut coarse = vec![false; bd[0] * bd[1] * bd[2]];
        let slice = dims[0] * dims[1];
        coarse
            .par_chunks_mut(bd[0] * bd[1])
            .enumerate()
            .for_each(|(bz, slab)| {
                let z1 = ((bz + 1) * block).min(dims[2]);
                for z in bz * block..z1 {
                    for (y, row) in mask[slice * z..][..slice].chunks_exact(dims[0]).enumerate() {
                        let out = &mut slab[bd[0] * (y / block)..][..bd[0]];
                        for (o, cells) in out.iter_mut().zip(row.chunks(block)) {
                            *o |= cells.iter().any(&visible);
                        }
                    }
                }
            });
        DistanceMap::build(&coarse, bd, algorithm)
    }

    /// Fraction of cells with a distance of at least 2 (where a ray leaps).
    pub fn leapable_fraction(&self) -> f64 {
        self.d.iter().filter(|&&v| v >= 2).count() as f64 / self.d.len().max(1) as f64
    }
}

fn two_pass(mask: &[bool], [nx, ny, nz]: [usize; 3]) -> Vec<u8> {
    let mut d: Vec<u8> = mask
        .iter()
        .map(|&m| if m { 0 } else { MAX_DISTANCE })
        .collect();
    let idx = |x: usize, y: usize, z: usize| x + nx * (y + ny * z);
    // Forward: the 13 neighbours that come earlier in raster order.
    for z in 0..nz {
        for y in 0..ny {
            for x in 0..nx {
                let i = idx(x, y, z);
                if d[i] == 0 {
                    continue;
                }
                let mut m = d[i];
                let mut see = |xx: isize, yy: isize, zz: isize| {
                    if xx >= 0 && yy >= 0 && zz >= 0 && (xx as usize) < nx && (yy as usize) < ny {
                        let v = d[idx(xx as usize, yy as usize, zz as usize)];
                        m = m.min(v.saturating_add(1));
                    }
                };
                let (x, y, z) = (x as isize, y as isize, z as isize);
                see(x - 1, y, z);
                for dx in -1..=1 {
                    see(x + dx, y - 1, z);
                }
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        see(x + dx, y + dy, z - 1);
                    }
                }
                d[i] = m;
            }
        }
    }
    // Backward: the 13 neighbours that come later.
    for z in (0..nz).rev() {
        for y in (0..ny).rev() {
            for x in (0..nx).rev() {
                let i = idx(x, y, z);
                if d[i] == 0 {
                    continue;
                }
                let mut m = d[i];
                let mut see = |xx: usize, yy: isize, zz: usize, dx: isize| {
                    let xx = xx as isize + dx;
                    if xx >= 0 && yy >= 0 && (xx as usize) < nx && (yy as usize) < ny && zz < nz {
                        let v = d[idx(xx as usize, yy as usize, zz)];
                        m = m.min(v.saturating_add(1));
                    }
                };
                see(x, y as isize, z, 1);
                for dx in -1..=1 {
                    see(x, y as isize + 1, z, dx);
                }
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        see(x, y as isize + dy, z + 1, dx);
                    }
                }
                d[i] = m;
            }
        }
    }
    d
}

/// The two raster sweeps over the 26-neighbourhood (Rosenfeld-Pfaltz: exact for the chessboard
/// distance, every step of a king's path costing one) on `d` in place: 0 on visible cells,
/// [`MAX_DISTANCE`] elsewhere, to the clamped distance. Each sweep takes a row at a time: the
/// minimum over the 12 neighbours in the rows already swept (the row before in this slice, the
/// three rows of the slice before) is a byte-wise minimum over whole rows, which the compiler
/// makes 16 or 32 cells an instruction; only the neighbour along the row is a scalar recurrence.
/// About 2 ns a cell on one core, where the separable transform took 10 on two.
fn chamfer(d: &mut [u8], [nx, ny, nz]: [usize; 3]) {
    let slice = nx * ny;
    let mut t = vec![0u8; nx];
    // Forward: rows in raster order; the neighbours (x-1..=x+1, y-1, z), (x-1..=x+1,
    // y-1..=y+1, z-1) and (x-1, y, z) come earlier.
    for z in 0..nz {
        for y in 0..ny {
            let at = nx * y + slice * z;
            let (done, rest) = d.split_at_mut(at);
            t.fill(MAX_DISTANCE);
            if y > 0 {
                fold3(&mut t, &done[at - nx..]);
            }
            if z > 0 {
                for yy in y.saturating_sub(1)..(y + 2).min(ny) {
                    fold3(&mut t, &done[nx * yy + slice * (z - 1)..][..nx]);
                }
            }
            scan(&mut rest[..nx], &mut t, false);
        }
    }
    // Backward: the mirror image, rows and cells in reverse.
    for z in (0..nz).rev() {
        for y in (0..ny).rev() {
            let at = nx * y + slice * z;
            let (head, done) = d.split_at_mut(at + nx);
            t.fill(MAX_DISTANCE);
            if y + 1 < ny {
                fold3(&mut t, &done[..nx]);
            }
            if z + 1 < nz {
                for yy in y.saturating_sub(1)..(y + 2).min(ny) {
                    // Row (yy, z + 1) starts at nx * yy + slice * (z + 1), `done` at at + nx.
                    let from = nx * yy + slice * (z + 1) - (at + nx);
                    fold3(&mut t, &done[from..][..nx]);
                }
            }
            scan(&mut head[at..], &mut t, true);
        }
    }
}

/// Cells a scan step takes at once (16 bytes: one SSE2 register, x86-64's baseline).
const SCAN: usize = 16;

/// One row of a sweep: `row[x] = min(row[x], t[x] + 1, row[x - 1] + 1)` from the row's start
/// (or, `reverse`, with `row[x + 1]` from its end), saturating at [`MAX_DISTANCE`]. As a
/// min-plus prefix scan in blocks of [`SCAN`] cells: within a block by doubling (cell x takes
/// the best of x - 1, then of x - 2 .. x - 3, then x - 4 .. x - 7, ...), then the block before's
/// last cell, so the work is vector minima and saturating adds rather than a chain of scalar
/// steps (which was 80 % of the sweeps' time). A backward row is reversed into `scratch`.
#[inline]
fn scan(row: &mut [u8], t: &mut [u8], reverse: bool) {
    if reverse {
        row.reverse();
        t.reverse();
    }
    let mut carry = MAX_DISTANCE;
    let mut rows = row.chunks_exact_mut(SCAN);
    let mut ts = t.chunks_exact(SCAN);
    for (r, t) in (&mut rows).zip(&mut ts) {
        let r: &mut [u8; SCAN] = r.try_into().expect("a block");
        let t: &[u8; SCAN] = t.try_into().expect("a block");
        carry = scan_block(r, t, carry);
    }
    let (r, t) = (rows.into_remainder(), ts.remainder());
    if !r.is_empty() {
        let (mut rb, mut tb) = ([MAX_DISTANCE; SCAN], [MAX_DISTANCE; SCAN]);
        rb[..r.len()].copy_from_slice(r);
        tb[..t.len()].copy_from_slice(t);
        scan_block(&mut rb, &tb, carry);
        let n = r.len();
        r.copy_from_slice(&rb[..n]);
    }
    if reverse {
        row.reverse();
    }
}

/// [`scan`] of one block after a cell of distance `carry`; returns the block's last cell.
#[inline(always)]
fn scan_block(r: &mut [u8; SCAN], t: &[u8; SCAN], carry: u8) -> u8 {
    let mut v = [0u8; SCAN];
    for ((v, &r), &t) in v.iter_mut().zip(r.iter()).zip(t) {
        *v = r.min(t.saturating_add(1));
    }
    let mut k = 1;
    while k < SCAN {
        let mut s = [MAX_DISTANCE; SCAN];
        s[k..].copy_from_slice(&v[..SCAN - k]);
        for (v, s) in v.iter_mut().zip(s) {
            *v = (*v).min(s.saturating_add(k as u8));
        }
        k *= 2;
    }
    for (i, v) in v.iter_mut().enumerate() {
        *v = (*v).min(carry.saturating_add(i as u8 + 1));
    }
    *r = v;
    v[SCAN - 1]
}

/// `t[x] = min(t[x], src[x - 1], src[x], src[x + 1])` over a row (`src` at least as long as
/// `t`; the neighbours past the row's ends are absent).
#[inline]
fn fold3(t: &mut [u8], src: &[u8]) {
    let n = t.len();
    let src = &src[..n];
    for (t, &s) in t.iter_mut().zip(src) {
        *t = (*t).min(s);
    }
    for (t, &s) in t[1..].iter_mut().zip(&src[..n - 1]) {
        *t = (*t).min(s);
    }
    for (t, &s) in t[..n - 1].iter_mut().zip(&src[1..]) {
        *t = (*t).min(s);
    }
}

/// Meijster's second phase for the L∞ metric on one line: `out[x] = min_i max(|x - i|, g[i])`.
/// `s` and `t` are scratch buffers of the line's length.
fn envelope_line(g: &[i32], out: &mut [i32], s: &mut [usize], t: &mut [i32]) {
    let m = g.len();
    // A line of clamped distances only (no site nearer than the clamp) stays as it is; so does a
    // line of zeros and ones (no site can beat its own cell's value).
    let (lo, hi) = g
        .iter()
        .fold((i32::MAX, 0), |(l, h), &v| (l.min(v), h.max(v)));
    if lo >= MAX_DISTANCE as i32 || hi <= 1 {
        out.copy_from_slice(g);
        return;
    }
    let f = |x: i32, i: usize| (x - i as i32).abs().max(g[i]);
    let sep = |i: usize, u: usize| -> i32 {
        let (i32i, i32u) = (i as i32, u as i32);
        if g[i] <= g[u] {
            (i32i + g[u]).max((i32i + i32u) / 2)
        } else {
            (i32u - g[i]).min((i32i + i32u) / 2)
        }
    };
    let mut q: isize = 0;
    s[0] = 0;
    t[0] = 0;
    for u in 1..m {
        while q >= 0 && f(t[q as usize], s[q as usize]) > f(t[q as usize], u) {
            q -= 1;
        }
        if q < 0 {
            q = 0;
            s[0] = u;
        } else {
            let w = 1 + sep(s[q as usize], u);
            if w < m as i32 {
                q += 1;
                s[q as usize] = u;
                t[q as usize] = w;
            }
        }
    }
    for u in (0..m).rev() {
        out[u] = f(u as i32, s[q as usize]);
        if u as i32 == t[q as usize] {
            q -= 1;
        }
    }
}

/// One pass of the separable transform across `n` rows of `nx` cells: `row(j)` is row j (read
/// whole, contiguous; a column read cell by cell would touch a new page at every j), the rows
/// are transposed into one column per x, each column enveloped, and the result written to `dst`
/// as `dst[x + nx * j]`, clamped to [`MAX_DISTANCE`].
fn envelope_across_rows<'a>(nx: usize, n: usize, row: impl Fn(usize) -> &'a [u8], dst: &mut [u8]) {
    let mut cols = vec![0i32; nx * n];
    for j in 0..n {
        for (x, &v) in row(j).iter().enumerate() {
            cols[n * x + j] = v as i32;
        }
    }
    let mut out = vec![0i32; n];
    let (mut s, mut t) = (vec![0usize; n], vec![0i32; n]);
    for (x, col) in cols.chunks_exact(n).enumerate() {
        envelope_line(col, &mut out, &mut s, &mut t);
        for (j, &o) in out.iter().enumerate() {
            dst[x + nx * j] = o.min(MAX_DISTANCE as i32) as u8;
        }
    }
}

/// The separable transform. Every pass stores its result clamped to [`MAX_DISTANCE`], one byte
/// per cell: `max(a, min(b, C))` is `min(max(a, b), max(a, C))`, so each later pass computes
/// `min(true distance, something >= C)`, and the final clamp to C gives the exact clamped
/// distance. One byte instead of four per cell is a quarter of the memory to touch.
fn separable(mask: &[bool], dims: [usize; 3]) -> Vec<u8> {
    across_y_and_z(along_x(mask, dims[0]), dims)
}

/// Pass 1 of the separable transform, along x: distance to the nearest visible cell in the row.
fn along_x(mask: &[bool], nx: usize) -> Vec<u8> {
    let mut g = vec![MAX_DISTANCE; mask.len()];
    g.par_chunks_mut(nx)
        .zip(mask.par_chunks(nx))
        .for_each(|(row, m)| {
            let mut d = MAX_DISTANCE;
            for (r, &v) in row.iter_mut().zip(m) {
                d = if v { 0 } else { d.saturating_add(1) };
                *r = d;
            }
            let mut d = MAX_DISTANCE;
            for (r, &v) in row.iter_mut().zip(m).rev() {
                d = if v { 0 } else { d.saturating_add(1) };
                *r = (*r).min(d);
            }
        });
    g
}

/// Passes 2 and 3 of the separable transform on `g` (pass 1's result), in place: no second
/// buffer of the map's size, only a few slabs.
fn across_y_and_z(mut g: Vec<u8>, [nx, ny, nz]: [usize; 3]) -> Vec<u8> {
    // Pass 2, along z: per y, the rows (y, 0..nz) into a slab ([z][x]); the slabs of a batch of
    // y are made in parallel (each reads only its own rows), then written back.
    let slab = nx * nz;
    let batch = (2 * rayon::current_num_threads()).clamp(1, ny);
    let mut h = vec![0u8; slab * batch];
    for y0 in (0..ny).step_by(batch) {
        let n = batch.min(ny - y0);
        h[..slab * n]
            .par_chunks_mut(slab)
            .enumerate()
            .for_each(|(i, hy)| {
                let y = y0 + i;
                envelope_across_rows(nx, nz, |z| &g[nx * (y + ny * z)..][..nx], hy);
            });
        g.par_chunks_mut(nx * ny).enumerate().for_each(|(z, gz)| {
            for i in 0..n {
                gz[nx * (y0 + i)..][..nx].copy_from_slice(&h[slab * i + nx * z..][..nx]);
            }
        });
    }
    drop(h);
    // Pass 3, along y: per z, the rows (0..ny, z) of slice z, from a copy, back into it.
    g.par_chunks_mut(nx * ny).for_each(|gz| {
        let src = gz.to_vec();
        envelope_across_rows(nx, ny, |y| &src[nx * y..][..nx], gz);
    });
    g
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn brute(mask: &[bool], [nx, ny, _]: [usize; 3]) -> Vec<u8> {
        let pts: Vec<(i64, i64, i64)> = (0..mask.len())
            .filter(|&i| mask[i])
            .map(|i| {
                (
                    (i % nx) as i64,
                    ((i / nx) % ny) as i64,
                    (i / (nx * ny)) as i64,
                )
            })
            .collect();
        (0..mask.len())
            .map(|i| {
                let (x, y, z) = (
                    (i % nx) as i64,
                    ((i / nx) % ny) as i64,
                    (i / (nx * ny)) as i64,
                );
                let d = pts
                    .iter()
                    .map(|p| (p.0 - x).abs().max((p.1 - y).abs()).max((p.2 - z).abs()))
                    .min()
                    .unwrap_or(255);
                d.min(255) as u8
            })
            .collect()
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn both_algorithms_are_exact(
            nx in 1usize..9, ny in 1usize..9, nz in 1usize..9,
            seed in any::<u64>(), density in 0.0f64..0.3
        ) {
            let mut s = seed | 1;
            let mask: Vec<bool> = (0..nx * ny * nz).map(|_| {
                s ^= s << 13; s ^= s >> 7; s ^= s << 17;
                (s % 1000) as f64 / 1000.0 < density
            }).collect();
            let want = brute(&mask, [nx, ny, nz]);
            prop_assert_eq!(&two_pass(&mask, [nx, ny, nz]), &want);
            prop_assert_eq!(&separable(&mask, [nx, ny, nz]), &want);
            let seed: Vec<u8> = mask.iter().map(|&m| if m { 0 } else { MAX_DISTANCE }).collect();
            prop_assert_eq!(&DistanceMap::from_seed(seed.clone(), [nx, ny, nz]).d, &want);
            prop_assert_eq!(&DistanceMap::from_seed_separable(seed, [nx, ny, nz]).d, &want);
            let seed: Vec<u8> = mask.iter().map(|&m| if m { 0 } else { MAX_DISTANCE }).collect();
            let (a, b) = (
                DistanceMap::coarse(&mask, [nx, ny, nz], 2, Algorithm::Separable),
                DistanceMap::coarse_of_seed(&seed, [nx, ny, nz], 2),
            );
            prop_assert_eq!(a.d, b.d);
        }
    }

    #[test]
    fn coarse_distances_bound_the_fine_ones() {
        let dims = [37, 20, 9];
        let mut mask = vec![false; dims[0] * dims[1] * dims[2]];
        mask[5 + 37 * (3 + 20 * 4)] = true;
        mask[30 + 37 * (17 + 20)] = true; // (30, 17, 1)
        let fine = DistanceMap::build(&mask, dims, Algorithm::Separable);
        let coarse = DistanceMap::coarse(&mask, dims, 8, Algorithm::Separable);
        assert_eq!(coarse.dims, [5, 3, 2]);
        for z in 0..dims[2] {
            for y in 0..dims[1] {
                for x in 0..dims[0] {
                    let b = coarse.get(x / 8, y / 8, z / 8) as usize;
                    let f = fine.get(x, y, z) as usize;
                    assert!(
                        f >= 8 * b.saturating_sub(1),
                        "({x},{y},{z}): fine {f}, coarse {b}"
                    );
                }
            }
        }
    }

    /// Distances past the clamp along every axis: the passes store clamped bytes, and the
    /// result must still be the exact clamped distance.
    #[test]
    fn clamped_passes_stay_exact_past_the_clamp() {
        let dims = [300, 270, 4];
        let mut mask = vec![false; dims[0] * dims[1] * dims[2]];
        for (x, y, z) in [(0, 0, 0), (10, 260, 3), (40, 130, 2)] {
            mask[x + dims[0] * (y + dims[1] * z)] = true;
        }
        let want = brute(&mask, dims);
        assert!(want.contains(&255) && want.iter().any(|&d| d > 200 && d < 255));
        assert_eq!(separable(&mask, dims), want);
        assert_eq!(two_pass(&mask, dims), want);
        let seed: Vec<u8> = mask
            .iter()
            .map(|&m| if m { 0 } else { MAX_DISTANCE })
            .collect();
        assert_eq!(DistanceMap::from_seed(seed.clone(), dims).d, want);
        assert_eq!(DistanceMap::from_seed_separable(seed, dims).d, want);
    }

    #[test]
    fn empty_mask_is_all_max_and_clamps() {
        let m = DistanceMap::build(&[false; 27], [3, 3, 3], Algorithm::Separable);
        assert!(m.d.iter().all(|&d| d == 255));
        let mut mask = vec![false; 300];
        mask[0] = true;
        let m = DistanceMap::build(&mask, [300, 1, 1], Algorithm::Separable);
        assert_eq!(m.d[299], 255);
        assert_eq!(m.d[200], 200);
    }
}
