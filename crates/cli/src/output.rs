//! The guard every command that writes images passes first: never replace a user's file.

use std::path::{Path, PathBuf};

use anyhow::{Result, bail};

/// The image files vge writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// 8-bit sRGB PNG (also the animated turntable).
    Png,
    /// Linear float RGB PFM.
    Pfm,
}

/// Refuses an output path whose extension is not the kind written (a `.jpg` would get PNG
/// bytes), a folder, and a file that is not an image vge could have written.
pub fn check_output(path: &Path, kind: Kind) -> Result<()> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    let want = match kind {
        Kind::Png => "png",
        Kind::Pfm => "pfm",
    };
    if ext.as_deref() != Some(want) {
        bail!(
            "{}: vge writes this image as {} (.{want}); name the file .{want}",
            path.display(),
            want.to_ascii_uppercase()
        );
    }
    if path.is_dir() {
        bail!("{}: is a folder", path.display());
    }
    if !vge_render::may_replace(path) {
        bail!(
            "{}: exists and is not a PNG or PFM image; vge will not overwrite it (choose another --out)",
            path.display()
        );
    }
    Ok(())
}

/// What `--force` asks of a writer: to replace a file that exists (never, without it).
pub fn existing(force: bool) -> vge_io::Existing {
    if force {
        vge_io::Existing::Replace
    } else {
        vge_io::Existing::Refuse
    }
}

/// `out.png` -> `out_007.png`.
pub fn numbered(out: &Path, i: usize) -> PathBuf {
    let stem = out.file_stem().unwrap_or_default().to_string_lossy();
    let ext = out
        .extension()
        .map_or(String::from("png"), |e| e.to_string_lossy().into_owned());
    out.with_file_name(format!("{stem}_{i:03}.{ext}"))
}

/// A progress bar on stderr of `n` steps named `what` (hidden when stderr is not a terminal).
pub fn progress(n: u64, what: &str) -> indicatif::ProgressBar {
    let pb =
        indicatif::ProgressBar::with_draw_target(Some(n), indicatif::ProgressDrawTarget::stderr());
    pb.set_style(
        indicatif::ProgressStyle::with_template(&format!(
            "{what} [{{bar:30}}] {{pos}}/{{len}} {{elapsed}}"
        ))
        .expect("template"),
    );
    pb
}
