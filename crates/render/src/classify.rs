//! Classification and shading of one sample, the same for every compositing visitor: the table
//! lookup (colour, unit-step opacity, extinction), gradient opacity, and Blinn-Phong shading.
//! Because [`Classifier::classify`] is the only place this happens, the rectangle rule, the
//! adaptive visitor's unit steps and pre-integration's shading agree bit for bit (adaptive
//! sampling at ε = 0 is leap+ERT by construction).

use vge_transfer::Lut;

pub(crate) use crate::extinction::{Classified, exp_neg};
use crate::labels::Extras;
use crate::light::LightMap;
use crate::shade::{ShadeFrame, ShadeRay};
use crate::walk::IndexRay;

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
    /// The frame's light map (shadows, ambient occlusion) and the ray in the scan's index
    /// space.
    pub lit: Option<(&'a LightMap, IndexRay)>,
}

impl Classifier<'_> {
    /// The sample `s` (value, gradient per voxel step) at distance `t` along the ray through
    /// the table, with gradient opacity and shading, and the overlay and labels there
    /// (labels/optics.rs).
    #[inline(always)]
    pub fn classify(&self, s: [f32; 4], t: f32) -> Classified {
        let lit = self.lit_at(t);
        let c = self.classify_scan(s, lit);
        match &self.extras {
            None => c,
            Some((extras, ray)) => {
                let light = self.shading.then_some((self.shade, &self.ray, lit));
                extras.merge(ray.position(t), c, light)
            }
        }
    }

    /// The light map's (transmittance, ambient visibility) at distance `t` along the ray
    /// (`[1, 1]` without a map).
    #[inline(always)]
    pub fn lit_at(&self, t: f32) -> [f32; 2] {
        match &self.lit {
            Some((map, ray)) if self.shading => map.at(ray.position(t)),
            _ => [1.0, 1.0],
        }
    }

    /// The scan's part of [`Classifier::classify`]: the sample through the table, lit by `lit`.
    #[inline(always)]
    fn classify_scan(&self, s: [f32; 4], lit: [f32; 2]) -> Classified {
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
            let (factor, rgb) = self.surface(s, c.rgb, lit);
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
    /// sample `s`, which the light map's `lit` reaches: what the surface the gradient
    /// describes does to a segment ending there.
    #[inline(always)]
    pub fn surface(&self, s: [f32; 4], rgb: [f32; 3], lit: [f32; 2]) -> (Option<f32>, [f32; 3]) {
        let g = [s[1], s[2], s[3]];
        let mag = self.shade.magnitude(g);
        let factor = self.gradient_opacity.then(|| self.lut.gradient_factor(mag));
        let rgb = if self.shading {
            let (d, sp) = self.shade.light_in(&self.ray, g, mag, lit);
            rgb.map(|c| (c * d + sp).min(1.0))
        } else {
            rgb
        };
        (factor, rgb)
    }
}
