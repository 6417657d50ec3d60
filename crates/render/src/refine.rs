//! Refinement below one step, where one step is not good enough ([`Refined`]): each interval
//! between consecutive samples is integrated by the trapezoid rule on extinction, unless the
//! optics at its two ends differ by more than the tolerance as the eye sees them (the change
//! of opacity-weighted, shaded colour, times the transmittance left); then it is halved at a
//! new sample, recursively, down to [`MAX_REFINEMENT`] sub-intervals of a step. It is halved
//! too where the value may peak inside it (the slopes of its ends along the ray, from their
//! gradients, have opposite signs) and its cells could hold more opacity than its ends show
//! (potential.rs: the largest opacity of the cells of its two lattice ends, which its
//! sub-intervals inherit): a shell thinner than a step that both ends miss is found, and the
//! halvings follow the slopes to it.
//!
//! Measured on the peers' scenes (docs/benchmarks.md): the error at one step is where optics
//! jump (the wood-grain rings of a sharp TF edge) and where shading of noisy gradients changes
//! within a step. Both show in the shaded colour, neither in a view-independent map of the
//! transfer function's opacity, so the criterion is taken on the fly, from the samples.

use crate::classify::{Classified, Classifier, exp_neg};
use crate::composite::Accum;
use crate::grid::{Layout, SampleGrid, Word};
use crate::potential::Potential;
use crate::walk::{IndexRay, Visitor};

/// The finest sub-interval refinement makes: `1 / MAX_REFINEMENT` of a step.
pub const MAX_REFINEMENT: u32 = 8;

/// The optics of one end of an interval, as compositing needs them: extinction (per world
/// unit), shaded colour, and the opacity-weighted colour over one step (`[α, αr, αg, αb]`) the
/// refinement criterion compares; the potential of its cell (the largest opacity of one step a
/// sample in it can have; 0 in an empty cell, its parent's between lattice points) and the
/// value's slope along the ray (gradient · direction). A transparent end is all zeros but its
/// potential and slope; an end in an empty cell is all zeros.
#[derive(Clone, Copy, Debug, Default)]
struct End {
    sigma: f32,
    rgb: [f32; 3],
    seen: [f32; 4],
    pot: f32,
    slope: f32,
}

impl End {
    fn of(c: &Classified) -> End {
        if c.transparent || c.sigma <= 0.0 {
            return End::default();
        }
        End {
            sigma: c.sigma,
            rgb: c.rgb,
            seen: [
                c.alpha,
                c.alpha * c.rgb[0],
                c.alpha * c.rgb[1],
                c.alpha * c.rgb[2],
            ],
            pot: 0.0,
            slope: 0.0,
        }
    }
}

/// Front-to-back compositing with error-bounded refinement below one step (see the module doc).
/// Each sample's interval stays open until the next lattice point (or a leap, or the end of the
/// ray) gives its far end.
pub(crate) struct Refined<'a, W: Word, L: Layout> {
    cls: Classifier<'a>,
    grid: &'a SampleGrid<W, L>,
    ray: IndexRay,
    /// The largest change across an interval, as the eye sees it, left unrefined.
    tolerance: f32,
    /// The open interval: its first lattice point, its length in steps, its near end.
    open: Option<(u32, u32, End)>,
    /// The simulator's trace does not follow refinement: nothing is logged.
    acc: Accum<false>,
    /// The transmittance in front of the ray (1 unless the ray starts behind another brick):
    /// the transmittance left the criterion weighs is the whole ray's.
    t_in: f32,
    /// The cells' potential, when the frame has it.
    potential: Option<&'a Potential>,
    done: bool,
    /// Samples taken inside intervals.
    extra: u64,
}

impl<'a, W: Word, L: Layout> Refined<'a, W, L> {
    /// A ray's refining compositor: `cls` classifies, `grid` is sampled between lattice points
    /// of `ray`, `ert` terminates, `t_in` is the transmittance in front of the ray; `potential`
    /// (in `grid`'s cell order) lets it see between samples.
    pub fn new(
        cls: Classifier<'a>,
        grid: &'a SampleGrid<W, L>,
        ray: IndexRay,
        (tolerance, potential): (f32, Option<&'a Potential>),
        (ert, t_in): (f32, f32),
    ) -> Self {
        Refined {
            cls,
            grid,
            ray,
            tolerance,
            open: None,
            acc: Accum::new(ert),
            t_in,
            potential,
            done: false,
            extra: 0,
        }
    }

    /// What `end` makes of the composited colour and opacity (a pixel or a part).
    #[inline(always)]
    pub fn ended<T>(&self, end: &impl Fn([f32; 3], f32) -> T) -> T {
        self.acc.ended(end)
    }
}

impl<W: Word, L: Layout> Refined<'_, W, L> {
    /// The optics at lattice coordinate `kf` (fractional), sampled.
    #[inline(always)]
    fn at(&mut self, kf: f32) -> End {
        let t = self.ray.t_at(kf);
        let p = self.ray.position(t);
        self.extra += 1;
        let s = self.grid.sample(p);
        End {
            slope: self.slope(s),
            ..End::of(&self.cls.classify(s, t))
        }
    }

    /// The value's change along the ray at sample `s`, as its gradient gives it.
    #[inline(always)]
    fn slope(&self, s: [f32; 4]) -> f32 {
        let d = self.ray.dir;
        s[1] * d[0] + s[2] * d[1] + s[3] * d[2]
    }

    /// The potential of `cell` (the grid's cell order).
    #[inline(always)]
    fn potential_of(&self, cell: usize) -> f32 {
        self.potential
            .map_or(0.0, |p| p.alpha[p.cells[cell] as usize])
    }

    /// Whether an interval `len` steps long with ends `a` and `b` and potential `pot` may be off
    /// by more than the tolerance as the eye sees it: the change across it, times its length
    /// (what a jump inside it can move), times the transmittance left (the whole ray's: times
    /// `t_in`); or, where the value may peak inside it (its slopes at the ends have opposite
    /// signs), the opacity its cells could hold above what its ends show over an eighth of its
    /// length (the thinnest layer refinement resolves), times the transmittance left.
    #[inline(always)]
    fn jumps(&self, a: &End, b: &End, len: f32, pot: f32) -> bool {
        let left = self.t_in * (1.0 - self.acc.opacity()) * len;
        let peaks = (a.slope > 0.0 && b.slope < 0.0) || (a.slope < 0.0 && b.slope > 0.0);
        (0..4).any(|i| left * (a.seen[i] - b.seen[i]).abs() > self.tolerance)
            || peaks
                && left * (pot - a.seen[0].max(b.seen[0])) > self.tolerance * MAX_REFINEMENT as f32
    }

    /// Composites the interval from lattice coordinate `a` to `b` with ends `ea`, `eb`, halving
    /// it while its ends jump and it is longer than the finest sub-interval.
    fn interval(&mut self, a: f32, b: f32, ea: End, eb: End) {
        if self.done {
            return;
        }
        let len = b - a;
        let pot = ea.pot.max(eb.pot);
        if len * MAX_REFINEMENT as f32 > 1.5 && self.jumps(&ea, &eb, len, pot) {
            let m = 0.5 * (a + b);
            let em = End { pot, ..self.at(m) };
            self.interval(a, m, ea, em);
            self.interval(m, b, em, eb);
            return;
        }
        self.trapezoid(&ea, &eb, len);
    }

    /// The trapezoid rule on extinction over `len` steps between ends `ea` and `eb`, the colour
    /// weighted by extinction. Over one whole step the transmittance is the geometric mean of
    /// the ends' (`exp(-(σa + σb) Δ / 2) = sqrt((1 - αa)(1 - αb))`), without an exponential.
    #[inline(always)]
    fn trapezoid(&mut self, ea: &End, eb: &End, len: f32) {
        let sum = ea.sigma + eb.sigma;
        if sum > 0.0 {
            let inv = 1.0 / sum;
            let rgb = [0, 1, 2].map(|i| (ea.sigma * ea.rgb[i] + eb.sigma * eb.rgb[i]) * inv);
            let alpha = if len == 1.0 {
                1.0 - ((1.0 - ea.seen[0]) * (1.0 - eb.seen[0])).sqrt()
            } else {
                1.0 - exp_neg(0.5 * sum * len * self.cls.step)
            };
            self.done = !self.acc.add(alpha, rgb);
        }
    }

    /// Closes the open interval at far end `eb`.
    #[inline(always)]
    fn close(&mut self, eb: End) {
        if let Some((k0, len, ea)) = self.open.take() {
            self.interval(k0 as f32, (k0 + len) as f32, ea, eb);
        }
    }
}

impl<W: Word, L: Layout> Visitor for Refined<'_, W, L> {
    fn extra_samples(&self) -> u64 {
        self.extra
    }

    fn sample(&mut self, k: u32, t: f32, s: [f32; 4]) -> bool {
        self.sample_step(k, t, s, 1)
    }

    #[inline(always)]
    fn sample_step(&mut self, k: u32, t: f32, s: [f32; 4], next: u32) -> bool {
        let (c, _) = self.grid.locate(self.ray.point(k));
        let (_, cell) = self.grid.layout().base_and_cell(c);
        self.sample_in(k, t, s, next, cell)
    }

    /// The walk located the sample's cell already: its potential is read there.
    #[inline(always)]
    fn sample_in(&mut self, k: u32, t: f32, s: [f32; 4], next: u32, cell: usize) -> bool {
        // A lattice point in an empty cell (potential 0) is what a leap makes it: an end with
        // nothing, its slope included, so that leaping never changes a pixel.
        let pot = self.potential_of(cell);
        let e = End {
            pot,
            slope: if pot > 0.0 { self.slope(s) } else { 0.0 },
            ..End::of(&self.cls.classify(s, t))
        };
        if self.open.is_some() {
            self.close(e);
        } else if k > self.ray.k_first {
            // Entered from a leap: the lattice point before lies in a cell proven empty, so the
            // interval from it is transparent at its near end.
            self.interval(k as f32 - 1.0, k as f32, End::default(), e);
        }
        self.open = Some((k, next.max(1), e));
        !self.done
    }

    #[inline(always)]
    fn leap(&mut self, _from: u32, _to: u32) -> bool {
        // The leap starts at a point in an empty cell: the open interval ends transparent.
        self.close(End::default());
        !self.done
    }

    fn end(&mut self) {
        // The last sample stands for one step, as in the rectangle rule; a brick's ray that
        // goes on into the next brick (its tail) has closed its last interval at that point.
        if let Some((_, _, e)) = self.open.take()
            && !self.ray.tail
            && e.seen[0] > 0.0
            && !self.done
        {
            self.done = !self.acc.add(e.seen[0], e.rgb);
        }
    }
}
