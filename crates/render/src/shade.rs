//! Blinn-Phong shading with the normalised gradient as normal, a headlight by default, two-sided
//! (a volume's gradient sign says nothing about which side faces the viewer), and a smooth fade to
//! unshaded where the gradient vanishes, so homogeneous regions neither turn NaN nor speckle.

use vge_volume::Geometry;

use crate::camera::{dot, normalize, scale};

/// Shading parameters (VTK's defaults in the peers' scenes: 0.15, 0.75, 0.25, 16).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shading {
    /// Ambient weight.
    pub ambient: f32,
    /// Diffuse weight.
    pub diffuse: f32,
    /// Specular weight (white highlights).
    pub specular: f32,
    /// Specular exponent.
    pub shininess: f32,
    /// Direction *towards* the light in world space; `None` is a headlight (from the eye).
    pub light: Option<[f64; 3]>,
}

impl Default for Shading {
    fn default() -> Self {
        Shading {
            ambient: 0.15,
            diffuse: 0.75,
            specular: 0.25,
            shininess: 16.0,
            light: None,
        }
    }
}

/// Entries of the specular power table over cos in 0..1.
const SPEC_BINS: usize = 1024;

/// Per-frame shading state: the gradient-to-world transform and the power table.
#[derive(Clone, Debug)]
pub struct ShadeFrame {
    /// Row-major matrix taking a gradient per voxel step to per world unit (world axes).
    to_world: [[f32; 3]; 3],
    pub(crate) p: Shading,
    spec: Vec<f32>,
    /// Gradient magnitudes (value units per world unit) below this are "flat".
    flat: f32,
}

/// Per-ray shading state: light and half vectors.
#[derive(Clone, Copy, Debug)]
pub struct ShadeRay {
    l: [f32; 3],
    h: [f32; 3],
}

impl ShadeFrame {
    /// Shading for a volume with geometry `g` and value range `range`.
    pub fn new(p: Shading, g: &Geometry, range: (f64, f64)) -> ShadeFrame {
        // World gradient = D · diag(1/spacing) · index gradient.
        let mut m = [[0f32; 3]; 3];
        for (r, row) in m.iter_mut().enumerate() {
            for (c, cell) in row.iter_mut().enumerate() {
                *cell = (g.direction[r][c] / g.spacing[c]) as f32;
            }
        }
        let min_spacing = g.spacing.iter().cloned().fold(f64::INFINITY, f64::min);
        let spec = (0..SPEC_BINS)
            .map(|i| (i as f32 / (SPEC_BINS - 1) as f32).powf(p.shininess))
            .collect();
        ShadeFrame {
            to_world: m,
            p,
            spec,
            flat: ((range.1 - range.0).abs().max(1e-12) / 256.0 / min_spacing) as f32,
        }
    }

    /// The per-ray vectors for a ray with unit world direction `dir`.
    pub fn ray(&self, dir: [f64; 3]) -> ShadeRay {
        let v = scale(dir, -1.0);
        let l = match self.p.light {
            Some(l) => normalize(l),
            None => v,
        };
        let h = normalize([l[0] + v[0], l[1] + v[1], l[2] + v[2]]);
        ShadeRay {
            l: l.map(|x| x as f32),
            h: h.map(|x| x as f32),
        }
    }

    /// The world gradient and its magnitude for a gradient per voxel step.
    #[inline(always)]
    pub fn world_gradient(&self, g: [f32; 3]) -> ([f32; 3], f32) {
        let m = &self.to_world;
        let w = [
            m[0][0] * g[0] + m[0][1] * g[1] + m[0][2] * g[2],
            m[1][0] * g[0] + m[1][1] * g[1] + m[1][2] * g[2],
            m[2][0] * g[0] + m[2][1] * g[1] + m[2][2] * g[2],
        ];
        (w, (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt())
    }

    /// `(diffuse factor, specular term)`: the colour is `c * diffuse + specular`.
    #[inline(always)]
    pub fn light(&self, r: &ShadeRay, gw: [f32; 3], mag: f32) -> (f32, f32) {
        let p = &self.p;
        // Fade from unshaded (as if lit head-on, no highlight) to shaded over [flat, 2 flat].
        let w = ((mag - self.flat) / self.flat).clamp(0.0, 1.0);
        if w == 0.0 {
            return (p.ambient + p.diffuse, 0.0);
        }
        let inv = 1.0 / mag;
        let n = [gw[0] * inv, gw[1] * inv, gw[2] * inv];
        let ndl = (n[0] * r.l[0] + n[1] * r.l[1] + n[2] * r.l[2]).abs();
        let ndh = (n[0] * r.h[0] + n[1] * r.h[1] + n[2] * r.h[2])
            .abs()
            .min(1.0);
        let spec = self.spec[(ndh * (SPEC_BINS - 1) as f32) as usize];
        let diffuse = p.ambient + p.diffuse * (w * ndl + (1.0 - w));
        (diffuse, w * p.specular * spec)
    }
}

/// The same shading in f64, for the reference renderer (no tables).
pub(crate) fn light_f64(f: &ShadeFrame, r: &ShadeRay, g: [f64; 3]) -> (f64, f64, f64) {
    let m = &f.to_world;
    let w =
        [0, 1, 2].map(|i| m[i][0] as f64 * g[0] + m[i][1] as f64 * g[1] + m[i][2] as f64 * g[2]);
    let mag = dot(w, w).sqrt();
    let p = &f.p;
    let flat = f.flat as f64;
    let fade = ((mag - flat) / flat).clamp(0.0, 1.0);
    if fade == 0.0 {
        return ((p.ambient + p.diffuse) as f64, 0.0, mag);
    }
    let n = scale(w, 1.0 / mag);
    let l = r.l.map(|x| x as f64);
    let h = r.h.map(|x| x as f64);
    let ndl = dot(n, l).abs();
    let ndh = dot(n, h).abs().min(1.0);
    let diffuse = p.ambient as f64 + p.diffuse as f64 * (fade * ndl + (1.0 - fade));
    (
        diffuse,
        fade * p.specular as f64 * ndh.powf(p.shininess as f64),
        mag,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_gradient_is_finite_and_unshaded() {
        let g = Geometry::new([4, 4, 4], [1.0; 3]);
        let f = ShadeFrame::new(Shading::default(), &g, (0.0, 255.0));
        let r = f.ray([0.0, 1.0, 0.0]);
        let (gw, m) = f.world_gradient([0.0, 0.0, 0.0]);
        let (d, s) = f.light(&r, gw, m);
        assert_eq!((d, s), (0.9, 0.0));
        // A gradient facing the headlight: full diffuse and the highlight.
        let (gw, m) = f.world_gradient([0.0, -50.0, 0.0]);
        let (d, s) = f.light(&r, gw, m);
        assert!((d - 0.9).abs() < 1e-6 && (s - 0.25).abs() < 1e-3, "{d} {s}");
        // Sideways: ambient only.
        let (gw, m) = f.world_gradient([50.0, 0.0, 0.0]);
        assert!((f.light(&r, gw, m).0 - 0.15).abs() < 1e-6);
    }

    #[test]
    fn anisotropic_spacing_scales_the_gradient() {
        let g = Geometry::new([4, 4, 4], [1.0, 1.0, 2.0]);
        let f = ShadeFrame::new(Shading::default(), &g, (0.0, 255.0));
        let (w, m) = f.world_gradient([0.0, 0.0, 10.0]);
        assert_eq!(w, [0.0, 0.0, 5.0]);
        assert_eq!(m, 5.0);
    }
}
