//! `vge render` of a volume whose renderer does not fit the memory budget (`--max-memory`,
//! else the memory available): out of core, brick by brick from the file.
//!
//! The volume is cut by the distributed renderer's k-d tree into bricks small enough that a
//! brick's voxels and its renderer (grid and maps) fit the budget. The whole volume's value
//! range and histogram (which the transfer function, the presets and the bricks' grids need)
//! come from a first pass over the bricks' own voxels; then each frame renders the bricks
//! front to back, each read (with its ghost layers) by `vge_io::Region` only when a ray of
//! the frame meets it, each behind the transmittance the bricks in front left
//! (`Renderer::render_parts_behind`), so its rays terminate and refine as one walk's would,
//! and their parts are composited in that order (`vge_render::merge`): the in-core picture
//! within float rounding. Built bricks are kept, least recently used first out, while they
//! fit the budget (a turntable reads each brick once when they all fit).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, anyhow, bail};
use serde_json::json;
use vge_io::{LoadOptions, Region};
use vge_render::{
    Accel, Brick, Integrator, KdTree, Mode, Prepared, Renderer, empty_part, footprint,
    ghost_layers, memory_estimate, merge,
};
use vge_transfer::VolumeStats;
use vge_volume::{DType, Geometry};

use super::Args;
use crate::job::Facts;
use crate::output::{Kind, check_output};

/// What the process holds besides the bricks and the frame's buffers: the binary, the thread
/// pool, the readers' buffers (measured: a 128x128 render of a 32^3 volume peaks at 13 MB
/// resident).
const BASE_BYTES: u64 = 24 << 20;

/// The most bricks a volume is cut into (2^12).
const MAX_LEVELS: usize = 12;

/// A volume that needs rendering out of core, and the budget it must keep.
pub(super) struct Need {
    pub(super) path: PathBuf,
    opts: LoadOptions,
    pub(super) whole: Geometry,
    dtype: DType,
    /// What the in-core render would hold: the voxels read and the renderer built from them.
    in_core: u64,
    budget: u64,
    /// Where the budget came from, for messages.
    what: &'static str,
    /// The frame's size and frames.
    pub(super) size: (usize, usize),
    frames: usize,
}

/// What a render holds besides the volume's voxels and renderer: [`BASE_BYTES`], the parts
/// composited and a brick's, the transmittance in front, and the images kept for an animation.
fn fixed_bytes((w, h): (usize, usize), frames: usize) -> u64 {
    let pixels = (w * h) as u64;
    BASE_BYTES + pixels * (16 + 16 + 4 + 12) + pixels * 12 * frames as u64
}

/// The out-of-core plan when the volume's renderer does not fit the budget and its reader
/// reads regions; `None` to render in core (a reader that reads whole volumes keeps the
/// in-core path, whose memory check then explains).
pub(super) fn needed(a: &Args) -> Result<Option<Need>> {
    if a.session.is_some() || a.time_series || a.options.scene.is_some() && a.path.is_none() {
        return Ok(None);
    }
    let path = match &a.path {
        Some(p) => p.clone(),
        None => crate::input::default_volume_path()?,
    };
    let opts = LoadOptions {
        progress: false,
        ..a.load.options()?
    };
    let format = vge_io::format_of(&path, &opts)?;
    if a.max_error.is_some() {
        lod_source(&path, format)?;
    } else if !format.is_some_and(vge_io::Format::reads_regions) {
        return Ok(None);
    }
    let (budget, what) = match a.options.max_memory {
        Some(b) => (b, "--max-memory"),
        None => match vge_io::available_memory() {
            Some(m) => (m, "the memory available"),
            None => return Ok(None),
        },
    };
    let (whole, dtype) = header(&path, &opts)?;
    let voxels = whole.dims.iter().map(|&d| d as u64).product::<u64>();
    let in_core = memory_estimate(whole.dims, dtype) + voxels * dtype.size() as u64;
    let size = match &a.options.scene {
        Some(p) => {
            let s = crate::scene::Scene::read(p)?;
            (s.width, s.height)
        }
        None => a.options.size,
    };
    let frames = a.turntable.unwrap_or(1);
    if a.max_error.is_none() && in_core.saturating_add(fixed_bytes(size, frames)) <= budget {
        return Ok(None);
    }
    Ok(Some(Need {
        path,
        opts,
        whole,
        dtype,
        in_core,
        budget,
        what,
        size,
        frames,
    }))
}

/// Checks that `path` (of `format`) is a pyramid a level-of-detail render can choose from.
fn lod_source(path: &std::path::Path, format: Option<vge_io::Format>) -> Result<()> {
    let hint = || format!("`vge convert {} out.ome.zarr` writes one", path.display());
    if format != Some(vge_io::Format::OmeZarr) {
        bail!(
            "--max-error chooses among the levels of an OME-Zarr pyramid, and {} is not one: {}",
            path.display(),
            hint()
        );
    }
    let levels = vge_io::zarr::open(path)?.levels.len();
    if levels < 2 {
        bail!(
            "--max-error chooses among the levels of an OME-Zarr pyramid, and {} has one level: {}",
            path.display(),
            hint()
        );
    }
    Ok(())
}

/// The whole volume's geometry and type, from its header (a one-voxel region read).
fn header(path: &std::path::Path, opts: &LoadOptions) -> Result<(Geometry, DType)> {
    let head = vge_io::probe(path, opts)?;
    Ok((head.geometry, head.dtype))
}

/// The options an out-of-core render does not take, with why.
fn refuse(a: &Args, n: &Need) -> Result<()> {
    let why = if a.max_error.is_some() {
        format!(
            "--max-error renders {} brick by brick, each at a level of its pyramid",
            n.path.display()
        )
    } else {
        format!(
            "{} needs about {:.2} GB in core, more than {} ({:.2} GB), so it renders out of core, brick by brick",
            n.path.display(),
            n.in_core as f64 / 1e9,
            n.what,
            n.budget as f64 / 1e9
        )
    };
    let o = &a.options;
    let refused = if o.reference {
        Some("--reference")
    } else if o.accel == Some(Accel::Adaptive) {
        Some("--accel adaptive")
    } else if o.integrator == Some(Integrator::PreIntegrated) {
        Some("--integrator pre-integrated")
    } else if o.shadows.on() || o.ao.on() {
        Some(
            "--shadows and --ao (a brick's light comes through the bricks between it and the light)",
        )
    } else if o.labels.labels.is_some() || o.labels.overlay.is_some() || o.labels.labels_only {
        Some("--labels and --overlay")
    } else {
        None
    };
    match refused {
        Some(r) => bail!("{why}; that does not take {r}"),
        None => Ok(()),
    }
}

/// A brick: its box (voxel coordinates, `[lo, hi]` per axis) and the voxels read for it, its
/// ghost layers included.
#[derive(Clone)]
pub(super) struct Piece {
    pub(super) owned: [[usize; 2]; 3],
    pub(super) start: [usize; 3],
    pub(super) end: [usize; 3],
    /// A coarser level's brick: the box it renders, not whole voxels ([`Brick::within`]).
    pub(super) within: Option<[[f64; 2]; 3]>,
}

impl Piece {
    fn of(owned: [[usize; 2]; 3], ghost: [usize; 3], dims: [usize; 3]) -> Piece {
        Piece {
            owned,
            start: [0, 1, 2].map(|a| owned[a][0].saturating_sub(ghost[a])),
            end: [0, 1, 2].map(|a| (owned[a][1] + 1 + ghost[a]).min(dims[a])),
            within: None,
        }
    }

    pub(super) fn dims(&self) -> [usize; 3] {
        [0, 1, 2].map(|a| self.end[a] - self.start[a])
    }

    /// The bytes it holds while it is built: its voxels as read and its renderer.
    pub(super) fn bytes(&self, dtype: DType) -> u64 {
        let d = self.dims();
        memory_estimate(d, dtype)
            + d.iter().map(|&n| n as u64).product::<u64>() * dtype.size() as u64
    }

    /// The voxels it owns, each voxel of the volume in exactly one brick: its box's low
    /// corners, and the volume's last voxel where the box reaches the far face.
    fn own(&self, dims: [usize; 3]) -> Region {
        Region {
            lo: [0, 1, 2].map(|a| self.owned[a][0]),
            hi: [0, 1, 2].map(|a| {
                if self.owned[a][1] + 1 >= dims[a] {
                    dims[a]
                } else {
                    self.owned[a][1]
                }
            }),
        }
    }
}

/// The fewest bricks (a power of two, at least `2^fewest`) whose largest fits `room` bytes.
fn cut(n: &Need, ghost: [usize; 3], room: u64, fewest: usize) -> Result<(KdTree, Vec<Piece>)> {
    for levels in fewest.max(1)..=MAX_LEVELS {
        let Ok(tree) = KdTree::new(n.whole.dims, &vec![2; levels], 2) else {
            break;
        };
        let pieces: Vec<Piece> = tree
            .boxes()
            .iter()
            .map(|b| Piece::of(*b, ghost, n.whole.dims))
            .collect();
        if pieces.iter().all(|p| p.bytes(n.dtype) <= room) {
            return Ok((tree, pieces));
        }
    }
    bail!(
        "{}: no cut into at most {} bricks fits {} ({:.2} GB, {:.0} MB of it for a brick): raise it",
        n.path.display(),
        1 << MAX_LEVELS,
        n.what,
        n.budget as f64 / 1e9,
        room as f64 / 1e6
    )
}

/// The whole volume's facts from its bricks' own voxels: the range of all, then the
/// histogram over that range (two reads; each voxel counted once).
fn facts(n: &Need, pieces: &[Piece]) -> Result<(Facts, f64)> {
    let t = Instant::now();
    let pb = crate::output::progress(2 * pieces.len() as u64, "statistics");
    let read = |p: &Piece| -> Result<vge_volume::Volume> {
        let o = LoadOptions {
            region: Some(p.own(n.whole.dims)),
            ..n.opts.clone()
        };
        Ok(vge_io::load(&n.path, &o)?.volume)
    };
    let (mut lo, mut hi, mut units) = (f64::INFINITY, f64::NEG_INFINITY, None);
    for p in pieces {
        let v = read(p)?;
        let (a, b) = v.range();
        (lo, hi) = (lo.min(a), hi.max(b));
        units = v.meta.units.clone();
        pb.inc(1);
    }
    let range = (lo, hi);
    let mut counts = vec![0u64; 256];
    let mut non_finite = 0;
    for p in pieces {
        let v = read(p)?;
        for (c, x) in counts.iter_mut().zip(v.histogram_over(range, 256).counts) {
            *c += x;
        }
        non_finite += v.non_finite();
        pb.inc(1);
    }
    pb.finish_and_clear();
    let stats = VolumeStats {
        range,
        histogram: vge_volume::Histogram {
            min: lo,
            max: hi,
            counts,
        },
        units,
    };
    let facts = Facts {
        geometry: n.whole.clone(),
        stats,
        non_finite,
    };
    Ok((facts, t.elapsed().as_secs_f64() * 1e3))
}

/// Built bricks (brick, pyramid level), the least recently used first.
pub(super) struct Cache {
    pub(super) held: Vec<((usize, usize), Renderer, Prepared)>,
    capacity: usize,
    loads: usize,
    read_ms: f64,
}

impl Cache {
    /// Brick `i`'s renderer (brick, level), built now if it is not held (the least recently
    /// used one goes first when the cache is full).
    pub(super) fn get(
        &mut self,
        i: (usize, usize),
        build: impl FnOnce() -> Result<(Renderer, Prepared)>,
    ) -> Result<usize> {
        if let Some(k) = self.held.iter().position(|h| h.0 == i) {
            let h = self.held.remove(k);
            self.held.push(h);
            return Ok(self.held.len() - 1);
        }
        if self.held.len() >= self.capacity {
            self.held.remove(0);
        }
        let t = Instant::now();
        let (r, p) = build()?;
        self.read_ms += t.elapsed().as_secs_f64() * 1e3;
        self.loads += 1;
        self.held.push((i, r, p));
        Ok(self.held.len() - 1)
    }
}

/// What the budget leaves for bricks besides the frame's buffers and the process.
fn room_for_bricks(n: &Need) -> Result<u64> {
    let fixed = fixed_bytes(n.size, n.frames);
    n.budget.checked_sub(fixed).filter(|r| *r > 0).ok_or_else(|| {
        let [x, y, z] = n.whole.dims;
        anyhow!(
            "{}: this {x}x{y}x{z} {} volume needs about {:.2} GB in core, more than {} ({:.2} GB); out of core, the frame's buffers and the process ({:.0} MB) leave no room for its bricks: raise {}",
            n.path.display(),
            n.dtype,
            n.in_core as f64 / 1e9,
            n.what,
            n.budget as f64 / 1e9,
            fixed as f64 / 1e6,
            n.what
        )
    })
}

/// Renders `a` out of core (see the module doc).
pub(super) fn run(a: &Args, n: &Need) -> Result<()> {
    refuse(a, n)?;
    let frames = n.frames;
    let t0 = Instant::now();
    let scene = a
        .options
        .scene
        .as_deref()
        .map(crate::scene::Scene::read)
        .transpose()?;
    let (w, h) = n.size;
    vge_render::check_pixel_budget(w, h, frames, a.options.max_pixels)
        .map_err(|e| anyhow!("--size: {e}"))?;
    let room = room_for_bricks(n)?;
    let step = match &scene {
        Some(s) => s.step * a.options.step,
        None => a.options.step * n.whole.min_spacing(),
    };
    let ghost = ghost_layers(&n.whole, step);
    let fewest = if a.max_error.is_some() {
        super::lod::FEWEST
    } else {
        1
    };
    let (tree, pieces) = cut(n, ghost, room, fewest)?;
    let (facts, stats_ms) = facts(n, &pieces)?;
    let plan = a.options.plan(&facts, scene.as_ref(), frames)?;
    let mut lod = a
        .max_error
        .map(|e| super::lod::Lod::new(n, &pieces, &plan.settings, e))
        .transpose()?;
    let room = match &lod {
        Some(l) => l.room(n, pieces.len(), room)?,
        None => room,
    };
    let cameras = a.cameras(&plan.cameras)?;
    check_output(&a.out, Kind::Png)?;
    if let Some(f) = &a.out_float {
        check_output(f, Kind::Pfm)?;
    }
    let largest = pieces
        .iter()
        .map(|p| p.bytes(n.dtype))
        .max()
        .unwrap_or(1)
        .max(1);
    let mut cache = Cache {
        held: Vec::new(),
        capacity: ((room / largest) as usize).max(1),
        loads: 0,
        read_ms: 0.0,
    };
    let s = &plan.settings;
    let mut shown = s.clone();
    let (mut images, mut spent) = (Vec::new(), Spent::default());
    let pb = crate::output::progress((cameras.len() * pieces.len()) as u64, "bricks");
    for cam in &cameras {
        let bricks = Bricks {
            need: n,
            tree: &tree,
            pieces: &pieces,
            ghost,
        };
        let image = frame(
            &bricks,
            &mut cache,
            (&facts, &plan, a),
            cam,
            (&mut shown, &mut spent, &pb),
            lod.as_mut(),
        )?;
        images.push(image);
    }
    pb.finish_and_clear();
    super::write_frames(a, &images)?;
    let done = Done {
        bricks: pieces.len(),
        largest,
        cache: &cache,
        spent: &spent,
        frames: images.len(),
        stats_ms,
        total_ms: t0.elapsed().as_secs_f64() * 1e3,
        lod: lod.as_ref(),
    };
    report(a, n, &plan, &done);
    Ok(())
}

/// What an out-of-core run did, for its report.
struct Done<'a> {
    bricks: usize,
    largest: u64,
    cache: &'a Cache,
    spent: &'a Spent,
    frames: usize,
    stats_ms: f64,
    total_ms: f64,
    lod: Option<&'a super::lod::Lod>,
}

/// Prints what the run did: one JSON object with `--json`, else a line.
fn report(a: &Args, n: &Need, plan: &crate::job::Plan, d: &Done) {
    let (w, h) = n.size;
    let s = &plan.settings;
    let peak = crate::rss::peak_rss();
    if a.json {
        let mut j = json!({
            "out_of_core": true,
            "budget": n.budget,
            "in_core_bytes": n.in_core,
            "bricks": d.bricks,
            "brick_bytes_max": d.largest,
            "cache_bricks": d.cache.capacity,
            "brick_loads": d.cache.loads,
            "stats_ms": d.stats_ms,
            "load_build_ms": d.cache.read_ms,
            "render_ms": d.spent.render_ms,
            "total_ms": d.total_ms,
            "samples": d.spent.samples,
            "peak_rss": peak,
            "dims": n.whole.dims,
            "width": w,
            "height": h,
            "frames": d.frames,
            "tf": plan.tf_name,
            "mode": s.mode.to_string(),
            "integrator": s.integrator.name(),
            "accel": s.accel.name(),
        });
        if let Some(l) = d.lod {
            j["lod"] = l.report();
        }
        println!("{j}");
    } else {
        eprintln!(
            "wrote {} ({w}x{h}, {} frame{}) out of core: {} bricks ({} loads, {} held at once) within {} {:.0} MB, peak {:.0} MB resident; {:.0} ms ({:.0} rendering), TF {}",
            a.out.display(),
            d.frames,
            if d.frames > 1 { "s" } else { "" },
            d.bricks,
            d.cache.loads,
            d.cache.capacity.min(d.bricks),
            n.what,
            n.budget as f64 / 1e6,
            peak.unwrap_or(0) as f64 / 1e6,
            d.total_ms,
            d.spent.render_ms,
            plan.tf_name
        );
        if let Some(l) = d.lod {
            eprintln!("{}", l.summary());
        }
    }
}

/// The rendering time and samples of a run's frames.
#[derive(Default)]
struct Spent {
    render_ms: f64,
    samples: u64,
}

/// The volume's bricks: the tree, each brick's box and voxels, the ghost layers.
struct Bricks<'a> {
    need: &'a Need,
    tree: &'a KdTree,
    pieces: &'a [Piece],
    ghost: [usize; 3],
}

/// One frame: the bricks a ray of `cam` meets, front to back, each (at level 0, or at the
/// level `lod` chooses) behind the transmittance of those in front, their parts composited;
/// the picture through the window `shown` keeps.
fn frame(
    b: &Bricks,
    cache: &mut Cache,
    (facts, plan, a): (&Facts, &crate::job::Plan, &Args),
    cam: &vge_render::Camera,
    (shown, spent, pb): (
        &mut vge_render::Settings,
        &mut Spent,
        &indicatif::ProgressBar,
    ),
    mut lod: Option<&mut super::lod::Lod>,
) -> Result<vge_render::Image> {
    let (n, s) = (b.need, &plan.settings);
    let (w, h) = n.size;
    let (visible, rects): (Vec<usize>, Vec<[usize; 4]>) = b
        .tree
        .visibility_order(&n.whole, cam)
        .into_iter()
        .filter_map(|i| {
            let p = &b.pieces[i];
            footprint(&n.whole, cam, (w, h), p.owned, b.ghost).map(|r| (i, r))
        })
        .unzip();
    pb.inc((b.pieces.len() - visible.len()) as u64);
    let levels = match lod.as_deref_mut() {
        Some(l) => l.choose(n, &visible, cache, (facts, plan, a), cam, shown)?,
        None => vec![0; visible.len()],
    };
    let before = spent.render_ms;
    let mut acc = vec![empty_part(s.mode); w * h];
    let mut front = vec![1f32; w * h];
    let mut last = None;
    for ((&i, &l), &rect) in visible.iter().zip(&levels).zip(&rects) {
        pb.inc(1);
        let (p, at) = match lod.as_deref() {
            Some(lod) => lod.at(i, l),
            None => (
                &b.pieces[i],
                At {
                    level: 0,
                    geometry: &n.whole,
                    settings: s,
                },
            ),
        };
        let k = cache.get((i, l), || build(n, p, &at, facts, plan, a))?;
        let (_, renderer, prep) = &cache.held[k];
        let frame = if s.mode == Mode::Composite {
            renderer.render_parts_behind(prep, cam, w, h, at.settings, Some(&front))
        } else {
            renderer.render_parts(prep, cam, w, h, at.settings)
        };
        spent.render_ms += frame.stats.ms;
        spent.samples += frame.stats.counts.samples;
        composite(s, rect, w, (&mut acc, &mut front), &frame.parts);
        last = Some(k);
    }
    if let Some(l) = lod {
        l.record(b.pieces.len(), &visible, spent.render_ms - before);
    }
    Ok(match last {
        // The bricks' renderers share the whole volume's domain and range: any finishes.
        Some(k) => {
            let (_, renderer, prep) = &cache.held[k];
            let (image, window) = renderer.finish(prep, shown, &acc, w, h);
            shown.window = shown.window.keeping(window);
            image
        }
        None => vge_render::Image::new(w, h, s.background),
    })
}

/// The pyramid level a brick is read and rendered at: its grid and the settings its rays take
/// (level 0: the volume's own).
pub(super) struct At<'a> {
    pub(super) level: usize,
    pub(super) geometry: &'a Geometry,
    pub(super) settings: &'a vge_render::Settings,
}

/// Composites a brick's `parts` (of a frame `w` wide) behind `acc` and the transmittance
/// `front` in front of it, in the rectangle `rect` (`[x0, x1, y0, y1]`, ends excluded) that
/// holds every pixel it put anything into.
fn composite(
    s: &vge_render::Settings,
    rect: [usize; 4],
    w: usize,
    (acc, front): (&mut [vge_render::Part], &mut [f32]),
    parts: &[vge_render::Part],
) {
    for y in rect[2]..rect[3] {
        let row = y * w + rect[0]..y * w + rect[1];
        let (a, t, p) = (&mut acc[row.clone()], &mut front[row.clone()], &parts[row]);
        for ((acc, t), part) in a.iter_mut().zip(t).zip(p) {
            merge(s.mode, s.termination(), acc, part);
            *t *= 1.0 - part[3];
        }
    }
}

/// Reads brick `p` (of level `at`) with its ghost layers and builds its renderer and maps.
pub(super) fn build(
    n: &Need,
    p: &Piece,
    at: &At,
    facts: &Facts,
    plan: &crate::job::Plan,
    a: &Args,
) -> Result<(Renderer, Prepared)> {
    let o = LoadOptions {
        region: Some(Region {
            lo: p.start,
            hi: p.end,
        }),
        level: if at.level > 0 {
            Some(at.level)
        } else {
            n.opts.level
        },
        ..n.opts.clone()
    };
    let vol = vge_io::load(&n.path, &o)
        .with_context(|| match at.level {
            0 => format!("reading the brick at {:?}", p.start),
            l => format!("reading the brick at {:?} of level {l}", p.start),
        })?
        .volume;
    let brick = Brick {
        whole: at.geometry.clone(),
        range: facts.stats.range,
        start: p.start,
        owned: p.owned,
        within: p.within,
    };
    let renderer = Renderer::for_brick(&vol, brick, a.options.layout);
    drop(vol);
    let prep = renderer.prepare(&plan.tf, at.settings);
    Ok((renderer, prep))
}
