//! Lookup tables: the transfer function sampled at the resolution of the data, with opacity
//! corrected for the actual step, and a prefix count of visible bins for exact emptiness tests.

use crate::TransferFunction;

/// How the renderer's sampled values (in its stored units) map to table bins.
///
/// Stored value `s` is physical value `s * slope + offset` (the offset lets signed data be stored
/// unsigned). Bin `i` holds stored value `lo + i / scale`; a sample `s` reads bin
/// `round((s - lo) * scale)`, clamped. For integer data there are up to four bins per integer
/// step and never fewer than one, so 16-bit data keeps its full resolution (up to 65536 bins).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Domain {
    /// Stored value of bin 0.
    pub lo: f32,
    /// Bins per stored unit.
    pub scale: f32,
    /// Number of bins.
    pub bins: usize,
    /// `bins - 1` as f32, the clamp of a bin index. Private: [`Domain::bin`] converts unchecked
    /// below it, so only [`Domain::new`] may set it (to at most `MAX_BINS - 1`).
    top: f32,
    /// Physical value = stored * slope + offset.
    pub slope: f64,
    /// See `slope`.
    pub offset: f64,
}

/// What values a domain's data takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Values {
    /// Whole numbers (integer voxel types): whole bins per step.
    Integers,
    /// Any real number (float voxel types): the most bins.
    Reals,
}

/// The most bins a table has.
pub const MAX_BINS: usize = 65536;

impl Domain {
    /// A domain over stored values `lo..=hi`; [`Values::Integers`] get whole bins per step.
    pub fn new(lo: f64, hi: f64, values: Values, slope: f64, offset: f64) -> Domain {
        let span = (hi - lo).max(0.0);
        let (scale, bins) = if span == 0.0 {
            (1.0, 1)
        } else if values == Values::Integers {
            let k = ((MAX_BINS - 1) as f64 / span).floor().clamp(1.0, 4.0);
            let bins = ((span * k).round() as usize + 1).min(MAX_BINS);
            (k, bins)
        } else {
            ((MAX_BINS - 1) as f64 / span, MAX_BINS)
        };
        Domain {
            lo: lo as f32,
            scale: scale as f32,
            bins,
            top: (bins - 1) as f32,
            slope,
            offset,
        }
    }

    /// The bin a stored sample value falls in.
    #[inline(always)]
    pub fn bin(&self, s: f32) -> usize {
        // max/min map NaN to 0 and clamp, so the conversion is always in range.
        let x = ((s - self.lo) * self.scale + 0.5).max(0.0).min(self.top);
        // SAFETY: max/min make x finite and in 0..=top, and top <= MAX_BINS - 1 (set only by
        // `Domain::new`), which fits u32.
        unsafe { x.to_int_unchecked::<u32>() as usize }
    }

    /// The physical value at the centre of bin `i`.
    pub fn physical(&self, i: usize) -> f64 {
        (self.lo as f64 + i as f64 / self.scale as f64) * self.slope + self.offset
    }

    /// The stored value of a physical value.
    pub fn stored(&self, v: f64) -> f64 {
        (v - self.offset) / self.slope
    }
}

/// Opacity of a step `ell` times as long as the unit the opacity `a` refers to:
/// `1 - (1 - a)^ell`, exact for constant extinction.
#[inline]
pub fn correct_opacity(a: f64, ell: f64) -> f64 {
    if a >= 1.0 {
        1.0
    } else if a <= 0.0 {
        0.0
    } else {
        1.0 - (1.0 - a).powf(ell)
    }
}

/// A transfer function tabulated for one step length.
#[derive(Clone, Debug)]
pub struct Lut {
    /// The bin mapping.
    pub domain: Domain,
    /// Per bin: colour r, g, b and the opacity of one step.
    pub rgba: Vec<[f32; 4]>,
    /// Per bin: extinction per world unit, `-ln(1 - a) / unit_distance` (capped for a = 1).
    pub sigma: Vec<f32>,
    /// `visible[i]` = number of bins before `i` with positive opacity (length `bins + 1`).
    visible: Vec<u32>,
    /// Per bin: the integrals from bin 0 of extinction times colour (lanes 0-2) and of extinction
    /// (lane 3) over the stored value, for pre-integrated segments.
    integral: Vec<[f32; 4]>,
    /// Gradient-magnitude factors over `0..=grad_max` (empty when the TF has none).
    grad: Vec<f32>,
    grad_scale: f32,
    /// The step (world units) the opacities are corrected for.
    pub step: f64,
}

/// Opacities this close to 1 count as 1 when turned into extinction.
const ALPHA_CAP: f64 = 1.0 - 1e-6;

impl Lut {
    /// Tabulates `tf` over `domain` for steps of `step` world units.
    pub fn new(tf: &TransferFunction, domain: Domain, step: f64) -> Lut {
        let ell = step / tf.unit_distance;
        let mut rgba = Vec::with_capacity(domain.bins);
        let mut sigma = Vec::with_capacity(domain.bins);
        let mut visible = Vec::with_capacity(domain.bins + 1);
        let mut count = 0u32;
        for i in 0..domain.bins {
            let v = domain.physical(i);
            let a = tf.opacity_at(v);
            let c = tf.color_at(v);
            visible.push(count);
            if a > 0.0 {
                count += 1;
            }
            rgba.push([
                c[0] as f32,
                c[1] as f32,
                c[2] as f32,
                correct_opacity(a, ell) as f32,
            ]);
            sigma.push((-(1.0 - a.min(ALPHA_CAP)).ln() / tf.unit_distance) as f32);
        }
        visible.push(count);
        // Trapezoid sums over the bins (in stored units: one bin is 1/scale wide), in f64 so that
        // runs of transparent bins give exactly equal f32 values.
        let mut integral = Vec::with_capacity(domain.bins);
        let mut acc = [0f64; 4];
        let width = 1.0 / domain.scale as f64;
        let mut prev: Option<[f64; 4]> = None;
        for (e, &sg) in rgba.iter().zip(&sigma) {
            let cur = [
                sg as f64 * e[0] as f64,
                sg as f64 * e[1] as f64,
                sg as f64 * e[2] as f64,
                sg as f64,
            ];
            if let Some(p) = prev {
                for c in 0..4 {
                    acc[c] += 0.5 * (p[c] + cur[c]) * width;
                }
            }
            integral.push(acc.map(|x| x as f32));
            prev = Some(cur);
        }
        let (grad, grad_scale) = match &tf.gradient_opacity {
            Some(p) => {
                let gmax = p[p.len() - 1][0].max(1e-12);
                let n = 1024;
                let scale = (n - 1) as f64 / gmax;
                let t = (0..n)
                    .map(|i| tf.gradient_factor(i as f64 / scale) as f32)
                    .collect();
                (t, scale as f32)
            }
            None => (Vec::new(), 0.0),
        };
        Lut {
            domain,
            rgba,
            sigma,
            visible,
            integral,
            grad,
            grad_scale,
            step,
        }
    }

    /// The table entry for a stored sample value.
    #[inline(always)]
    pub fn lookup(&self, s: f32) -> [f32; 4] {
        self.rgba[self.domain.bin(s)]
    }

    /// The pre-integration integrals at stored value `s`, interpolated linearly between bins:
    /// `[∫σ·r, ∫σ·g, ∫σ·b, ∫σ]` from the domain's low end (stored units × per world unit).
    // max/min rather than clamp: they map NaN to the bound instead of propagating it.
    #[allow(clippy::manual_clamp)]
    #[inline(always)]
    pub fn integral_at(&self, s: f32) -> [f32; 4] {
        let d = &self.domain;
        let x = ((s - d.lo) * d.scale).max(0.0).min(d.top);
        // SAFETY: as in `Domain::bin`: x is finite and in 0..=top <= MAX_BINS - 1.
        let i = unsafe { x.to_int_unchecked::<u32>() } as usize;
        let j = (i + 1).min(d.bins - 1);
        let f = x - i as f32;
        let (a, b) = (self.integral[i], self.integral[j]);
        [0, 1, 2, 3].map(|c| a[c] + (b[c] - a[c]) * f)
    }

    /// True if any bin in `lo..=hi` has positive opacity: the exact emptiness test for a cell
    /// whose corner values map to bins `lo` and `hi` (trilinear samples stay within them).
    #[inline]
    pub fn any_visible(&self, lo: usize, hi: usize) -> bool {
        self.visible[hi + 1] > self.visible[lo]
    }

    /// True when `other` has visible opacity in exactly the bins this table has (so the same
    /// emptiness maps serve both: a table of the same TF at another step, say).
    pub fn same_visibility(&self, other: &Lut) -> bool {
        self.domain == other.domain && self.visible == other.visible
    }

    /// True if the TF modulates opacity by gradient magnitude.
    pub fn has_gradient_opacity(&self) -> bool {
        !self.grad.is_empty()
    }

    /// The gradient-magnitude factors and the scale from magnitude to entry
    /// ([`Lut::gradient_factor`] reads entry `(g * scale + 0.5) as usize`, at most the last).
    pub fn gradient_table(&self) -> (&[f32], f32) {
        (&self.grad, self.grad_scale)
    }

    /// The gradient-magnitude factor for magnitude `g` (value units per world unit).
    #[inline]
    pub fn gradient_factor(&self, g: f32) -> f32 {
        let i = ((g * self.grad_scale + 0.5) as usize).min(self.grad.len() - 1);
        self.grad[i]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tf(op: Vec<[f64; 2]>) -> TransferFunction {
        TransferFunction {
            opacity: op,
            color: vec![[0.0, 1.0, 1.0, 1.0]],
            unit_distance: 1.0,
            gradient_opacity: None,
        }
    }

    #[test]
    fn domain_resolution() {
        let d = Domain::new(0.0, 255.0, Values::Integers, 1.0, 0.0);
        assert_eq!(d.bins, 1021);
        assert_eq!(d.bin(127.3), 509);
        assert_eq!(d.bin(-5.0), 0);
        assert_eq!(d.bin(1e9), 1020);
        let d16 = Domain::new(0.0, 65535.0, Values::Integers, 1.0, -32768.0);
        assert_eq!(d16.bins, 65536);
        assert_eq!(d16.physical(0), -32768.0);
        let d = Domain::new(0.0, 3272.0, Values::Integers, 1.0, 0.0);
        assert_eq!(d.scale, 4.0);
    }

    #[test]
    fn opacity_correction_converges() {
        // Two half steps compose to one full step.
        let a = 0.3;
        let h = correct_opacity(a, 0.5);
        assert!(((1.0 - (1.0 - h) * (1.0 - h)) - a).abs() < 1e-12);
        assert_eq!(correct_opacity(1.0, 0.1), 1.0);
    }

    #[test]
    fn narrow_peaks_are_visible_in_their_bins() {
        // A peak on [118, 122] only.
        let t = tf(vec![[117.9, 0.0], [118.0, 1.0], [122.0, 1.0], [122.1, 0.0]]);
        let l = Lut::new(&t, Domain::new(0.0, 255.0, Values::Integers, 1.0, 0.0), 1.0);
        let b = |v: f32| l.domain.bin(v);
        assert!(l.any_visible(b(100.0), b(140.0)));
        assert!(!l.any_visible(b(0.0), b(117.0)));
        assert!(!l.any_visible(b(123.0), b(255.0)));
        assert!(l.lookup(120.0)[3] > 0.99);
    }
}
