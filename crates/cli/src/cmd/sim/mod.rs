//! `vge sim`: the VGE pipeline, cycle by cycle, on the renderer's own walk of a frame: cycles,
//! efficiency, frame rate at the clock, samples, page hits, queue occupancy, stall causes; sweeps
//! of one parameter (or of the TF classes) with PNG plots.

use std::path::{Path, PathBuf};
use std::time::Instant;

mod pipeline;
mod sweep;

use anyhow::{Context, Result, bail};
use serde_json::{Value, json};
use vge_render::{FrameTrace, Image, Mode, Projection};
use vge_sim::{Config, Report, simulate};

pub use self::pipeline::{HwArgs, config};
use self::sweep::{parse_sweep, sweep, sweep_tf};
use crate::args::SceneArgs;
use crate::input::LoadArgs;
use crate::job::Job;
use crate::plot::{Plot, Series};

/// Arguments of `vge sim`.
#[derive(clap::Args)]
pub struct Args {
    /// The volume. Default: the embedded engine (the paper's 256x256x128 volume).
    pub path: Option<PathBuf>,
    /// Pipeline parameters from a TOML file (keys as the long options with `_` for `-`, e.g.
    /// `queue = 32`, `mem_hit = 4`; unknown keys are errors). The command line overrides it.
    #[arg(long, value_name = "FILE", help_heading = "Pipeline")]
    pub config: Option<PathBuf>,
    #[command(flatten)]
    pub hw: HwArgs,
    /// Print one JSON object (with a sweep: its points).
    #[arg(long)]
    pub json: bool,
    /// Sweep one parameter: NAME=LO..HI (queue, mem-latency, mem-miss, banks, row-brick,
    /// watermark, address, update, clock-mhz), or `tf` (the opaque, semi-transparent and
    /// transparent TF classes, with and without adaptive sampling). Plots go to --out.
    #[arg(long, value_name = "NAME=LO..HI|tf")]
    pub sweep: Option<String>,
    /// Memory latencies (row hits, cycles) of the curves of `--sweep queue=...`.
    #[arg(long, value_delimiter = ',', default_value = "2,4,8,16")]
    pub latencies: Vec<u32>,
    /// Where to write the report (sim.json), the simulated image (sim.png), the occupancy plot
    /// and sweep plots. Existing files of those names are replaced.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    // The frame's options (scene, camera, settings).
    pub options: SceneArgs,
    #[command(flatten)]
    pub load: LoadArgs,
}

/// Refuses, before any work, to replace files in `dir` that vge sim did not write: an image
/// that does not decode, or a JSON file that is not a vge sim report.
fn check_outputs(dir: &Path, names: &[&str]) -> Result<()> {
    for n in names {
        let p = dir.join(n);
        if n.ends_with(".png") {
            crate::output::check_output(&p, crate::output::Kind::Png)?;
        } else if p.exists() {
            let ours = vge_volume::read_text(&p)
                .ok()
                .and_then(|t| serde_json::from_str::<Value>(&t).ok())
                .is_some_and(|v| v.get("cycles").is_some() || v.get("sweep").is_some());
            if !ours {
                bail!(
                    "{}: exists and is not a vge sim report; vge will not overwrite it (choose another --out)",
                    p.display()
                );
            }
        }
    }
    Ok(())
}

/// Writes `v` as pretty JSON, atomically.
fn write_json(path: &Path, v: &Value) -> Result<()> {
    vge_render::write_file(path, (serde_json::to_string_pretty(v)? + "\n").as_bytes())
        .with_context(|| format!("writing {}", path.display()))
}

/// Records the job's frame for the simulator.
fn trace(job: &Job, no_cache: bool) -> Result<FrameTrace> {
    let s = &job.plan.settings;
    if s.mode != Mode::Composite || s.reference {
        bail!("vge sim models compositing: use --mode composite without --reference");
    }
    if s.integrator == vge_render::Integrator::Refined {
        bail!(
            "vge sim models the paper's pipeline, which does not refine: use --integrator rectangle or preintegrated"
        );
    }
    let (prep, _) = job.prepare(no_cache);
    Ok(job.renderer.trace(
        &prep,
        &job.plan.cameras[0],
        job.plan.width,
        job.plan.height,
        s,
    ))
}

/// Runs `vge sim`.
pub fn run(mut a: Args) -> Result<()> {
    let cfg = config(a.config.as_deref(), &a.hw)?;
    // The pipeline composites by the rectangle rule unless told otherwise.
    a.options
        .integrator
        .get_or_insert(vge_render::Integrator::Rectangle);
    if let Some(dir) = &a.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let stem = match a.sweep.as_deref() {
            None => None,
            Some("tf") => Some("sweep-tf".to_string()),
            Some(spec) => Some(format!("sweep-{}", parse_sweep(spec)?.0.replace('_', "-"))),
        };
        match stem {
            None => check_outputs(dir, &["sim.json", "sim.png", "occupancy.png"])?,
            Some(s) => check_outputs(dir, &[&format!("{s}.json"), &format!("{s}.png")])?,
        }
    }
    let mut job = a.options.job_keyed(a.path.as_deref(), &a.load, 1, true)?;
    match a.sweep.as_deref() {
        None => single(&a, &job, &cfg),
        Some("tf") => sweep_tf(&a, &mut job, &cfg),
        Some(spec) => sweep(&a, &job, &cfg, spec),
    }
}

/// The report as JSON, with the run's context.
fn report_json(r: &Report, cfg: &Config, job: &Job, sim_s: f64) -> Value {
    let mut v = serde_json::to_value(r).expect("report serialises");
    let o = v.as_object_mut().expect("object");
    o.insert("samples_pct".into(), json!(r.samples_per_voxel * 100.0));
    o.insert(
        "sim_cycles_per_s".into(),
        json!(r.cycles as f64 / sim_s.max(1e-9)),
    );
    o.insert("sim_seconds".into(), json!(sim_s));
    o.insert("config".into(), config_json(cfg));
    o.insert("tf".into(), json!(job.plan.tf_name));
    o.insert("accel".into(), json!(job.plan.settings.accel.name()));
    o.insert("width".into(), json!(job.plan.width));
    o.insert("height".into(), json!(job.plan.height));
    o.insert(
        "projection".into(),
        json!(match job.plan.cameras[0].projection {
            Projection::Perspective { .. } => "perspective",
            Projection::Parallel { .. } => "parallel",
        }),
    );
    v
}

fn config_json(c: &Config) -> Value {
    json!({
        "clock_mhz": c.clock_mhz, "queue": c.queue, "bundle": c.bundle,
        "refill": format!("{:?}", c.refill).to_lowercase(), "watermark": c.watermark,
        "sort": format!("{:?}", c.sort).to_lowercase(), "lookahead": c.lookahead,
        "address": c.address,
        "mem_hit": c.mem_hit, "mem_miss": c.mem_miss, "banks": c.banks,
        "row_brick": c.row_brick, "layout": format!("{:?}", c.layout).to_lowercase(),
        "update": c.update, "interpolate": c.interpolate, "gradient": c.gradient,
        "classify": c.classify, "shade": c.shade, "composite": c.composite,
        "loop_latency": c.loop_latency(),
    })
}

fn single(a: &Args, job: &Job, cfg: &Config) -> Result<()> {
    let t = trace(job, a.options.no_cache)?;
    let t0 = Instant::now();
    let r = simulate(&t, cfg);
    let sim_s = t0.elapsed().as_secs_f64();
    let v = report_json(&r, cfg, job, sim_s);
    if let Some(dir) = &a.out {
        write_json(&dir.join("sim.json"), &v)?;
        r.image.write_png(&dir.join("sim.png"))?;
        occupancy_plot(&r, cfg).write_png(&dir.join("occupancy.png"))?;
    }
    if a.json {
        println!("{v}");
        return Ok(());
    }
    let s = r.stalls;
    let pct = |x: u64| 100.0 * x as f64 / r.cycles.max(1) as f64;
    println!(
        "{}x{} {}, {}, queue {} ({:?} refill, {:?} order), memory {}/{} cycles (hit/miss), loop {} cycles",
        job.plan.width,
        job.plan.height,
        job.plan.tf_name,
        job.plan.settings.accel,
        cfg.queue,
        cfg.refill,
        cfg.sort,
        cfg.mem_hit,
        cfg.mem_miss,
        cfg.loop_latency()
    );
    println!(
        "cycles {}  efficiency {:.1}%  {:.1} Hz at {} MHz ({:.2} ms/frame)",
        r.cycles,
        r.efficiency * 100.0,
        r.fps,
        cfg.clock_mhz,
        r.frame_ms
    );
    println!(
        "samples {} ({:.2}% of {} voxels), leaps {}, squashed {}, rays {} ({} terminated)",
        r.samples,
        r.samples_per_voxel * 100.0,
        r.voxels,
        r.leaps,
        r.squashed,
        r.rays,
        r.terminated
    );
    println!(
        "page hits {:.1}%  mean queue occupancy {:.1}  stalls: bank {:.1}%, latency {:.1}%, refill {:.1}%, drain {:.1}%",
        r.page_hit_rate * 100.0,
        r.mean_occupancy,
        pct(s.bank),
        pct(s.latency),
        pct(s.refill),
        pct(s.drain)
    );
    let bound = r.samples_at_138hz;
    println!(
        "the paper's 138 Hz at {} MHz allows {} cycles per frame: at one read per clock, {:.1}% of these voxels; this frame issues {} reads ({:.1}%)",
        cfg.clock_mhz,
        bound,
        100.0 * bound as f64 / r.voxels.max(1) as f64,
        r.issued,
        100.0 * r.issued as f64 / r.voxels.max(1) as f64
    );
    println!(
        "simulated in {:.2} s ({:.1} M cycles/s)",
        sim_s,
        r.cycles as f64 / sim_s.max(1e-9) / 1e6
    );
    Ok(())
}

fn occupancy_plot(r: &Report, cfg: &Config) -> Image {
    let total: u64 = r.occupancy.iter().sum::<u64>().max(1);
    Plot {
        title: "RAY QUEUE OCCUPANCY".into(),
        x_label: "RAYS IN THE QUEUE".into(),
        y_label: "% OF CYCLES".into(),
        series: vec![Series {
            name: format!("QUEUE {}", cfg.queue),
            color: [0.1, 0.35, 0.85],
            points: r
                .occupancy
                .iter()
                .enumerate()
                .map(|(n, c)| (n as f64, 100.0 * *c as f64 / total as f64))
                .collect(),
        }],
        ..Plot::default()
    }
    .draw(900, 500)
}
