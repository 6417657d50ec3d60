//! What a sample is, optically, over one step ([`Classified`]: the classifier's output, which
//! the visitors composite and the labels and overlays merge into), and [`exp_neg`], the
//! transmittance of an extinction, without a libm call. Below both the classifier and the
//! labels, which use it.

/// What a sample is, optically, over one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Classified {
    /// Opacity of one step (gradient opacity applied).
    pub alpha: f32,
    /// Extinction per world unit (gradient opacity applied); 0 wherever `alpha` is 0.
    pub sigma: f32,
    /// Colour, shaded.
    pub rgb: [f32; 3],
    /// The table made the sample transparent: nothing was shaded.
    pub transparent: bool,
}

/// `exp(-x)` for `x >= 0` to about 1e-7 relative, without a libm call: 2^(-x log2 e) split into
/// an integer power (built in the exponent bits) and a Taylor polynomial on the rest.
#[allow(clippy::manual_clamp)]
#[inline(always)]
pub(crate) fn exp_neg(x: f32) -> f32 {
    // max/min (not clamp) map NaN to 0: exp(-x) = 2^-z with z in 0..=125.6.
    let z = x.max(0.0).min(87.0) * std::f32::consts::LOG2_E;
    // SAFETY: z + 0.5 is finite and in 0..127, which fits i32.
    let c = unsafe { (z + 0.5).to_int_unchecked::<i32>() }; // round(z)
    let f = c as f32 - z; // 2^-z = 2^-c * 2^f, f in [-0.5, 0.5]
    let l = std::f32::consts::LN_2 * f;
    let p = 1.0
        + l * (1.0
            + l * (0.5
                + l * (1.0 / 6.0
                    + l * (1.0 / 24.0 + l * (1.0 / 120.0 + l * (1.0 / 720.0 + l / 5040.0))))));
    f32::from_bits(((127 - c) as u32) << 23) * p
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_exp_is_accurate() {
        let mut x = 0.0f32;
        while x < 80.0 {
            let (a, b) = (exp_neg(x), (-x).exp());
            // The rounding of x·log2(e) grows with x; far below what compositing can see.
            assert!(((a - b) / b).abs() < 1e-7 * (1.0 + x), "x {x}: {a} vs {b}");
            x += 0.0137;
        }
        assert_eq!(exp_neg(0.0), 1.0);
        assert!(exp_neg(1000.0) < 1e-37);
        assert_eq!(exp_neg(f32::NAN), 1.0);
    }
}
