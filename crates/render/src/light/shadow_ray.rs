//! The reference's shadows: at each sample a shadow ray towards the light, sampled at the
//! reference's own step (a sixteenth of the frame's) with the exact transfer function, nothing
//! cached, from the light map's bias out (sweep.rs) to where it leaves the kept space (the crop
//! box and the clip planes: what they removed casts no shadow).

use vge_transfer::TransferFunction;
use vge_volume::Geometry;

use crate::shade::ShadeFrame;
use crate::walk::{RaySpace, plane_span, span_in};

/// The optical depth past which a shadow ray stops: its transmittance, below 1e-17, is zero to
/// any pixel.
const OPAQUE: f64 = 40.0;

/// Shadow rays through one grid.
pub(crate) struct ShadowRays<'a> {
    /// The grid's trilinear value and gradient at an index-space point.
    pub sample: &'a (dyn Fn([f32; 3]) -> [f32; 4] + Sync),
    pub tf: &'a TransferFunction,
    pub shade: &'a ShadeFrame,
    /// Physical value = stored value + offset.
    pub offset: f64,
    /// World distance between the shadow ray's samples.
    pub step: f64,
    /// Towards the light: world (unit) and index space.
    pub light: [f64; 3],
    pub di: [f64; 3],
    pub space: &'a RaySpace,
    pub g: &'a Geometry,
    /// Grid voxels per light-map voxel along each axis (`shrink_of`).
    pub shrink: usize,
}

impl ShadowRays<'_> {
    /// The light's transmittance to index-space point `p`.
    pub fn transmittance(&self, p: [f64; 3]) -> f64 {
        let (_, mut end) = span_in(self.space.lo, self.space.hi, p, self.di);
        let o = self.g.index_to_world(p);
        for plane in &self.space.planes {
            end = plane_span(plane, o, self.light, 0.0, end).1;
        }
        // From as far out as the light map takes its light (sweep.rs), on a map of the
        // resolution the fast walk's would have.
        let start = super::sweep::bias(self.di.map(|v| v / self.shrink as f64));
        // NaN (a degenerate span) casts no shadow either.
        if end.is_nan() || end <= start {
            return 1.0;
        }
        let n = ((end - start) / self.step).ceil() as u64;
        let mut tau = 0.0;
        for j in 0..n {
            let a = start + j as f64 * self.step;
            let b = (a + self.step).min(end);
            let m = 0.5 * (a + b);
            let q = [0, 1, 2].map(|i| (p[i] + m * self.di[i]) as f32);
            tau += self.sigma((self.sample)(q)) * (b - a);
            if tau > OPAQUE {
                return 0.0;
            }
        }
        (-tau).exp()
    }

    /// The exact extinction per world unit of sample `s` (value, gradient per voxel step).
    fn sigma(&self, s: [f32; 4]) -> f64 {
        let v = s[0] as f64 + self.offset;
        let a = self.tf.opacity_at(v);
        if a <= 0.0 {
            return 0.0;
        }
        let mag = self.shade.magnitude([s[1], s[2], s[3]]) as f64;
        -(1.0 - a.min(1.0 - 1e-6)).ln() / self.tf.unit_distance * self.tf.gradient_factor(mag)
    }
}
