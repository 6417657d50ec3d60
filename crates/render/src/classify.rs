//! Classification and shading of one sample, the same for every compositing visitor: the table
//! lookup (colour, unit-step opacity, extinction), gradient opacity, and Blinn-Phong shading.
//! Because [`Classifier::classify`] is the only place this happens, the rectangle rule, the
//! adaptive visitor's unit steps and pre-integration's shading agree bit for bit (adaptive
//! sampling at ε = 0 is leap+ERT by construction).

use vge_transfer::Lut;

use crate::labels::Extras;
use crate::shade::{ShadeFrame, ShadeRay};
use crate::walk::IndexRay;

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

/// Classifies and shades the samples of one ray.
#[derive(Clone, Copy)]
pub(crate) struct Classifier<'a> {
    pub lut: &'a Lut,
    pub shade: &'a ShadeFrame,
    pub ray: ShadeRay,
    pub shading: bool,
    pub gradient_opacity: bool,
    /// The step, world units (the opacity of `alpha` is over this distance).
    pub step: f32,
    /// The frame's labels and overlay, and the ray in the scan's index space (where a sample
    /// at `t` lies).
    pub extras: Option<(Extras<'a>, IndexRay)>,
}

impl Classifier<'_> {
    /// The sample `s` (value, gradient per voxel step) at distance `t` along the ray through
    /// the table, with gradient opacity and shading, and the overlay and labels there
    /// (labels/optics.rs).
    #[inline(always)]
    pub fn classify(&self, s: [f32; 4], t: f32) -> Classified {
        let c = self.classify_scan(s);
        match &self.extras {
            None => c,
            Some((extras, ray)) => {
                let light = self.shading.then_some((self.shade, &self.ray));
                extras.merge(ray.position(t), c, light)
            }
        }
    }

    /// The scan's part of [`Classifier::classify`]: the sample through the table.
    #[inline(always)]
    fn classify_scan(&self, s: [f32; 4]) -> Classified {
        let bin = self.lut.domain.bin(s[0]);
        let e = self.lut.rgba[bin];
        let mut c = Classified {
            alpha: e[3],
            sigma: self.lut.sigma[bin],
            rgb: [e[0], e[1], e[2]],
            transparent: e[3] <= 0.0,
        };
        if c.transparent {
            c.sigma = 0.0;
            return c;
        }
        if self.shading || self.gradient_opacity {
            let (factor, rgb) = self.surface(s, c.rgb);
            if let Some(f) = factor {
                // Gradient opacity scales the extinction: alpha = 1 - exp(-sigma f step).
                c.alpha = 1.0 - exp_neg(self.lut.sigma[bin] * f * self.step);
                c.sigma *= f;
            }
            c.rgb = rgb;
        }
        if c.alpha <= 0.0 {
            c.sigma = 0.0;
        }
        c
    }

    /// The gradient-opacity factor (`None` without gradient opacity) and the shaded `rgb` at
    /// sample `s`: what the surface the gradient describes does to a segment ending there.
    #[inline(always)]
    pub fn surface(&self, s: [f32; 4], rgb: [f32; 3]) -> (Option<f32>, [f32; 3]) {
        let g = [s[1], s[2], s[3]];
        let mag = self.shade.magnitude(g);
        let factor = self.gradient_opacity.then(|| self.lut.gradient_factor(mag));
        let rgb = if self.shading {
            let (d, sp) = self.shade.light(&self.ray, g, mag);
            rgb.map(|c| (c * d + sp).min(1.0))
        } else {
            rgb
        };
        (factor, rgb)
    }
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
