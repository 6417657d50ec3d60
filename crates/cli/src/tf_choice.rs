//! The transfer function a user asked for (a preset, a file or the automatic choice) and its
//! name for reports: below the argument groups (args.rs) and the label options (labels.rs),
//! which both resolve TFs.

use std::path::Path;

use anyhow::{Context, Result};
use vge_transfer::{TransferFunction, VolumeStats};

/// What follows the preset's name in the name of an automatic choice: `soft (auto)`.
pub const AUTO_SUFFIX: &str = " (auto)";

/// The transfer function a user asked for: a preset, a file, or the automatic choice; and its
/// name for reports.
pub fn resolve_tf(
    preset: Option<&str>,
    file: Option<&Path>,
    vol: &vge_volume::Volume,
) -> Result<(TransferFunction, String)> {
    resolve_tf_for(preset, file, &VolumeStats::of(vol))
}

/// [`resolve_tf`] for a volume of statistics `stats`.
pub fn resolve_tf_for(
    preset: Option<&str>,
    file: Option<&Path>,
    stats: &VolumeStats,
) -> Result<(TransferFunction, String)> {
    Ok(match (preset, file) {
        (Some(p), _) => {
            let tf = vge_transfer::preset(p, stats)?;
            if let Some(w) = vge_transfer::preset_mismatch(&p.to_ascii_lowercase(), stats) {
                eprintln!("warning: {w}");
            }
            (tf, p.to_string())
        }
        (None, Some(f)) => {
            let text =
                vge_volume::read_text(f).with_context(|| format!("reading {}", f.display()))?;
            (
                TransferFunction::from_json(&text, &f.display().to_string())?,
                f.display().to_string(),
            )
        }
        (None, None) => (
            vge_transfer::auto(stats),
            format!("{}{AUTO_SUFFIX}", vge_transfer::auto_name(stats)),
        ),
    })
}
