//! The guard every command that writes images passes first: never replace a user's file.

use std::path::Path;

use anyhow::{Result, bail};

/// Refuses to replace a file that is not an image vge could have written.
pub fn check_output(path: &Path) -> Result<()> {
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
