//! NRRD (placeholder).

use std::path::Path;

use crate::error::{Error, ErrorKind, Result};
use crate::{LoadOptions, Loaded};

/// Reads an NRRD file.
pub(crate) fn read(path: &Path, _opts: &LoadOptions) -> Result<Loaded> {
    Err(Error::file(ErrorKind::Unsupported, path, "NRRD reader not built yet"))
}
