//! Blinn-Phong shading with the normalised gradient as normal, a headlight by default, two-sided
//! (a volume's gradient sign says nothing about which side faces the viewer), and a smooth fade to
//! unshaded where the gradient vanishes, so homogeneous regions neither turn NaN nor speckle.
//! With shadows and ambient occlusion (light/), the light that reaches a sample and the ambient
//! visibility around it scale the diffuse and specular terms, and the whole, at each sample.

use vge_volume::Geometry;

use crate::camera::{Camera, Orbit, cross, dot, normalize, scale, sub};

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
    /// Direction *towards* the light in world space; `None` is a headlight (from the eye), or
    /// with [`Shading::shadows`] the light of [`Shading::resolved`].
    pub light: Option<[f64; 3]>,
    /// Shadows: the light reaching each sample through the volume, by the transfer function's
    /// opacity, from the directional light (light/).
    pub shadows: bool,
    /// Ambient occlusion: the opacity within [`Shading::ao_radius`] around a sample darkens it.
    pub ao: bool,
    /// The occlusion radius, in voxels of the smallest spacing ([`AO_RADIUS_RANGE`]).
    pub ao_radius: f32,
}

/// The occlusion radius's range, voxels.
pub const AO_RADIUS_RANGE: std::ops::RangeInclusive<f32> = 1.0..=32.0;

/// The occlusion radius when none is given, voxels.
pub const DEFAULT_AO_RADIUS: f32 = 6.0;

impl Shading {
    /// The shading a frame of a volume of geometry `g` is lit with: with shadows and no light
    /// given, the light comes from [`camera_side_light`] of the volume's default view (a
    /// headlight casts no shadow the camera sees, and a light that follows the camera would
    /// need the light map rebuilt for every view). The front ends that know the camera give the
    /// camera's own ([`camera_side_light`]).
    pub fn resolved(self, g: &Geometry) -> Shading {
        match (self.shadows, self.light) {
            (true, None) => Shading {
                light: Some(camera_side_light(&Camera::orbit(g, &Orbit::default()))),
                ..self
            },
            _ => self,
        }
    }
}

/// A light for shadows seen from `camera`: from its upper left, in front (about 55 degrees off
/// the view axis), so that the lit sides face the camera and the shadows fall to the lower
/// right, where the camera sees them. World space, towards the light, unit length.
pub fn camera_side_light(camera: &Camera) -> [f64; 3] {
    let f = normalize(sub(camera.target, camera.eye));
    let r = normalize(cross(f, camera.up));
    let u = cross(r, f);
    normalize([0, 1, 2].map(|i| -0.6 * r[i] + 0.6 * u[i] - 0.5 * f[i]))
}

impl Default for Shading {
    fn default() -> Self {
        Shading {
            ambient: 0.15,
            diffuse: 0.75,
            specular: 0.25,
            shininess: 16.0,
            light: None,
            shadows: false,
            ao: false,
            ao_radius: DEFAULT_AO_RADIUS,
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
        self.light_in(r, g, mag, [1.0, 1.0])
    }

    /// [`ShadeFrame::light`] at a sample that `lit` = (the light's transmittance to it, the
    /// ambient visibility around it) of the light map reaches: the diffuse part and the
    /// highlight scaled by the first, the whole by the second. Unlit (`[1, 1]`) it is
    /// [`ShadeFrame::light`] exactly (a product with 1 is exact).
    #[inline(always)]
    pub(crate) fn light_in(
        &self,
        r: &ShadeRay,
        g: [f32; 3],
        mag: f32,
        lit: [f32; 2],
    ) -> (f32, f32) {
        let p = &self.p;
        let [shadow, ao] = lit;
        // Fade from unshaded (as if lit head-on, no highlight) to shaded over [flat, 2 flat].
        if mag <= self.flat {
            return ((p.ambient + p.diffuse * shadow) * ao, 0.0);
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
        let diffuse = (p.ambient + p.diffuse * (w * ndl + (1.0 - w)) * shadow) * ao;
        (diffuse, w * p.specular * spec * shadow * ao)
    }
}

/// The same shading in f64, for the reference renderer (no tables), at a sample that `lit`
/// (shadow transmittance, ambient visibility) reaches: `(diffuse, specular, magnitude)`.
pub(crate) fn light_f64(
    f: &ShadeFrame,
    r: &ShadeRay,
    g: [f64; 3],
    lit: [f64; 2],
) -> (f64, f64, f64) {
    let m = &f.to_world;
    let w =
        [0, 1, 2].map(|i| m[i][0] as f64 * g[0] + m[i][1] as f64 * g[1] + m[i][2] as f64 * g[2]);
    let (l, h) = (r.lw, r.hw);
    let [shadow, ao] = lit;
    let mag = dot(w, w).sqrt();
    let p = &f.p;
    let flat = f.flat as f64;
    let fade = ((mag - flat) / flat).clamp(0.0, 1.0);
    if fade == 0.0 {
        return (
            (p.ambient as f64 + p.diffuse as f64 * shadow) * ao,
            0.0,
            mag,
        );
    }
    let n = scale(w, 1.0 / mag);
    let ndl = dot(n, l).abs();
    let ndh = dot(n, h).abs().min(1.0);
    let diffuse = (p.ambient as f64 + p.diffuse as f64 * (fade * ndl + (1.0 - fade)) * shadow) * ao;
    (
        diffuse,
        fade * p.specular as f64 * ndh.powf(p.shininess as f64) * shadow * ao,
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
        let (d64, s64, m64) = light_f64(&f, &r, [0.0, -50.0, 0.0], [1.0, 1.0]);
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
