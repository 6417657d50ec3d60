//! Ambient occlusion: how much of the space within the occlusion radius around a point is
//! filled, from each voxel's opacity over one voxel length, averaged on a grid of half the
//! resolution (occlusion is smooth at the radius's scale) and blurred there by two box passes
//! per axis (a tent a radius wide; the space outside the volume is empty). The visibility is
//! `2 (1 - filled)` capped at 1: a point on a flat opaque surface (half its neighbourhood
//! filled) keeps its light, a crevice (more than half) darkens, a point deep in a fold goes
//! dark; soft, since the blur is, and without noise, since nothing is sampled at random
//! (after the obscurance of Zhukov et al. 1998 and the density-based volume occlusion of
//! Schlegel et al. 2011, made by filtering rather than by rays).

use rayon::prelude::*;

use super::{Order, byte, opacity_of};

/// Fills byte 1 of `out` (x fastest, `dims`) with the ambient visibility at each voxel for
/// each voxel's extinction `sigma` per world unit (in `order`), voxels `h` world units long, and
/// an occlusion radius of `radius` voxels.
pub(super) fn ambient(sigma: &[f32], order: Order, h: f32, radius: f32, out: &mut [[u8; 2]]) {
    let dims = order.dims;
    let hd = dims.map(|n| n.div_ceil(2));
    let [hx, hy, hz] = hd;
    // Each half-resolution cell: the mean opacity of its (up to) 2x2x2 voxels.
    let mut filled = vec![0f32; hx * hy * hz];
    filled
        .par_chunks_mut(hx)
        .enumerate()
        .for_each(|(row, out)| {
            let (cy, cz) = (row % hy, row / hy);
            for (cx, o) in out.iter_mut().enumerate() {
                let (mut sum, mut n) = (0f32, 0f32);
                for z in 2 * cz..(2 * cz + 2).min(dims[2]) {
                    for y in 2 * cy..(2 * cy + 2).min(dims[1]) {
                        for x in 2 * cx..(2 * cx + 2).min(dims[0]) {
                            sum += opacity_of(sigma[order.index([x, y, z])] * h);
                            n += 1.0;
                        }
                    }
                }
                *o = sum / n;
            }
        });
    // Two box passes per axis of half-width r cells: a tent about the radius wide.
    let r = ((radius * 0.5 * 0.5).round() as usize).max(1);
    for _ in 0..2 {
        for axis in 0..3 {
            filled = box_pass(&filled, hd, axis, r);
        }
    }
    let vis: Vec<f32> = filled.iter().map(|&f| (2.0 * (1.0 - f)).min(1.0)).collect();
    // Back to full resolution, trilinear (voxel x lies at (x - 0.5) / 2 of the half grid).
    let at = |a: usize, x: usize| {
        let q = ((x as f32 - 0.5) * 0.5).max(0.0).min((hd[a] - 1) as f32);
        let i = (q as usize).min(hd[a].saturating_sub(2));
        (i, (q - i as f32).min(1.0), (i + 1).min(hd[a] - 1))
    };
    out.par_chunks_mut(dims[0])
        .enumerate()
        .for_each(|(row, out)| {
            let (y, z) = (row % dims[1], row / dims[1]);
            let ((y0, fy, y1), (z0, fz, z1)) = (at(1, y), at(2, z));
            let v = |x: usize, y: usize, z: usize| vis[x + hx * (y + hy * z)];
            for (x, o) in out.iter_mut().enumerate() {
                let (x0, fx, x1) = at(0, x);
                let l = |a: f32, b: f32, t: f32| a + (b - a) * t;
                let c0 = l(
                    l(v(x0, y0, z0), v(x1, y0, z0), fx),
                    l(v(x0, y1, z0), v(x1, y1, z0), fx),
                    fy,
                );
                let c1 = l(
                    l(v(x0, y0, z1), v(x1, y0, z1), fx),
                    l(v(x0, y1, z1), v(x1, y1, z1), fx),
                    fy,
                );
                o[1] = byte(l(c0, c1, fz));
            }
        });
}

/// The mean over a window of `2r + 1` cells along `axis` of `data` (`dims`, x fastest), the
/// cells outside taken as empty.
fn box_pass(data: &[f32], dims: [usize; 3], axis: usize, r: usize) -> Vec<f32> {
    let [nx, ny, nz] = dims;
    let w = 1.0 / (2 * r + 1) as f32;
    let mut out = vec![0f32; data.len()];
    out.par_chunks_mut(nx).enumerate().for_each(|(row, o)| {
        let (y, z) = (row % ny, row / ny);
        match axis {
            0 => {
                for (x, o) in o.iter_mut().enumerate() {
                    let lo = x.saturating_sub(r);
                    let hi = (x + r).min(nx - 1);
                    let s: f32 = data[row * nx + lo..=row * nx + hi].iter().sum();
                    *o = s * w;
                }
            }
            _ => {
                let (i, n) = if axis == 1 { (y, ny) } else { (z, nz) };
                for j in i.saturating_sub(r)..=(i + r).min(n - 1) {
                    let src = if axis == 1 { j + ny * z } else { y + ny * j };
                    for (o, &v) in o.iter_mut().zip(&data[src * nx..(src + 1) * nx]) {
                        *o += v;
                    }
                }
                for o in o.iter_mut() {
                    *o *= w;
                }
            }
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flat_surface_keeps_its_light_and_a_corner_darkens() {
        // An opaque floor z < 8 and wall x < 8 of a 32^3 grid meet in a crevice along y.
        let n = 32;
        let sigma: Vec<f32> = (0..n * n * n)
            .map(|i| {
                if i / (n * n) < 8 || i % n < 8 {
                    50.0
                } else {
                    0.0
                }
            })
            .collect();
        let mut out = vec![[255u8; 2]; n * n * n];
        ambient(&sigma, Order::new(2, [n; 3]), 1.0, 6.0, &mut out);
        let a = |x: usize, y: usize, z: usize| out[x + n * (y + n * z)][1] as f32 / 255.0;
        // On the floor, far from the wall: lit; in the air far from both: lit.
        assert!(a(24, 16, 8) > 0.9, "floor {}", a(24, 16, 8));
        assert!(a(24, 16, 24) > 0.99);
        // In the crevice where floor and wall meet: dark.
        let crevice = a(8, 16, 8);
        assert!(crevice < 0.75, "crevice {crevice}");
    }
}
