//! `vge render --time-series`: every time point of a file with a time axis, one frame each,
//! with the first point's camera, transfer function and (for projections) window, written as
//! `OUT_000.png` ... and an animated PNG at `OUT`.

use anyhow::{Result, bail};
use vge_render::{Frame, Renderer, write_apng};

use super::{Args, Rendered};
use crate::input;
use crate::job::Job;
use crate::output::{Kind, check_output, numbered};
use crate::stepcache::VolumeKey;

/// Renders the time points of `job`'s file in order (the job holds the first); each later point
/// is loaded only when its frame is due, so one point's grid is in memory at a time.
pub(super) fn render(a: &Args, job: &mut Job) -> Result<Rendered> {
    let shown = a
        .path
        .as_ref()
        .map_or("the embedded volume".to_string(), |p| {
            p.display().to_string()
        });
    let times = match &job.series {
        Some(s) if s.times > 1 => s.times,
        _ => bail!("--time-series: {shown} has no time axis (vge info lists a file's axes)"),
    };
    if a.options.labels.labels.is_some() || a.options.labels.overlay.is_some() {
        bail!(
            "--time-series does not take --labels or --overlay (they are one volume, not a series)"
        );
    }
    vge_render::check_pixel_budget(job.plan.width, job.plan.height, times, a.options.max_pixels)
        .map_err(|e| anyhow::anyhow!("--time-series of {times} frames: {e}"))?;
    let camera = *job.plan.cameras.first().expect("a camera");
    let mut settings = job.plan.settings.clone();
    let pb = crate::output::progress(times as u64, "time points");
    let (mut images, mut last): (Vec<_>, Option<Frame>) = (Vec::new(), None);
    let (mut ms, mut samples) = (0.0, 0);
    for t in 0..times {
        if t > 0 {
            let mut load = a.load.clone();
            load.time = Some(t);
            let loaded = input::load(a.path.as_deref(), &load)?;
            let dims = loaded.volume.dims();
            if dims != job.facts.geometry.dims {
                bail!(
                    "{shown}: time point {t} has {dims:?} voxels, time point 0 {:?}",
                    job.facts.geometry.dims
                );
            }
            if job.volume_key.is_some() {
                job.volume_key = Some(VolumeKey::of(&loaded.volume));
            }
            job.renderer = Renderer::with_layout(&loaded.volume, a.options.layout);
        }
        let (prep, _) = job.prepare(a.options.no_cache);
        let frame = job
            .renderer
            .render(&prep, &camera, job.plan.width, job.plan.height, &settings);
        settings.window = settings.window.keeping(frame.window);
        let p = numbered(&a.out, t);
        check_output(&p, Kind::Png)?;
        frame.image.write_png(&p)?;
        ms += frame.stats.ms;
        samples += frame.stats.counts.samples;
        images.push(frame.image.clone());
        last = Some(frame);
        pb.inc(1);
    }
    pb.finish_and_clear();
    write_apng(&a.out, &images, a.frame_ms)?;
    Ok(Rendered {
        last: last.expect("at least two time points"),
        frames: images.len(),
        ms,
        samples,
    })
}
