//! `vge compare`: image error metrics of one image against a reference.

use std::path::PathBuf;

use anyhow::Result;
use serde_json::json;
use vge_render::Image;

use crate::output::{Kind, check_output};

/// Arguments of `vge compare`.
#[derive(clap::Args)]
pub struct Args {
    /// The image under test (PNG or PFM).
    pub a: PathBuf,
    /// The reference image (PNG or PFM), e.g. from `vge render --reference`.
    pub b: PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Write a heatmap of the per-pixel difference (PNG).
    #[arg(long, value_name = "FILE")]
    pub diff: Option<PathBuf>,
    /// The difference (8-bit steps) shown as white in the heatmap (default: the largest).
    #[arg(long, value_name = "STEPS")]
    pub diff_scale: Option<f64>,
    /// The background both images were rendered over: pixels equal to it in both are not object
    /// pixels. black, white or R,G,B.
    #[arg(long, default_value = "black", value_parser = crate::args::parse_background)]
    pub background: [f32; 3],
    /// Refuse images with more pixels than this (checked from the header, before decoding).
    #[arg(long, value_name = "N", default_value_t = vge_render::DEFAULT_MAX_PIXELS)]
    pub max_pixels: u64,
}

/// Runs `vge compare`.
pub fn run(a: Args) -> Result<()> {
    let ia = Image::read(&a.a, a.max_pixels)?;
    let ib = Image::read(&a.b, a.max_pixels)?;
    let m = vge_render::compare(&ia, &ib, a.background)
        .map_err(|e| anyhow::anyhow!("{} against {}: {e}", a.a.display(), a.b.display()))?;
    if let Some(d) = &a.diff {
        check_output(d, Kind::Png)?;
        vge_render::heatmap(&ia, &ib, a.diff_scale)?.write_png(d)?;
    }
    let finite = |v: f64| if v.is_finite() { json!(v) } else { json!(null) };
    if a.json {
        println!(
            "{}",
            json!({
                "e_rel": finite(m.e_rel),
                "nrmse": m.nrmse,
                "psnr": finite(m.psnr),
                "ssim": m.ssim,
                "max_diff": m.max_diff,
                "p99_diff": m.p99_diff,
                "object_pixels": m.object_pixels,
                "width": ia.width,
                "height": ia.height,
            })
        );
    } else {
        println!(
            "E_rel {:.4} %  NRMSE {:.5}  PSNR {:.2} dB  SSIM {:.5}  max {:.1}  p99 {:.1} (8-bit steps)  object pixels {}",
            m.e_rel, m.nrmse, m.psnr, m.ssim, m.max_diff, m.p99_diff, m.object_pixels
        );
    }
    Ok(())
}
