//! `vge render --max-error E`: level of detail from an OME-Zarr pyramid, each brick at the
//! coarsest level that keeps the frame's error against full resolution within `E` percent
//! E_rel, by an estimated bound (docs/big-data.md derives it and measures it).
//!
//! The volume is cut into bricks as out of core (at least [`FEWEST`] levels of the k-d tree,
//! so that the choice is local). Every pyramid level's brick covers the same box of the world
//! as level 0's (its box in the level's index space is fractional: [`vge_render::Brick::within`])
//! and its rays take a step as many times the volume's as its voxels are larger, from the same
//! lattice origin, so that a coarse brick's lattice points are a subset of a fine one's and no
//! seam samples a point twice.
//!
//! For each frame, every brick a ray meets is rendered at every level on a probe frame of a
//! quarter of the frame's side (a sixteenth of its rays: points of the same image plane). Any
//! choice of levels composites from those parts exactly as the frame would on the probe's
//! pixels, so the probe measures the error of a choice against level 0 everywhere: the ratio
//! estimate of E_rel over the probe's pixels, and its standard error ([`e_rel_estimate`]).
//! The bound is the estimate plus [`Z`] standard errors. Starting from the coarsest level
//! everywhere, the brick whose refining by one level removes the most error (its own error
//! alone against level 0, on the probe) per sample it adds is refined, until the bound holds;
//! with every brick at level 0 the estimate is 0, so the loop ends. The frame is then rendered
//! at the chosen levels, each brick behind the transmittance of those in front.
//!
//! It is an estimate of a bound, not a guarantee: the probe's pixels are a systematic sample
//! of the image plane, and the frame's own pixels can differ where the probe saw none of an
//! error (a thin feature between its rays).

use std::time::Instant;

use anyhow::{Result, bail};
use serde_json::{Value, json};
use vge_render::{Part, Settings, e_rel_estimate, empty_part, ghost_layers, merge};
use vge_volume::Geometry;

use super::Args;
use super::out_of_core::{At, Cache, Need, Piece, build};
use crate::job::{Facts, Plan};

/// Levels of the k-d tree a level-of-detail render cuts at least (16 bricks).
pub(super) const FEWEST: usize = 3;

/// Standard errors added to the estimate: the bound (about 98 % one-sided, were the
/// estimate's error normal).
const Z: f64 = 2.0;

/// The probe frame's rays per side of the frame's.
const PROBE: usize = 8;

/// One level of the pyramid, as the bricks use it.
struct Level {
    geometry: Geometry,
    settings: Settings,
    pieces: Vec<Piece>,
}

/// A level-of-detail render's levels and what its frames chose.
pub(super) struct Lod {
    max_error: f64,
    levels: Vec<Level>,
    probe: (usize, usize),
    probe_ms: f64,
    probe_render_ms: f64,
    /// The choice of the frame under way, until it is recorded.
    chosen: Option<Choice>,
    frames: Vec<Value>,
}

/// The levels of `n`'s pyramid, finest first (`n` is checked to be an OME-Zarr file with more
/// than one level by `out_of_core::needed`).
fn pyramid(n: &Need) -> Result<Vec<Geometry>> {
    let p = vge_io::zarr::open(&n.path)?;
    Ok(p.levels.iter().map(|l| l.geometry()).collect())
}

/// Index coordinate along axis `a` of `coarse` of the point at index `f` of `fine` (both
/// axis-aligned, as OME-Zarr's are).
fn to_coarse(fine: &Geometry, coarse: &Geometry, a: usize, f: f64) -> f64 {
    (fine.origin[a] + f * fine.spacing[a] - coarse.origin[a]) / coarse.spacing[a]
}

/// The brick of level `coarse` that covers the box `owned` of `fine` (with `ghost` layers of
/// its own voxels): its kept box cut where the fine one is, clipped to the coarse grid (whose
/// voxels' centres lie up to half a coarse voxel inside the fine grid's faces).
fn coarse_piece(
    fine: &Geometry,
    coarse: &Geometry,
    owned: [[usize; 2]; 3],
    ghost: [usize; 3],
) -> Piece {
    let top = coarse.dims.map(|d| (d.max(2) - 1) as f64);
    let within = [0, 1, 2].map(|a| {
        let c = |f: usize| to_coarse(fine, coarse, a, f as f64).clamp(0.0, top[a]);
        [c(owned[a][0]), c(owned[a][1])]
    });
    let rounded = [0, 1, 2].map(|a| {
        [
            within[a][0].floor() as usize,
            (within[a][1].ceil() as usize).max(within[a][0].floor() as usize),
        ]
    });
    Piece {
        owned: rounded,
        start: [0, 1, 2].map(|a| rounded[a][0].saturating_sub(ghost[a])),
        end: [0, 1, 2].map(|a| (rounded[a][1] + 1 + ghost[a]).min(coarse.dims[a])),
        within: Some(within),
    }
}

impl Lod {
    /// The levels of `n`'s pyramid for bricks `pieces` (level 0's) and the frame's settings
    /// `s`; `max_error` in percent E_rel.
    pub(super) fn new(n: &Need, pieces: &[Piece], s: &Settings, max_error: f64) -> Result<Lod> {
        let fine = &n.whole;
        let mut levels = Vec::new();
        for (l, g) in pyramid(n)?.into_iter().enumerate() {
            if l > 0 && g.dims.iter().any(|&d| d < 2) {
                break;
            }
            // The step grows by the whole factor the voxels did, so lattices nest.
            let factor = (g.min_spacing() / fine.min_spacing()).round().max(1.0);
            let mut settings = s.clone();
            settings.step = s.step * factor;
            settings.crop = s.crop.map(|(lo, hi)| {
                let m = |p: [f64; 3]| [0, 1, 2].map(|a| to_coarse(fine, &g, a, p[a]));
                (m(lo), m(hi))
            });
            let ghost = ghost_layers(&g, settings.step);
            let pieces = if l == 0 {
                pieces.to_vec()
            } else {
                pieces
                    .iter()
                    .map(|p| coarse_piece(fine, &g, p.owned, ghost))
                    .collect()
            };
            levels.push(Level {
                geometry: g,
                settings,
                pieces,
            });
        }
        if levels.len() < 2 {
            bail!(
                "{}: --max-error needs a pyramid of at least two levels",
                n.path.display()
            );
        }
        let (w, h) = n.size;
        Ok(Lod {
            max_error,
            levels,
            probe: (w.div_ceil(PROBE), h.div_ceil(PROBE)),
            probe_ms: 0.0,
            probe_render_ms: 0.0,
            chosen: None,
            frames: Vec::new(),
        })
    }

    /// What `room` bytes leave for bricks once the probe's parts of `bricks` bricks at every
    /// level are held.
    pub(super) fn room(&self, n: &Need, bricks: usize, room: u64) -> Result<u64> {
        let (w, h) = self.probe;
        let probe = (w * h * 16 * bricks * self.levels.len()) as u64;
        room.checked_sub(probe).filter(|r| *r > 0).ok_or_else(|| {
            anyhow::anyhow!(
                "{}: the memory budget leaves no room for the level-of-detail probe ({:.0} MB)",
                n.path.display(),
                probe as f64 / 1e6
            )
        })
    }

    /// What the last frame chose, in a line.
    pub(super) fn summary(&self) -> String {
        let Some(f) = self.frames.last() else {
            return String::new();
        };
        format!(
            "level of detail within {} % E_rel: bricks per level {} (finest first), estimated E_rel {:.2} %, bound {:.2} % ({:.0} ms choosing, the bricks' loads included)",
            self.max_error,
            f["bricks_at_level"],
            f["estimate"].as_f64().unwrap_or(0.0),
            f["bound"].as_f64().unwrap_or(0.0),
            self.probe_ms
        )
    }

    /// What the frames chose, for `--json`.
    pub(super) fn report(&self) -> Value {
        json!({
            "max_error": self.max_error,
            "levels": self.levels.len(),
            "probe": [self.probe.0, self.probe.1],
            "probe_ms": self.probe_ms,
            "probe_render_ms": self.probe_render_ms,
            "frames": self.frames,
        })
    }

    /// Brick `i`'s piece and level `l` as the bricks are read and rendered at it.
    pub(super) fn at(&self, i: usize, l: usize) -> (&Piece, At<'_>) {
        let lv = &self.levels[l];
        let at = At {
            level: l,
            geometry: &lv.geometry,
            settings: &lv.settings,
        };
        (&lv.pieces[i], at)
    }

    /// The levels of a frame's `visible` bricks (front to back), chosen on the probe (see the
    /// module doc); every brick at level 0 with `--max-error 0`.
    pub(super) fn choose(
        &mut self,
        n: &Need,
        visible: &[usize],
        cache: &mut Cache,
        ctx: (&Facts, &Plan, &Args),
        cam: &vge_render::Camera,
        shown: &Settings,
    ) -> Result<Vec<usize>> {
        let t = Instant::now();
        let choice = if self.max_error > 0.0 && !visible.is_empty() {
            self.probe_choice(n, visible, cache, ctx, cam, shown)?
        } else {
            Choice {
                levels: vec![0; visible.len()],
                estimate: 0.0,
                bound: 0.0,
                probe_samples: 0,
                probe_render_ms: 0.0,
            }
        };
        self.probe_ms += t.elapsed().as_secs_f64() * 1e3;
        self.probe_render_ms += choice.probe_render_ms;
        let levels = choice.levels.clone();
        self.chosen = Some(choice);
        Ok(levels)
    }

    /// Records what the frame [`Lod::choose`] chose for (of `bricks` bricks, `visible` front to
    /// back) came to, rendered in `render_ms`.
    pub(super) fn record(&mut self, bricks: usize, visible: &[usize], render_ms: f64) {
        let Some(choice) = self.chosen.take() else {
            return;
        };
        let mut at_level = vec![0usize; self.levels.len()];
        let mut per_brick = vec![Value::Null; bricks];
        for (&i, &l) in visible.iter().zip(&choice.levels) {
            at_level[l] += 1;
            per_brick[i] = json!(l);
        }
        self.frames.push(json!({
            "estimate": choice.estimate,
            "bound": choice.bound,
            "bricks_at_level": at_level,
            "brick_levels": per_brick,
            "probe_samples": choice.probe_samples,
            "probe_render_ms": choice.probe_render_ms,
            "render_ms": render_ms,
        }));
    }

    /// The levels of the `visible` bricks (front to back) that keep the probe's bound within
    /// the budget, coarsest first.
    fn probe_choice(
        &self,
        n: &Need,
        visible: &[usize],
        cache: &mut Cache,
        (facts, plan, a): (&Facts, &Plan, &Args),
        cam: &vge_render::Camera,
        shown: &Settings,
    ) -> Result<Choice> {
        let n_levels = self.levels.len();
        let (pw, ph) = self.probe;
        let mode = plan.settings.mode;
        let ert = plan.settings.termination();
        // parts[v][l]: brick v's probe parts at level l; cost[v][l]: its samples.
        let mut parts: Vec<Vec<Vec<Part>>> = Vec::with_capacity(visible.len());
        let mut cost: Vec<Vec<u64>> = Vec::with_capacity(visible.len());
        let mut last = 0;
        let mut probe_render_ms = 0.0;
        for &i in visible {
            let (mut ps, mut cs) = (Vec::new(), Vec::new());
            for l in 0..n_levels {
                let (piece, at) = self.at(i, l);
                let k = cache.get((i, l), || build(n, piece, &at, facts, plan, a))?;
                let (_, renderer, prep) = &cache.held[k];
                let f = renderer.render_parts(prep, cam, pw, ph, at.settings);
                probe_render_ms += f.stats.ms;
                cs.push(f.stats.counts.samples.max(1));
                ps.push(f.parts);
                last = k;
            }
            parts.push(ps);
            cost.push(cs);
        }
        let probe_samples = cost.iter().flatten().sum();
        let compose = |levels: &[usize]| {
            let mut acc = vec![empty_part(mode); pw * ph];
            for (v, &l) in levels.iter().enumerate() {
                for (a, p) in acc.iter_mut().zip(&parts[v][l]) {
                    merge(mode, ert, a, p);
                }
            }
            acc
        };
        let (_, renderer, prep) = &cache.held[last];
        let mut seen = shown.clone();
        let (reference, window) =
            renderer.finish(prep, &seen, &compose(&vec![0; visible.len()]), pw, ph);
        seen.window = seen.window.keeping(window);
        let error = |levels: &[usize]| -> (f64, f64) {
            let (img, _) = renderer.finish(prep, &seen, &compose(levels), pw, ph);
            e_rel_estimate(&img, &reference, seen.background).unwrap_or((f64::INFINITY, 0.0))
        };
        // Each brick's own error at each level, the others at level 0.
        let single: Vec<Vec<f64>> = (0..visible.len())
            .map(|v| {
                (0..n_levels)
                    .map(|l| {
                        let mut c = vec![0; visible.len()];
                        c[v] = l;
                        error(&c).0
                    })
                    .collect()
            })
            .collect();
        let mut levels = vec![n_levels - 1; visible.len()];
        loop {
            let (e, se) = error(&levels);
            let bound = e + Z * se;
            if bound <= self.max_error || levels.iter().all(|&l| l == 0) {
                return Ok(Choice {
                    levels,
                    estimate: e,
                    bound,
                    probe_samples,
                    probe_render_ms,
                });
            }
            let refine = pick(&levels, &single, &cost);
            levels[refine] -= 1;
        }
    }
}

/// The brick to refine by one level: the most error removed (alone, on the probe) per sample
/// added; with none removing any, the one with the most error; else the coarsest.
fn pick(levels: &[usize], single: &[Vec<f64>], cost: &[Vec<u64>]) -> usize {
    let open = || (0..levels.len()).filter(|&v| levels[v] > 0);
    let gain = |v: usize| {
        let l = levels[v];
        let added = cost[v][l - 1].saturating_sub(cost[v][l]).max(1) as f64;
        (single[v][l] - single[v][l - 1]) / added
    };
    let best = open().fold(None, |m: Option<usize>, v| match m {
        Some(b) if gain(b) >= gain(v) => Some(b),
        _ => Some(v),
    });
    match best {
        Some(v) if gain(v) > 0.0 => v,
        _ => {
            let worst = open().fold(None, |m: Option<usize>, v| match m {
                Some(b) if single[b][levels[b]] >= single[v][levels[v]] => Some(b),
                _ => Some(v),
            });
            match worst {
                Some(v) if single[v][levels[v]] > 0.0 => v,
                _ => open()
                    .fold(None, |m: Option<usize>, v| match m {
                        Some(b) if levels[b] >= levels[v] => Some(b),
                        _ => Some(v),
                    })
                    .expect("a brick above level 0"),
            }
        }
    }
}

/// The levels chosen for a frame's visible bricks and the probe's error at them.
struct Choice {
    levels: Vec<usize>,
    estimate: f64,
    bound: f64,
    probe_samples: u64,
    probe_render_ms: f64,
}
