//! `vge encode`: the paper's adaptive step codes of a volume under a transfer function.

use std::path::PathBuf;

use anyhow::{Result, bail};
use serde_json::json;
use vge_render::{Accel, Encoder, Renderer, Settings};
use vge_transfer::TransferFunction;
use vge_volume::{Geometry, Volume, VoxelData};

use crate::args::{TfArgs, flag_error, names};
use crate::input::{self, LoadArgs};

/// Arguments of `vge encode`.
#[derive(clap::Args)]
pub struct Args {
    /// The volume. Default: the embedded engine CT.
    pub path: Option<PathBuf>,
    #[command(flatten)]
    pub transfer: TfArgs,
    /// heuristic: the paper's fast encoder (start 9, neighbours + 1, 14 directions), parallel by
    /// slices; sequential: the same in raster order on one thread (the paper's timing); exhaustive:
    /// 98 directions searched down from half the volume size (use --sample on large volumes).
    #[arg(long, default_value_t = Encoder::Heuristic, value_parser = names::<Encoder>())]
    pub method: Encoder,
    /// The error bound ε (optical-depth units).
    #[arg(long, default_value_t = vge_render::DEFAULT_EPSILON, allow_negative_numbers = true)]
    pub epsilon: f32,
    /// Base step in units of the smallest voxel spacing.
    #[arg(long, default_value_t = 1.0)]
    pub step: f64,
    /// Exhaustive only: encode this many randomly chosen voxels (a fixed seed) and extrapolate the
    /// full time; also compares them with the heuristic codes.
    #[arg(long, value_name = "N")]
    pub sample: Option<usize>,
    /// Exhaustive only: the paper-literal search (every sum recomputed for every candidate step).
    #[arg(long)]
    pub literal: bool,
    /// Write the codes as a u8 volume (.nrrd, .nhdr, .mha, .mhd) with the volume's geometry.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Replace --out if it exists.
    #[arg(long)]
    pub force: bool,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub load: LoadArgs,
}

/// Voxel indices chosen by a fixed xorshift sequence, sorted and distinct.
pub fn sample_voxels(n: usize, total: usize) -> Vec<usize> {
    let mut s = 0x2545_f491_4f6c_dd1du64;
    let mut v: Vec<usize> = (0..n.min(total))
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s % total as u64) as usize
        })
        .collect();
    v.sort_unstable();
    v.dedup();
    v
}

/// Counts of each code value 1..=255 (index = code).
pub fn histogram(codes: &[u8]) -> Vec<u64> {
    let mut h = vec![0u64; 256];
    for &c in codes {
        h[c as usize] += 1;
    }
    h
}

/// Runs `vge encode`.
pub fn run(a: Args) -> Result<()> {
    let mut settings = check(&a)?;
    let loaded = input::load(a.path.as_deref(), &a.load)?;
    let vol = &loaded.volume;
    let (tf, tf_name) = a.transfer.resolve(vol)?;
    settings.step *= vol.min_spacing();
    let spinner =
        indicatif::ProgressBar::with_draw_target(None, indicatif::ProgressDrawTarget::stderr());
    spinner.set_message(format!("encoding ({})", a.method));
    spinner.enable_steady_tick(std::time::Duration::from_millis(120));
    let r = Renderer::new(vol);
    let dims = r.voxel_dims();
    let total = dims.iter().product::<usize>();
    let mut out = json!({
        "method": a.method.name(),
        "epsilon": a.epsilon,
        "voxels": total,
        "tf": tf_name,
        "threads": rayon::current_num_threads(),
    });
    let codes = match a.sample {
        Some(n) => encode_sample(&r, &tf, &settings, n, a.literal, &mut out),
        None => {
            let (c, ms) = r.encode_for(&tf, &settings);
            out["encode_ms"] = json!(ms);
            out["extrapolated"] = json!(false);
            c
        }
    };
    spinner.finish_and_clear();
    let h = histogram(&codes);
    let hist: serde_json::Map<String, serde_json::Value> = h
        .iter()
        .enumerate()
        .filter(|(_, n)| **n > 0)
        .map(|(c, n)| (c.to_string(), json!(n)))
        .collect();
    out["histogram"] = serde_json::Value::Object(hist);
    let mean = codes.iter().map(|&c| c as f64).sum::<f64>() / codes.len().max(1) as f64;
    out["mean_code"] = json!(mean);
    if let Some(o) = &a.out {
        let geom = Geometry {
            dims,
            ..vol.geometry().clone()
        };
        let v = Volume::new(geom, VoxelData::U8(codes))?;
        let written = vge_io::save(&v, o, crate::output::existing(a.force))?;
        out["out"] = json!(
            written
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
        );
    }
    if a.json {
        println!("{out}");
    } else {
        print_report(&a, &out, total, mean, &h);
    }
    Ok(())
}

/// Checks the options before any loading, and returns the encoder's settings with the step in
/// voxels of the smallest spacing (the unit `validate` then measures it in is 1).
fn check(a: &Args) -> Result<Settings> {
    let settings = Settings {
        accel: Accel::Adaptive,
        epsilon: a.epsilon,
        encoder: a.method,
        step: a.step,
        ..Settings::default()
    };
    settings.validate(1.0).map_err(flag_error)?;
    if (a.sample.is_some() || a.literal) && a.method != Encoder::Exhaustive {
        bail!("--sample and --literal apply to --method exhaustive");
    }
    if a.out.is_some() && a.sample.is_some() {
        bail!("--out needs every voxel's code; drop --sample");
    }
    if let Some(o) = &a.out
        && o.exists()
        && !a.force
    {
        bail!(
            "{}: exists already; vge does not overwrite files without --force",
            o.display()
        );
    }
    Ok(settings)
}

/// The exhaustive codes of `n` sampled voxels, their time extrapolated to the volume, and how
/// they compare with the heuristic's (in `out`).
fn encode_sample(
    r: &Renderer,
    tf: &TransferFunction,
    settings: &Settings,
    n: usize,
    literal: bool,
    out: &mut serde_json::Value,
) -> Vec<u8> {
    let total = r.voxel_dims().iter().product::<usize>();
    let list = sample_voxels(n, total);
    let (ex, ms) = r.encode_exhaustive_sample(tf, settings, &list, literal);
    let heuristic = Settings {
        encoder: Encoder::Heuristic,
        ..settings.clone()
    };
    let heur = r.encode_for(tf, &heuristic).0;
    // Compare where the renderer reads codes (not in empty space), the exhaustive code
    // capped at the heuristic's largest (9).
    let empty = r.empty_space_voxels(tf, settings);
    let used: Vec<(usize, u8)> = list
        .iter()
        .zip(&ex)
        .filter(|(i, _)| !empty[**i])
        .map(|(i, e)| (*i, *e))
        .collect();
    let capped = |c: u8| c.min(vge_accel::HEURISTIC_START);
    let agree = used.iter().filter(|(i, e)| capped(*e) == heur[*i]).count();
    let larger = used.iter().filter(|(i, e)| heur[*i] > capped(*e)).count();
    let n_used = used.len().max(1) as f64;
    out["sampled_voxels"] = json!(list.len());
    out["compared_voxels"] = json!(used.len());
    out["sample_ms"] = json!(ms);
    out["encode_ms"] = json!(ms * total as f64 / list.len() as f64);
    out["extrapolated"] = json!(true);
    out["agreement_with_heuristic"] = json!(agree as f64 / n_used);
    out["heuristic_larger"] = json!(larger as f64 / n_used);
    ex
}

/// The human-readable report: time, mean code, the histogram, the agreement of a sample.
fn print_report(a: &Args, out: &serde_json::Value, total: usize, mean: f64, h: &[u64]) {
    let ms = out["encode_ms"].as_f64().unwrap_or(0.0);
    let how = if a.sample.is_some() {
        " (extrapolated from the sample)"
    } else {
        ""
    };
    println!(
        "{} encoding of {total} voxels under TF {}, epsilon {}: {:.0} ms{how}; mean code {mean:.2}",
        a.method,
        out["tf"].as_str().unwrap_or("?"),
        a.epsilon,
        ms
    );
    let shown: Vec<String> = h
        .iter()
        .enumerate()
        .filter(|(_, n)| **n > 0)
        .map(|(c, n)| format!("{c}:{n}"))
        .collect();
    println!("codes  {}", shown.join("  "));
    if let Some(x) = out.get("agreement_with_heuristic") {
        println!(
            "agreement with the heuristic on {} voxels outside empty space (codes capped at 9): {:.1} %, heuristic larger on {:.1} %",
            out["compared_voxels"],
            x.as_f64().unwrap_or(0.0) * 100.0,
            out["heuristic_larger"].as_f64().unwrap_or(0.0) * 100.0
        );
    }
}
