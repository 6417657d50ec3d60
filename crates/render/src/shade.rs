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
pub(crate) const SPEC_BINS: usize = 1024;

/// Per-frame shading state: the gradient-to-world transform and the power table.
///
/// With `M` the map from a gradient per voxel step to per world unit (`D · diag(1/spacing)`),
/// the world gradient is `M g`; rather than transforming every sample's gradient, each ray folds
/// `M` into its light and half vectors (`n · l = g · (Mᵀ l) / |M g|`) and the magnitude comes from
/// the Gram matrix `MᵀM` (diagonal for the usual orthonormal directions).
#[derive(Clone, Debug)]
pub struct ShadeFrame {
    /// Row-major `M`.
    to_world: [[f32; 3]; 3],
    /// `MᵀM`: diagonal, then the (0,1), (0,2), (1,2) entries.
    pub(crate) gram: [f32; 6],
    /// True when the off-diagonal Gram entries vanish.
    pub(crate) diagonal: bool,
    pub(crate) p: Shading,
    /// The specular power over cos in 0..1, `SPEC_BINS` entries.
    pub(crate) spec: Vec<f32>,
    /// Gradient magnitudes (value units per world unit) below this are "flat".
    pub(crate) flat: f32,
}

/// Per-ray shading state: light and half vectors folded with the gradient transform.
#[derive(Clone, Copy, Debug)]
pub struct ShadeRay {
    /// `Mᵀ l`.
    pub(crate) l: [f32; 3],
    /// `Mᵀ h`.
    pub(crate) h: [f32; 3],
    /// World-space unit vectors, for the f64 reference.
    lw: [f64; 3],
    hw: [f64; 3],
}

impl ShadeRay {
    /// A ray's shading vectors as the packet walk holds them (`l`, `h`; the f64 reference's
    /// world vectors are not kept there and stay zero: only the reference reads them).
    pub(crate) fn of_lanes(l: [f32; 3], h: [f32; 3]) -> ShadeRay {
        ShadeRay {
            l,
            h,
            lw: [0.0; 3],
            hw: [0.0; 3],
        }
    }
}

impl ShadeFrame {
    /// Shading for a volume with geometry `g` and value range `range`.
    pub fn new(p: Shading, g: &Geometry, range: (f64, f64)) -> ShadeFrame {
        let mut m = [[0f64; 3]; 3];
        for (r, row) in m.iter_mut().enumerate() {
            for (c, cell) in row.iter_mut().enumerate() {
                *cell = g.direction[r][c] / g.spacing[c];
            }
        }
        let gram_at = |i: usize, j: usize| (0..3).map(|r| m[r][i] * m[r][j]).sum::<f64>();
        let gram = [
            gram_at(0, 0),
            gram_at(1, 1),
            gram_at(2, 2),
            gram_at(0, 1),
            gram_at(0, 2),
            gram_at(1, 2),
        ];
        let scale = gram[0].max(gram[1]).max(gram[2]);
        let diagonal = gram[3..].iter().all(|x| x.abs() <= 1e-9 * scale);
        let min_spacing = g.min_spacing();
        let spec = (0..SPEC_BINS)
            .map(|i| (i as f32 / (SPEC_BINS - 1) as f32).powf(p.shininess))
            .collect();
        ShadeFrame {
            to_world: m.map(|r| r.map(|x| x as f32)),
            gram: gram.map(|x| x as f32),
            diagonal,
            p,
            spec,
            flat: ((range.1 - range.0).abs().max(1e-12) / 256.0 / min_spacing) as f32,
        }
    }

    /// The per-ray vectors for a ray with unit world direction `dir`.
    #[inline(always)]
    pub fn ray(&self, dir: [f64; 3]) -> ShadeRay {
        self.ray_lit(self.light_dir(), dir)
    }

    /// The unit world light direction, `None` for a headlight.
    #[inline(always)]
    pub(crate) fn light_dir(&self) -> Option<[f64; 3]> {
        self.p.light.map(normalize)
    }

    /// [`ShadeFrame::ray`] with the light direction given (`ShadeFrame::light_dir`, taken once for
    /// many rays): written without branches so that a loop over rays vectorizes.
    #[inline(always)]
    pub(crate) fn ray_lit(&self, light: Option<[f64; 3]>, dir: [f64; 3]) -> ShadeRay {
        let v = scale(dir, -1.0);
        let l = match light {
            Some(l) => l,
            None => v,
        };
        let h = normalize([l[0] + v[0], l[1] + v[1], l[2] + v[2]]);
        let m = &self.to_world;
        // Mᵀ x, summed left to right in f64 (no closures or `array::map`: this runs per ray in
        // loops that must vectorize).
        let col = |c: usize, x: [f64; 3]| {
            (m[0][c] as f64 * x[0] + m[1][c] as f64 * x[1] + m[2][c] as f64 * x[2]) as f32
        };
        let fold = |x: [f64; 3]| [col(0, x), col(1, x), col(2, x)];
        ShadeRay {
            l: fold(l),
            h: fold(h),
            lw: l,
            hw: h,
        }
    }

    /// The world-space magnitude of a gradient per voxel step (value units per world unit).
    #[inline(always)]
    pub fn magnitude(&self, g: [f32; 3]) -> f32 {
        let q = &self.gram;
        let mut m2 = q[0] * g[0] * g[0] + q[1] * g[1] * g[1] + q[2] * g[2] * g[2];
        if !self.diagonal {
            m2 += 2.0 * (q[3] * g[0] * g[1] + q[4] * g[0] * g[2] + q[5] * g[1] * g[2]);
        }
        m2.max(0.0).sqrt()
    }

    /// `(diffuse factor, specular term)` for gradient `g` (per voxel step) of world magnitude
    /// `mag`: the shaded colour is `c * diffuse + specular`.
    #[inline(always)]
    pub fn light(&self, r: &ShadeRay, g: [f32; 3], mag: f32) -> (f32, f32) {
        let p = &self.p;
        // Fade from unshaded (as if lit head-on, no highlight) to shaded over [flat, 2 flat].
        if mag <= self.flat {
            return (p.ambient + p.diffuse, 0.0);
        }
        let inv = 1.0 / mag;
        let w = ((mag - self.flat) * (1.0 / self.flat)).min(1.0);
        let ndl = (g[0] * r.l[0] + g[1] * r.l[1] + g[2] * r.l[2]).abs() * inv;
        let ndh = ((g[0] * r.h[0] + g[1] * r.h[1] + g[2] * r.h[2]).abs() * inv).min(1.0);
        // SAFETY: ndh is in 0..=1: abs() is >= 0 and min(1.0) maps NaN (a non-finite gradient or
        // magnitude) to 1; so the index is in 0..SPEC_BINS, the length of `spec`.
        let spec = unsafe {
            let i = (ndh * (SPEC_BINS - 1) as f32).to_int_unchecked::<i32>() as usize;
            *self.spec.get_unchecked(i)
        };
        let diffuse = p.ambient + p.diffuse * (w * ndl + (1.0 - w));
        (diffuse, w * p.specular * spec)
    }
}

/// The same shading in f64, for the reference renderer (no tables).
pub(crate) fn light_f64(f: &ShadeFrame, r: &ShadeRay, g: [f64; 3]) -> (f64, f64, f64) {
    let m = &f.to_world;
    let w =
        [0, 1, 2].map(|i| m[i][0] as f64 * g[0] + m[i][1] as f64 * g[1] + m[i][2] as f64 * g[2]);
    let (l, h) = (r.lw, r.hw);
    let mag = dot(w, w).sqrt();
    let p = &f.p;
    let flat = f.flat as f64;
    let fade = ((mag - flat) / flat).clamp(0.0, 1.0);
    if fade == 0.0 {
        return ((p.ambient + p.diffuse) as f64, 0.0, mag);
    }
    let n = scale(w, 1.0 / mag);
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
        let g = [0.0, 0.0, 0.0];
        let (d, s) = f.light(&r, g, f.magnitude(g));
        assert_eq!((d, s), (0.9, 0.0));
        // A gradient facing the headlight: full diffuse and the highlight.
        let g = [0.0, -50.0, 0.0];
        let (d, s) = f.light(&r, g, f.magnitude(g));
        assert!((d - 0.9).abs() < 1e-6 && (s - 0.25).abs() < 1e-3, "{d} {s}");
        // Sideways: ambient only.
        let g = [50.0, 0.0, 0.0];
        assert!((f.light(&r, g, f.magnitude(g)).0 - 0.15).abs() < 1e-6);
        // The f64 reference agrees.
        let (d64, s64, m64) = light_f64(&f, &r, [0.0, -50.0, 0.0]);
        assert!((d64 - 0.9).abs() < 1e-6 && (s64 - 0.25).abs() < 1e-6 && m64 == 50.0);
    }

    #[test]
    fn anisotropic_spacing_scales_the_gradient() {
        let g = Geometry::new([4, 4, 4], [1.0, 1.0, 2.0]);
        let f = ShadeFrame::new(Shading::default(), &g, (0.0, 255.0));
        assert_eq!(f.magnitude([0.0, 0.0, 10.0]), 5.0);
        // A gradient along z lit from +z (folded through M) is fully diffuse.
        let r = f.ray([0.0, 0.0, -1.0]);
        let g = [0.0, 0.0, 100.0];
        assert!((f.light(&r, g, f.magnitude(g)).0 - 0.9).abs() < 1e-6);
    }
}
