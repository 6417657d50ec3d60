//! The blend modes that do not composite: the projections (maximum, minimum and mean value
//! along the ray) and the iso-surface (the first crossing of a value).

use crate::grid::{Layout, SampleGrid, Word};
use crate::settings::Mode;
use crate::walk::{IndexRay, Visitor};

/// Maximum, minimum and mean of the values along a ray.
pub(crate) struct Projection {
    max: f32,
    min: f32,
    sum: f64,
    n: u64,
}

impl Projection {
    /// Nothing seen yet.
    pub fn new() -> Projection {
        Projection {
            max: f32::NEG_INFINITY,
            min: f32::INFINITY,
            sum: 0.0,
            n: 0,
        }
    }

    /// What a ray saw, from its maximum, minimum, f64 sum and count of values (the packet
    /// walk's lanes).
    pub fn of(max: f32, min: f32, sum: f64, n: u32) -> Projection {
        Projection {
            max,
            min,
            sum,
            n: n as u64,
        }
    }

    /// The maximum, minimum, f64 sum and count of the values seen.
    pub fn parts(&self) -> (f32, f32, f64, u64) {
        (self.max, self.min, self.sum, self.n)
    }

    /// The projected value of `mode` (MIP, MinIP or average), or `None` if the ray saw nothing.
    pub fn value(&self, mode: Mode) -> Option<f32> {
        if self.n == 0 {
            return None;
        }
        Some(match mode {
            Mode::Mip => self.max,
            Mode::Minip => self.min,
            _ => (self.sum / self.n as f64) as f32,
        })
    }
}

impl Visitor for Projection {
    #[inline(always)]
    fn sample(&mut self, _k: u32, _t: f32, s: [f32; 4]) -> bool {
        let v = s[0];
        self.max = self.max.max(v);
        self.min = self.min.min(v);
        self.sum += v as f64;
        self.n += 1;
        true
    }
}

/// The first crossing of the iso value, refined linearly between the two samples around it.
pub(crate) struct Iso<'a, W: Word, L: Layout> {
    grid: &'a SampleGrid<W, L>,
    ray: IndexRay,
    iso: f32,
    prev: Option<(f32, f32)>,
    /// The sample (value, gradient) at the crossing.
    pub hit: Option<[f32; 4]>,
}

impl<'a, W: Word, L: Layout> Iso<'a, W, L> {
    /// A search along `ray` for stored value `iso`.
    pub fn new(grid: &'a SampleGrid<W, L>, ray: &IndexRay, iso: f32) -> Self {
        Iso {
            grid,
            ray: *ray,
            iso,
            prev: None,
            hit: None,
        }
    }
}

/// Refinement steps of an iso crossing on the trilinear field.
const ISO_REFINE_STEPS: usize = 8;

impl<W: Word, L: Layout> Iso<'_, W, L> {
    /// The crossing between samples `a` and `b` (t, value; the values on either side of the
    /// isovalue), found on the trilinear field itself by the Illinois variant of regula falsi:
    /// one linear interpolation between two samples puts the hit at a place that depends on
    /// the sample lattice wherever the data is far from linear over a step (a bone edge jumps
    /// a thousand HU inside a voxel), which draws rings. The sample (value and gradient) at the
    /// refined point is returned.
    fn refine(&self, a: (f32, f32), b: (f32, f32)) -> [f32; 4] {
        let at = |t: f32| self.grid.sample(self.ray.position(t));
        let (mut ta, mut fa) = (a.0, a.1 - self.iso);
        let (mut tb, mut fb) = (b.0, b.1 - self.iso);
        let mut best = None;
        let mut side = 0i8;
        for _ in 0..ISO_REFINE_STEPS {
            let f = (fa / (fa - fb)).clamp(0.0, 1.0);
            let tm = ta + f * (tb - ta);
            let s = at(tm);
            let fm = s[0] - self.iso;
            best = Some(s);
            if fm == 0.0 || (tb - ta).abs() <= 1e-4 * (ta.abs() + tb.abs()).max(1.0) {
                break;
            }
            // Keep the bracket; halve the stale end's value when the same end stays twice
            // (Illinois), so the bracket closes from both sides.
            if (fm < 0.0) == (fa < 0.0) {
                (ta, fa) = (tm, fm);
                if side == -1 {
                    fb *= 0.5;
                }
                side = -1;
            } else {
                (tb, fb) = (tm, fm);
                if side == 1 {
                    fa *= 0.5;
                }
                side = 1;
            }
        }
        best.unwrap_or_else(|| at(b.0))
    }
}

impl<W: Word, L: Layout> Visitor for Iso<'_, W, L> {
    // A crossing is detected between consecutive samples, so a leap must land one point early
    // to keep the sample before the first one it reaches.
    const SEGMENTS: bool = true;

    fn sample(&mut self, _k: u32, t: f32, s: [f32; 4]) -> bool {
        let v = s[0];
        if let Some((pt, pv)) = self.prev
            && (pv - self.iso) * (v - self.iso) <= 0.0
            && pv != v
        {
            self.hit = Some(self.refine((pt, pv), (t, v)));
            return false;
        }
        if v == self.iso {
            self.hit = Some(s);
            return false;
        }
        self.prev = Some((t, v));
        true
    }
    fn leap(&mut self, _from: u32, _to: u32) -> bool {
        // The leapt cells do not contain the iso value, so no crossing lies inside a leap.
        self.prev = None;
        true
    }
}
