//! The shadows' sweep: the light's transmittance at every voxel centre, slice by slice along
//! the axis the light runs most along, from the slice nearest the light. A voxel's light comes
//! from the point one slice nearer the light along the light's direction (bilinear in that
//! slice, the light entering unattenuated from outside the volume), attenuated over the slice
//! step by the trapezoid of the two points' extinctions (Behrens and Ratering 1998 propagate
//! light through slices the same way). Each slice's rows run in parallel.
//!
//! What a voxel keeps is the light [`BIAS_SLICES`] slices nearer the light along the light's
//! direction: a surface's own material does not shadow it. (A sample on an opaque surface lies
//! a little inside it, where the light has already crossed some of the surface; read there,
//! every lit surface would darken with the angle of the light. Shadow maps add a bias for the
//! same reason.) The reference's shadow rays start as far out ([`bias`]).

use rayon::prelude::*;

use super::byte;
use crate::extinction::exp_neg;

/// How many slices nearer the light a voxel's light is taken.
pub(crate) const BIAS_SLICES: usize = 2;

/// The world distance along the light at which a voxel's light is taken: [`BIAS_SLICES`]
/// slices of the sweep, for the light's index-space direction `di` (voxels per world unit).
pub(crate) fn bias(di: [f64; 3]) -> f64 {
    let da = di.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    BIAS_SLICES as f64 / da
}

/// Fills byte 0 of `out` (x fastest, `dims`) with the transmittance from the light, whose
/// direction in index space is `di` (voxels per world unit along the unit world direction
/// towards the light), through the extinction `sigma(x, y, z)` per world unit of each voxel.
pub(super) fn shadows<F>(sigma: &F, dims: [usize; 3], di: [f64; 3], out: &mut [[u8; 2]])
where
    F: Fn(usize, usize, usize) -> f32 + Sync,
{
    // The sweep's axis a, and the slice's axes b (along a row) and c (across rows).
    let a = (0..3)
        .max_by(|&i, &j| di[i].abs().total_cmp(&di[j].abs()))
        .expect("three axes");
    let (b, c) = match a {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    };
    let da = di[a].abs();
    if !(da > 0.0 && da.is_finite()) {
        return;
    }
    // Per slice towards the light: the row and column offsets, the world distance.
    let (ob, oc, ds) = ((di[b] / da) as f32, (di[c] / da) as f32, (1.0 / da) as f32);
    let (na, nb, nc) = (dims[a], dims[b], dims[c]);
    let stride = [1, dims[0], dims[0] * dims[1]];
    let (sa, sb, sc) = (stride[a], stride[b], stride[c]);
    let mut prev = vec![(1f32, 0f32); nb * nc];
    let mut cur = vec![(1f32, 0f32); nb * nc];
    // The slice BIAS_SLICES = 2 nearer the light, where what a voxel keeps is read.
    let mut far = vec![(1f32, 0f32); nb * nc];
    let mut kept = vec![1f32; nb * nc];
    let (fb, fc) = (BIAS_SLICES as f32 * ob, BIAS_SLICES as f32 * oc);
    for step in 0..na {
        // The light enters from the +a side when it lies towards +a.
        let k = if di[a] > 0.0 { na - 1 - step } else { step };
        cur.par_chunks_mut(nb).enumerate().for_each(|(v, row)| {
            for (u, e) in row.iter_mut().enumerate() {
                let mut p = [0usize; 3];
                (p[a], p[b], p[c]) = (k, u, v);
                let s = sigma(p[0], p[1], p[2]);
                *e = if step == 0 {
                    (1.0, s)
                } else {
                    let (t, sq) = bilinear(&prev, nb, nc, u as f32 + ob, v as f32 + oc);
                    (t * exp_neg(ds * 0.5 * (s + sq)), s)
                };
            }
        });
        if step >= BIAS_SLICES {
            kept.par_chunks_mut(nb).enumerate().for_each(|(v, row)| {
                for (u, e) in row.iter_mut().enumerate() {
                    *e = bilinear(&far, nb, nc, u as f32 + fb, v as f32 + fc).0;
                }
            });
        }
        for v in 0..nc {
            let row = &kept[v * nb..(v + 1) * nb];
            let at = k * sa + v * sc;
            for (u, &t) in row.iter().enumerate() {
                out[at + u * sb][0] = byte(t);
            }
        }
        // far <- prev <- cur (cur is rewritten whole next slice).
        std::mem::swap(&mut far, &mut prev);
        std::mem::swap(&mut prev, &mut cur);
    }
}

/// The (transmittance, extinction) of slice `s` (`nb` x `nc`, rows along b) at `(qb, qc)`,
/// bilinear; outside the slice the light is unattenuated and the extinction zero.
#[inline(always)]
fn bilinear(s: &[(f32, f32)], nb: usize, nc: usize, qb: f32, qc: f32) -> (f32, f32) {
    let (fb, fc) = (qb.floor(), qc.floor());
    let (tb, tc) = (qb - fb, qc - fc);
    let (ib, ic) = (fb as i64, fc as i64);
    let at = |i: i64, j: i64| {
        if i >= 0 && j >= 0 && (i as usize) < nb && (j as usize) < nc {
            s[j as usize * nb + i as usize]
        } else {
            (1.0, 0.0)
        }
    };
    let lerp =
        |x: (f32, f32), y: (f32, f32), t: f32| (x.0 + (y.0 - x.0) * t, x.1 + (y.1 - x.1) * t);
    let r0 = lerp(at(ib, ic), at(ib + 1, ic), tb);
    let r1 = lerp(at(ib, ic + 1), at(ib + 1, ic + 1), tb);
    lerp(r0, r1, tc)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_slab_attenuates_what_lies_behind_it_and_nothing_beside() {
        // A slab of extinction 0.5 per unit at x = 4..=5 of a 12 x 6 x 6 grid, lit from +x.
        let dims = [12, 6, 6];
        let sigma = |x: usize, _: usize, _: usize| if (4..=5).contains(&x) { 0.5 } else { 0.0 };
        let mut out = vec![[255u8; 2]; 12 * 36];
        shadows(&sigma, dims, [1.0, 0.0, 0.0], &mut out);
        // A voxel keeps the light two slices nearer the light (the bias): t(x) is what voxel
        // x - 2 keeps.
        let t = |x: usize| out[x - BIAS_SLICES + 12 * (3 + 6 * 3)][0] as f32 / 255.0;
        assert_eq!(t(11), 1.0);
        assert_eq!(t(6), 1.0);
        assert!((t(5) - (-0.25f32).exp()).abs() < 1.0 / 255.0, "{}", t(5));
        // Behind the slab: the trapezoid over 6 -> 5 (0.25), 5 -> 4 (0.5), 4 -> 3 (0.25).
        let want = (-1.0f32).exp();
        assert!((t(3) - want).abs() < 1.0 / 255.0, "{} vs {want}", t(3));
        assert!((t(2) - want).abs() < 1.0 / 255.0);
        // Lit from -x instead, the far side is the other one.
        let mut out = vec![[255u8; 2]; 12 * 36];
        shadows(&sigma, dims, [-1.0, 0.0, 0.0], &mut out);
        assert_eq!(out[12 * 21][0], 255);
        assert!((out[11 + 12 * 21][0] as f32 / 255.0 - want).abs() < 1.0 / 255.0);
        assert_eq!(
            out[5 + 12 * 21][0],
            255,
            "the bias: voxel 5 keeps the light at 3"
        );
    }
}
