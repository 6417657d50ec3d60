//! The run of `vge render --distributed` on one rank.
//!
//! Every rank runs the same command. Each reads the volume's header, cuts the volume by the
//! k-d tree whose fan-outs are the compositing rounds' factors (`vge_render::KdTree`), reads
//! only its own brick with its ghost layers (`vge_io::Region`), builds its own grid and maps,
//! and renders the whole frame's rays inside its brick into parts (`vge_render::Part`). The
//! statistics the options need (the value range, the histograms of the presets and of the
//! automatic window) are reduced over the ranks, so every rank decides the same transfer
//! function, settings and cameras as a single process would for the whole volume. The parts
//! are composited by radix-k (`schedule.rs`) and rank 0 writes the outputs. Every step that
//! can fail is checked on all ranks together (`Mpi::check`): one rank's error ends them all,
//! with one message.

use std::time::Instant;

use anyhow::{Result, anyhow, bail};
use serde_json::json;
use vge_io::{LoadOptions, Region};
use vge_render::{
    Accel, Brick, Integrator, KdTree, Mode, Renderer, footprint, ghost_layers, radix_factors,
};
use vge_transfer::VolumeStats;

use super::super::flags::{Args, Compositing, Termination};
use super::mpi::Mpi;
pub use super::mpi::Reported;
use super::schedule;
use crate::job::Facts;
use crate::output::numbered;
use crate::output::{Kind, check_output};
use crate::rss::peak_rss;
use crate::scene::Scene;

/// FNV-1a of the command line: ranks started with other options disagree on it.
fn argv_hash() -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for a in std::env::args_os().skip(1) {
        for b in a.as_encoded_bytes().iter().chain(&[0u8]) {
            h = (h ^ *b as u64).wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}

/// The compositing rounds for `n` ranks.
fn rounds(c: Compositing, radix: usize, n: usize) -> Result<Vec<usize>> {
    Ok(match c {
        Compositing::DirectSend => vec![n],
        Compositing::BinarySwap if n.is_power_of_two() => radix_factors(n, 2),
        Compositing::BinarySwap => {
            bail!(
                "--compositing binary-swap needs a power-of-two number of ranks, not {n} (radix-k takes any)"
            )
        }
        Compositing::RadixK if radix >= 2 => radix_factors(n, radix),
        Compositing::RadixK => bail!("--radix must be at least 2"),
    })
}

/// The options a distributed render does not take, refused before anything is read.
fn refuse(a: &Args) -> Result<()> {
    if a.session.is_some() {
        bail!(
            "--distributed renders a volume from its options; a --session is rendered by one process"
        );
    }
    if a.options.scene.is_some() && a.path.is_none() {
        bail!("--distributed reads the volume by its path: give it with the --scene");
    }
    let v = &a.options;
    if v.reference || v.accel == Some(Accel::Adaptive) {
        bail!(
            "--distributed renders with --accel none, leap or leap+ert, not the adaptive step or the reference"
        );
    }
    if v.integrator == Some(Integrator::PreIntegrated) {
        bail!("--distributed integrates by the rectangle rule or refinement, not pre-integration");
    }
    if v.shadows.on() || v.ao.on() {
        bail!(
            "--distributed renders without --shadows and --ao: a brick's light comes through the bricks between it and the light, and its occlusion from its neighbours' voxels (docs/lighting.md)"
        );
    }
    Ok(())
}

/// What a rank holds: its brick's box and the box of voxels it reads for it.
struct Share {
    owned: [[usize; 2]; 3],
    start: [usize; 3],
    end: [usize; 3],
}

impl Share {
    fn dims(&self) -> [usize; 3] {
        [0, 1, 2].map(|a| self.end[a] - self.start[a])
    }
}

/// Runs `vge render --distributed` on this rank.
pub fn run(a: &Args) -> Result<()> {
    let mpi = Mpi::init(std::time::Duration::from_secs_f64(a.rank_timeout))?;
    let (rank, n) = (mpi.rank(), mpi.size());
    mpi.agree(argv_hash(), "were started with other options")?;
    mpi.check(refuse(a))?;
    let frames = a.turntable.unwrap_or(1);
    mpi.check(outputs(a, rank, frames))?;
    let scene = mpi.check(a.options.scene.as_deref().map(Scene::read).transpose())?;
    let path = mpi.check(match &a.path {
        Some(p) => Ok(p.clone()),
        None => crate::input::default_volume_path(),
    })?;
    let opts = mpi.check(a.load.options())?;
    let (whole, dtype) = mpi.check(header(&path, &opts))?;
    let factors = mpi.check(rounds(a.compositing, a.radix, n))?;
    let step = match &scene {
        Some(s) => s.step * a.options.step,
        None => a.options.step * whole.min_spacing(),
    };
    let ghost = ghost_layers(&whole, step);
    let tree_factors: Vec<usize> = factors.iter().rev().copied().collect();
    let tree = mpi.check(
        KdTree::new(whole.dims, &tree_factors, 2)
            .map_err(|e| anyhow!("--distributed over {n} ranks: {e}")),
    )?;
    let b = tree.boxes()[rank];
    let share = Share {
        owned: b,
        start: [0, 1, 2].map(|x| b[x][0].saturating_sub(ghost[x])),
        end: [0, 1, 2].map(|x| (b[x][1] + 1 + ghost[x]).min(whole.dims[x])),
    };
    mpi.check(budget(a, &share, dtype, rank))?;
    let t_read = Instant::now();
    let region = Region {
        lo: share.start,
        hi: share.end,
    };
    let loaded = mpi.check(
        vge_io::load(
            &path,
            &LoadOptions {
                region: Some(region),
                ..opts
            },
        )
        .map_err(anyhow::Error::from),
    )?;
    let read_ms = t_read.elapsed().as_secs_f64() * 1e3;
    let vol = loaded.volume;
    let facts = facts(&mpi, &vol, &share, whole.clone());
    let plan = mpi.check(a.options.plan(&facts, scene.as_ref(), frames))?;
    let brick = Brick {
        whole: whole.clone(),
        range: facts.stats.range,
        start: share.start,
        owned: share.owned,
        within: None,
    };
    let t_build = Instant::now();
    let renderer = Renderer::for_brick(&vol, brick, a.options.layout);
    drop(vol);
    let prep = renderer.prepare(&plan.tf, &plan.settings);
    let build_ms = t_build.elapsed().as_secs_f64() * 1e3;
    let cameras = mpi.check(a.cameras(&plan.cameras))?;
    let s = &plan.settings;
    let (w, h) = (plan.width, plan.height);
    let mut images = Vec::new();
    let mut shown = s.clone();
    let (mut render_ms, mut composite_ms, mut front_ms) = (0.0, 0.0, 0.0);
    let mut traffic = schedule::Traffic::default();
    let mut counts = vge_render::Counts::default();
    let behind = a.termination == Termination::Global && s.mode == Mode::Composite && n > 1;
    for cam in &cameras {
        let order = tree.visibility_order(&whole, cam);
        let (frame, waited, sent) = render_parts(
            (&mpi, behind),
            (&renderer, &prep, s),
            (&tree, &whole, ghost),
            cam,
            (&order, (w, h)),
        );
        front_ms += waited;
        traffic.bytes_sent += sent;
        render_ms += frame.stats.ms;
        counts += frame.stats.counts;
        let t = Instant::now();
        let (parts, tr) = schedule::composite(
            &mpi,
            frame.parts,
            &order,
            &factors,
            (s.mode, s.termination()),
        );
        composite_ms += t.elapsed().as_secs_f64() * 1e3;
        traffic.bytes_sent += tr.bytes_sent;
        traffic.rounds += tr.rounds;
        if let Some(parts) = parts {
            let (image, window) = renderer.finish(&prep, &shown, &parts, w, h);
            shown.window = shown.window.keeping(window);
            images.push(image);
        }
    }
    let mine = [
        read_ms,
        build_ms,
        render_ms,
        composite_ms,
        traffic.bytes_sent as f64,
        counts.samples as f64,
        counts.visits as f64,
        peak_rss().unwrap_or(0) as f64,
        share.dims().iter().product::<usize>() as f64,
        front_ms,
    ];
    let all = mpi.gather_all(&mine);
    let write = || super::super::write_frames(a, &images);
    mpi.check(if rank == 0 { write() } else { Ok(()) })?;
    if rank == 0 {
        report(a, &plan, &tree, &factors, &all, (w, h, images.len()));
    }
    Ok(())
}

/// This rank's parts of a frame. With `behind` (`--termination global` in compositing mode,
/// so its rays stop and refine as one process's; projections and the iso-surface composite
/// exactly without it) they are rendered behind the ranks in front of it: it waits for the opacity of the ranks in front that overlap it on screen
/// (`schedule::Depth`), renders with the transmittance they leave, and sends its own opacity
/// to the ranks behind. The parts, the milliseconds spent waiting (and placing the bricks on
/// screen), and the bytes sent.
fn render_parts(
    (mpi, behind): (&Mpi, bool),
    (renderer, prep, s): (&Renderer, &vge_render::Prepared, &vge_render::Settings),
    (tree, whole, ghost): (&KdTree, &vge_volume::Geometry, [usize; 3]),
    cam: &vge_render::Camera,
    (order, (w, h)): (&[usize], (usize, usize)),
) -> (vge_render::PartFrame, f64, u64) {
    if !behind {
        return (renderer.render_parts(prep, cam, w, h, s), 0.0, 0);
    }
    let t = Instant::now();
    let feet: Vec<_> = tree
        .boxes()
        .iter()
        .map(|b| footprint(whole, cam, (w, h), *b, ghost))
        .collect();
    let depth = schedule::Depth::new(mpi.rank(), order, &feet);
    let front = depth.receive(mpi, (w, h));
    let waited = t.elapsed().as_secs_f64() * 1e3;
    let frame = renderer.render_parts_behind(prep, cam, w, h, s, Some(&front));
    let sent = depth.send(mpi, &frame.parts, w);
    (frame, waited, sent)
}

/// The whole volume's geometry and type, from its header (a one-voxel region read).
fn header(
    path: &std::path::Path,
    opts: &LoadOptions,
) -> Result<(vge_volume::Geometry, vge_volume::DType)> {
    let head = vge_io::probe(path, opts)?;
    Ok((head.geometry, head.dtype))
}

/// The outputs rank 0 writes, checked before anything is read.
fn outputs(a: &Args, rank: usize, frames: usize) -> Result<()> {
    if a.turntable == Some(0) {
        bail!("--turntable needs at least 1 frame");
    }
    if rank != 0 {
        return Ok(());
    }
    check_output(&a.out, Kind::Png)?;
    if let Some(f) = &a.out_float {
        check_output(f, Kind::Pfm)?;
    }
    if frames > 1 {
        for i in 0..frames {
            check_output(&numbered(&a.out, i), Kind::Png)?;
        }
    }
    Ok(())
}

/// This rank's memory against `--max-memory`: its brick's voxels as read and the renderer
/// built from them (grid, maps), before the brick is read.
fn budget(a: &Args, share: &Share, dtype: vge_volume::DType, rank: usize) -> Result<()> {
    let Some(limit) = a.options.max_memory else {
        return Ok(());
    };
    let dims = share.dims();
    let voxels = dims.iter().map(|&d| d as u64).product::<u64>();
    let need = vge_render::memory_estimate(dims, dtype) + voxels * dtype.size() as u64;
    if need > limit {
        bail!(
            "rank {rank}'s brick ({}x{}x{} voxels with its ghost layers) needs about {:.2} GB, more than --max-memory {:.2} GB: start more ranks",
            dims[0],
            dims[1],
            dims[2],
            need as f64 / 1e9,
            limit as f64 / 1e9
        );
    }
    Ok(())
}

/// The whole volume's facts from the ranks' bricks: the range of all the voxels read, the
/// histograms of each brick's own box (each voxel counted once), summed.
fn facts(mpi: &Mpi, vol: &vge_volume::Volume, s: &Share, whole: vge_volume::Geometry) -> Facts {
    let range = mpi.range(vol.range());
    // The voxels a brick owns: its box's low corners, and the volume's last voxel where the
    // box reaches the volume's far face.
    let lo = [0, 1, 2].map(|a| s.owned[a][0] - s.start[a]);
    let hi = [0, 1, 2].map(|a| {
        let end = if s.owned[a][1] + 1 >= whole.dims[a] {
            whole.dims[a]
        } else {
            s.owned[a][1]
        };
        end - s.start[a]
    });
    let own = vol.region(lo, hi.map(|x| x.max(1)));
    let hist = |bins: usize| {
        let mut h = match &own {
            Some(v) => v.histogram_over(range, bins),
            None => vge_volume::Histogram {
                min: range.0,
                max: range.1,
                counts: vec![0; bins],
            },
        };
        h.counts = mpi.sum(&h.counts);
        h
    };
    let non_finite = mpi.sum(&[own.as_ref().map_or(0, |v| v.non_finite() as u64)])[0];
    Facts {
        geometry: whole,
        stats: VolumeStats {
            range,
            histogram: hist(256),
            units: vol.meta.units.clone(),
        },
        non_finite: non_finite as usize,
    }
}

/// Rank 0's report: the summary line, or with `--json` the statistics summed over the ranks
/// and each rank's times, bytes sent and peak memory.
fn report(
    a: &Args,
    plan: &crate::job::Plan,
    tree: &KdTree,
    factors: &[usize],
    all: &[Vec<f64>],
    (w, h, frames): (usize, usize, usize),
) {
    let sum = |i: usize| all.iter().map(|r| r[i]).sum::<f64>();
    let max = |i: usize| all.iter().map(|r| r[i]).fold(0.0, f64::max);
    if a.json {
        let ranks: Vec<_> = all
            .iter()
            .enumerate()
            .map(|(i, r)| {
                json!({
                    "rank": i,
                    "brick": tree.boxes()[i],
                    "voxels_held": r[8],
                    "read_ms": r[0],
                    "build_ms": r[1],
                    "render_ms": r[2],
                    "composite_ms": r[3],
                    "front_wait_ms": r[9],
                    "bytes_sent": r[4],
                    "samples": r[5],
                    "peak_rss": r[7],
                })
            })
            .collect();
        let j = json!({
            "distributed": true,
            "ranks": all.len(),
            "compositing": a.compositing.name(),
            "termination": match a.termination {
                Termination::Global => "global",
                Termination::Local => "local",
            },
            "rounds": factors,
            "width": w,
            "height": h,
            "frames": frames,
            "tf": plan.tf_name,
            "mode": plan.settings.mode.to_string(),
            "integrator": plan.settings.integrator.name(),
            "accel": plan.settings.accel.name(),
            "samples": sum(5),
            "visits": sum(6),
            "render_ms_max": max(2),
            "composite_ms_max": max(3),
            "bytes_sent": sum(4),
            "peak_rss_max": max(7),
            "per_rank": ranks,
        });
        println!("{j}");
    } else {
        eprintln!(
            "wrote {} ({w}x{h}, {frames} frame{}) from {} ranks ({} compositing, rounds {factors:?}): render {:.0} ms, composite {:.0} ms (slowest rank), {:.1} MB sent, TF {}",
            a.out.display(),
            if frames > 1 { "s" } else { "" },
            all.len(),
            a.compositing.name(),
            max(2),
            max(3),
            sum(4) / 1e6,
            plan.tf_name
        );
    }
}
