//! TIFF (placeholder until the reader lands).

use std::path::{Path, PathBuf};

use crate::error::{Error, ErrorKind, Result};
use crate::{LoadOptions, Loaded};

/// Reads a multi-page TIFF.
pub(crate) fn read(path: &Path, _opts: &LoadOptions) -> Result<Loaded> {
    Err(Error::file(ErrorKind::Unsupported, path, "TIFF reader not built yet"))
}

/// Reads a folder of 2D TIFFs in the given order.
pub(crate) fn read_stack(dir: &Path, _files: &[PathBuf], _opts: &LoadOptions) -> Result<Loaded> {
    Err(Error::file(ErrorKind::Unsupported, dir, "TIFF reader not built yet"))
}
