//! DICOM series and single files (placeholder until the reader lands).

use std::path::PathBuf;

use crate::error::{Error, ErrorKind, Result};
use crate::{LoadOptions, Loaded};

/// True if `head` looks like DICOM without the 128-byte preamble and `DICM` magic.
pub(crate) fn looks_like_headless(_head: &[u8]) -> bool {
    false
}

/// Reads DICOM files as one series set.
pub(crate) fn read_files(files: &[PathBuf], _opts: &LoadOptions) -> Result<Loaded> {
    Err(Error::file(ErrorKind::Unsupported, &files[0], "DICOM reader not built yet"))
}
