//! `vge render`: one image (or a turntable) of a volume.

use std::path::Path;

use anyhow::{Result, bail};
use serde_json::json;
use vge_render::{Camera, Frame, Prepared, write_apng};

use crate::job::Job;
use crate::numbers::significant;
use crate::output::{Kind, check_output, numbered};

pub mod distributed;
mod flags;
mod lod;
mod out_of_core;
mod series;

pub use flags::Args;

/// The JSON statistics of a frame.
pub fn stats_json(job: &Job, frame: &Frame, prep_ms: (f64, f64, f64, f64)) -> serde_json::Value {
    let s = &frame.stats;
    json!({
        "ms": s.ms,
        "rays": s.rays,
        "rays_hit": s.rays_hit,
        "samples": s.counts.samples,
        "visits": s.counts.visits,
        "leaps": s.counts.leaps,
        "terminated": s.counts.terminated,
        "samples_per_voxel": s.samples_per_voxel(),
        "visits_per_voxel": s.visits_per_voxel(),
        "voxels": s.voxels,
        "dims": job.facts.geometry.dims,
        "format": job.format.name(),
        "width": frame.image.width,
        "height": frame.image.height,
        "tf": job.plan.tf_name,
        "step": job.plan.settings.step,
        "accel": job.plan.settings.accel.name(),
        "integrator": job.plan.settings.integrator.name(),
        "simd": job.plan.settings.simd.name(),
        "packet_rays": s.packets.rays,
        "packet_steps": s.packets.steps,
        "packet_locates": s.packets.locates,
        "reference": job.plan.settings.reference,
        "window": frame.window,
        "mask_ms": prep_ms.0,
        "distance_ms": prep_ms.1,
        "encode_ms": prep_ms.2,
        "light_ms": prep_ms.3,
        "shadows": job.plan.settings.shading.is_some_and(|s| s.shadows),
        "ao": job.plan.settings.shading.is_some_and(|s| s.ao),
        "light": job.plan.settings.shading.and_then(|s| s.light),
    })
}

/// Runs `vge render`.
pub fn run(a: Args) -> Result<()> {
    if a.distributed {
        #[cfg(feature = "mpi")]
        return distributed::run(&a);
        #[cfg(not(feature = "mpi"))]
        bail!(
            "--distributed: this vge was built without MPI; build it with `cargo build --release --features mpi` (Open MPI and libclang installed) and start it with mpirun"
        );
    }
    let frames = a.turntable.unwrap_or(1);
    if a.turntable == Some(0) {
        bail!("--turntable needs at least 1 frame");
    }
    if let Some(need) = out_of_core::needed(&a)? {
        return out_of_core::run(&a, &need);
    }
    if a.frame.is_some() && a.options.scene.is_none() {
        bail!("--frame selects a frame of a --scene");
    }
    let mut job = match &a.session {
        Some(p) => Job::from_session(p)?,
        None => a.options.job(a.path.as_deref(), &a.load, frames)?,
    };
    let cameras = a.cameras(&job.plan.cameras)?;
    check_output(&a.out, Kind::Png)?;
    if let Some(f) = &a.out_float {
        check_output(f, Kind::Pfm)?;
    }
    let (prep, cache, done) = if a.time_series {
        (None, None, series::render(&a, &mut job)?)
    } else {
        let (prep, cache) = job.prepare(a.options.no_cache);
        let done = render_frames(&a.out, &job, &prep, &cameras, a.frame_ms)?;
        (Some(prep), cache, done)
    };
    let prep_ms = prep.map_or((0.0, 0.0, 0.0, 0.0), |p| {
        (p.mask_ms, p.distance_ms, p.encode_ms, p.light_ms)
    });
    let frame = &done.last;
    if let Some(f) = &a.out_float {
        frame.image.write_pfm(f)?;
    }
    let mut j = stats_json(&job, frame, prep_ms);
    j["frames"] = json!(done.frames);
    if let Some(c) = &cache {
        j["step_map_cached"] = serde_json::json!(c.hit);
        j["step_map_file"] = serde_json::json!(c.path.display().to_string());
        if let Some(m) = &c.miss {
            j["step_map_rebuilt_because"] = serde_json::json!(m);
        }
    }
    if a.json {
        println!("{j}");
    } else if a.stats {
        eprintln!("{}", wrote(&a.out, &job, done.frames));
        let s = &frame.stats;
        println!(
            "ms {:.1}  rays {}  samples {}  visits {}  leaps {}  samples/voxel {:.3}  tf {}",
            s.ms,
            s.rays,
            s.counts.samples,
            s.counts.visits,
            s.counts.leaps,
            s.samples_per_voxel(),
            job.plan.tf_name
        );
    } else {
        eprintln!("{}", summary(&a.out, &job, &done));
    }
    Ok(())
}

/// What the frames of a run came to.
struct Rendered {
    /// The last frame (the one `--out-float` and the statistics describe).
    last: Frame,
    /// How many frames.
    frames: usize,
    /// Milliseconds of rendering, all frames.
    ms: f64,
    /// Samples taken, all frames.
    samples: u64,
}

/// Renders one frame per camera and writes them: a still to `out`; a turntable's frames to
/// `OUT_000.png` ... and all of them as an animated PNG at `out`.
fn render_frames(
    out: &Path,
    job: &Job,
    prep: &Prepared,
    cameras: &[Camera],
    frame_ms: u16,
) -> Result<Rendered> {
    let mut images = Vec::new();
    let mut last: Option<Frame> = None;
    let (mut ms, mut samples) = (0.0, 0);
    let mut settings = job.plan.settings.clone();
    for (i, cam) in cameras.iter().enumerate() {
        let frame = job
            .renderer
            .render(prep, cam, job.plan.width, job.plan.height, &settings);
        settings.window = settings.window.keeping(frame.window);
        if cameras.len() > 1 {
            let p = numbered(out, i);
            check_output(&p, Kind::Png)?;
            frame.image.write_png(&p)?;
        }
        ms += frame.stats.ms;
        samples += frame.stats.counts.samples;
        images.push(frame.image.clone());
        last = Some(frame);
    }
    let last = last.expect("at least one camera");
    if images.len() > 1 {
        write_apng(out, &images, frame_ms)?;
    } else {
        last.image.write_png(out)?;
    }
    Ok(Rendered {
        last,
        frames: images.len(),
        ms,
        samples,
    })
}

/// Writes frames rendered by bricks (out of core, distributed): a still to `--out`, a
/// turntable's frames to `OUT_000.png` ... and all of them as an animated PNG at `--out`
/// (`--frame-ms` a frame); and the last as `--out-float`.
fn write_frames(a: &Args, images: &[vge_render::Image]) -> Result<()> {
    if images.len() > 1 {
        for (i, img) in images.iter().enumerate() {
            let p = numbered(&a.out, i);
            check_output(&p, Kind::Png)?;
            img.write_png(&p)?;
        }
        write_apng(&a.out, images, a.frame_ms)?;
    } else if let Some(img) = images.first() {
        img.write_png(&a.out)?;
    }
    if let (Some(f), Some(img)) = (&a.out_float, images.last()) {
        img.write_pfm(f)?;
    }
    Ok(())
}

/// `wrote vge.png (512x512, 1 frame)`.
fn wrote(out: &Path, job: &Job, frames: usize) -> String {
    format!(
        "wrote {} ({}x{}, {frames} frame{})",
        out.display(),
        job.plan.width,
        job.plan.height,
        if frames > 1 { "s" } else { "" }
    )
}

/// The line a default run ends with: what was written, the time and samples (a turntable's per
/// frame, the mean), and the transfer function, e.g.
/// `wrote vge.png (512x512, 1 frame): 38 ms, 1.2 M samples, TF soft (auto)`.
fn summary(out: &Path, job: &Job, r: &Rendered) -> String {
    let n = r.frames.max(1);
    let per = if n > 1 { " a frame" } else { "" };
    // A projection through a window shows no transfer function: say the window instead.
    let shown = match r.last.window {
        Some([lo, hi]) => format!("window {} .. {}", significant(lo, 4), significant(hi, 4)),
        None => format!("TF {}", job.plan.tf_name),
    };
    format!(
        "{}: {} ms, {} samples{per}, {shown}",
        wrote(out, job, r.frames),
        millis(r.ms / n as f64),
        count(r.samples as f64 / n as f64),
    )
}

/// Milliseconds to two or three significant figures: `38`, `4.2`.
fn millis(ms: f64) -> String {
    if ms >= 10.0 {
        format!("{ms:.0}")
    } else {
        format!("{ms:.1}")
    }
}

/// A count to a tenth of its unit: `1.2 M`, `20.3 k`, `512`.
fn count(n: f64) -> String {
    if n >= 1e6 {
        format!("{:.1} M", n / 1e6)
    } else if n >= 1e3 {
        format!("{:.1} k", n / 1e3)
    } else {
        format!("{n:.0}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summaries_round_to_what_a_reader_takes_in() {
        assert_eq!(millis(38.4), "38");
        assert_eq!(millis(4.24), "4.2");
        assert_eq!(count(1_234_567.0), "1.2 M");
        assert_eq!(count(20_345.0), "20.3 k");
        assert_eq!(count(512.0), "512");
        assert_eq!(numbered(Path::new("d/t.png"), 7), Path::new("d/t_007.png"));
    }
}
