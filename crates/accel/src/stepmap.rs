//! The paper's contribution: a per-voxel step code. For voxel v the code is the largest step d
//! (in base steps) such that one trapezoid over [0, d] integrates the classified extinction and
//! emission along a path from v to within ε of the unit-step rectangle rule, for every direction of
//! a set Ω, so that it holds whatever the view (Xia et al. 2002; ALGORITHMS.md §3).
//!
//! Along a path `p_k = v + k·u·Δ` (Δ the base step, u a unit world direction, trilinear samples,
//! post-classification):
//! `g_τ(k) = σ(f(p_k))·Δ` (optical depth of one base step) and `g_e(k) = g_τ(k)·c(f(p_k))` (c the
//! colour's luminance); `R(d) = Σ_{k<d} g(k)`, `T(d) = d·(g(0) + g(d))/2`, and
//! `er = max(|R_τ − T_τ|, |R_e − T_e|)`. The code is `max{d : er(v, u, d') < ε ...}` searched
//! downwards from `d_start` (the paper's semantics: the first d from the top that passes).
//!
//! Two encoders: the exhaustive one (the paper's slow reference: Ω = all primitive integer
//! directions in [−R, R]³, `d_start` half the volume size; a paper-literal mode that recomputes
//! every sum and a prefix-sum mode) and the heuristic one (the paper's fast method: start at 9,
//! or at the smallest already-encoded neighbour's code + 1; Ω14 = 6 axis and 8 diagonal
//! directions), sequential in raster order or parallel slice by slice (each slice then depends on
//! the previous one only, which keeps the result deterministic on any number of threads).

use rayon::prelude::*;

/// The codes vge stores are at most this (a u8; the heuristic caps at 9 anyway).
pub const MAX_CODE: u8 = 255;

/// The heuristic encoder's starting (and largest) step, the paper's H1.
pub const HEURISTIC_START: u8 = 9;

/// A scalar field and its classification, as the encoder sees them.
#[derive(Clone, Debug)]
pub struct Field<'a> {
    /// Voxel values (x fastest), in the units of the classification table.
    pub values: &'a [f32],
    /// Voxels along x, y, z.
    pub dims: [usize; 3],
    /// Row-major map from a unit world direction to the index-space displacement of one base
    /// step along it (`Δ · diag(1/spacing) · Dᵀ`, D the direction matrix).
    pub to_index: [[f32; 3]; 3],
    /// Per table bin: optical depth of one base step (σ·Δ).
    pub tau: &'a [f32],
    /// Per table bin: emitted luminance of one base step (σ·Δ·c).
    pub emission: &'a [f32],
    /// Value of bin 0 and bins per value unit (as `vge_transfer::Domain`).
    pub lo: f32,
    /// Bins per value unit.
    pub scale: f32,
}

impl Field<'_> {
    /// Index-space displacement of one base step along unit world direction u.
    #[inline(always)]
    fn displacement(&self, u: [f32; 3]) -> [f32; 3] {
        let m = &self.to_index;
        [0, 1, 2].map(|r| m[r][0] * u[0] + m[r][1] * u[1] + m[r][2] * u[2])
    }

    #[inline(always)]
    fn bin(&self, v: f32) -> usize {
        let x = ((v - self.lo) * self.scale + 0.5).max(0.0);
        (x as usize).min(self.tau.len() - 1)
    }

    /// Trilinear value at index-space point p, clamped to the grid.
    #[inline(always)]
    fn value(&self, p: [f32; 3]) -> f32 {
        let [nx, ny, nz] = self.dims;
        let mut i = [0usize; 3];
        let mut f = [0f32; 3];
        for a in 0..3 {
            let hi = (self.dims[a].max(2) - 2) as f32;
            let x = p[a].max(0.0);
            let c = x.min(hi) as usize;
            i[a] = c;
            f[a] = (x - c as f32).min(1.0);
        }
        let step = |a: usize, n: usize| if i[a] + 1 < n { 1 } else { 0 };
        let strides = (step(0, nx), step(1, ny) * nx, step(2, nz) * nx * ny);
        self.trilinear(i[0] + nx * (i[1] + ny * i[2]), strides, f)
    }

    /// [`Field::value`] at a point `p` whose cell lies inside the grid (each coordinate within
    /// `0 ..= dims - 2`): no clamps needed, the same value.
    #[inline(always)]
    fn value_inside(&self, p: [f32; 3]) -> f32 {
        let [nx, ny, _] = self.dims;
        let c = p.map(|x| x as usize);
        let f = [0, 1, 2].map(|a| p[a] - c[a] as f32);
        self.trilinear(c[0] + nx * (c[1] + ny * c[2]), (1, nx, nx * ny), f)
    }

    /// The trilinear blend of the cube at voxel `b` whose corners lie `strides` (x, y, z) apart,
    /// at fractions `f`.
    #[inline(always)]
    fn trilinear(&self, b: usize, (sx, sy, sz): (usize, usize, usize), f: [f32; 3]) -> f32 {
        let v = self.values;
        let l = |a: f32, b: f32, t: f32| a + (b - a) * t;
        let x00 = l(v[b], v[b + sx], f[0]);
        let x10 = l(v[b + sy], v[b + sy + sx], f[0]);
        let x01 = l(v[b + sz], v[b + sz + sx], f[0]);
        let x11 = l(v[b + sz + sy], v[b + sz + sy + sx], f[0]);
        l(l(x00, x10, f[1]), l(x01, x11, f[1]), f[2])
    }

    /// The classified integrands (τ, e) at index-space point p.
    #[inline(always)]
    fn g(&self, p: [f32; 3]) -> (f32, f32) {
        let b = self.bin(self.value(p));
        (self.tau[b], self.emission[b])
    }
}

/// The paper's Ω14: the 6 axis directions and the 8 body diagonals, unit world vectors.
pub fn omega14() -> Vec<[f32; 3]> {
    let mut v = vec![
        [1.0, 0.0, 0.0],
        [-1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, -1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.0, 0.0, -1.0],
    ];
    let s = 1.0 / 3f32.sqrt();
    for x in [-s, s] {
        for y in [-s, s] {
            for z in [-s, s] {
                v.push([x, y, z]);
            }
        }
    }
    v
}

fn gcd(a: i32, b: i32) -> i32 {
    if b == 0 { a.abs() } else { gcd(b, a % b) }
}

/// All primitive integer directions in [−r, r]³, normalised: 26 for r = 1, 98 for r = 2.
/// The set is centrally symmetric (rays cross a voxel both ways).
pub fn omega(r: i32) -> Vec<[f32; 3]> {
    let mut v = Vec::new();
    for x in -r..=r {
        for y in -r..=r {
            for z in -r..=r {
                if (x, y, z) == (0, 0, 0) || gcd(gcd(x, y), z) != 1 {
                    continue;
                }
                let l = ((x * x + y * y + z * z) as f32).sqrt();
                v.push([x as f32 / l, y as f32 / l, z as f32 / l]);
            }
        }
    }
    v
}

/// The integrands along direction `u` from voxel `v` for k = 0..=n, into `out`.
#[inline]
fn path(field: &Field, v: [usize; 3], u: [f32; 3], n: usize, out: &mut Vec<(f32, f32)>) {
    out.clear();
    let d = field.displacement(u);
    let p0 = v.map(|x| x as f32);
    let end = [0, 1, 2].map(|a| p0[a] + n as f32 * d[a]);
    // Where the whole path lies inside the grid's cells (clamping would change nothing: a line
    // between two points inside a box stays inside it), the samples are taken without clamps,
    // and along a whole-voxel displacement (an axis of isotropic voxels) without interpolating:
    // the same values, bit for bit, as `Field::value`.
    let inside = (0..3).all(|a| {
        let hi = field.dims[a] as f32 - 2.0;
        field.dims[a] >= 2 && p0[a].min(end[a]) >= 0.0 && p0[a].max(end[a]) <= hi
    });
    // (A whole number by a round trip through an integer: `fract` is a libm call here.)
    if inside && d.iter().all(|&x| (x as i32) as f32 == x) {
        let [nx, ny, _] = field.dims;
        let step = d[0] as isize + nx as isize * (d[1] as isize + ny as isize * d[2] as isize);
        let mut i = (v[0] + nx * (v[1] + ny * v[2])) as isize;
        for _ in 0..=n {
            let b = field.bin(field.values[i as usize]);
            out.push((field.tau[b], field.emission[b]));
            i += step;
        }
        return;
    }
    for k in 0..=n {
        let t = k as f32;
        let p = [p0[0] + t * d[0], p0[1] + t * d[1], p0[2] + t * d[2]];
        let value = if inside {
            field.value_inside(p)
        } else {
            field.value(p)
        };
        let b = field.bin(value);
        out.push((field.tau[b], field.emission[b]));
    }
}

/// The rectangle-against-trapezoid error for step d over one path's integrands `g` (prefix sums
/// `pre`, `pre[k] = Σ_{j<k} g(j)`).
#[inline]
fn error(g: &[(f32, f32)], pre: &[(f32, f32)], d: usize) -> f32 {
    let (r_t, r_e) = pre[d];
    let half = d as f32 * 0.5;
    let t_t = half * (g[0].0 + g[d].0);
    let t_e = half * (g[0].1 + g[d].1);
    (r_t - t_t).abs().max((r_e - t_e).abs())
}

fn prefix(g: &[(f32, f32)], pre: &mut Vec<(f32, f32)>) {
    pre.clear();
    let mut acc = (0.0f32, 0.0f32);
    pre.push(acc);
    for &(a, b) in g {
        acc.0 += a;
        acc.1 += b;
        pre.push(acc);
    }
}

/// The code of voxel `v`: the largest d in 1..=d_start with er < ε along every direction (prefix
/// sums: O(|Ω|·d_start) samples).
pub fn encode_voxel(
    field: &Field,
    v: [usize; 3],
    dirs: &[[f32; 3]],
    d_start: usize,
    eps: f32,
) -> u8 {
    encode_voxel_in(field, v, dirs, (d_start, eps), &mut Scratch::default())
}

/// The buffers of one encoder thread: a path's integrands and their prefix sums.
#[derive(Default)]
struct Scratch {
    g: Vec<(f32, f32)>,
    pre: Vec<(f32, f32)>,
}

/// [`encode_voxel`] in the buffers of `scratch` (no allocation per voxel).
fn encode_voxel_in(
    field: &Field,
    v: [usize; 3],
    dirs: &[[f32; 3]],
    (d_start, eps): (usize, f32),
    scratch: &mut Scratch,
) -> u8 {
    let Scratch { g, pre } = scratch;
    let mut d = d_start.max(1);
    // Lower d while some direction fails at it, until every direction passes at the same d. d
    // never drops below the answer (no direction fails there), so this finds the largest passing
    // d: the paper's "first d from the top", without testing every d for every direction.
    loop {
        let mut lowered = false;
        for u in dirs {
            if d == 1 {
                break;
            }
            path(field, v, *u, d, g);
            prefix(g, pre);
            while d > 1 && error(g, pre, d) >= eps {
                d -= 1;
                lowered = true;
            }
        }
        if !lowered || d == 1 {
            break;
        }
    }
    d.min(MAX_CODE as usize) as u8
}

/// The paper-literal exhaustive search: for each candidate d from the top, every sum is
/// recomputed from freshly sampled integrands (O(|Ω|·d_start²) samples). Same result as
/// [`encode_voxel`]; kept to time the paper's method.
pub fn encode_voxel_literal(
    field: &Field,
    v: [usize; 3],
    dirs: &[[f32; 3]],
    d_start: usize,
    eps: f32,
) -> u8 {
    let p0 = v.map(|x| x as f32);
    'd: for d in (2..=d_start.max(1)).rev() {
        for u in dirs {
            let step = field.displacement(*u);
            let at = |k: usize| {
                let t = k as f32;
                field.g([
                    p0[0] + t * step[0],
                    p0[1] + t * step[1],
                    p0[2] + t * step[2],
                ])
            };
            let (mut r_t, mut r_e) = (0.0f32, 0.0f32);
            for k in 0..d {
                let (a, b) = at(k);
                r_t += a;
                r_e += b;
            }
            let (g0, gd) = (at(0), at(d));
            let half = d as f32 * 0.5;
            let er = (r_t - half * (g0.0 + gd.0))
                .abs()
                .max((r_e - half * (g0.1 + gd.1)).abs());
            if er >= eps {
                continue 'd;
            }
        }
        return d.min(MAX_CODE as usize) as u8;
    }
    1
}

/// How the heuristic encoder orders its work.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Order {
    /// Strict raster order with the 13 causal neighbours (the paper's method, one thread).
    Sequential,
    /// Slice by slice, each voxel starting from its 9 neighbours in the previous slice; the voxels
    /// of a slice are encoded in parallel, deterministically.
    Slices,
}

/// True if every cell touching voxel v is empty (distance ≥ 1): the renderer reads codes only in
/// visible cells (it leaps over or steps through empty ones without a sample), so there the code
/// only feeds the neighbours' start (H2).
pub fn in_empty_space(cell_dist: &[u8], cells: [usize; 3], v: [usize; 3]) -> bool {
    let [cx, cy, cz] = cells;
    for dz in 0..2 {
        for dy in 0..2 {
            for dx in 0..2 {
                let (x, y, z) = (v[0] as isize - dx, v[1] as isize - dy, v[2] as isize - dz);
                if x < 0
                    || y < 0
                    || z < 0
                    || x as usize >= cx
                    || y as usize >= cy
                    || z as usize >= cz
                {
                    continue;
                }
                if cell_dist[x as usize + cx * (y as usize + cy * z as usize)] == 0 {
                    return false;
                }
            }
        }
    }
    true
}

/// The heuristic encoder: H1 (start at 9), H2 (start at the smallest encoded neighbour's code + 1),
/// H3 (Ω14). `cell_dist` is the distance map (x-fastest cells) of the same transfer function.
/// Returns one code per voxel, x fastest.
pub fn encode_heuristic(
    field: &Field,
    cell_dist: &[u8],
    cell_dims: [usize; 3],
    eps: f32,
    order: Order,
) -> Vec<u8> {
    let [nx, ny, nz] = field.dims;
    let dirs = omega14();
    let mut codes = vec![0u8; nx * ny * nz];
    let voxel = |codes: &[u8],
                 [x, y, z]: [usize; 3],
                 causal: &[(isize, isize, isize)],
                 scratch: &mut Scratch|
     -> u8 {
        if in_empty_space(cell_dist, cell_dims, [x, y, z]) {
            return HEURISTIC_START;
        }
        let mut start = HEURISTIC_START as usize;
        for &(dx, dy, dz) in causal {
            let (xx, yy, zz) = (x as isize + dx, y as isize + dy, z as isize + dz);
            if xx < 0 || yy < 0 || zz < 0 || xx as usize >= nx || yy as usize >= ny {
                continue;
            }
            let w = codes[xx as usize + nx * (yy as usize + ny * zz as usize)] as usize;
            start = start.min(w + 1);
        }
        encode_voxel_in(field, [x, y, z], &dirs, (start, eps), scratch)
    };
    match order {
        Order::Sequential => {
            let causal: Vec<(isize, isize, isize)> = (-1..=1)
                .flat_map(|dy| (-1..=1).flat_map(move |dx| [(dx, dy, -1)]))
                .chain((-1..=1).map(|dx| (dx, -1, 0)))
                .chain([(-1, 0, 0)])
                .collect();
            let mut scratch = Scratch::default();
            for z in 0..nz {
                for y in 0..ny {
                    for x in 0..nx {
                        let c = voxel(&codes, [x, y, z], &causal, &mut scratch);
                        codes[x + nx * (y + ny * z)] = c;
                    }
                }
            }
        }
        Order::Slices => {
            let causal: Vec<(isize, isize, isize)> = (-1..=1)
                .flat_map(|dy| (-1..=1).map(move |dx| (dx, dy, -1)))
                .collect();
            let slice = nx * ny;
            for z in 0..nz {
                // Voxels of slice z read only slice z-1, which lies in `done` at its usual index.
                let (done, rest) = codes.split_at_mut(z * slice);
                let done: &[u8] = done;
                rest[..slice].par_chunks_mut(nx).enumerate().for_each_init(
                    Scratch::default,
                    |scratch, (y, row)| {
                        for (x, c) in row.iter_mut().enumerate() {
                            *c = voxel(done, [x, y, z], &causal, scratch);
                        }
                    },
                );
            }
        }
    }
    codes
}

/// The exhaustive encoder over `voxels` (linear indices; all voxels when `None`), in parallel:
/// directions `dirs`, search from `d_start` down, prefix sums or (`literal`) the paper's
/// recomputation. Returns the codes of the listed voxels, in order.
pub fn encode_exhaustive(
    field: &Field,
    dirs: &[[f32; 3]],
    d_start: usize,
    eps: f32,
    literal: bool,
    voxels: Option<&[usize]>,
) -> Vec<u8> {
    let [nx, ny, nz] = field.dims;
    let at = |i: usize| [i % nx, (i / nx) % ny, i / (nx * ny)];
    let one = |i: usize| {
        if literal {
            encode_voxel_literal(field, at(i), dirs, d_start, eps)
        } else {
            encode_voxel(field, at(i), dirs, d_start, eps)
        }
    };
    match voxels {
        Some(list) => list.par_iter().map(|&i| one(i)).collect(),
        None => (0..nx * ny * nz).into_par_iter().map(one).collect(),
    }
}

/// The largest error of a step of `d` from voxel `v` over `dirs` (for checking a code).
pub fn max_error(field: &Field, v: [usize; 3], dirs: &[[f32; 3]], d: usize) -> f32 {
    let mut g = Vec::new();
    let mut pre = Vec::new();
    dirs.iter()
        .map(|u| {
            path(field, v, *u, d, &mut g);
            prefix(&g, &mut pre);
            error(&g, &pre, d)
        })
        .fold(0.0, f32::max)
}

/// Per cell (x fastest over `cell_dims`), the smallest code of its 8 corner voxels: the step a ray
/// may take from anywhere in the cell.
pub fn cell_codes(codes: &[u8], dims: [usize; 3], cell_dims: [usize; 3]) -> Vec<u8> {
    let [nx, ny, nz] = dims;
    let [cx, cy, cz] = cell_dims;
    let mut out = vec![0u8; cx * cy * cz];
    out.par_chunks_mut(cx * cy).enumerate().for_each(|(z, sl)| {
        let z1 = (z + 1).min(nz - 1);
        for y in 0..cy {
            let y1 = (y + 1).min(ny - 1);
            for x in 0..cx {
                let x1 = (x + 1).min(nx - 1);
                let at = |x: usize, y: usize, z: usize| codes[x + nx * (y + ny * z)];
                let m = [
                    at(x, y, z),
                    at(x1, y, z),
                    at(x, y1, z),
                    at(x1, y1, z),
                    at(x, y, z1),
                    at(x1, y, z1),
                    at(x, y1, z1),
                    at(x1, y1, z1),
                ];
                sl[x + cx * y] = *m.iter().min().expect("8 corners");
            }
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A field over `values` with a classification of 256 bins over 0..255 where the optical depth
    /// of a base step is `value / 255 * k` and the emission half of it.
    fn field<'a>(values: &'a [f32], dims: [usize; 3], tau: &'a [f32], em: &'a [f32]) -> Field<'a> {
        Field {
            values,
            dims,
            to_index: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            tau,
            emission: em,
            lo: 0.0,
            scale: 1.0,
        }
    }

    fn tables(k: f32) -> (Vec<f32>, Vec<f32>) {
        let tau: Vec<f32> = (0..256).map(|i| i as f32 / 255.0 * k).collect();
        let em = tau.iter().map(|t| 0.5 * t).collect();
        (tau, em)
    }

    fn noise(n: usize, seed: u64) -> Vec<f32> {
        let mut s = seed | 1;
        (0..n)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                (s % 256) as f32
            })
            .collect()
    }

    #[test]
    fn paths_inside_and_along_whole_voxels_sample_as_the_clamped_field_does() {
        let dims = [13, 11, 9];
        let values: Vec<f32> = noise(13 * 11 * 9, 7).iter().map(|v| v * 0.93).collect();
        let (tau, em) = tables(0.5);
        let mut f = field(&values, dims, &tau, &em);
        let mut dirs = omega(2);
        dirs.push([0.6, 0.0, 0.8]);
        // Isotropic voxels (axis paths by whole voxels) and anisotropic ones (none).
        for m in [1.0, 0.5] {
            f.to_index = [[1.0, 0.0, 0.0], [0.0, m, 0.0], [0.0, 0.0, 1.0]];
            let mut out = Vec::new();
            for v in [[0, 0, 0], [6, 5, 4], [12, 10, 8], [3, 9, 1]] {
                for u in &dirs {
                    for n in [1, 3, 9] {
                        path(&f, v, *u, n, &mut out);
                        let d = f.displacement(*u);
                        let want: Vec<(f32, f32)> = (0..=n)
                            .map(|k| {
                                let t = k as f32;
                                f.g([0, 1, 2].map(|a| v[a] as f32 + t * d[a]))
                            })
                            .collect();
                        assert_eq!(out, want, "{v:?} {u:?} {n} {m}");
                    }
                }
            }
        }
    }

    #[test]
    fn direction_sets_have_the_documented_sizes() {
        assert_eq!(omega(1).len(), 26);
        assert_eq!(omega(2).len(), 98);
        assert_eq!(omega(3).len(), 290);
        assert_eq!(omega14().len(), 14);
        // Centrally symmetric.
        for u in omega(2) {
            assert!(
                omega(2)
                    .iter()
                    .any(|w| (0..3).all(|a| (w[a] + u[a]).abs() < 1e-6))
            );
        }
    }

    #[test]
    fn constant_fields_take_the_longest_step() {
        let dims = [12, 12, 12];
        let v = vec![100.0f32; 12 * 12 * 12];
        let (t, e) = tables(0.5);
        let f = field(&v, dims, &t, &e);
        assert_eq!(encode_voxel(&f, [6, 6, 6], &omega14(), 9, 1e-3), 9);
        assert_eq!(encode_voxel_literal(&f, [6, 6, 6], &omega(2), 5, 1e-3), 5);
    }

    #[test]
    fn codes_honour_the_error_bound_along_every_direction() {
        let dims = [10, 9, 8];
        let v = noise(10 * 9 * 8, 7);
        let (t, e) = tables(0.05);
        let f = field(&v, dims, &t, &e);
        let dirs = omega14();
        for eps in [0.01f32, 0.05, 0.2] {
            for z in 0..8 {
                for y in 0..9 {
                    for x in 0..10 {
                        let d = encode_voxel(&f, [x, y, z], &dirs, 9, eps) as usize;
                        if d > 1 {
                            let er = max_error(&f, [x, y, z], &dirs, d);
                            assert!(er < eps, "({x},{y},{z}) code {d}: error {er} >= {eps}");
                        }
                        // The next step up fails somewhere (the search is from the top, so a
                        // code below 9 means d+1 failed).
                        if d < 9 {
                            assert!(max_error(&f, [x, y, z], &dirs, d + 1) >= eps || d == 1);
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn literal_and_prefix_searches_agree() {
        let dims = [7, 7, 7];
        let v = noise(343, 99);
        let (t, e) = tables(0.02);
        let f = field(&v, dims, &t, &e);
        let dirs = omega(1);
        let a = encode_exhaustive(&f, &dirs, 4, 0.03, false, None);
        let b = encode_exhaustive(&f, &dirs, 4, 0.03, true, None);
        assert_eq!(a, b);
        let some = [0usize, 17, 200, 342];
        assert_eq!(
            encode_exhaustive(&f, &dirs, 4, 0.03, false, Some(&some)),
            some.map(|i| a[i])
        );
    }

    #[test]
    fn parallel_slices_are_deterministic_and_close_to_raster_order() {
        let dims = [16, 12, 10];
        // A smooth field with some structure.
        let v: Vec<f32> = (0..16 * 12 * 10)
            .map(|i| {
                let (x, y, z) = ((i % 16) as f32, ((i / 16) % 12) as f32, (i / 192) as f32);
                128.0 + 100.0 * ((x * 0.4).sin() * (y * 0.3).cos() + 0.3 * (z * 0.5).sin())
            })
            .collect();
        let (t, e) = tables(0.2);
        let f = field(&v, dims, &t, &e);
        let cells = [15, 11, 9];
        let dist = vec![0u8; 15 * 11 * 9];
        let a = encode_heuristic(&f, &dist, cells, 0.02, Order::Slices);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let b = pool.install(|| encode_heuristic(&f, &dist, cells, 0.02, Order::Slices));
        assert_eq!(a, b);
        let c = encode_heuristic(&f, &dist, cells, 0.02, Order::Sequential);
        let same = a.iter().zip(&c).filter(|(x, y)| x == y).count();
        assert!(same * 10 >= a.len() * 8, "{same} of {} agree", a.len());
        // Every code holds along Ω14.
        for (i, &d) in a.iter().enumerate() {
            let p = [i % 16, (i / 16) % 12, i / 192];
            if d > 1 {
                assert!(max_error(&f, p, &omega14(), d as usize) < 0.02);
            }
        }
        assert!(a.iter().any(|&d| d > 1) && a.iter().any(|&d| d < 9));
    }

    #[test]
    fn empty_space_gets_the_start_code_and_cells_take_the_minimum() {
        let dims = [4, 4, 4];
        let v = noise(64, 3);
        let (t, e) = tables(1.0);
        let f = field(&v, dims, &t, &e);
        let dist = vec![5u8; 27];
        let codes = encode_heuristic(&f, &dist, [3, 3, 3], 0.01, Order::Slices);
        assert!(codes.iter().all(|&c| c == HEURISTIC_START));
        let mut c = vec![9u8; 64];
        c[21] = 2; // voxel (1, 1, 1)
        let cc = cell_codes(&c, dims, [3, 3, 3]);
        assert_eq!(cc[0], 2);
        assert_eq!(cc[13], 2);
        assert_eq!(cc[26], 9);
    }
}
