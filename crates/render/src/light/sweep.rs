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

use super::{Order, byte};
use crate::extinction::exp_neg;

/// How many slices nearer the light a voxel's light is taken.
pub(crate) const BIAS_SLICES: usize = 2;

/// The world distance along the light at which a voxel's light is taken: [`BIAS_SLICES`]
/// slices of the sweep, for the light's index-space direction `di` (voxels per world unit).
pub(crate) fn bias(di: [f64; 3]) -> f64 {
    let da = di.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    BIAS_SLICES as f64 / da
}

/// The border of the sweep's slices, light entering unattenuated through it: the bilinear
/// reads of the slice one nearer the light (offsets up to 1) and of the slice [`BIAS_SLICES`]
/// nearer (up to 2) stay inside the padded slice without a test.
const PAD: usize = 3;

/// The axis a light of index-space direction `di` runs most along: the sweep's.
pub(super) fn axis(di: [f64; 3]) -> usize {
    (0..3)
        .max_by(|&i, &j| di[i].abs().total_cmp(&di[j].abs()))
        .expect("three axes")
}

/// The transmittance from the light, as bytes, at each voxel in `order` (a sweep along
/// [`axis`] of `di`), for a light whose direction in index space is `di` (voxels per world
/// unit along the unit world direction towards the light), through each voxel's extinction
/// `sigma` per world unit (in `order`).
pub(super) fn shadows(sigma: &[f32], order: Order, di: [f64; 3]) -> Vec<u8> {
    let (a, b, c) = (order.a, order.b, order.c);
    let [na, nb, nc] = order.n;
    let mut out = vec![255u8; sigma.len()];
    let da = di[a].abs();
    if !(da > 0.0 && da.is_finite()) {
        return out;
    }
    // Per slice towards the light: the row and column offsets, the world distance.
    let (ob, oc, ds) = ((di[b] / da) as f32, (di[c] / da) as f32, (1.0 / da) as f32);
    // Padded slices of (transmittance, extinction), rows along b: this one, the one before
    // (nearer the light), and the one BIAS_SLICES = 2 nearer, where a voxel's light is read.
    let pb = nb + 2 * PAD;
    let fresh = vec![(1f32, 0f32); pb * (nc + 2 * PAD)];
    let (mut far, mut prev, mut cur) = (fresh.clone(), fresh.clone(), fresh);
    let pad = PAD as f32;
    let (fb, fc) = (BIAS_SLICES as f32 * ob + pad, BIAS_SLICES as f32 * oc + pad);
    let (ob, oc) = (ob + pad, oc + pad);
    let slice = nb * nc;
    for step in 0..na {
        // The light enters from the +a side when it lies towards +a.
        let k = if di[a] > 0.0 { na - 1 - step } else { step };
        let here = &sigma[k * slice..(k + 1) * slice];
        let rows = cur[PAD * pb..(PAD + nc) * pb].par_chunks_mut(pb);
        rows.zip(here.par_chunks(nb))
            .enumerate()
            .for_each(|(v, (row, sig))| {
                let row = &mut row[PAD..PAD + nb];
                if step == 0 {
                    for (e, &s) in row.iter_mut().zip(sig) {
                        *e = (1.0, s);
                    }
                    return;
                }
                let qc = v as f32 + oc;
                for (u, (e, &s)) in row.iter_mut().zip(sig).enumerate() {
                    let (t, sq) = bilinear(&prev, pb, u as f32 + ob, qc);
                    *e = (t * exp_neg(ds * 0.5 * (s + sq)), s);
                }
            });
        // What the voxels of slice k keep: the light BIAS_SLICES nearer the light.
        if step >= BIAS_SLICES {
            let far = &far;
            out[k * slice..(k + 1) * slice]
                .par_chunks_mut(nb)
                .enumerate()
                .for_each(|(v, row)| {
                    let qc = v as f32 + fc;
                    for (u, o) in row.iter_mut().enumerate() {
                        *o = byte(bilinear(far, pb, u as f32 + fb, qc).0);
                    }
                });
        }
        // far <- prev <- cur (cur's interior is rewritten whole by the next slice).
        std::mem::swap(&mut far, &mut prev);
        std::mem::swap(&mut prev, &mut cur);
    }
    out
}

/// The (transmittance, extinction) of padded slice `s` (rows `pb` long) at padded coordinates
/// `(qb, qc)`, bilinear (the border holds unattenuated light, zero extinction).
#[inline(always)]
fn bilinear(s: &[(f32, f32)], pb: usize, qb: f32, qc: f32) -> (f32, f32) {
    // qb, qc >= PAD - BIAS_SLICES >= 1 and below the padded size less one: in range.
    let (ib, ic) = (qb as usize, qc as usize);
    let (tb, tc) = (qb - ib as f32, qc - ic as f32);
    let i = ic * pb + ib;
    let lerp =
        |x: (f32, f32), y: (f32, f32), t: f32| (x.0 + (y.0 - x.0) * t, x.1 + (y.1 - x.1) * t);
    let r0 = lerp(s[i], s[i + 1], tb);
    let r1 = lerp(s[i + pb], s[i + pb + 1], tb);
    lerp(r0, r1, tc)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_slab_attenuates_what_lies_behind_it_and_nothing_beside() {
        // A slab of extinction 0.5 per unit at x = 4..=5 of a 12 x 6 x 6 grid, lit from +x.
        let dims = [12, 6, 6];
        // In the sweep's order along x: slices x, rows along y.
        let order = Order::new(0, dims);
        let sigma: Vec<f32> = (0..12 * 36)
            .map(|i| {
                if (4..=5).contains(&(i / 36)) {
                    0.5
                } else {
                    0.0
                }
            })
            .collect();
        let t = shadows(&sigma, order, [1.0, 0.0, 0.0]);
        let out: Vec<[u8; 2]> = (0..12 * 36)
            .map(|i| [t[order.index([i % 12, i / 12 % 6, i / 72])], 255])
            .collect();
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
        let t = shadows(&sigma, order, [-1.0, 0.0, 0.0]);
        let out: Vec<[u8; 2]> = (0..12 * 36)
            .map(|i| [t[order.index([i % 12, i / 12 % 6, i / 72])], 255])
            .collect();
        assert_eq!(out[12 * 21][0], 255);
        assert!((out[11 + 12 * 21][0] as f32 / 255.0 - want).abs() < 1.0 / 255.0);
        assert_eq!(
            out[5 + 12 * 21][0],
            255,
            "the bias: voxel 5 keeps the light at 3"
        );
    }
}
