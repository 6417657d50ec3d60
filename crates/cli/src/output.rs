//! The guard every command that writes images passes first: never replace a user's file.

use std::path::Path;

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
