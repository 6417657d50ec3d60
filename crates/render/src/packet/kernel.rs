//! The packet walk itself, written once over [`Isa`]: each lane is one ray doing what
//! `Walker::step` and the rectangle-rule `Classifier` do, operation for operation in the same
//! IEEE order. The entry points at the end compile it for AVX-512F and for AVX2.

use super::isa::Isa;
use super::{BUNDLE_RAYS, PacketFrame};
use crate::grid::{BRICK, BRICK_CELLS};
use crate::rays::BundleRays;
use crate::shade::SPEC_BINS;
use crate::walk::{LEAP_MARGIN, LEAP_MAX};
use crate::work::PacketWork;

pub(super) mod cube;
mod labels;
pub(super) mod light;
mod refine_lanes;

use cube::{locate, locate_at, sample_cube, sample_value};
use refine_lanes::Refine;

/// The most packets a bundle has: 64 rays in packets of 8 (AVX2).
const MAX_PACKETS: usize = BUNDLE_RAYS / 8;

/// What a lane's ray ended with: the composited colour and opacity (composite), or the maximum
/// and minimum in `c[0]`, `c[1]` and the f64 sum of the values (projections); and its visits,
/// samples, leaps and terminations.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Lane {
    pub c: [f32; 3],
    pub a: f32,
    pub sum: f64,
    pub counts: [u32; 4],
}

/// `a + (b - a) * t`, as `F4::lerp`.
#[inline(always)]
fn lerp<S: Isa>(x: S, a: S::F, b: S::F, t: S::F) -> S::F {
    x.add(a, x.mul(x.sub(b, a), t))
}

/// A packet's rays, one per lane.
struct Lanes<S: Isa> {
    o: [S::F; 3],
    d: [S::F; 3],
    step: S::F,
    offset: S::F,
    leap_scale: S::F,
    l: [S::F; 3],
    h: [S::F; 3],
    k_first: S::I,
    k_last: S::I,
    live: S::M,
    /// `IndexRay::shift` and `IndexRay::tail`.
    shift: [S::F; 3],
    tail: S::M,
    /// Each ray's termination opacity and the transmittance in front of it
    /// (`BundleRays::behind`).
    ert: S::F,
    t_in: S::F,
}

/// Rays `at..at + LANES` of the bundle as lanes: origin, direction, step, offset, leap scale
/// and the shading vectors l and h, first and last lattice points, and the rays that enter the
/// volume (the bundle's entries past its last ray are empty).
#[inline(always)]
fn lanes<S: Isa>(x: S, rays: &BundleRays, at: usize) -> Lanes<S> {
    let f = |a: &[f32]| x.load(a[at..at + 16].try_into().expect("16 entries"));
    let u = |a: &[u32]| x.load_i(a[at..at + 16].try_into().expect("16 entries"));
    let (k_first, k_last) = (u(&rays.k_first), u(&rays.k_last));
    Lanes {
        o: [f(&rays.o[0]), f(&rays.o[1]), f(&rays.o[2])],
        d: [f(&rays.d[0]), f(&rays.d[1]), f(&rays.d[2])],
        step: x.splat(rays.step),
        offset: f(&rays.offset),
        leap_scale: f(&rays.leap_scale),
        l: [f(&rays.l[0]), f(&rays.l[1]), f(&rays.l[2])],
        h: [f(&rays.h[0]), f(&rays.h[1]), f(&rays.h[2])],
        k_first,
        k_last,
        live: x.le_u(k_first, k_last),
        shift: [
            x.splat(rays.shift[0]),
            x.splat(rays.shift[1]),
            x.splat(rays.shift[2]),
        ],
        tail: x.le_u(x.splat_i(1), u(&rays.tail)),
        ert: f(&rays.ert),
        t_in: f(&rays.t_in),
    }
}

/// A packet in flight: its rays' lanes, where each is, and what each has composited.
struct Packet<S: Isa> {
    r: Lanes<S>,
    k: S::I,
    live: S::M,
    /// Lanes whose next sample is located: its cube's first word and fractions are held (and its
    /// cell, when refinement reads the cells' potential).
    ready: S::M,
    word: S::I,
    fr: [S::F; 3],
    cell: S::I,
    rgb: [S::F; 3],
    acc: S::F,
    /// Projections: the sum of the values in f64 (the maximum and minimum are in `rgb[0]` and
    /// `rgb[1]`).
    sum: [S::D; 2],
    /// Visits, samples, leaps and terminations per lane.
    counts: [S::I; 4],
    steps: u32,
    locates: u32,
}

impl<S: Isa> Packet<S> {
    #[inline(always)]
    fn new(x: S, f: &PacketFrame<'_>, rays: &BundleRays, at: usize) -> Packet<S> {
        let r = lanes(x, rays, at);
        let (z, zi) = (x.splat(0.0), x.splat_i(0));
        let rgb = if f.project {
            [x.splat(f32::NEG_INFINITY), x.splat(f32::INFINITY), z]
        } else {
            [z; 3]
        };
        Packet {
            k: r.k_first,
            live: r.live,
            r,
            ready: x.mask(0),
            word: zi,
            fr: [z; 3],
            cell: zi,
            rgb,
            acc: z,
            sum: [x.zero_d(); 2],
            counts: [zi; 4],
            steps: 0,
            locates: 0,
        }
    }

    #[inline(always)]
    fn is_live(&self, x: S) -> bool {
        x.bits(self.live) != 0
    }

    /// One round: the lanes still looking for their next sample locate it (leap, step over an
    /// empty cell, or stop at a cell to sample; rays past their end die), then the lanes that
    /// have one sample, shade and composite it (and may terminate). `rf` is the packet's
    /// refinement, when the frame refines.
    #[inline(always)]
    fn round(
        &mut self,
        x: S,
        f: &PacketFrame<'_>,
        maxc: &[S::F; 3],
        mut rf: Option<&mut Refine<S>>,
    ) {
        let ones = x.splat_i(1);
        let mut looking = x.andnot(self.live, self.ready);
        if let Some(rf) = rf.as_deref() {
            looking = x.andnot(looking, rf.busy());
        }
        if x.bits(looking) != 0 {
            let inside = x.and(looking, x.le_u(self.k, self.r.k_last));
            let leaving = x.andnot(looking, inside);
            if let Some(rf) = rf.as_deref_mut()
                && x.bits(leaving) != 0
            {
                self.refine_end(x, leaving, rf);
            }
            self.live = x.andnot(self.live, leaving);
            if x.bits(inside) != 0 {
                self.locates += 1;
                let (w, f3, b, l3) = locate(x, f, &self.r, self.k, maxc);
                let c = &mut self.counts;
                c[0] = x.add_on_i(inside, c[0], ones);
                let mut here = inside;
                let cell = if f.cells.is_some() || f.potential.is_some() {
                    cell_index(x, b, l3)
                } else {
                    x.splat_i(0)
                };
                if f.cells.is_some() {
                    (self.k, c[2], here) =
                        leap_or_skip(x, f, b, cell, self.k, inside, self.r.leap_scale, c[2]);
                }
                if f.potential.is_some() {
                    self.cell = x.blend_i(here, self.cell, cell);
                }
                let passed = x.andnot(inside, here);
                if let Some(rf) = rf.as_deref_mut()
                    && x.bits(passed) != 0
                {
                    self.refine_leap(x, f, passed, rf);
                }
                self.word = x.blend_i(here, self.word, w);
                for (v, n) in self.fr.iter_mut().zip(f3) {
                    *v = x.blend(here, *v, n);
                }
                self.ready = x.or(self.ready, here);
            }
        }
        if let Some(rf) = rf {
            if x.bits(x.or(self.ready, rf.waiting())) != 0 {
                self.sample_refined(x, f, maxc, rf);
            }
            self.advance(x, f, rf);
        } else if x.bits(self.ready) != 0 {
            if f.project {
                self.project(x, f);
            } else {
                self.sample(x, f);
            }
        }
    }

    /// The lanes ready to sample, counted as a sample round and one sample each; none is ready
    /// after.
    #[inline(always)]
    fn take_ready(&mut self, x: S) -> S::M {
        let sample = self.ready;
        self.ready = x.mask(0);
        self.steps += 1;
        self.counts[1] = x.add_on_i(sample, self.counts[1], x.splat_i(1));
        sample
    }

    /// The ready lanes' samples: cube, table, shading, compositing, termination.
    #[inline(always)]
    fn sample(&mut self, x: S, f: &PacketFrame<'_>) {
        let ones = x.splat_i(1);
        let sample = self.take_ready(x);
        let at = (self.word, self.fr, x.to_f(self.k));
        let o = optics(x, f, &self.r, at, sample);
        let shown = o
            .merged
            .as_ref()
            .map_or(o.visible, |m| x.or(o.visible, m.lanes));
        let stop = self.composite(x, shown, o.alpha, o.rgb);
        if x.bits(stop) != 0 {
            self.counts[3] = x.add_on_i(stop, self.counts[3], ones);
            self.live = x.andnot(self.live, stop);
        }
        self.k = x.add_on_i(x.andnot(sample, stop), self.k, ones);
    }

    /// `Accum::add` (`composite_segment`) on the lanes of `m`: a segment of opacity `alpha` and
    /// colour `rgb`; the lanes that reached their termination opacity (their remaining
    /// transmittance takes the segment's colour).
    #[inline(always)]
    fn composite(&mut self, x: S, m: S::M, alpha: S::F, rgb: [S::F; 3]) -> S::M {
        let one = x.splat(1.0);
        let acc = self.acc;
        let wgt = x.mul(x.sub(one, acc), alpha);
        for (c, v) in self.rgb.iter_mut().zip(rgb) {
            *c = x.add_on(m, *c, x.mul(wgt, v));
        }
        let acc = x.add_on(m, acc, wgt);
        let stop = x.andnot(m, x.lt(acc, self.r.ert));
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

    /// A projection's samples (`Projection::sample`): the value only; maximum, minimum and f64
    /// sum. Projections never terminate.
    #[inline(always)]
    fn project(&mut self, x: S, f: &PacketFrame<'_>) {
        let ones = x.splat_i(1);
        let sample = self.take_ready(x);
        let v = sample_value(x, f, self.word, self.fr, sample);
        self.rgb[0] = x.blend(sample, self.rgb[0], x.max(self.rgb[0], v));
        self.rgb[1] = x.blend(sample, self.rgb[1], x.min(self.rgb[1], v));
        self.sum = x.add_wide(sample, self.sum, v);
        self.k = x.add_on_i(sample, self.k, ones);
    }

    /// What each lane ended with.
    #[inline(always)]
    fn finish(&self, x: S, out: &mut [Lane], work: &mut PacketWork) {
        let c = [
            x.store(self.rgb[0]),
            x.store(self.rgb[1]),
            x.store(self.rgb[2]),
        ];
        let a = x.store(self.acc);
        let sum = x.store_d(self.sum);
        let mut cs = [[0u32; 16]; 4];
        for (o, v) in cs.iter_mut().zip(self.counts) {
            *o = x.store_i(v);
        }
        for (i, o) in out.iter_mut().enumerate() {
            *o = Lane {
                c: [c[0][i], c[1][i], c[2][i]],
                a: a[i],
                sum: sum[i],
                counts: [cs[0][i], cs[1][i], cs[2][i], cs[3][i]],
            };
        }
        work.steps += self.steps as u64;
        work.locates += self.locates as u64;
    }
}

/// A bundle's rays (at most `BUNDLE_RAYS`), its packets walked together to their ends: a
/// packet's rounds are chains of dependent gathers, and the other packets' rounds fill the time
/// they wait.
#[inline(always)]
fn packets<S: Isa>(
    x: S,
    f: &PacketFrame<'_>,
    rays: &BundleRays,
    out: &mut [Lane],
    work: &mut PacketWork,
) {
    let m = f.max_cell;
    let maxc = [x.splat(m[0]), x.splat(m[1]), x.splat(m[2])];
    let mut ps: [Option<Packet<S>>; MAX_PACKETS] = [const { None }; MAX_PACKETS];
    for (i, p) in ps.iter_mut().enumerate().take(rays.n.div_ceil(S::LANES)) {
        *p = Some(Packet::new(x, f, rays, i * S::LANES));
    }
    // The refinement state, only when the frame refines (a third of a packet's state).
    let mut rfs = if f.refine.is_some() {
        Some([Refine::new(x); MAX_PACKETS])
    } else {
        None
    };
    loop {
        let mut any = false;
        for (i, p) in ps.iter_mut().enumerate() {
            let Some(p) = p else { continue };
            if p.is_live(x) {
                match &mut rfs {
                    Some(rfs) => p.round(x, f, &maxc, Some(&mut rfs[i])),
                    None => p.round(x, f, &maxc, None),
                }
                any = true;
            }
        }
        if !any {
            break;
        }
    }
    for (i, p) in ps.iter().flatten().enumerate() {
        let at = i * S::LANES;
        let n = (rays.n - at).min(S::LANES);
        p.finish(x, &mut out[at..at + n], work);
    }
}

/// What a sample is optically, lane by lane (`Classifier::classify`).
struct Optics<S: Isa> {
    /// Opacity of one step (gradient opacity applied).
    alpha: S::F,
    /// Colour, shaded.
    rgb: [S::F; 3],
    /// The sampling lanes whose table entry is not transparent.
    visible: S::M,
    /// The table bins.
    bin: S::I,
    /// Gradient opacity's factor, when the table has it.
    factor: Option<S::F>,
    /// The trilinear gradient.
    g: [S::F; 3],
    /// The lanes a label changed, with their extinction.
    merged: Option<labels::Merged<S>>,
}

/// The optics of each lane of `sample` at its cube's first word `word` and fraction `fr`, at
/// lattice coordinate `kf`: the trilinear value and gradient, the table, gradient opacity and
/// shading on the visible lanes, and the labels there.
#[inline(always)]
fn optics<S: Isa>(
    x: S,
    f: &PacketFrame<'_>,
    r: &Lanes<S>,
    (word, fr, kf): (S::I, [S::F; 3], S::F),
    sample: S::M,
) -> Optics<S> {
    let s = sample_cube(x, f, word, fr, sample);
    let (mut alpha, mut rgb, visible, bin) = classify(x, f, s[0], sample);
    let mut factor = None;
    let gv = [s[1], s[2], s[3]];
    // The light map's, on every sampling lane (the labels shade with it too).
    let lit = match &f.light {
        Some(l) if f.shading => Some(light::lit(x, l, r, kf, sample)),
        _ => None,
    };
    if (f.shading || f.gradient.is_some()) && x.bits(visible) != 0 {
        let mag = magnitude(x, f, gv);
        if let Some(g) = &f.gradient {
            let (a, k) = gradient_opacity(x, g, mag, bin, r.step, alpha, visible);
            (alpha, factor) = (a, Some(k));
        }
        if f.shading {
            rgb = shade(x, f, (gv, mag), rgb, visible, (r.l, r.h), lit);
        }
    }
    let merged = labels::merge(
        x,
        f,
        r,
        kf,
        sample,
        (visible, bin, factor),
        lit,
        &mut alpha,
        &mut rgb,
    );
    Optics {
        alpha,
        rgb,
        visible,
        bin,
        factor,
        g: gv,
        merged,
    }
}

/// The table's colour and unit-step opacity at value `v` (`Domain::bin`, the lookup), the
/// lanes whose sample is visible, and the bins.
#[inline(always)]
fn classify<S: Isa>(
    x: S,
    f: &PacketFrame<'_>,
    v: S::F,
    sample: S::M,
) -> (S::F, [S::F; 3], S::M, S::I) {
    let zero = x.splat(0.0);
    let v = x.add(
        x.mul(x.sub(v, x.splat(f.lo)), x.splat(f.scale)),
        x.splat(0.5),
    );
    // top < 2^24: the signed truncation is the scalar's `as usize`.
    let bin = x.trunc_i(x.min(x.max(v, zero), x.splat(f.top)));
    let quad = x.shl::<2>(bin);
    let rgba = f.rgba.as_ptr().cast::<u8>();
    // The entry as two qwords, (r, g) and (b, a): half the loads of four dword gathers.
    // SAFETY: bin <= top = bins - 1 < rgba.len(), so the f32 quad + 3 < 4 * rgba.len(): the
    // qwords at f32 quad and quad + 2 are inside the table.
    let ((r, g), (b, a)) = unsafe {
        (
            x.gather_q::<4>(rgba, quad, sample),
            x.gather_q::<4>(rgba, x.add_i(quad, x.splat_i(2)), sample),
        )
    };
    let alpha = x.bits_f(a);
    let visible = x.and(sample, x.gt(alpha, zero));
    (alpha, [x.bits_f(r), x.bits_f(g), x.bits_f(b)], visible, bin)
}

/// The walk's leap (walk.rs, `Walker::step`): the larger of the block and the cell distance's
/// reach (near visible blocks the cell's alone); leap to the lattice point past the proven-empty
/// radius, or step over an empty cell without reading its cube. Returns the lattice points, the
/// leap counts and the lanes that sample here.
///
/// The cell's distance is read first, the block's only for the lanes whose cell is empty: a
/// visible cell's block is visible (the block map is the coarse map of the same cells), so
/// there the walk's reach is the cell's, below one, and the lane samples. Where every lane's
/// cell is visible (inside material) nothing more is done.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn leap_or_skip<S: Isa>(
    x: S,
    f: &PacketFrame<'_>,
    b: S::I,
    cell: S::I,
    mut k: S::I,
    live: S::M,
    leap_scale: S::F,
    mut leaps: S::I,
) -> (S::I, S::I, S::M) {
    let (Some(cells), Some(blocks)) = (f.cells, &f.blocks) else {
        return (k, leaps, live);
    };
    let (zero, one, ones) = (x.splat(0.0), x.splat(1.0), x.splat_i(1));
    // SAFETY: cell < cell_count (Layout's contract) = the map's length (checked by Medium), a
    // multiple of 4 (PacketFrame::new).
    let cd = unsafe { cell_byte(x, cells, cell, live) };
    // Distances are bytes: signed compares and conversions are exact.
    let empty = x.and(live, x.gt_i(cd, x.splat_i(0)));
    if x.bits(empty) == 0 {
        return (k, leaps, live);
    }
    // SAFETY: every lane's cell is within the grid's cells (locate clamps), so its brick index
    // b is below bricks.product() = blocks.len() (PacketFrame::new copied the block map of a
    // Medium that checked it).
    let nb = unsafe { x.gather_i(blocks.as_ptr().cast(), b, empty) };
    let far = x.gt_i(nb, ones);
    let reach_block = x.mul(x.splat(BRICK as f32), x.to_f(x.add_i(nb, x.splat_i(-1))));
    let reach_cell = x.sub(x.to_f(cd), one);
    let reach = x.blend(far, reach_cell, x.max(reach_block, reach_cell));
    // Leap: m = ceil((reach - margin) * leap_scale).max(1) lattice steps.
    let leapable = x.and(empty, x.ge(reach, one));
    let v = x.mul(x.sub(reach, x.splat(LEAP_MARGIN)), leap_scale);
    let v = x.min(x.max(v, zero), x.splat(LEAP_MAX));
    let tr = x.trunc_i(v);
    let up = x.lt(x.to_f(tr), v);
    let m = x.max_u(x.add_on_i(up, tr, ones), ones);
    // k.saturating_add(m)
    let sum = x.add_i(k, m);
    let wrapped = x.lt_u(sum, k);
    let to = x.blend_i(wrapped, sum, x.splat_i(-1));
    let leap = x.andnot(leapable, x.le_u(to, k));
    leaps = x.add_on_i(leap, leaps, ones);
    k = x.blend_i(leap, k, to);
    let rest = x.andnot(live, leap);
    // An empty cell next to a visible one: no cube read, one step.
    let skip = x.and(rest, x.eq(reach, zero));
    leaps = x.add_on_i(skip, leaps, ones);
    k = x.add_on_i(skip, k, ones);
    (k, leaps, x.andnot(rest, skip))
}

/// Each lane's cell in the bricked cell order (`Bricked::base_and_cell`) from its brick `b` and
/// its cell `l3` within the brick.
#[inline(always)]
fn cell_index<S: Isa>(x: S, b: S::I, l3: [S::I; 3]) -> S::I {
    const { assert!(BRICK == 16 && BRICK_CELLS == 4096, "the cell index shifts") };
    x.add_i(
        x.shl::<12>(b),
        x.add_i(l3[0], x.shl::<4>(x.add_i(l3[1], x.shl::<4>(l3[2])))),
    )
}

/// The byte of per-cell map `map` at each lane of `m`'s `cell`, read as the aligned dword
/// holding it.
///
/// # Safety
/// Every lane of `m` has `cell < map.len()`, and `map.len()` is a multiple of 4 (so the dword
/// holding the byte is inside the map).
#[inline(always)]
unsafe fn cell_byte<S: Isa>(x: S, map: &[u8], cell: S::I, m: S::M) -> S::I {
    let dword = x.shr::<2>(cell);
    // SAFETY: dword * 4 + 3 < map.len(), by the caller's contract.
    let raw = unsafe { x.gather_i(map.as_ptr(), dword, m) };
    let shift = x.shl::<3>(x.and_i(cell, x.splat_i(3)));
    x.and_i(x.shr_by(raw, shift), x.splat_i(0xFF))
}

/// `q * a * b`.
#[inline(always)]
fn sq<S: Isa>(x: S, q: S::F, a: S::F, b: S::F) -> S::F {
    x.mul(x.mul(q, a), b)
}

/// `g · v`, as the scalar dot product.
#[inline(always)]
fn dot<S: Isa>(x: S, g: [S::F; 3], v: [S::F; 3]) -> S::F {
    x.add(
        x.add(x.mul(g[0], v[0]), x.mul(g[1], v[1])),
        x.mul(g[2], v[2]),
    )
}

/// Gradient opacity on the visible lanes (`Classifier::classify`): the bin's extinction scaled
/// by the factor of the gradient magnitude `mag` (`Lut::gradient_factor`), over the ray's step;
/// and the factor.
#[inline(always)]
fn gradient_opacity<S: Isa>(
    x: S,
    g: &super::GradientOpacity<'_>,
    mag: S::F,
    bin: S::I,
    step: S::F,
    alpha: S::F,
    visible: S::M,
) -> (S::F, S::F) {
    // (mag * scale + 0.5) as usize, at most the last entry: mag >= 0 (a square root of a
    // non-negative value), so the clamp before truncating is the clamp after it.
    let i = x.add(x.mul(mag, x.splat(g.scale)), x.splat(0.5));
    let i = x.trunc_i(x.min(i, x.splat((g.factors.len() - 1) as f32)));
    // SAFETY: i <= factors.len() - 1 (the clamp above), and bin < sigma.len() (classify's
    // bins are below the table's length, which sigma shares).
    let (factor, sigma) = unsafe {
        (
            x.gather_f(g.factors.as_ptr(), i, visible),
            x.gather_f(g.sigma.as_ptr(), bin, visible),
        )
    };
    let a = x.sub(x.splat(1.0), exp_neg(x, x.mul(x.mul(sigma, factor), step)));
    (x.blend(visible, alpha, a), factor)
}

/// `ShadeFrame::magnitude`: the world-space magnitude of gradient `gv`.
#[inline(always)]
fn magnitude<S: Isa>(x: S, f: &PacketFrame<'_>, gv: [S::F; 3]) -> S::F {
    let sh = f.shade;
    let mut g = [x.splat(0.0); 6];
    for (g, &q) in g.iter_mut().zip(&sh.gram) {
        *g = x.splat(q);
    }
    let mut m2 = x.add(
        x.add(sq(x, g[0], gv[0], gv[0]), sq(x, g[1], gv[1], gv[1])),
        sq(x, g[2], gv[2], gv[2]),
    );
    if !sh.diagonal {
        let off = x.add(
            x.add(sq(x, g[3], gv[0], gv[1]), sq(x, g[4], gv[0], gv[2])),
            sq(x, g[5], gv[1], gv[2]),
        );
        m2 = x.add(m2, x.mul(x.splat(2.0), off));
    }
    x.sqrt(x.max(m2, x.splat(0.0)))
}

/// `exp_neg` (classify.rs), lane by lane: `exp(-x)` from an integer power of two built in the
/// exponent bits and the same polynomial, in the same order.
#[inline(always)]
fn exp_neg<S: Isa>(x: S, v: S::F) -> S::F {
    let z = x.mul(
        x.min(x.max(v, x.splat(0.0)), x.splat(87.0)),
        x.splat(std::f32::consts::LOG2_E),
    );
    let c = x.trunc_i(x.add(z, x.splat(0.5)));
    let fr = x.sub(x.to_f(c), z);
    let l = x.mul(x.splat(std::f32::consts::LN_2), fr);
    let k = |c: f32| x.splat(c);
    let inner = x.add(k(1.0 / 720.0), x.div(l, k(5040.0)));
    let p = x.add(k(1.0 / 120.0), x.mul(l, inner));
    let p = x.add(k(1.0 / 24.0), x.mul(l, p));
    let p = x.add(k(1.0 / 6.0), x.mul(l, p));
    let p = x.add(k(0.5), x.mul(l, p));
    let p = x.add(k(1.0), x.mul(l, p));
    let p = x.add(k(1.0), x.mul(l, p));
    let pow = x.bits_f(x.shl::<23>(x.add_i(x.splat_i(127), x.mul_i(c, x.splat_i(-1)))));
    x.mul(pow, p)
}

/// `ShadeFrame::light_in` on gradient `gv` of magnitude `mag` for light and half vectors
/// `l`, `h`, lit by the light map's `lit` (when the frame has one), applied to `rgb` as
/// `Classifier::surface` does.
#[inline(always)]
fn shade<S: Isa>(
    x: S,
    f: &PacketFrame<'_>,
    (gv, mag): ([S::F; 3], S::F),
    rgb: [S::F; 3],
    visible: S::M,
    (l, h): ([S::F; 3], [S::F; 3]),
    light: Option<[S::F; 2]>,
) -> [S::F; 3] {
    let sh = f.shade;
    let (zero, one) = (x.splat(0.0), x.splat(1.0));
    let flat = x.splat(sh.flat);
    let inv_flat = x.splat(1.0 / sh.flat);
    let ambient = x.splat(sh.p.ambient);
    let diffuse = x.splat(sh.p.diffuse);
    let specular = x.splat(sh.p.specular);
    let flat_diffuse = x.splat(sh.p.ambient + sh.p.diffuse);
    let spec_top = x.splat((SPEC_BINS - 1) as f32);
    // ShadeFrame::light.
    let lit = x.andnot(visible, x.le(mag, flat));
    let inv = x.div(one, mag);
    let w = x.min(x.mul(x.sub(mag, flat), inv_flat), one);
    let ndl = x.mul(x.abs(dot(x, gv, l)), inv);
    let ndh = x.min(x.mul(x.abs(dot(x, gv, h)), inv), one);
    let si = x.trunc_i(x.mul(ndh, spec_top));
    // SAFETY: on lit lanes ndh is in 0..=1 (abs, min), so si is in 0..SPEC_BINS, the specular
    // table's length.
    let sp = unsafe { x.gather_f(sh.spec.as_ptr(), si, lit) };
    let (dif, spc) = match light {
        // Without a light map, `light_in`'s products with 1 left out (they are exact).
        None => {
            let lit_diffuse = x.add(ambient, x.mul(diffuse, x.add(x.mul(w, ndl), x.sub(one, w))));
            let lit_spec = x.mul(x.mul(w, specular), sp);
            (
                x.blend(lit, flat_diffuse, lit_diffuse),
                x.blend(lit, zero, lit_spec),
            )
        }
        Some([shadow, ao]) => {
            let flat_diffuse = x.mul(x.add(ambient, x.mul(diffuse, shadow)), ao);
            let lit_diffuse = x.mul(
                x.add(
                    ambient,
                    x.mul(x.mul(diffuse, x.add(x.mul(w, ndl), x.sub(one, w))), shadow),
                ),
                ao,
            );
            let lit_spec = x.mul(x.mul(x.mul(x.mul(w, specular), sp), shadow), ao);
            (
                x.blend(lit, flat_diffuse, lit_diffuse),
                x.blend(lit, zero, lit_spec),
            )
        }
    };
    let mut out = rgb;
    for c in out.iter_mut() {
        *c = x.min(x.add(x.mul(*c, dif), spc), one);
    }
    out
}

/// The packet walk for AVX-512F.
///
/// # Safety
/// Only with an `Avx512` from [`Isa::detect`] (the CPU has AVX-512F).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
pub(super) unsafe fn packets_avx512(
    x: super::isa::Avx512,
    f: &PacketFrame<'_>,
    rays: &BundleRays,
    out: &mut [Lane],
    work: &mut PacketWork,
) {
    packets(x, f, rays, out, work)
}

/// The packet walk for AVX2.
///
/// # Safety
/// Only with an `Avx2` from [`Isa::detect`] (the CPU has AVX2).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(super) unsafe fn packets_avx2(
    x: super::isa::Avx2,
    f: &PacketFrame<'_>,
    rays: &BundleRays,
    out: &mut [Lane],
    work: &mut PacketWork,
) {
    packets(x, f, rays, out, work)
}
