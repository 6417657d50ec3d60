//! NIfTI-1 (placeholder until the reader lands).

use std::path::Path;

use crate::error::{Error, ErrorKind, Result};
use crate::{LoadOptions, Loaded};

/// True if `head` starts with a NIfTI-1 header (either byte order).
pub(crate) fn is_nifti_header(head: &[u8]) -> bool {
    head.len() >= 348 && (&head[344..348] == b"n+1\0" || &head[344..348] == b"ni1\0")
}

/// Reads a `.nii` or `.nii.gz` file.
pub(crate) fn read(path: &Path, _opts: &LoadOptions) -> Result<Loaded> {
    Err(Error::file(ErrorKind::Unsupported, path, "NIfTI reader not built yet"))
}
