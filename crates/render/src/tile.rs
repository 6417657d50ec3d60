//! Scheduling the rays of a frame: 8x8 tiles (the VGE's ray bundles), each a bundle of rays that
//! walk together, front to back, in depth bands; the per-pixel jitter; the AVX2 build of the tile
//! loop; the choice of visitor for the blend mode; and, for the simulator, the record of each
//! visit. What a sample *does* is the visitors' business (`composite.rs`, `blend.rs`).

use vge_transfer::Domain;

use crate::blend::{Iso, Projection};
use crate::camera::RayGen;
use crate::classify::Classifier;
use crate::composite::{Accum, Adaptive, Composite, PreIntegrated, Reference, over_background};
use crate::depth::FirstHit;
use crate::grid::{Layout, Word};
use crate::labels::Extras;
use crate::light::ShadowRays;
use crate::packet::{Lane, PacketFrame};
use crate::prepare::Prepared;
use crate::rays::{BUNDLE, BundleRays};
use crate::refine::Refined;
use crate::settings::{Mode, Settings, VisitorKind, Window};
use crate::shade::ShadeFrame;
use crate::trace::{NO_VISIT, RayRecord, Trace, Visit};
use crate::walk::{IndexRay, Medium, RaySpace, Visitor, Walker};
use crate::work::Tile;

/// Lattice steps a ray may run ahead of the slowest one in its bundle.
const BAND: u32 = 4;

/// Everything a tile needs.
pub(crate) struct Ctx<'a, W: Word, L: Layout> {
    /// The grid with the frame's leap maps (when leaping).
    pub leaping: Medium<'a, W, L>,
    /// The grid without leap maps (projections and the reference see every lattice point).
    pub plain: Medium<'a, W, L>,
    pub prep: &'a Prepared,
    pub rays: RayGen,
    pub space: RaySpace,
    pub shade: &'a ShadeFrame,
    /// The packet walk's frame, when the settings, grid and CPU take it.
    pub packets: Option<PacketFrame<'a>>,
    /// The frame's visible labels and overlay, when it has them.
    pub extras: Option<Extras<'a>>,
    /// The reference's shadow rays, with shadows.
    pub shadows: Option<&'a ShadowRays<'a>>,
    /// Each ray gives its part (`part::Part`) instead of its pixel: a brick's frame.
    pub parts: bool,
    pub s: &'a Settings,
    pub domain: Domain,
    /// A brick's frame behind others: per pixel the transmittance in front (row by row), and
    /// the frame's width.
    pub front: Option<(&'a [f32], usize)>,
}

/// A deterministic per-pixel value in 0..1 (splitmix64).
fn jitter(seed: u64, x: usize, y: usize) -> f64 {
    let mut z = seed ^ ((x as u64) << 32 | y as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

/// True when this CPU has every feature `tile_avx2` is compiled for (AVX2, FMA, BMI1, BMI2,
/// LZCNT, POPCNT; checked once): the tile loop is then compiled a second time for them. No FMA
/// contraction happens (Rust never fuses on its own), so both versions compute the same IEEE
/// operations and give identical images.
#[cfg(target_arch = "x86_64")]
fn has_avx2() -> bool {
    static AVX2: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *AVX2.get_or_init(|| {
        is_x86_feature_detected!("avx2")
            && is_x86_feature_detected!("fma")
            && is_x86_feature_detected!("bmi1")
            && is_x86_feature_detected!("bmi2")
            && is_x86_feature_detected!("lzcnt")
            && is_x86_feature_detected!("popcnt")
    })
}

impl<W: Word, L: Layout> Ctx<'_, W, L> {
    /// The tile whose top-left pixel is `(x0, y0)` of a `width` x `height` frame; `REC` records
    /// the walks.
    pub fn tile<const REC: bool>(&self, x0: usize, y0: usize, width: usize, height: usize) -> Tile {
        #[cfg(target_arch = "x86_64")]
        if has_avx2() {
            // SAFETY: the CPU supports the features the function is compiled for (checked above).
            return unsafe { self.tile_avx2::<REC>(x0, y0, width, height) };
        }
        self.tile_impl::<REC>(x0, y0, width, height)
    }

    /// # Safety
    /// The CPU must support AVX2, FMA, BMI1, BMI2, LZCNT and POPCNT.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
    unsafe fn tile_avx2<const REC: bool>(
        &self,
        x0: usize,
        y0: usize,
        width: usize,
        height: usize,
    ) -> Tile {
        self.tile_impl::<REC>(x0, y0, width, height)
    }

    #[inline(always)]
    fn tile_impl<const REC: bool>(
        &self,
        x0: usize,
        y0: usize,
        width: usize,
        height: usize,
    ) -> Tile {
        let (x1, y1) = ((x0 + BUNDLE).min(width), (y0 + BUNDLE).min(height));
        let s = self.s;
        let mut b = self.bundle_rays((x0, x1), (y0, y1));
        b.ert.fill(s.termination());
        if let Some((front, w)) = self.front
            && s.mode == Mode::Composite
        {
            b.behind(|x, y| front[x + w * y], (x0, x1), (y0, y1));
        }
        let mut tile = Tile {
            hit: b.hits(),
            px: Vec::with_capacity(b.n),
            ..Tile::default()
        };
        if REC {
            tile.trace.rays = vec![RayRecord::default(); b.n];
        }
        if self.parts {
            self.pixels::<REC, true>(&b, &mut tile);
        } else {
            self.pixels::<REC, false>(&b, &mut tile);
        }
        tile
    }

    /// The classifier of ray `r` of view direction `d`, shading or not.
    #[inline(always)]
    fn classifier(&self, r: &IndexRay, d: [f64; 3], shading: bool) -> Classifier<'_> {
        Classifier {
            lut: &self.prep.lut,
            shade: self.shade,
            ray: self.shade.ray(d),
            shading,
            gradient_opacity: self.prep.lut.has_gradient_opacity(),
            step: r.step,
            extras: self.extras.map(|l| (l, *r)),
            lit: self.prep.light.as_deref().map(|m| (m, *r)),
        }
    }

    /// The rays of the bundle of pixels `xs` x `ys` (half-open), with the frame's jitter.
    #[inline(always)]
    fn bundle_rays(&self, xs: (usize, usize), ys: (usize, usize)) -> BundleRays {
        let s = self.s;
        let offset = |x, y| s.jitter.map_or(0.0, |seed| jitter(seed, x, y) * s.step);
        BundleRays::new(
            &self.rays,
            &self.space,
            self.shade,
            xs,
            ys,
            s.sample_step(),
            offset,
        )
    }

    /// The depths of the tile whose top-left pixel is `(x0, y0)` (see [`crate::depth`]): each
    /// ray's distance at which its opacity reaches `threshold`, NaN where it never does, in the
    /// first channel of the tile's pixels.
    pub fn depth_tile(
        &self,
        (x0, y0): (usize, usize),
        (width, height): (usize, usize),
        threshold: f32,
    ) -> Tile {
        let b = self.bundle_rays(
            (x0, (x0 + BUNDLE).min(width)),
            (y0, (y0 + BUNDLE).min(height)),
        );
        let mut tile = Tile {
            hit: b.hits(),
            px: Vec::with_capacity(b.n),
            ..Tile::default()
        };
        let rays: Vec<(IndexRay, [f64; 3])> = (0..b.n).map(|i| b.ray(i)).collect();
        let make = |_, r: &IndexRay, d| FirstHit {
            // Opacity only: the colour is not wanted.
            cls: self.classifier(r, d, false),
            threshold,
            a: 0.0,
            t: None,
        };
        let finish = |v: &FirstHit<'_>, _| [v.t.unwrap_or(f32::NAN), 0.0, 0.0, 0.0];
        self.bundle::<_, false>(&rays, self.leaping, make, finish, &mut tile);
        tile
    }

    /// Walks the rays of a bundle together, front to back: in each round every ray advances to
    /// a few lattice steps beyond the slowest one, so the bundle works through the volume slab by
    /// slab and the slab's bricks stay in the first-level cache (the software form of the VGE's
    /// depth-sorted ray queue). `make` builds each ray's visitor, `finish` turns it into a pixel.
    #[inline(always)]
    fn bundle<V: Visitor, const REC: bool>(
        &self,
        rays: &[(IndexRay, [f64; 3])],
        medium: Medium<'_, W, L>,
        make: impl Fn(usize, &IndexRay, [f64; 3]) -> V,
        finish: impl Fn(&V, [f64; 3]) -> [f32; 4],
        tile: &mut Tile,
    ) {
        let mut lanes: Vec<(Walker, V)> = rays
            .iter()
            .enumerate()
            .map(|(i, (r, d))| (Walker::new(r), make(i, r, *d)))
            .collect();
        loop {
            let slowest = lanes
                .iter()
                .filter(|(w, _)| !w.done)
                .map(|(w, _)| w.k)
                .min();
            let Some(slowest) = slowest else { break };
            let front = slowest.saturating_add(BAND);
            for (i, ((w, v), (r, _))) in lanes.iter_mut().zip(rays).enumerate() {
                while !w.done && w.k < front {
                    if REC {
                        recorded_step(medium, r, w, v, i, &mut tile.trace);
                    } else {
                        w.step(medium, r, v);
                    }
                }
            }
        }
        for ((w, v), (_, d)) in lanes.iter().zip(rays) {
            tile.counts += w.counts;
            tile.counts.samples += v.extra_samples();
            tile.px.push(finish(v, *d));
        }
    }

    /// The bundle's pixels (or with `PART`, its parts) through the visitor of the frame's
    /// blend mode and integrator.
    #[inline(always)]
    fn pixels<const REC: bool, const PART: bool>(&self, b: &BundleRays, tile: &mut Tile) {
        let bg = self.s.background;
        // A composited colour and opacity as the pixel over the background, or as a part.
        let over = move |c: [f32; 3], a: f32| {
            if PART {
                [c[0], c[1], c[2], a]
            } else {
                px(over_background(c, a, bg))
            }
        };
        if !REC && let Some(p) = &self.packets {
            if self.s.mode.is_projection() {
                let lane = |l: &Lane| Projection::of(l.c[0], l.c[1], l.sum, l.counts[1]);
                return p.bundle(b, tile, |l| self.projection(&lane(l), PART));
            }
            return p.bundle(b, tile, |l| over(l.c, l.a));
        }
        let rays: Vec<(IndexRay, [f64; 3])> = (0..b.n).map(|i| b.ray(i)).collect();
        let rays = &rays[..];
        // Each ray's termination opacity and transmittance in front (`BundleRays::behind`).
        let (ert, t_in) = (&b.ert, &b.t_in);
        let cls = |r: &IndexRay, d: [f64; 3]| self.classifier(r, d, self.s.shading.is_some());
        let (s, walk) = (self.s, self.leaping);
        match s.visitor() {
            VisitorKind::Reference => self.bundle::<_, REC>(
                rays,
                self.plain,
                |_, r, d| Reference {
                    tf: &self.prep.tf,
                    shade: self.shade,
                    ray: self.shade.ray(d),
                    shading: s.shading.is_some(),
                    offset: self.domain.offset,
                    step: r.step as f64,
                    c: [0.0; 3],
                    a: 0.0,
                    at: *r,
                    lit: self.prep.light.as_deref(),
                    shadows: self.shadows,
                },
                |v, _| {
                    if PART {
                        let c = v.c.map(|x| x as f32);
                        [c[0], c[1], c[2], v.a as f32]
                    } else {
                        px(v.pixel(bg))
                    }
                },
                tile,
            ),
            VisitorKind::Adaptive => {
                let make = |i: usize, r: &IndexRay, d| Adaptive {
                    cls: cls(r, d),
                    prev: None,
                    acc: Accum::<REC>::new(ert[i]),
                    done: false,
                };
                self.bundle::<_, REC>(rays, walk, make, |v, _| v.acc.ended(&over), tile)
            }
            VisitorKind::Refined => {
                let make = |i: usize, r: &IndexRay, d| {
                    let tol = (s.refine_tolerance, self.prep.potential.as_ref());
                    Refined::new(cls(r, d), walk.grid(), *r, tol, (ert[i], t_in[i]))
                };
                self.bundle::<_, REC>(rays, walk, make, |v, _| v.ended(&over), tile)
            }
            VisitorKind::PreIntegrated => {
                let make = |i: usize, r: &IndexRay, d| PreIntegrated {
                    cls: cls(r, d),
                    prev: None,
                    acc: Accum::<REC>::new(ert[i]),
                };
                self.bundle::<_, REC>(rays, walk, make, |v, _| v.acc.ended(&over), tile)
            }
            VisitorKind::Rectangle => {
                let make = |i: usize, r: &IndexRay, d| Composite {
                    cls: cls(r, d),
                    acc: Accum::<REC>::new(ert[i]),
                };
                self.bundle::<_, REC>(rays, walk, make, |v, _| v.acc.ended(&over), tile)
            }
            VisitorKind::Projection => self.bundle::<_, REC>(
                rays,
                self.plain,
                |_, _, _| Projection::new(),
                |v, _| self.projection(v, PART),
                tile,
            ),
            VisitorKind::Iso(iso) => {
                let iso = (iso - self.domain.offset) as f32;
                let make = |_, r: &IndexRay, _| Iso::new(walk.grid(), r, iso);
                let finish = |v: &Iso<'_, W, L>, d| match self.iso_colour(v, d) {
                    Some(c) if PART => [c[0], c[1], c[2], 1.0],
                    Some(c) => px(c),
                    None if PART => [0.0; 4],
                    None => px(bg),
                };
                self.bundle::<_, REC>(rays, walk, make, finish, tile)
            }
        }
    }

    /// A projection's pixel (see [`projected`]), or with `part` its part.
    fn projection(&self, v: &Projection, part: bool) -> [f32; 4] {
        if part {
            crate::part::projection_part(self.s.mode, v)
        } else {
            // A frame with the automatic window is made of parts (Renderer::frame).
            debug_assert!(self.s.window != Window::Auto);
            let s = self.s;
            px(projected(
                s.mode,
                s.window.range(),
                s.background,
                &self.domain,
                self.prep,
                v,
            ))
        }
    }

    /// An iso-surface's colour: the crossing's, lit for view direction `d`; `None` where the
    /// ray found no crossing.
    fn iso_colour(&self, v: &Iso<'_, W, L>, d: [f64; 3]) -> Option<[f32; 3]> {
        let s = v.hit?;
        let e = self.prep.unit_lut.lookup(s[0]);
        let g = [s[1], s[2], s[3]];
        let (diff, spec) = if self.s.shading.is_some() {
            self.shade
                .light(&self.shade.ray(d), g, self.shade.magnitude(g))
        } else {
            (1.0, 0.0)
        };
        Some([0, 1, 2].map(|i| (e[i] * diff + spec).min(1.0)))
    }
}

/// A pixel as a tile holds it.
#[inline(always)]
fn px(c: [f32; 3]) -> [f32; 4] {
    [c[0], c[1], c[2], 0.0]
}

/// A projection's pixel: the projected value as grey through `window`, or through the
/// unit-distance table without one; `bg` where the ray saw nothing.
pub(crate) fn projected(
    mode: Mode,
    window: Option<[f64; 2]>,
    bg: [f32; 3],
    domain: &Domain,
    prep: &Prepared,
    v: &Projection,
) -> [f32; 3] {
    let Some(value) = v.value(mode) else {
        return bg;
    };
    if let Some([lo, hi]) = window {
        // The grid holds value - offset (Domain).
        let g = ((value as f64 + domain.offset - lo) / (hi - lo)).clamp(0.0, 1.0) as f32;
        return [g; 3];
    }
    let e = prep.unit_lut.lookup(value);
    [0, 1, 2].map(|i| e[i] * e[3] + (1.0 - e[3]) * bg[i])
}

/// One walk step of ray `i`, recorded for the simulator: which cube (or distance value) was read,
/// whether it was a sample, and what it composited. A step that reaches the end of the ray also
/// takes the closing step, so that what the end composites belongs to this visit.
#[inline(always)]
fn recorded_step<W: Word, L: Layout, V: Visitor>(
    medium: Medium<'_, W, L>,
    r: &IndexRay,
    w: &mut Walker,
    v: &mut V,
    i: usize,
    trace: &mut Trace,
) {
    let k = w.k;
    let (c, _) = medium.grid().locate(r.point(k));
    let before = w.counts;
    let seg = trace.segments.len();
    w.step(medium, r, v);
    if !w.done && w.k > r.k_last {
        w.step(medium, r, v);
    }
    v.drain_segments(&mut trace.segments);
    if w.counts.visits == before.visits {
        return;
    }
    trace.push(
        i,
        Visit {
            cell: c.map(|x| x as u16),
            sample: w.counts.samples > before.samples,
            segments: (trace.segments.len() - seg) as u8,
            t: r.t(k),
            seg: seg as u32,
            next: NO_VISIT,
        },
    );
    trace.rays[i].terminated |= w.counts.terminated > before.terminated;
}
