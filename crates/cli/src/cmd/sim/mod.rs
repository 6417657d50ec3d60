//! `vge sim`: the VGE pipeline, cycle by cycle, on the renderer's own walk of a frame: cycles,
//! efficiency, frame rate at the clock, samples, page hits, queue occupancy, stall causes; sweeps
//! of one parameter (or of the TF classes) with PNG plots.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use rayon::prelude::*;
use serde_json::{Value, json};
use vge_render::{Accel, FrameTrace, Image, Mode, Projection};
use vge_sim::{Config, MemLayout, Refill, Report, Sort, simulate};

use crate::cmd::render::{Job, ViewArgs};
use crate::input::LoadArgs;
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
    pub view: ViewArgs,
    #[command(flatten)]
    pub load: LoadArgs,
}

/// Every pipeline parameter (defaults: docs/vge-sim.md).
#[derive(clap::Args, Default)]
pub struct HwArgs {
    /// Clock, MHz [default: 100, the paper's 10 ns].
    #[arg(long, help_heading = "Pipeline")]
    pub clock_mhz: Option<f64>,
    /// Rays the queue holds [default: 64, one 8x8 bundle].
    #[arg(long, help_heading = "Pipeline")]
    pub queue: Option<usize>,
    /// Rays per bundle edge [default: 8].
    #[arg(long, help_heading = "Pipeline")]
    pub bundle: Option<usize>,
    /// When rays enter: strict (the next bundles once the queue is empty) or watermark (as soon
    /// as fewer than --watermark rays are queued) [default: strict].
    #[arg(long, value_parser = ["strict", "watermark"], help_heading = "Pipeline")]
    pub refill: Option<String>,
    /// Occupancy below which watermark refill lets rays in [default: 32].
    #[arg(long, help_heading = "Pipeline")]
    pub watermark: Option<usize>,
    /// Issue order: depth (nearest the viewer first, the paper's re-sorting) or fifo
    /// [default: depth].
    #[arg(long, value_parser = ["depth", "fifo"], help_heading = "Pipeline")]
    pub sort: Option<String>,
    /// Ready rays the address stage may try, nearest first, when the first one's memory banks
    /// are busy opening a row [default: 1: strictly in order, the head ray blocks].
    #[arg(long, help_heading = "Pipeline")]
    pub lookahead: Option<usize>,
    /// Cycles to pop a ray and generate its address [default: 1].
    #[arg(long, help_heading = "Pipeline")]
    pub address: Option<u32>,
    /// Memory latency of a cube read when every row is open, cycles [default: 4]. A miss costs
    /// --mem-miss (by default this plus 6).
    #[arg(long, help_heading = "Pipeline")]
    pub mem_latency: Option<u32>,
    /// Memory latency when a row must be opened, cycles [default: 10].
    #[arg(long, help_heading = "Pipeline")]
    pub mem_miss: Option<u32>,
    /// Banks (open rows) per voxel memory [default: 4].
    #[arg(long, help_heading = "Pipeline")]
    pub banks: Option<usize>,
    /// Edge of the brick of half-resolution voxels one row holds, a power of two [default: 8].
    #[arg(long, help_heading = "Pipeline")]
    pub row_brick: Option<usize>,
    /// Row layout: bricked or linear [default: bricked].
    #[arg(long, value_parser = ["bricked", "linear"], help_heading = "Pipeline")]
    pub mem_layout: Option<String>,
    /// Cycles to update a ray's position and test its bounds [default: 2].
    #[arg(long, help_heading = "Pipeline")]
    pub update: Option<u32>,
    /// Back-end latencies, cycles: interpolation [default: 3].
    #[arg(long, help_heading = "Pipeline")]
    pub interpolate: Option<u32>,
    /// Gradient [default: 3].
    #[arg(long, help_heading = "Pipeline")]
    pub gradient: Option<u32>,
    /// Classification [default: 1].
    #[arg(long, help_heading = "Pipeline")]
    pub classify: Option<u32>,
    /// Shading [default: 4].
    #[arg(long, help_heading = "Pipeline")]
    pub shade: Option<u32>,
    /// Compositing [default: 2].
    #[arg(long, help_heading = "Pipeline")]
    pub composite: Option<u32>,
}

impl HwArgs {
    /// `base` with the given options applied.
    fn apply(&self, mut c: Config) -> Config {
        macro_rules! set {
            ($($f:ident),*) => { $( if let Some(v) = self.$f { c.$f = v; } )* };
        }
        set!(
            clock_mhz,
            queue,
            bundle,
            watermark,
            lookahead,
            address,
            mem_miss,
            banks,
            row_brick,
            update,
            interpolate,
            gradient,
            classify,
            shade,
            composite
        );
        if let Some(l) = self.mem_latency {
            if self.mem_miss.is_none() {
                c.mem_miss = l + c.mem_miss.saturating_sub(c.mem_hit);
            }
            c.mem_hit = l;
        }
        if let Some(r) = &self.refill {
            c.refill = if r == "strict" {
                Refill::Strict
            } else {
                Refill::Watermark
            };
        }
        if let Some(s) = &self.sort {
            c.sort = if s == "depth" {
                Sort::Depth
            } else {
                Sort::Fifo
            };
        }
        if let Some(l) = &self.mem_layout {
            c.layout = if l == "bricked" {
                MemLayout::Bricked
            } else {
                MemLayout::Linear
            };
        }
        // A queue smaller than the default watermark lowers the watermark with it.
        if self.watermark.is_none() && c.watermark > c.queue {
            c.watermark = c.queue;
        }
        c
    }
}

/// The pipeline configuration: defaults, then the TOML file, then the command line.
pub fn config(path: Option<&Path>, hw: &HwArgs) -> Result<Config> {
    let base = match path {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            let c: Config = toml::from_str(&text)
                .map_err(|e| anyhow::anyhow!("{}: {}", p.display(), e.to_string().trim_end()))?;
            c
        }
        None => Config::default(),
    };
    let c = hw.apply(base);
    c.validate()
        .map_err(|e| anyhow::anyhow!("invalid pipeline parameter: {e}"))?;
    Ok(c)
}

/// Refuses, before any work, to replace files in `dir` that vge sim did not write: an image
/// that does not decode, or a JSON file that is not a vge sim report.
fn check_outputs(dir: &Path, names: &[&str]) -> Result<()> {
    for n in names {
        let p = dir.join(n);
        if n.ends_with(".png") {
            crate::cmd::render::check_output(&p)?;
        } else if p.exists() {
            let ours = std::fs::read_to_string(&p)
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
    let s = &job.settings;
    if s.mode != Mode::Composite || s.reference {
        bail!("vge sim models compositing: use --mode composite without --reference");
    }
    let (prep, _) = job.prepare(no_cache);
    Ok(job
        .renderer
        .trace(&prep, &job.cameras[0], job.width, job.height, s))
}

/// Runs `vge sim`.
pub fn run(a: Args) -> Result<()> {
    let cfg = config(a.config.as_deref(), &a.hw)?;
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
    let mut job = a.view.job(a.path.as_deref(), &a.load, 1)?;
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
    o.insert("tf".into(), json!(job.tf_name));
    o.insert("accel".into(), json!(accel_name(job.settings.accel)));
    o.insert("width".into(), json!(job.width));
    o.insert("height".into(), json!(job.height));
    o.insert(
        "projection".into(),
        json!(match job.cameras[0].projection {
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

fn accel_name(a: Accel) -> &'static str {
    match a {
        Accel::None => "none",
        Accel::Leap => "leap",
        Accel::LeapErt => "leap+ert",
        Accel::Adaptive => "adaptive",
    }
}

fn single(a: &Args, job: &Job, cfg: &Config) -> Result<()> {
    let t = trace(job, a.view.no_cache)?;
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
    let clock = cfg.clock_mhz * 1e6;
    let s = r.stalls;
    let pct = |x: u64| 100.0 * x as f64 / r.cycles.max(1) as f64;
    println!(
        "{}x{} {}, {}, queue {} ({:?} refill, {:?} order), memory {}/{} cycles (hit/miss), loop {} cycles",
        job.width,
        job.height,
        job.tf_name,
        accel_name(job.settings.accel),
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
    let _ = clock;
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

/// The values of a sweep from LO to HI: every integer for short ranges, else powers of two
/// (with the ends).
fn sweep_values(lo: f64, hi: f64, integer: bool) -> Vec<f64> {
    if !integer {
        let n = 8;
        return (0..=n)
            .map(|i| lo + (hi - lo) * i as f64 / n as f64)
            .collect();
    }
    let (lo, hi) = (lo.round() as u64, hi.round() as u64);
    if hi - lo <= 16 {
        return (lo..=hi).map(|v| v as f64).collect();
    }
    let mut v = vec![lo];
    let mut p = lo.next_power_of_two();
    if p == lo {
        p *= 2;
    }
    while p < hi {
        v.push(p);
        p *= 2;
    }
    v.push(hi);
    v.into_iter().map(|x| x as f64).collect()
}

/// Parses NAME=LO..HI.
fn parse_sweep(spec: &str) -> Result<(String, f64, f64)> {
    let err = || anyhow::anyhow!("--sweep {spec}: expected NAME=LO..HI (e.g. queue=1..256) or tf");
    let (name, range) = spec.split_once('=').ok_or_else(err)?;
    let (lo, hi) = range.split_once("..").ok_or_else(err)?;
    let lo: f64 = lo.trim().parse().map_err(|_| err())?;
    let hi: f64 = hi.trim().parse().map_err(|_| err())?;
    if !(lo.is_finite() && hi.is_finite() && lo <= hi && lo >= 0.0) {
        bail!("--sweep {spec}: need 0 <= LO <= HI");
    }
    Ok((name.trim().replace('-', "_"), lo, hi))
}

/// `c` with parameter `name` set to `v`.
fn with(c: &Config, name: &str, v: f64) -> Result<Config> {
    let mut c = c.clone();
    let u = v.round() as u32;
    match name {
        "queue" => c.queue = u as usize,
        "watermark" => c.watermark = u as usize,
        "banks" => c.banks = u as usize,
        "row_brick" => c.row_brick = u as usize,
        "address" => c.address = u,
        "update" => c.update = u,
        "mem_latency" | "mem_hit" => {
            c.mem_miss = u + c.mem_miss - c.mem_hit;
            c.mem_hit = u;
        }
        "mem_miss" => c.mem_miss = u,
        "clock_mhz" => c.clock_mhz = v,
        _ => bail!(
            "--sweep {name}: not a sweepable parameter (queue, mem-latency, mem-miss, banks, row-brick, watermark, address, update, clock-mhz)"
        ),
    }
    if name == "queue" && c.watermark > c.queue {
        c.watermark = c.queue;
    }
    c.validate()
        .map_err(|e| anyhow::anyhow!("--sweep {name}={v}: invalid pipeline parameter: {e}"))?;
    Ok(c)
}

fn progress(n: usize) -> indicatif::ProgressBar {
    let pb = indicatif::ProgressBar::with_draw_target(
        Some(n as u64),
        indicatif::ProgressDrawTarget::stderr(),
    );
    pb.set_style(
        indicatif::ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} {elapsed}")
            .expect("template")
            .progress_chars("=> "),
    );
    pb
}

const COLORS: [[f32; 3]; 6] = [
    [0.85, 0.2, 0.1],
    [0.1, 0.35, 0.85],
    [0.2, 0.65, 0.2],
    [0.6, 0.3, 0.7],
    [0.9, 0.6, 0.1],
    [0.3, 0.3, 0.3],
];

fn sweep(a: &Args, job: &Job, cfg: &Config, spec: &str) -> Result<()> {
    let (name, lo, hi) = parse_sweep(spec)?;
    let xs = sweep_values(lo, hi, name != "clock_mhz");
    // The queue sweep draws one curve per memory latency; the others one curve.
    let curves: Vec<(String, Config)> = if name == "queue" {
        if a.latencies.is_empty() {
            bail!("--latencies: give at least one");
        }
        a.latencies
            .iter()
            .map(|&l| {
                Ok((
                    format!("MEMORY {l} CYCLES"),
                    with(cfg, "mem_latency", l as f64)?,
                ))
            })
            .collect::<Result<_>>()?
    } else {
        vec![(format!("QUEUE {}", cfg.queue), cfg.clone())]
    };
    let mut runs = Vec::new();
    for (ci, (_, base)) in curves.iter().enumerate() {
        for &x in &xs {
            runs.push((ci, x, with(base, &name, x)?));
        }
    }
    let t = trace(job, a.view.no_cache)?;
    let pb = progress(runs.len());
    pb.set_message(format!("sweeping {name}"));
    let reports: Vec<(usize, f64, Config, Report)> = runs
        .into_par_iter()
        .map(|(ci, x, c)| {
            let r = simulate(&t, &c);
            pb.inc(1);
            (ci, x, c, r)
        })
        .collect();
    pb.finish_and_clear();
    let points: Vec<Value> = reports
        .iter()
        .map(|(ci, x, c, r)| {
            json!({
                "curve": curves[*ci].0,
                name.as_str(): if name == "clock_mhz" { json!(x) } else { json!(x.round() as u64) },
                "loop_latency": c.loop_latency(),
                "efficiency": r.efficiency, "fps": r.fps, "cycles": r.cycles,
                "page_hit_rate": r.page_hit_rate, "samples": r.samples,
                "samples_per_voxel": r.samples_per_voxel, "stalls": r.stalls,
            })
        })
        .collect();
    let out = json!({
        "sweep": name, "tf": job.tf_name, "accel": accel_name(job.settings.accel),
        "width": job.width, "height": job.height, "config": config_json(cfg), "points": points,
    });
    if let Some(dir) = &a.out {
        let series = curves
            .iter()
            .enumerate()
            .map(|(ci, (label, _))| Series {
                name: label.clone(),
                color: COLORS[ci % COLORS.len()],
                points: reports
                    .iter()
                    .filter(|r| r.0 == ci)
                    .map(|r| (r.1, r.3.efficiency * 100.0))
                    .collect(),
            })
            .collect();
        let upper = name.to_uppercase().replace('_', " ");
        let plot = Plot {
            title: format!(
                "PIPELINE EFFICIENCY AGAINST {upper} ({}, ROW MISS +{})",
                job.tf_name.to_uppercase(),
                cfg.mem_miss - cfg.mem_hit
            ),
            x_label: upper.clone(),
            y_label: "EFFICIENCY (%)".into(),
            series,
            log_x: name == "queue" && xs.len() > 2 && lo >= 1.0,
            ..Plot::default()
        };
        let stem = format!("sweep-{}", name.replace('_', "-"));
        plot.draw(900, 600)
            .write_png(&dir.join(format!("{stem}.png")))?;
        write_json(&dir.join(format!("{stem}.json")), &out)?;
    }
    if a.json {
        println!("{out}");
    } else {
        println!(
            "{:<22} {:>10} {:>8} {:>11} {:>9} {:>9}",
            "curve", name, "loop", "efficiency", "Hz", "page hits"
        );
        for (ci, x, c, r) in &reports {
            println!(
                "{:<22} {:>10} {:>8} {:>10.1}% {:>9.1} {:>8.1}%",
                curves[*ci].0.to_lowercase(),
                x,
                c.loop_latency(),
                r.efficiency * 100.0,
                r.fps,
                r.page_hit_rate * 100.0
            );
        }
    }
    Ok(())
}

/// Frame rate per TF class with and without adaptive sampling.
fn sweep_tf(a: &Args, job: &mut Job, cfg: &Config) -> Result<()> {
    if a.view.transfer.given() {
        bail!(
            "--sweep tf runs the opaque, semi and transparent presets itself: drop --tf / --preset"
        );
    }
    let classes = ["opaque", "semi", "transparent"];
    let modes = [Accel::LeapErt, Accel::Adaptive];
    let pb = progress(classes.len() * modes.len());
    pb.set_message("TF classes");
    let mut rows = Vec::new();
    for (xi, class) in classes.iter().enumerate() {
        let (tf, name) = crate::cmd::render::resolve_tf(Some(class), None, &job.loaded.volume)?;
        (job.tf, job.tf_name) = (tf, name);
        for &accel in &modes {
            job.settings.accel = accel;
            let t = trace(job, a.view.no_cache)?;
            let r = simulate(&t, cfg);
            pb.inc(1);
            rows.push((xi, *class, accel, r));
        }
    }
    pb.finish_and_clear();
    let points: Vec<Value> = rows
        .iter()
        .map(|(_, class, accel, r)| {
            json!({
                "tf": class, "accel": accel_name(*accel), "fps": r.fps,
                "efficiency": r.efficiency, "cycles": r.cycles, "samples": r.samples,
                "samples_per_voxel": r.samples_per_voxel, "issued": r.issued,
                "leaps": r.leaps, "squashed": r.squashed,
                "reads_per_voxel": r.issued as f64 / r.voxels.max(1) as f64,
                "page_hit_rate": r.page_hit_rate, "stalls": r.stalls,
            })
        })
        .collect();
    let out = json!({
        "sweep": "tf", "width": job.width, "height": job.height,
        "config": config_json(cfg), "points": points,
    });
    if let Some(dir) = &a.out {
        let series = modes
            .iter()
            .enumerate()
            .map(|(mi, m)| Series {
                name: accel_name(*m).to_uppercase(),
                color: COLORS[mi],
                points: rows
                    .iter()
                    .filter(|r| r.2 == *m)
                    .map(|r| (r.0 as f64, r.3.fps))
                    .collect(),
            })
            .collect();
        let plot = Plot {
            title: "SIMULATED FRAME RATE PER TF CLASS".into(),
            x_label: "TRANSFER FUNCTION".into(),
            y_label: format!("FRAMES PER SECOND AT {} MHZ", cfg.clock_mhz),
            series,
            bars: true,
            x_names: classes
                .iter()
                .enumerate()
                .map(|(i, c)| (i as f64, c.to_uppercase()))
                .collect(),
            ..Plot::default()
        };
        plot.draw(900, 600).write_png(&dir.join("sweep-tf.png"))?;
        write_json(&dir.join("sweep-tf.json"), &out)?;
    }
    if a.json {
        println!("{out}");
    } else {
        println!(
            "{:<12} {:<9} {:>9} {:>11} {:>10} {:>8} {:>9}",
            "tf", "accel", "Hz", "efficiency", "samples %", "reads %", "page hits"
        );
        for (_, class, accel, r) in &rows {
            println!(
                "{:<12} {:<9} {:>9.1} {:>10.1}% {:>9.2}% {:>7.2}% {:>8.1}%",
                class,
                accel_name(*accel),
                r.fps,
                r.efficiency * 100.0,
                r.samples_per_voxel * 100.0,
                100.0 * r.issued as f64 / r.voxels.max(1) as f64,
                r.page_hit_rate * 100.0
            );
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sweeps_parse_and_step_by_powers_of_two() {
        assert_eq!(
            parse_sweep("queue=1..256").unwrap(),
            ("queue".into(), 1.0, 256.0)
        );
        assert_eq!(parse_sweep("mem-latency=2..40").unwrap().0, "mem_latency");
        assert!(parse_sweep("queue=5").is_err());
        assert!(parse_sweep("queue=9..3").is_err());
        assert_eq!(
            sweep_values(1.0, 256.0, true),
            [1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0, 256.0]
        );
        assert_eq!(sweep_values(3.0, 6.0, true), [3.0, 4.0, 5.0, 6.0]);
        assert!(with(&Config::default(), "queue", 0.0).is_err());
        assert!(with(&Config::default(), "colour", 1.0).is_err());
        let c = with(&Config::default(), "mem_latency", 20.0).unwrap();
        assert_eq!((c.mem_hit, c.mem_miss), (20, 26));
    }

    #[test]
    fn the_command_line_overrides_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("vge.toml");
        std::fs::write(&p, "queue = 16\nmem_miss = 30\n").unwrap();
        let hw = HwArgs {
            queue: Some(32),
            ..HwArgs::default()
        };
        let c = config(Some(&p), &hw).unwrap();
        assert_eq!((c.queue, c.mem_miss, c.watermark), (32, 30, 32));
        std::fs::write(&p, "queue = 16\nqueue_size = 3\n").unwrap();
        let e = config(Some(&p), &HwArgs::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("vge.toml") && e.contains("queue_size"), "{e}");
        let zero = HwArgs {
            clock_mhz: Some(0.0),
            ..HwArgs::default()
        };
        let e = config(None, &zero).unwrap_err().to_string();
        assert!(e.contains("clock_mhz"), "{e}");
    }
}
