//! Refinement below one step on the packet walk: each lane does what `Refined` (refine.rs) does
//! for its ray, operation for operation, so pixels and counts equal the scalar walk's bit for bit.
//!
//! Every lattice sample (or leap, or the end of the ray) closes its lane's open interval. The
//! lanes whose interval does not jump are composited at once by the trapezoid rule; the others
//! are refined together over the fixed tree of halvings (an interval, its halves, their halves:
//! down to [`MAX_REFINEMENT`] sub-intervals), visited depth first, left to right. At each node
//! a lane either composites the node's sub-interval, or, when its ends jump as the eye sees them
//! (the transmittance left is the lane's own, after what it composited to the left), takes the
//! node's midpoint as a new sample: one packet sample for every lane that splits there. Because
//! the tree is fixed, each node's ends sit in fixed slots, the same for every lane.

use super::{
    Lanes, Packet, classify, exp_neg, gradient_opacity, locate_at, magnitude, sample_cube, shade,
};
use crate::packet::PacketFrame;
use crate::packet::isa::Isa;
use crate::refine::MAX_REFINEMENT;

/// The tree of halvings of one interval, in eighths of it: each node's ends and its parent
/// (`usize::MAX` for the root), depth first, left to right.
const NODES: [(usize, usize, usize); 15] = [
    (0, 8, usize::MAX),
    (0, 4, 0),
    (0, 2, 1),
    (0, 1, 2),
    (1, 2, 2),
    (2, 4, 1),
    (2, 3, 5),
    (3, 4, 5),
    (4, 8, 0),
    (4, 6, 8),
    (4, 5, 9),
    (5, 6, 9),
    (6, 8, 8),
    (6, 7, 12),
    (7, 8, 12),
];

const _: () = assert!(
    MAX_REFINEMENT == 8,
    "NODES halves an interval down to eighths"
);

/// One end of an interval, lane by lane (refine.rs's `End`): extinction per world unit, the
/// opacity of one step and the shaded colour; all zero where the sample is transparent.
pub(super) struct EndV<S: Isa> {
    sigma: S::F,
    alpha: S::F,
    rgb: [S::F; 3],
}

impl<S: Isa> Clone for EndV<S> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<S: Isa> Copy for EndV<S> {}

impl<S: Isa> EndV<S> {
    /// A transparent end in every lane.
    #[inline(always)]
    pub(super) fn zero(x: S) -> Self {
        let z = x.splat(0.0);
        EndV {
            sigma: z,
            alpha: z,
            rgb: [z; 3],
        }
    }

    /// `b` on the lanes of `m`, `self` elsewhere.
    #[inline(always)]
    fn blend(self, x: S, m: S::M, b: Self) -> Self {
        EndV {
            sigma: x.blend(m, self.sigma, b.sigma),
            alpha: x.blend(m, self.alpha, b.alpha),
            rgb: [0, 1, 2].map(|i| x.blend(m, self.rgb[i], b.rgb[i])),
        }
    }

    /// The opacity-weighted colour the criterion compares: `[α, αr, αg, αb]`.
    #[inline(always)]
    fn seen(&self, x: S) -> [S::F; 4] {
        [
            self.alpha,
            x.mul(self.alpha, self.rgb[0]),
            x.mul(self.alpha, self.rgb[1]),
            x.mul(self.alpha, self.rgb[2]),
        ]
    }
}

/// The optics (`Classifier::classify`, then `End::of`) of each lane of `sample` at its cube's
/// first word `word` and fraction `fr`.
#[inline(always)]
fn end_at<S: Isa>(
    x: S,
    f: &PacketFrame<'_>,
    r: &Lanes<S>,
    word: S::I,
    fr: [S::F; 3],
    sample: S::M,
) -> EndV<S> {
    let zero = x.splat(0.0);
    let s = sample_cube(x, f, word, fr, sample);
    let (mut alpha, mut rgb, visible, bin) = classify(x, f, s[0], sample);
    // SAFETY: classify's bins are below the colour table's length, which the extinction table
    // shares (asserted by PacketFrame::new).
    let mut sigma = unsafe { x.gather_f(f.sigma.as_ptr(), bin, visible) };
    let gv = [s[1], s[2], s[3]];
    if (f.shading || f.gradient.is_some()) && x.bits(visible) != 0 {
        let mag = magnitude(x, f, gv);
        if let Some(g) = &f.gradient {
            let (a, factor) = gradient_opacity(x, g, mag, bin, r.step, alpha, visible);
            alpha = a;
            sigma = x.blend(visible, sigma, x.mul(sigma, factor));
        }
        if f.shading {
            rgb = shade(x, f, gv, mag, rgb, visible, r.l, r.h);
        }
    }
    let seen = x.and(visible, x.and(x.gt(alpha, zero), x.gt(sigma, zero)));
    EndV {
        sigma: x.blend(seen, zero, sigma),
        alpha: x.blend(seen, zero, alpha),
        rgb: rgb.map(|c| x.blend(seen, zero, c)),
    }
}

impl<S: Isa> Packet<S> {
    /// The lanes of `sample`: one lattice sample each, which closes the interval from the
    /// lattice point before (open, or entered from a leap: transparent there) and opens its own.
    #[inline(always)]
    pub(super) fn sample_refined(&mut self, x: S, f: &PacketFrame<'_>, maxc: &[S::F; 3]) {
        let sample = self.take_ready(x);
        let e = end_at(x, f, &self.r, self.word, self.fr, sample);
        let kf = x.to_f(self.k);
        // The ray's first sample closes nothing (k >= k_first: `le` is equality).
        let first = x.andnot(x.le_u(self.k, self.r.k_first), self.open);
        let closing = x.andnot(sample, first);
        let near = EndV::zero(x).blend(x, self.open, self.near);
        let stop = self.intervals(x, f, maxc, closing, x.sub(kf, x.splat(1.0)), near, e);
        self.near = self.near.blend(x, sample, e);
        self.open_k = x.blend(sample, self.open_k, kf);
        self.open = x.or(self.open, sample);
        self.terminate(x, stop);
        self.k = x.add_on_i(x.andnot(sample, stop), self.k, x.splat_i(1));
    }

    /// The lanes of `passed` leapt or stepped over an empty cell: their open interval ends
    /// transparent at the lattice point after its sample.
    #[inline(always)]
    pub(super) fn refine_leap(
        &mut self,
        x: S,
        f: &PacketFrame<'_>,
        maxc: &[S::F; 3],
        passed: S::M,
    ) {
        let closing = x.and(passed, self.open);
        let (near, a) = (self.near, self.open_k);
        let stop = self.intervals(x, f, maxc, closing, a, near, EndV::zero(x));
        self.open = x.andnot(self.open, passed);
        self.terminate(x, stop);
    }

    /// The lanes of `leaving` passed their last lattice point: the last sample stands for one
    /// step, as in the rectangle rule (`Refined::end`; no termination is counted).
    #[inline(always)]
    pub(super) fn refine_end(&mut self, x: S, f: &PacketFrame<'_>, leaving: S::M) {
        let m = x.and(
            x.and(leaving, self.open),
            x.gt(self.near.alpha, x.splat(0.0)),
        );
        let (alpha, rgb) = (self.near.alpha, self.near.rgb);
        self.composite(x, f, m, alpha, rgb);
        self.open = x.andnot(self.open, leaving);
    }

    /// The lanes of `stop` terminated: counted, and out of the walk.
    #[inline(always)]
    fn terminate(&mut self, x: S, stop: S::M) {
        self.counts[3] = x.add_on_i(stop, self.counts[3], x.splat_i(1));
        self.live = x.andnot(self.live, stop);
    }

    /// `Accum::add` (`composite_segment`) on the lanes of `m`; the lanes that reached the
    /// termination opacity.
    #[inline(always)]
    fn composite(
        &mut self,
        x: S,
        f: &PacketFrame<'_>,
        m: S::M,
        alpha: S::F,
        rgb: [S::F; 3],
    ) -> S::M {
        let one = x.splat(1.0);
        let acc = self.acc;
        let wgt = x.mul(x.sub(one, acc), alpha);
        for (c, v) in self.rgb.iter_mut().zip(rgb) {
            *c = x.add_on(m, *c, x.mul(wgt, v));
        }
        let acc = x.add_on(m, acc, wgt);
        let stop = x.andnot(m, x.lt(acc, x.splat(f.ert)));
        self.acc = acc;
        if x.bits(stop) != 0 {
            let rest = x.sub(one, acc);
            for (c, v) in self.rgb.iter_mut().zip(rgb) {
                *c = x.add_on(stop, *c, x.mul(rest, v));
            }
            self.acc = x.blend(stop, acc, one);
        }
        stop
    }

    /// The trapezoid rule on extinction over `len` lattice steps between ends `a` and `b`, on
    /// the lanes of `m` (`Refined::interval`'s leaf); the lanes that terminated.
    #[inline(always)]
    fn trapezoid(
        &mut self,
        x: S,
        f: &PacketFrame<'_>,
        m: S::M,
        a: &EndV<S>,
        b: &EndV<S>,
        len: S::F,
    ) -> S::M {
        let sum = x.add(a.sigma, b.sigma);
        let m = x.and(m, x.gt(sum, x.splat(0.0)));
        if x.bits(m) == 0 {
            return m;
        }
        let rgb = [0, 1, 2].map(|i| {
            x.div(
                x.add(x.mul(a.sigma, a.rgb[i]), x.mul(b.sigma, b.rgb[i])),
                sum,
            )
        });
        let tau = x.mul(x.mul(x.mul(x.splat(0.5), sum), len), self.r.step);
        let alpha = x.sub(x.splat(1.0), exp_neg(x, tau));
        self.composite(x, f, m, alpha, rgb)
    }

    /// The lanes of `m` whose ends `a` and `b` differ by more than the tolerance as the eye
    /// sees them (`Refined::jumps`).
    #[inline(always)]
    fn jumps(&self, x: S, tolerance: f32, m: S::M, a: &EndV<S>, b: &EndV<S>) -> S::M {
        let left = x.sub(x.splat(1.0), self.acc);
        let tol = x.splat(tolerance);
        let (sa, sb) = (a.seen(x), b.seen(x));
        let mut j = x.mask(0);
        for i in 0..4 {
            j = x.or(j, x.gt(x.mul(left, x.abs(x.sub(sa[i], sb[i]))), tol));
        }
        x.and(m, j)
    }

    /// The lanes of `m` composite the interval from lattice coordinate `a` to `a + 1` with ends
    /// `ea` and `eb`, refined where it jumps (the module doc); the lanes that terminated.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn intervals(
        &mut self,
        x: S,
        f: &PacketFrame<'_>,
        maxc: &[S::F; 3],
        m: S::M,
        a: S::F,
        ea: EndV<S>,
        eb: EndV<S>,
    ) -> S::M {
        let Some(tolerance) = f.refine else {
            return x.mask(0);
        };
        if x.bits(m) == 0 {
            return m;
        }
        let one = x.splat(1.0);
        let b = x.add(a, one);
        let jump = self.jumps(x, tolerance, m, &ea, &eb);
        let mut done = self.trapezoid(x, f, x.andnot(m, jump), &ea, &eb, x.sub(b, a));
        if x.bits(jump) == 0 {
            return done;
        }
        let half = x.splat(0.5);
        let mut pos = [a; 9];
        pos[8] = b;
        let mut ends = [ea; 9];
        ends[8] = eb;
        let mut split = [x.mask(0); NODES.len()];
        for (i, &(lo, hi, parent)) in NODES.iter().enumerate() {
            let active = if i == 0 { jump } else { split[parent] };
            let active = x.andnot(active, done);
            if x.bits(active) == 0 {
                continue;
            }
            // The root's jump is known; a sub-interval of one eighth is never halved.
            let halve = match i {
                0 => active,
                _ if hi - lo > 1 => self.jumps(x, tolerance, active, &ends[lo], &ends[hi]),
                _ => x.mask(0),
            };
            let len = x.sub(pos[hi], pos[lo]);
            let leaf = x.andnot(active, halve);
            if x.bits(leaf) != 0 {
                let stop = self.trapezoid(x, f, leaf, &ends[lo], &ends[hi], len);
                done = x.or(done, stop);
            }
            if x.bits(halve) != 0 {
                let mid = (lo + hi) / 2;
                pos[mid] = x.mul(half, x.add(pos[lo], pos[hi]));
                let (word, fr, _, _) = locate_at(x, f, &self.r, pos[mid], maxc);
                ends[mid] = end_at(x, f, &self.r, word, fr, halve);
                self.steps += 1;
                self.counts[1] = x.add_on_i(halve, self.counts[1], x.splat_i(1));
                split[i] = halve;
            }
        }
        done
    }
}
