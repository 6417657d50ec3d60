//! Front-to-back compositing: the accumulator every compositing visitor shares
//! ([`composite_segment`], also the simulator's arithmetic), and the visitors that composite: the
//! rectangle rule ([`Composite`]), the paper's adaptive trapezoid segments ([`Adaptive`]),
//! pre-integration ([`PreIntegrated`]) and the f64 ground truth ([`Reference`]). What a sample is
//! optically comes from [`Classifier`], the same for all of them.

use vge_transfer::TransferFunction;

use crate::classify::{Classified, Classifier, exp_neg};
use crate::light::{LightMap, ShadowRays};
use crate::shade::{ShadeFrame, ShadeRay, light_f64};
use crate::walk::{IndexRay, Visitor};

/// Front-to-back accumulation with early termination, shared by every compositing visitor so
/// that they do the same arithmetic (adaptive sampling at ε = 0 is leap+ERT bit for bit). With
/// `LOG` it also keeps the segments it composited since the last [`Accum::drain`], for the
/// simulator's trace (the renderer's own frames compile without it).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Accum<const LOG: bool> {
    c: [f32; 3],
    a: f32,
    ert: f32,
    n: u8,
    log: [[f32; 4]; 3],
}

impl<const LOG: bool> Accum<LOG> {
    pub fn new(ert: f32) -> Self {
        Accum {
            c: [0.0; 3],
            a: 0.0,
            ert,
            n: 0,
            log: [[0.0; 4]; 3],
        }
    }

    /// Composites a segment of opacity `alpha` and colour `rgb`; false once the ray should stop.
    #[inline(always)]
    pub(crate) fn add(&mut self, alpha: f32, rgb: [f32; 3]) -> bool {
        if LOG {
            // A walk step composites at most three segments (adaptive: the open segment, the
            // sample's own unit step, the end of the ray).
            self.log[self.n as usize] = [alpha, rgb[0], rgb[1], rgb[2]];
            self.n += 1;
        }
        composite_segment(&mut self.c, &mut self.a, self.ert, alpha, rgb)
    }

    /// The opacity accumulated so far.
    #[inline(always)]
    pub fn opacity(&self) -> f32 {
        self.a
    }

    /// Moves the logged segments to `out`.
    fn drain(&mut self, out: &mut Vec<[f32; 4]>) {
        out.extend_from_slice(&self.log[..self.n as usize]);
        self.n = 0;
    }

    /// What `end` makes of the composited colour and opacity (a pixel or a part).
    #[inline(always)]
    pub fn ended<T>(&self, end: &impl Fn([f32; 3], f32) -> T) -> T {
        end(self.c, self.a)
    }
}

/// Front-to-back compositing of one segment (opacity `alpha`, colour `rgb`) into colour `c` and
/// opacity `a`: false once `a` reached `ert` and the ray should stop. Public so that the VGE
/// simulator composites with exactly the renderer's arithmetic.
#[inline(always)]
pub fn composite_segment(
    c: &mut [f32; 3],
    a: &mut f32,
    ert: f32,
    alpha: f32,
    rgb: [f32; 3],
) -> bool {
    let w = (1.0 - *a) * alpha;
    for (c, x) in c.iter_mut().zip(rgb) {
        *c += w * x;
    }
    *a += w;
    if *a < ert {
        return true;
    }
    // Terminate: what lies behind is most likely more of the material just sampled, so the
    // remaining transmittance takes its colour rather than being dropped (measured: it never
    // raises the error and cuts the termination error severalfold, see docs/benchmarks.md).
    let rest = 1.0 - *a;
    for (c, x) in c.iter_mut().zip(rgb) {
        *c += rest * x;
    }
    *a = 1.0;
    false
}

/// A composited colour `c` of opacity `a` over background `bg`.
#[inline(always)]
pub fn over_background(c: [f32; 3], a: f32, bg: [f32; 3]) -> [f32; 3] {
    [0, 1, 2].map(|i| c[i] + (1.0 - a) * bg[i])
}

/// Front-to-back compositing in f32 with the step's table: the rectangle rule.
pub(crate) struct Composite<'a, const LOG: bool> {
    pub cls: Classifier<'a>,
    pub acc: Accum<LOG>,
}

impl<const LOG: bool> Visitor for Composite<'_, LOG> {
    fn drain_segments(&mut self, out: &mut Vec<[f32; 4]>) {
        self.acc.drain(out);
    }

    #[inline(always)]
    fn sample(&mut self, _k: u32, t: f32, s: [f32; 4]) -> bool {
        let c = self.cls.classify(s, t);
        if c.transparent {
            return true;
        }
        self.acc.add(c.alpha, c.rgb)
    }
}

/// The paper's adaptive compositing: where the step code is 1 a sample stands for one unit step
/// (the rectangle rule, exactly as [`Composite`]); where it is ℓ > 1 the segment to the next
/// sample is integrated by the trapezoid rule on extinction, `τ = ℓΔ(σ0 + σ1)/2`, with the
/// extinction-weighted mean of the two shaded colours. Each sample is composited when the next
/// one (or a leap, or the end of the ray) says how long its segment is.
pub(crate) struct Adaptive<'a, const LOG: bool> {
    pub cls: Classifier<'a>,
    /// The sample whose segment is still open: lattice point, σ (per world unit), unit-step
    /// opacity, shaded colour.
    pub prev: Option<(u32, f32, f32, [f32; 3])>,
    pub acc: Accum<LOG>,
    pub done: bool,
}

impl<const LOG: bool> Adaptive<'_, LOG> {
    /// Composites one segment; false once the ray is opaque enough to stop.
    #[inline(always)]
    fn composite(&mut self, alpha: f32, rgb: [f32; 3]) -> bool {
        let go = self.acc.add(alpha, rgb);
        self.done |= !go;
        go
    }

    /// Closes the open segment at lattice point `k` whose sample has extinction `sigma1` and
    /// colour `rgb1`.
    #[inline(always)]
    fn close(&mut self, k: u32, sigma1: f32, rgb1: [f32; 3]) -> bool {
        let Some((k0, s0, a0, rgb0)) = self.prev.take() else {
            return true;
        };
        let len = k - k0;
        if len <= 1 {
            return a0 <= 0.0 || self.composite(a0, rgb0);
        }
        let sum = s0 + sigma1;
        if sum <= 0.0 {
            return true;
        }
        let tau = len as f32 * self.cls.step * 0.5 * sum;
        let (w0, w1) = (s0 / sum, sigma1 / sum);
        let rgb = [0, 1, 2].map(|i| w0 * rgb0[i] + w1 * rgb1[i]);
        self.composite(1.0 - exp_neg(tau), rgb)
    }
}

impl<const LOG: bool> Visitor for Adaptive<'_, LOG> {
    fn drain_segments(&mut self, out: &mut Vec<[f32; 4]>) {
        self.acc.drain(out);
    }

    fn sample(&mut self, k: u32, t: f32, s: [f32; 4]) -> bool {
        self.sample_step(k, t, s, 1)
    }

    #[inline(always)]
    fn sample_step(&mut self, k: u32, t: f32, s: [f32; 4], next: u32) -> bool {
        let Classified {
            alpha, sigma, rgb, ..
        } = self.cls.classify(s, t);
        if !self.close(k, sigma, rgb) {
            return false;
        }
        if next == 1 {
            // A unit step: the rectangle rule at once, exactly as leap+ERT composites.
            return alpha <= 0.0 || self.composite(alpha, rgb);
        }
        self.prev = Some((k, sigma, alpha, rgb));
        true
    }

    #[inline(always)]
    fn leap(&mut self, from: u32, _to: u32) -> bool {
        // The leap starts in an empty cell: the open segment ends there with zero extinction
        // (and may make the ray opaque: then it stops here).
        let go = self.close(from, 0.0, [0.0; 3]);
        self.prev = None;
        go
    }

    #[inline(always)]
    fn end(&mut self) {
        // The last sample stands for one step, as in the rectangle rule.
        if let Some((_, _, a0, rgb0)) = self.prev.take()
            && a0 > 0.0
            && !self.done
        {
            self.composite(a0, rgb0);
        }
    }
}

/// Pre-integrated compositing: each segment between consecutive samples is integrated through
/// the transfer function's integral functions (T = ∫σ, K = ∫σc), assuming the value is linear
/// along the segment; the colour is the extinction-weighted mean colour, shaded at the back
/// sample.
pub(crate) struct PreIntegrated<'a, const LOG: bool> {
    pub cls: Classifier<'a>,
    /// The front sample of the open segment: lattice point, value, integral functions there.
    pub prev: Option<(u32, f32, [f32; 4])>,
    pub acc: Accum<LOG>,
}

impl<const LOG: bool> Visitor for PreIntegrated<'_, LOG> {
    fn drain_segments(&mut self, out: &mut Vec<[f32; 4]>) {
        self.acc.drain(out);
    }

    const SEGMENTS: bool = true;

    #[inline(always)]
    fn sample(&mut self, k: u32, t: f32, s: [f32; 4]) -> bool {
        let v = s[0];
        let lut = self.cls.lut;
        let cur = lut.integral_at(v);
        let Some((pk, pv, pi)) = self.prev.replace((k, v, cur)) else {
            return true;
        };
        // Segments are one lattice step, or longer under adaptive sampling.
        let len = (k - pk) as f32 * self.cls.step;
        let dv = v - pv;
        let dt = cur[3] - pi[3];
        let d = &lut.domain;
        let (mut tau, mut rgb);
        if (dv * d.scale).abs() > 1.0 {
            // τ = Δ (T(b) - T(f)) / (b - f); colour = ΔK / ΔT.
            tau = len * (dt / dv);
            if tau <= 1e-7 {
                return true;
            }
            let inv = 1.0 / dt;
            rgb = [
                (cur[0] - pi[0]) * inv,
                (cur[1] - pi[1]) * inv,
                (cur[2] - pi[2]) * inv,
            ];
        } else {
            // Within a bin the value is constant to the table's resolution.
            let bin = d.bin(0.5 * (v + pv));
            tau = len * lut.sigma[bin];
            if tau <= 1e-7 {
                return true;
            }
            let e = lut.rgba[bin];
            rgb = [e[0], e[1], e[2]];
        }
        if self.cls.shading || self.cls.gradient_opacity {
            let (factor, shaded) = self.cls.surface(s, rgb, self.cls.lit_at(t));
            if let Some(f) = factor {
                tau *= f;
            }
            rgb = shaded;
        }
        self.acc.add(1.0 - exp_neg(tau), rgb)
    }

    #[inline(always)]
    fn leap(&mut self, _from: u32, _to: u32) -> bool {
        self.prev = None;
        true
    }
}

/// The ground truth: f64 accumulation, exact transfer function, exact opacity correction.
pub(crate) struct Reference<'a> {
    pub tf: &'a TransferFunction,
    pub shade: &'a ShadeFrame,
    pub ray: ShadeRay,
    pub shading: bool,
    /// Physical value = stored value + offset.
    pub offset: f64,
    pub step: f64,
    pub c: [f64; 3],
    pub a: f64,
    /// The ray in index space, where the light map and the shadow rays are read.
    pub at: IndexRay,
    /// The frame's light map (its ambient visibility: the reference casts its own shadows).
    pub lit: Option<&'a LightMap>,
    /// Shadow rays, with shadows.
    pub shadows: Option<&'a ShadowRays<'a>>,
}

/// Below this weight a reference sample's shadow ray is not cast (the sample adds less than
/// it to its pixel, whatever its light).
const NEGLIGIBLE: f64 = 1e-7;

impl Reference<'_> {
    /// The pixel over background `bg`.
    pub fn pixel(&self, bg: [f32; 3]) -> [f32; 3] {
        [0, 1, 2].map(|i| (self.c[i] + (1.0 - self.a) * bg[i] as f64) as f32)
    }
}

impl Visitor for Reference<'_> {
    fn sample(&mut self, _k: u32, t: f32, s: [f32; 4]) -> bool {
        let v = s[0] as f64 + self.offset;
        let a_unit = self.tf.opacity_at(v);
        if a_unit <= 0.0 {
            return true;
        }
        let g = [s[1] as f64, s[2] as f64, s[3] as f64];
        let (mut diff, mut spec, mag) = light_f64(self.shade, &self.ray, g, [1.0, 1.0]);
        let sigma = -(1.0 - a_unit.min(1.0 - 1e-6)).ln() / self.tf.unit_distance;
        let alpha = 1.0 - (-sigma * self.tf.gradient_factor(mag) * self.step).exp();
        let w = (1.0 - self.a) * alpha;
        if self.shading && (self.lit.is_some() || self.shadows.is_some()) {
            let p = self.at.position(t);
            let ao = self.lit.map_or(1.0, |m| m.at(p)[1] as f64);
            let shadow = match self.shadows {
                Some(r) if w > NEGLIGIBLE => r.transmittance(p.map(|x| x as f64)),
                _ => 1.0,
            };
            (diff, spec, _) = light_f64(self.shade, &self.ray, g, [shadow, ao]);
        }
        let col = self.tf.color_at(v);
        let rgb = if self.shading {
            col.map(|c| (c * diff + spec).min(1.0))
        } else {
            col
        };
        for (c, x) in self.c.iter_mut().zip(rgb) {
            *c += w * x;
        }
        self.a += w;
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shade::Shading;
    use vge_transfer::{Domain, Lut};
    use vge_volume::Geometry;

    /// A table whose extinction is exactly linear in the value at integer values: opacity
    /// 1 - exp(-c·v) at every integer.
    fn linear_sigma_lut(c: f64) -> Lut {
        let pts: Vec<[f64; 2]> = (0..=255)
            .map(|v| [v as f64, 1.0 - (-c * v as f64).exp()])
            .collect();
        let tf = TransferFunction {
            opacity: pts,
            color: vec![[0.0, 1.0, 1.0, 1.0]],
            unit_distance: 1.0,
            gradient_opacity: None,
        };
        Lut::new(
            &tf,
            Domain::new(0.0, 255.0, vge_transfer::Values::Integers, 1.0, 0.0),
            1.0,
        )
    }

    fn visitor<'a>(lut: &'a Lut, shade: &'a ShadeFrame) -> Adaptive<'a, false> {
        Adaptive {
            cls: Classifier {
                lut,
                shade,
                ray: shade.ray([0.0, 0.0, 1.0]),
                shading: false,
                gradient_opacity: false,
                step: 1.0,
                extras: None,
                lit: None,
            },
            prev: None,
            acc: Accum::new(f32::INFINITY),
            done: false,
        }
    }

    #[test]
    fn the_trapezoid_is_exact_for_linearly_varying_extinction() {
        let c = 0.004;
        let lut = linear_sigma_lut(c);
        let shade = ShadeFrame::new(
            Shading::default(),
            &Geometry::new([2, 2, 2], [1.0; 3]),
            (0.0, 255.0),
        );
        // Values 40 → 72 over 8 lattice steps: σ rises linearly from 0.16 to 0.288 per unit.
        let mut v = visitor(&lut, &shade);
        // The walker says the next sample is 8 steps on, then that another segment follows.
        assert!(v.sample_step(0, 0.0, [40.0, 0.0, 0.0, 0.0], 8));
        assert!(v.sample_step(8, 8.0, [72.0, 0.0, 0.0, 0.0], 2));
        let exact = 8.0 * c * (40.0 + 72.0) / 2.0; // ∫ of the linear σ over the segment
        let want = 1.0 - (-exact).exp();
        assert!(
            (v.acc.a as f64 - want).abs() < 1e-6,
            "{} vs {want}",
            v.acc.a
        );
        // The unit-step rectangle rule over the same 8 steps is off by half a step's slope.
        let rect: f64 = (0..8).map(|k| c * (40.0 + 4.0 * k as f64)).sum();
        assert!((rect - exact).abs() > 0.03 * exact);
    }

    #[test]
    fn unit_steps_are_the_rectangle_rule() {
        let lut = linear_sigma_lut(0.004);
        let shade = ShadeFrame::new(
            Shading::default(),
            &Geometry::new([2, 2, 2], [1.0; 3]),
            (0.0, 255.0),
        );
        let mut v = visitor(&lut, &shade);
        let mut want_a = 0.0f32;
        for k in 0..5u32 {
            let val = 40.0 + 4.0 * k as f32;
            v.sample(k, k as f32, [val, 0.0, 0.0, 0.0]);
            if k > 0 {
                let alpha = lut.lookup(val - 4.0)[3];
                want_a += (1.0 - want_a) * alpha;
            }
        }
        v.end();
        want_a += (1.0 - want_a) * lut.lookup(56.0)[3];
        assert_eq!(v.acc.a, want_a);
    }
}
