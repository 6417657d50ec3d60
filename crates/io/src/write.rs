//! Writers (placeholder).

use std::path::Path;

use vge_volume::Volume;

use crate::error::{Error, ErrorKind, Result};

/// The formats vge writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SaveFormat {
    /// NRRD with gzip.
    Nrrd,
    /// MetaImage.
    MetaImage,
}

/// Writes a volume.
pub fn save(_v: &Volume, path: &Path, _force: bool) -> Result<Vec<std::path::PathBuf>> {
    Err(Error::file(ErrorKind::Unsupported, path, "writer not built yet"))
}
