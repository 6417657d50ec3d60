//! MetaImage (placeholder).

use std::path::Path;

use crate::error::{Error, ErrorKind, Result};
use crate::{LoadOptions, Loaded};

/// True if `head` starts like a MetaImage header.
pub(crate) fn looks_like(head: &[u8]) -> bool {
    head.starts_with(b"ObjectType")
}

/// Reads a MetaImage file.
pub(crate) fn read(path: &Path, _opts: &LoadOptions) -> Result<Loaded> {
    Err(Error::file(ErrorKind::Unsupported, path, "MetaImage reader not built yet"))
}
