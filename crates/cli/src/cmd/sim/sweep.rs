//! `vge sim --sweep`: one pipeline parameter over a range (one curve, or one per memory latency
//! for the queue), or the TF classes with and without adaptive sampling; a table, a JSON report
//! and a PNG plot of each.

use anyhow::{Result, bail};
use rayon::prelude::*;
use serde_json::{Value, json};
use vge_render::Accel;
use vge_sim::{Config, Report, simulate};

use super::{Args, config_json, trace, write_json};
use crate::job::Job;
use crate::plot::{Plot, Series};

/// The values of a sweep from LO to HI: every integer for short ranges, else powers of two
/// (with the ends).
pub(super) fn sweep_values(lo: f64, hi: f64, integer: bool) -> Vec<f64> {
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
pub(super) fn parse_sweep(spec: &str) -> Result<(String, f64, f64)> {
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

/// One curve of a parameter sweep: its legend and the configuration the parameter varies in.
type Curve = (String, Config);

/// One simulated point: the curve, the parameter's value, the configuration and its report.
type Point = (usize, f64, Config, Report);

/// Sweeps one parameter (`NAME=LO..HI`).
pub(super) fn sweep(a: &Args, job: &Job, cfg: &Config, spec: &str) -> Result<()> {
    let (name, lo, hi) = parse_sweep(spec)?;
    let xs = sweep_values(lo, hi, name != "clock_mhz");
    let curves = curves(a, cfg, &name)?;
    let mut runs = Vec::new();
    for (ci, (_, base)) in curves.iter().enumerate() {
        for &x in &xs {
            runs.push((ci, x, with(base, &name, x)?));
        }
    }
    let t = trace(job, a.options.no_cache)?;
    let pb = progress(runs.len());
    pb.set_message(format!("sweeping {name}"));
    let reports: Vec<Point> = runs
        .into_par_iter()
        .map(|(ci, x, c)| {
            let r = simulate(&t, &c);
            pb.inc(1);
            (ci, x, c, r)
        })
        .collect();
    pb.finish_and_clear();
    let out = sweep_json(&name, &curves, &reports, job, cfg);
    if let Some(dir) = &a.out {
        let log_x = name == "queue" && xs.len() > 2 && lo >= 1.0;
        let plot = sweep_plot(&name, &curves, &reports, job, cfg, log_x);
        let stem = format!("sweep-{}", name.replace('_', "-"));
        plot.draw(900, 600)
            .write_png(&dir.join(format!("{stem}.png")))?;
        write_json(&dir.join(format!("{stem}.json")), &out)?;
    }
    if a.json {
        println!("{out}");
    } else {
        print_sweep(&name, &curves, &reports);
    }
    Ok(())
}

/// The curves of a sweep: the queue sweep draws one per memory latency (`--latencies`), the
/// others one at the configured queue.
fn curves(a: &Args, cfg: &Config, name: &str) -> Result<Vec<Curve>> {
    if name != "queue" {
        return Ok(vec![(format!("QUEUE {}", cfg.queue), cfg.clone())]);
    }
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
        .collect()
}

fn sweep_json(name: &str, curves: &[Curve], reports: &[Point], job: &Job, cfg: &Config) -> Value {
    let points: Vec<Value> = reports
        .iter()
        .map(|(ci, x, c, r)| {
            json!({
                "curve": curves[*ci].0,
                name.to_string(): if name == "clock_mhz" { json!(x) } else { json!(x.round() as u64) },
                "loop_latency": c.loop_latency(),
                "efficiency": r.efficiency, "fps": r.fps, "cycles": r.cycles,
                "page_hit_rate": r.page_hit_rate, "samples": r.samples,
                "samples_per_voxel": r.samples_per_voxel, "stalls": r.stalls,
            })
        })
        .collect();
    json!({
        "sweep": name, "tf": job.plan.tf_name, "accel": job.plan.settings.accel.name(),
        "width": job.plan.width, "height": job.plan.height, "config": config_json(cfg), "points": points,
    })
}

/// Efficiency against the parameter, one line per curve.
fn sweep_plot(
    name: &str,
    curves: &[Curve],
    reports: &[Point],
    job: &Job,
    cfg: &Config,
    log_x: bool,
) -> Plot {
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
    Plot {
        title: format!(
            "PIPELINE EFFICIENCY AGAINST {upper} ({}, ROW MISS +{})",
            job.plan.tf_name.to_uppercase(),
            cfg.mem_miss - cfg.mem_hit
        ),
        x_label: upper.clone(),
        y_label: "EFFICIENCY (%)".into(),
        series,
        log_x,
        ..Plot::default()
    }
}

fn print_sweep(name: &str, curves: &[Curve], reports: &[Point]) {
    println!(
        "{:<22} {:>10} {:>8} {:>11} {:>9} {:>9}",
        "curve", name, "loop", "efficiency", "Hz", "page hits"
    );
    for (ci, x, c, r) in reports {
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

/// The TF classes of `--sweep tf`, and the accelerations each runs with.
const CLASSES: [&str; 3] = ["opaque", "semi", "transparent"];
const TF_ACCELS: [Accel; 2] = [Accel::LeapErt, Accel::Adaptive];

/// One row of the TF sweep: the class's index and name, the acceleration and the report.
type TfRow = (usize, &'static str, Accel, Report);

/// Frame rate per TF class with and without adaptive sampling.
pub(super) fn sweep_tf(a: &Args, job: &mut Job, cfg: &Config) -> Result<()> {
    if a.options.transfer.given() {
        bail!(
            "--sweep tf runs the opaque, semi and transparent presets itself: drop --tf / --preset"
        );
    }
    let rows = simulate_tf_classes(a, job, cfg)?;
    let out = tf_json(&rows, job, cfg);
    if let Some(dir) = &a.out {
        tf_plot(&rows, cfg)
            .draw(900, 600)
            .write_png(&dir.join("sweep-tf.png"))?;
        write_json(&dir.join("sweep-tf.json"), &out)?;
    }
    if a.json {
        println!("{out}");
    } else {
        print_tf_rows(&rows);
    }
    Ok(())
}

/// Traces and simulates the frame under each TF class's preset and each acceleration.
fn simulate_tf_classes(a: &Args, job: &mut Job, cfg: &Config) -> Result<Vec<TfRow>> {
    let pb = progress(CLASSES.len() * TF_ACCELS.len());
    pb.set_message("TF classes");
    let mut rows = Vec::new();
    for (xi, class) in CLASSES.iter().enumerate() {
        let (tf, name) = crate::args::resolve_tf_for(Some(class), None, &job.facts.stats)?;
        (job.plan.tf, job.plan.tf_name) = (tf, name);
        for &accel in &TF_ACCELS {
            job.plan.settings.accel = accel;
            let t = trace(job, a.options.no_cache)?;
            let r = simulate(&t, cfg);
            pb.inc(1);
            rows.push((xi, *class, accel, r));
        }
    }
    pb.finish_and_clear();
    Ok(rows)
}

fn tf_json(rows: &[TfRow], job: &Job, cfg: &Config) -> Value {
    let points: Vec<Value> = rows
        .iter()
        .map(|(_, class, accel, r)| {
            json!({
                "tf": class, "accel": accel.name(), "fps": r.fps,
                "efficiency": r.efficiency, "cycles": r.cycles, "samples": r.samples,
                "samples_per_voxel": r.samples_per_voxel, "issued": r.issued,
                "leaps": r.leaps, "squashed": r.squashed,
                "reads_per_voxel": r.issued as f64 / r.voxels.max(1) as f64,
                "page_hit_rate": r.page_hit_rate, "stalls": r.stalls,
            })
        })
        .collect();
    json!({
        "sweep": "tf", "width": job.plan.width, "height": job.plan.height,
        "config": config_json(cfg), "points": points,
    })
}

/// Frame rate per class, one bar per acceleration.
fn tf_plot(rows: &[TfRow], cfg: &Config) -> Plot {
    let series = TF_ACCELS
        .iter()
        .enumerate()
        .map(|(mi, m)| Series {
            name: m.name().to_uppercase(),
            color: COLORS[mi],
            points: rows
                .iter()
                .filter(|r| r.2 == *m)
                .map(|r| (r.0 as f64, r.3.fps))
                .collect(),
        })
        .collect();
    Plot {
        title: "SIMULATED FRAME RATE PER TF CLASS".into(),
        x_label: "TRANSFER FUNCTION".into(),
        y_label: format!("FRAMES PER SECOND AT {} MHZ", cfg.clock_mhz),
        series,
        bars: true,
        x_names: CLASSES
            .iter()
            .enumerate()
            .map(|(i, c)| (i as f64, c.to_uppercase()))
            .collect(),
        ..Plot::default()
    }
}

fn print_tf_rows(rows: &[TfRow]) {
    println!(
        "{:<12} {:<9} {:>9} {:>11} {:>10} {:>8} {:>9}",
        "tf", "accel", "Hz", "efficiency", "samples %", "reads %", "page hits"
    );
    for (_, class, accel, r) in rows {
        println!(
            "{:<12} {:<9} {:>9.1} {:>10.1}% {:>9.2}% {:>7.2}% {:>8.1}%",
            class,
            accel.name(),
            r.fps,
            r.efficiency * 100.0,
            r.samples_per_voxel * 100.0,
            100.0 * r.issued as f64 / r.voxels.max(1) as f64,
            r.page_hit_rate * 100.0
        );
    }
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
}
