//! Legacy VTK structured points (placeholder until the reader lands).

use std::path::Path;

use crate::error::{Error, ErrorKind, Result};
use crate::{LoadOptions, Loaded};

/// Reads a legacy VTK STRUCTURED_POINTS file.
pub(crate) fn read(path: &Path, _opts: &LoadOptions) -> Result<Loaded> {
    Err(Error::file(ErrorKind::Unsupported, path, "VTK reader not built yet"))
}
