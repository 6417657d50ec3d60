//! Refinement below one step on the packet walk: each lane does what `Refined` (refine.rs) does
//! for its ray, operation for operation, so pixels and counts equal the scalar walk's bit for bit.
//!
//! Every lattice sample (or leap, or the end of the ray) closes its lane's open interval. A lane
//! whose interval does not jump composites it at once by the trapezoid rule. A lane whose
//! interval jumps walks the tree of its halvings (down to [`MAX_REFINEMENT`] sub-intervals)
//! depth first, left to right, on its own: at each node it either composites the node's
//! sub-interval, or, when its ends jump as the eye sees them, asks for the node's midpoint as
//! its next sample. That sample is taken in the packet's next round together with the other
//! lanes' lattice samples, so a packet samples about as many lanes per round as the rectangle
//! rule does, wherever its lanes are in their trees. A lane's place in its tree is the node's
//! start and width in eighths of the interval and the right ends of the nodes on its path.

use super::{Lanes, Packet, cell_byte, exp_neg, locate_at, optics};
use crate::packet::PacketFrame;
use crate::packet::isa::Isa;
use crate::refine::MAX_REFINEMENT;

// Closures are not compiled with the packet functions' target features (their intrinsics would
// be calls): the lane-wise code below uses loops.

const _: () = assert!(
    MAX_REFINEMENT == 8,
    "a lane's tree is kept in eighths of an interval, its path in three right ends"
);

/// One end of an interval, lane by lane (refine.rs's `End`): extinction per world unit, the
/// opacity of one step and the shaded colour, all zero where the sample is transparent; and the
/// value's slope along the ray. (An end's potential is kept apart: every node of an interval's
/// tree has the interval's.)
pub(super) struct EndV<S: Isa> {
    sigma: S::F,
    alpha: S::F,
    rgb: [S::F; 3],
    slope: S::F,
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
            slope: z,
        }
    }

    /// `b` on the lanes of `m`, `self` elsewhere.
    #[inline(always)]
    pub(super) fn blend(self, x: S, m: S::M, b: Self) -> Self {
        let mut rgb = self.rgb;
        for (c, n) in rgb.iter_mut().zip(b.rgb) {
            *c = x.blend(m, *c, n);
        }
        EndV {
            sigma: x.blend(m, self.sigma, b.sigma),
            alpha: x.blend(m, self.alpha, b.alpha),
            rgb,
            slope: x.blend(m, self.slope, b.slope),
        }
    }

    /// `b` on the lanes of `m`, `self` elsewhere, read and written only when `m` has a lane
    /// (the ends live in memory: a blend is twelve loads and six stores).
    #[inline(always)]
    pub(super) fn blend_some(self, x: S, m: S::M, b: Self) -> Self {
        if x.bits(m) == 0 {
            self
        } else {
            self.blend(x, m, b)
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
    at: (S::I, [S::F; 3], S::F),
    sample: S::M,
) -> EndV<S> {
    let zero = x.splat(0.0);
    let o = optics(x, f, r, at, sample);
    // SAFETY: classify's bins are below the colour table's length, which the extinction table
    // shares (asserted by PacketFrame::new).
    let mut sigma = unsafe { x.gather_f(f.sigma.as_ptr(), o.bin, o.visible) };
    if let Some(factor) = o.factor {
        sigma = x.blend(o.visible, sigma, x.mul(sigma, factor));
    }
    let mut visible = o.visible;
    if let Some(m) = &o.merged {
        sigma = x.blend(m.lanes, sigma, m.sigma);
        visible = x.or(visible, m.lanes);
    }
    let seen = x.and(visible, x.and(x.gt(o.alpha, zero), x.gt(sigma, zero)));
    let mut rgb = o.rgb;
    for c in rgb.iter_mut() {
        *c = x.blend(seen, zero, *c);
    }
    // The slope as `Refined::slope`: gradient · direction, in the scalar's order.
    let d = &r.d;
    let slope = x.add(
        x.add(x.mul(o.g[0], d[0]), x.mul(o.g[1], d[1])),
        x.mul(o.g[2], d[2]),
    );
    EndV {
        sigma: x.blend(seen, zero, sigma),
        alpha: x.blend(seen, zero, o.alpha),
        rgb,
        slope,
    }
}

/// Each lane's refinement: its open interval, and its place in the tree of the interval it
/// refines.
pub(super) struct Refine<S: Isa> {
    /// Lanes whose last sample's interval is still open, its lattice point and its optics (the
    /// near end of the interval the next lattice point closes).
    open: S::M,
    open_k: S::F,
    near: EndV<S>,
    near_cell: S::I,
    /// Lanes refining an interval, and of those the lanes whose next sample is their node's
    /// midpoint.
    on: S::M,
    wait: S::M,
    /// The interval's first lattice coordinate and its potential; the node's start and width in
    /// eighths of it.
    a0: S::F,
    pot: S::F,
    j: S::I,
    w: S::I,
    /// The node's ends.
    ea: EndV<S>,
    eb: EndV<S>,
    /// The right ends of the nodes of width 8, 4 and 2 on the lane's path.
    r8: EndV<S>,
    r4: EndV<S>,
    r2: EndV<S>,
}

impl<S: Isa> Clone for Refine<S> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<S: Isa> Copy for Refine<S> {}

impl<S: Isa> Refine<S> {
    /// No lane has an interval.
    #[inline(always)]
    pub(super) fn new(x: S) -> Self {
        let (z, zi, e) = (x.splat(0.0), x.splat_i(0), EndV::zero(x));
        Refine {
            open: x.mask(0),
            open_k: z,
            near: e,
            near_cell: zi,
            on: x.mask(0),
            wait: x.mask(0),
            a0: z,
            pot: z,
            j: zi,
            w: zi,
            ea: e,
            eb: e,
            r8: e,
            r4: e,
            r2: e,
        }
    }

    /// The lanes refining an interval: they neither look for nor take lattice samples.
    #[inline(always)]
    pub(super) fn busy(&self) -> S::M {
        self.on
    }

    /// The lanes whose next sample is their node's midpoint.
    #[inline(always)]
    pub(super) fn waiting(&self) -> S::M {
        self.wait
    }
}

impl<S: Isa> Packet<S> {
    /// One refining round's samples: the ready lanes' lattice samples and the waiting lanes'
    /// midpoints, taken together. A lattice sample closes the interval from the lattice point
    /// before (open, or entered from a leap: transparent there) and opens its own; a midpoint
    /// halves its lane's node.
    #[inline(always)]
    pub(super) fn sample_refined(
        &mut self,
        x: S,
        f: &PacketFrame<'_>,
        maxc: &[S::F; 3],
        rf: &mut Refine<S>,
    ) {
        let lattice = self.take_ready(x);
        let sub = rf.wait;
        let (mut word, mut fr, mut kf) = (self.word, self.fr, x.to_f(self.k));
        if x.bits(sub) != 0 {
            let half = x.shr::<1>(rf.w);
            let mid = x.add(rf.a0, x.mul(x.to_f(x.add_i(rf.j, half)), x.splat(0.125)));
            let (w2, f2, _, _) = locate_at(x, f, &self.r, mid, maxc);
            word = x.blend_i(sub, word, w2);
            kf = x.blend(sub, kf, mid);
            for (v, n) in fr.iter_mut().zip(f2) {
                *v = x.blend(sub, *v, n);
            }
            self.counts[1] = x.add_on_i(sub, self.counts[1], x.splat_i(1));
        }
        let mut e = end_at(x, f, &self.r, (word, fr, kf), x.or(lattice, sub));
        let zero = x.splat(0.0);
        // A lattice point in an empty cell ends its interval as a leap would (`Refined`): no
        // slope. With leaping no lattice sample lies in an empty cell; without, its cell's
        // potential code (0 exactly where empty) says.
        if let (Some((map, _)), None) = (f.potential, f.cells)
            && x.bits(lattice) != 0
        {
            // SAFETY: a ready lane's cell is within the grid's cells (locate clamps), below
            // cell_count = map.len(), a multiple of 4 (PacketFrame::new).
            let q = unsafe { cell_byte(x, map, self.cell, lattice) };
            let empty = x.andnot(lattice, x.gt_i(q, x.splat_i(0)));
            e.slope = x.blend(empty, e.slope, zero);
        }
        if x.bits(sub) != 0 {
            // Halve: the node's right end is kept for its right half; the midpoint ends the left.
            let w = rf.w;
            let at8 = x.and(sub, x.ge_i(w, x.splat_i(8)));
            let at4 = x.andnot(x.and(sub, x.ge_i(w, x.splat_i(4))), at8);
            let at2 = x.andnot(x.andnot(sub, at8), at4);
            rf.r8 = rf.r8.blend_some(x, at8, rf.eb);
            rf.r4 = rf.r4.blend_some(x, at4, rf.eb);
            rf.r2 = rf.r2.blend_some(x, at2, rf.eb);
            rf.eb = rf.eb.blend(x, sub, e);
            rf.w = x.blend_i(sub, w, x.shr::<1>(w));
            rf.wait = x.andnot(rf.wait, sub);
        }
        if x.bits(lattice) != 0 {
            let kf = x.to_f(self.k);
            // The ray's first sample closes nothing (k >= k_first: `le` is equality).
            let first = x.andnot(x.le_u(self.k, self.r.k_first), rf.open);
            let closing = x.andnot(lattice, first);
            let near = if x.bits(x.andnot(lattice, rf.open)) == 0 {
                rf.near
            } else {
                EndV::zero(x).blend(x, rf.open, rf.near)
            };
            self.k = x.add_on_i(lattice, self.k, x.splat_i(1));
            let a = x.sub(kf, x.splat(1.0));
            let ends = ((near, rf.near_cell, rf.open), (e, self.cell, lattice));
            self.start(x, f, rf, closing, a, ends);
            rf.near = rf.near.blend(x, lattice, e);
            rf.near_cell = x.blend_i(lattice, rf.near_cell, self.cell);
            rf.open_k = x.blend(lattice, rf.open_k, kf);
            rf.open = x.or(rf.open, lattice);
        }
    }

    /// The lanes of `passed` leapt or stepped over an empty cell: their open interval ends
    /// transparent at the lattice point after its sample.
    #[inline(always)]
    pub(super) fn refine_leap(
        &mut self,
        x: S,
        f: &PacketFrame<'_>,
        passed: S::M,
        rf: &mut Refine<S>,
    ) {
        let closing = x.and(passed, rf.open);
        let ends = (
            (rf.near, rf.near_cell, rf.open),
            (EndV::zero(x), x.splat_i(0), x.mask(0)),
        );
        self.start(x, f, rf, closing, rf.open_k, ends);
        rf.open = x.andnot(rf.open, passed);
    }

    /// The lanes of `leaving` passed their last lattice point: the last sample stands for one
    /// step, as in the rectangle rule (`Refined::end`; no termination is counted), unless the
    /// lane's ray goes on into another brick (its tail closed the last interval).
    #[inline(always)]
    pub(super) fn refine_end(&mut self, x: S, leaving: S::M, rf: &mut Refine<S>) {
        let near = rf.near;
        let ending = x.andnot(x.and(leaving, rf.open), self.r.tail);
        let m = x.and(ending, x.gt(near.alpha, x.splat(0.0)));
        self.composite(x, m, near.alpha, near.rgb);
        rf.open = x.andnot(rf.open, leaving);
    }

    /// The lanes of `m` close the interval from lattice coordinate `a` to `a + 1` with ends
    /// `ea` and `eb`, each with its cell and the lanes where it has one (a lattice sample; an
    /// end entered from or leaping into empty cells has none, and no potential): composited at
    /// once where it does not jump, refined from the next round where it does.
    #[inline(always)]
    #[allow(clippy::type_complexity)]
    fn start(
        &mut self,
        x: S,
        f: &PacketFrame<'_>,
        rf: &mut Refine<S>,
        m: S::M,
        a: S::F,
        ((ea, ca, ha), (eb, cb, hb)): ((EndV<S>, S::I, S::M), (EndV<S>, S::I, S::M)),
    ) {
        let Some(tolerance) = f.refine else {
            return;
        };
        if x.bits(m) == 0 {
            return;
        }
        // The interval's potential, the larger of its ends' cells', read only where it counts:
        // where the value may peak inside, and where the interval is refined (its nodes may).
        let change = self.changes(x, tolerance, m, (&ea, &eb), None);
        let peaks = x.and(m, opposite(x, &ea, &eb));
        let need = x.or(change, peaks);
        let mut pot = x.splat(0.0);
        if let Some((map, alpha)) = f.potential
            && x.bits(need) != 0
        {
            let (na, nb) = (x.and(need, ha), x.and(need, hb));
            // SAFETY: an end's cell is a lattice sample's, within the grid's cells (locate
            // clamps), below cell_count = map.len(), a multiple of 4 (PacketFrame::new); a code
            // is a byte, below the table's 256 entries.
            unsafe {
                let pa = x.gather_f(alpha.as_ptr(), cell_byte(x, map, ca, na), na);
                let pb = x.gather_f(alpha.as_ptr(), cell_byte(x, map, cb, nb), nb);
                pot = x.max(pa, pb);
            }
        }
        let jump = x.or(
            change,
            self.hides(x, tolerance, peaks, (&ea, &eb), None, pot),
        );
        let flat = x.andnot(m, jump);
        if x.bits(flat) != 0 {
            let stop = self.trapezoid(x, flat, &ea, &eb, None);
            self.terminate(x, stop, rf);
        }
        if x.bits(jump) != 0 {
            // The root jumps (as `advance` would find again: its length is one step), so its
            // midpoint is the lane's next sample.
            rf.on = x.or(rf.on, jump);
            rf.wait = x.or(rf.wait, jump);
            rf.a0 = x.blend(jump, rf.a0, a);
            rf.pot = x.blend(jump, rf.pot, pot);
            rf.j = x.blend_i(jump, rf.j, x.splat_i(0));
            rf.w = x.blend_i(jump, rf.w, x.splat_i(8));
            rf.ea = rf.ea.blend(x, jump, ea);
            rf.eb = rf.eb.blend(x, jump, eb);
        }
    }

    /// The refining lanes that are not waiting for a midpoint walk their trees: composite each
    /// node whose ends do not jump (or that is one eighth long) and move to the next, until a
    /// node must be halved (its midpoint is the lane's next sample) or the interval is done.
    #[inline(always)]
    pub(super) fn advance(&mut self, x: S, f: &PacketFrame<'_>, rf: &mut Refine<S>) {
        let Some(tolerance) = f.refine else {
            return;
        };
        let mut decide = x.andnot(rf.on, rf.wait);
        while x.bits(decide) != 0 {
            let (ea, eb) = (rf.ea, rf.eb);
            let long = x.and(decide, x.ge_i(rf.w, x.splat_i(2)));
            let len = x.mul(x.to_f(rf.w), x.splat(0.125));
            let mut leaf = decide;
            if x.bits(long) != 0 {
                let halve = x.or(
                    self.changes(x, tolerance, long, (&ea, &eb), Some(len)),
                    self.hides(
                        x,
                        tolerance,
                        x.and(long, opposite(x, &ea, &eb)),
                        (&ea, &eb),
                        Some(len),
                        rf.pot,
                    ),
                );
                rf.wait = x.or(rf.wait, halve);
                leaf = x.andnot(decide, halve);
            }
            if x.bits(leaf) == 0 {
                break;
            }
            let stop = self.trapezoid(x, leaf, &ea, &eb, Some(len));
            self.terminate(x, stop, rf);
            rf.on = x.andnot(rf.on, stop);
            let go = x.andnot(leaf, stop);
            rf.ea = rf.ea.blend(x, go, eb);
            rf.j = x.add_on_i(go, rf.j, rf.w);
            let done = x.and(go, x.ge_i(rf.j, x.splat_i(8)));
            rf.on = x.andnot(rf.on, done);
            let next = x.andnot(go, done);
            if x.bits(next) == 0 {
                break;
            }
            // The next node starts at j; its width is j's lowest set bit, and its right end is
            // that of the node twice as wide on the path.
            let low = x.and_i(rf.j, x.mul_i(rf.j, x.splat_i(-1)));
            let w4 = x.ge_i(low, x.splat_i(4));
            let w2 = x.andnot(x.ge_i(low, x.splat_i(2)), w4);
            let w1 = x.andnot(x.andnot(next, w4), w2);
            rf.eb = rf.eb.blend_some(x, x.and(next, w4), rf.r8);
            rf.eb = rf.eb.blend_some(x, x.and(next, w2), rf.r4);
            rf.eb = rf.eb.blend_some(x, w1, rf.r2);
            rf.w = x.blend_i(next, rf.w, low);
            decide = next;
        }
    }

    /// The lanes of `stop` terminated: counted, and out of the walk.
    #[inline(always)]
    fn terminate(&mut self, x: S, stop: S::M, rf: &mut Refine<S>) {
        if x.bits(stop) != 0 {
            self.counts[3] = x.add_on_i(stop, self.counts[3], x.splat_i(1));
            self.live = x.andnot(self.live, stop);
            rf.on = x.andnot(rf.on, stop);
        }
    }

    /// `Refined::trapezoid` on the lanes of `m`: the trapezoid rule on extinction between ends
    /// `a` and `b`, over one step (`None`) or `len` steps; the lanes that terminated.
    #[inline(always)]
    fn trapezoid(&mut self, x: S, m: S::M, a: &EndV<S>, b: &EndV<S>, len: Option<S::F>) -> S::M {
        let one = x.splat(1.0);
        let sum = x.add(a.sigma, b.sigma);
        let m = x.and(m, x.gt(sum, x.splat(0.0)));
        if x.bits(m) == 0 {
            return m;
        }
        let inv = x.div(one, sum);
        let mut rgb = a.rgb;
        for (c, (&ca, &cb)) in rgb.iter_mut().zip(a.rgb.iter().zip(&b.rgb)) {
            *c = x.mul(x.add(x.mul(a.sigma, ca), x.mul(b.sigma, cb)), inv);
        }
        let alpha = match len {
            None => x.sub(one, x.sqrt(x.mul(x.sub(one, a.alpha), x.sub(one, b.alpha)))),
            Some(len) => {
                let tau = x.mul(x.mul(x.mul(x.splat(0.5), sum), len), self.r.step);
                x.sub(one, exp_neg(x, tau))
            }
        };
        self.composite(x, m, alpha, rgb)
    }

    /// The whole ray's transmittance left (as `Refined::jumps`), times the node's `len` steps.
    #[inline(always)]
    fn left(&self, x: S, len: Option<S::F>) -> S::F {
        let left = x.mul(self.r.t_in, x.sub(x.splat(1.0), self.acc));
        match len {
            Some(len) => x.mul(left, len),
            None => left,
        }
    }

    /// The lanes of `m` whose node `len` steps long (the root's is 1), with ends `a` and `b`,
    /// changes by more than the tolerance as the eye sees it (`Refined::jumps`, its first half).
    #[inline(always)]
    fn changes(
        &self,
        x: S,
        tolerance: f32,
        m: S::M,
        (a, b): (&EndV<S>, &EndV<S>),
        len: Option<S::F>,
    ) -> S::M {
        let left = self.left(x, len);
        let tol = x.splat(tolerance);
        let (sa, sb) = (a.seen(x), b.seen(x));
        let mut j = x.mask(0);
        for i in 0..4 {
            j = x.or(j, x.gt(x.mul(left, x.abs(x.sub(sa[i], sb[i]))), tol));
        }
        x.and(m, j)
    }

    /// The lanes of `m`, where the value may peak inside the node (its ends' slopes have
    /// opposite signs: `opposite`), whose node may hide more than the tolerance: its potential
    /// `pot` above what the ends show, over an eighth of it (`Refined::jumps`, its second half).
    #[inline(always)]
    fn hides(
        &self,
        x: S,
        tolerance: f32,
        m: S::M,
        (a, b): (&EndV<S>, &EndV<S>),
        len: Option<S::F>,
        pot: S::F,
    ) -> S::M {
        if x.bits(m) == 0 {
            return m;
        }
        let above = x.mul(self.left(x, len), x.sub(pot, x.max(a.alpha, b.alpha)));
        x.and(m, x.gt(above, x.splat(tolerance * MAX_REFINEMENT as f32)))
    }
}

/// The lanes whose ends' slopes along the ray have opposite signs: the value may peak between.
#[inline(always)]
fn opposite<S: Isa>(x: S, a: &EndV<S>, b: &EndV<S>) -> S::M {
    let zero = x.splat(0.0);
    let max = x.and(x.gt(a.slope, zero), x.lt(b.slope, zero));
    let min = x.and(x.lt(a.slope, zero), x.gt(b.slope, zero));
    x.or(max, min)
}
