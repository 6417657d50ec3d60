//! vge's errors as Python exceptions: what the operating system refused is `OSError`, what is
//! wrong with a file's contents or an argument's value is `ValueError`; the message names the
//! file and the place, as the command line's does.

use pyo3::PyErr;
use pyo3::exceptions::{PyOSError, PyValueError};

/// A reader's error: `OSError` when the file could not be opened, read or written, else
/// `ValueError` (a malformed or truncated file, a lying header, a volume too large).
pub fn io_error(e: vge_io::Error) -> PyErr {
    let msg = python_words(&e.to_string());
    match e.kind() {
        vge_io::ErrorKind::Io | vge_io::ErrorKind::Exists => PyOSError::new_err(msg),
        _ => PyValueError::new_err(msg),
    }
}

/// A message of the libraries that names the command line's flags, in `vge.read`'s and
/// `Renderer.render`'s keyword arguments instead.
pub fn python_words(msg: &str) -> String {
    const WORDS: [(&str, &str); 9] = [
        ("--raw-dims", "dims="),
        ("--raw-type", "dtype="),
        ("--raw-endian", "endian="),
        ("--raw-spacing", "spacing="),
        ("--raw-offset", "offset="),
        ("--raw-rescale", "rescale="),
        ("--max-voxels", "max_voxels="),
        ("--series", "series="),
        ("--preset ", "preset "),
    ];
    WORDS
        .iter()
        .fold(msg.to_string(), |m, (flag, kw)| m.replace(flag, kw))
}

/// An image file's error: `OSError` from the system, `ValueError` for a bad image.
pub fn image_error(e: vge_render::ImageError) -> PyErr {
    match e {
        vge_render::ImageError::Io { .. } => PyOSError::new_err(e.to_string()),
        vge_render::ImageError::Format { .. } => PyValueError::new_err(e.to_string()),
    }
}

/// A value the caller gave that vge cannot use.
pub fn value_error(msg: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(msg.to_string())
}
