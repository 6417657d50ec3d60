//! `vge bench`: reproducible timings. `bench frame` renders a turntable (or replays a peers'
//! scene) and reports the median, min and max milliseconds per frame and samples per second.

use std::path::PathBuf;

use anyhow::{Result, bail};
use serde_json::json;

use crate::args::SceneArgs;
use crate::input::LoadArgs;
use crate::numbers::median;

/// Arguments of `vge bench`.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub what: What,
}

/// The benchmarks.
#[derive(clap::Subcommand)]
pub enum What {
    /// Time frames of a turntable (or of a --scene's camera path).
    Frame(Box<FrameArgs>),
    /// Reproduce the paper's Tables 1 and 2 and the speed/error plot (docs/paper).
    Paper(crate::cmd::paper::Args),
}

/// Arguments of `vge bench frame`.
#[derive(clap::Args)]
pub struct FrameArgs {
    /// The volume. Default: the embedded engine (or the --scene's volume).
    pub path: Option<PathBuf>,
    /// Frames to time (a turntable of this many steps; for a scene, its first N frames, repeating).
    #[arg(long, default_value_t = 36)]
    pub frames: usize,
    /// Untimed frames first.
    #[arg(long, default_value_t = 2)]
    pub warmup: usize,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    // The frame's options (scene, camera, settings).
    pub options: SceneArgs,
    #[command(flatten)]
    pub load: LoadArgs,
}

/// Runs `vge bench`.
pub fn run(a: Args) -> Result<()> {
    match a.what {
        What::Frame(f) => frame(*f),
        What::Paper(p) => crate::cmd::paper::run(p),
    }
}

fn frame(a: FrameArgs) -> Result<()> {
    if a.frames == 0 {
        bail!("--frames must be at least 1");
    }
    let job = a.options.job(a.path.as_deref(), &a.load, a.frames)?;
    let t0 = std::time::Instant::now();
    let (prep, _) = job.prepare(a.options.no_cache);
    let prepare_ms = t0.elapsed().as_secs_f64() * 1e3;
    let cams = &job.plan.cameras;
    let pb = indicatif::ProgressBar::with_draw_target(
        Some((a.warmup + a.frames) as u64),
        indicatif::ProgressDrawTarget::stderr(),
    );
    for _ in 0..a.warmup {
        job.renderer.render(
            &prep,
            &cams[0],
            job.plan.width,
            job.plan.height,
            &job.plan.settings,
        );
        pb.inc(1);
    }
    let mut ms = Vec::with_capacity(a.frames);
    let mut samples = 0u64;
    let mut visits = 0u64;
    let mut packets = vge_render::PacketWork::default();
    for i in 0..a.frames {
        let f = job.renderer.render(
            &prep,
            &cams[i % cams.len()],
            job.plan.width,
            job.plan.height,
            &job.plan.settings,
        );
        ms.push(f.stats.ms);
        samples += f.stats.counts.samples;
        visits += f.stats.counts.visits;
        packets += f.stats.packets;
        pb.inc(1);
    }
    pb.finish_and_clear();
    let total_s: f64 = ms.iter().sum::<f64>() / 1e3;
    let med = median(&ms);
    let min = ms.iter().cloned().fold(f64::INFINITY, f64::min);
    let max = ms.iter().cloned().fold(0.0, f64::max);
    let threads = rayon::current_num_threads();
    let out = json!({
        "median_ms": med,
        "min_ms": min,
        "max_ms": max,
        "frames": a.frames,
        "samples_per_s": samples as f64 / total_s,
        "samples_per_s_per_thread": samples as f64 / total_s / threads as f64,
        "visits_per_s": visits as f64 / total_s,
        "samples_per_frame": samples as f64 / a.frames as f64,
        "visits_per_frame": visits as f64 / a.frames as f64,
        "packet_rays_per_frame": packets.rays as f64 / a.frames as f64,
        // Mean live lanes per packet sample step, and lanes looking per locate step.
        "lanes_per_step": (packets.steps > 0).then(|| samples as f64 / packets.steps as f64),
        "lanes_per_locate": (packets.locates > 0).then(|| visits as f64 / packets.locates as f64),
        "prepare_ms": prepare_ms,
        "distance_ms": prep.distance_ms,
        "encode_ms": prep.encode_ms,
        "mask_ms": prep.mask_ms,
        "light_ms": prep.light_ms,
        "shadows": job.plan.settings.shading.is_some_and(|s| s.shadows),
        "ao": job.plan.settings.shading.is_some_and(|s| s.ao),
        "threads": threads,
        "width": job.plan.width,
        "height": job.plan.height,
        "tf": job.plan.tf_name,
        "accel": job.plan.settings.accel.name(),
        "integrator": job.plan.settings.integrator.name(),
        "simd": job.plan.settings.simd.name(),
        "scene": a.options.scene.as_ref().map(|p| p.display().to_string()),
    });
    if a.json {
        println!("{out}");
    } else {
        println!(
            "{} frames {}x{} on {threads} threads: median {med:.1} ms (min {min:.1}, max {max:.1}), {:.1} M samples/s, {:.0} samples/frame",
            a.frames,
            job.plan.width,
            job.plan.height,
            samples as f64 / total_s / 1e6,
            samples as f64 / a.frames as f64
        );
    }
    Ok(())
}
