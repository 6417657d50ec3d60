//! Errors that name the file and the place in it.

use std::fmt;
use std::path::{Path, PathBuf};

/// Where in a file something went wrong.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Location {
    /// The whole file (or no more precise place is known).
    File,
    /// A 1-based header line.
    Line(usize),
    /// A byte offset from the start of the file (or of the decoded data stream, as the message says).
    Byte(u64),
    /// A DICOM element, e.g. `(0028,0010) Rows`.
    Element(String),
}

/// The kind of failure, for callers (and tests) that need to tell them apart.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ErrorKind {
    /// The operating system refused (missing file, permission, ...).
    Io,
    /// The file is not in any format vge reads, or not the one it claims.
    Format,
    /// A header field is missing, malformed or inconsistent.
    Header,
    /// The file holds less data than its header declares.
    Truncated,
    /// The declared volume exceeds the `--max-voxels` guard.
    TooLarge,
    /// A valid feature vge does not support (e.g. a DICOM transfer syntax without a decoder).
    Unsupported,
    /// Writing would overwrite an existing file.
    Exists,
}

/// The file (a header, or the folder of a series) through which another file was read, and what
/// in it named that file: a NRRD `data file`, a MetaImage `ElementDataFile`, ...
#[derive(Clone, Debug, PartialEq, Eq)]
struct Referrer {
    path: PathBuf,
    field: String,
}

/// An error reading or writing a volume file.
///
/// An error about a file that the file the user named refers to (a detached header's data file,
/// a member of a DICOM series folder) also names that referrer, first, so the message reads
/// `x.nhdr: data file x.raw.gz: byte 0: ...`; see [`Error::via`].
#[derive(Debug)]
pub struct Error {
    path: PathBuf,
    location: Location,
    kind: ErrorKind,
    message: String,
    /// Boxed: rare, and an `Error` must stay small enough to return by value.
    referrer: Option<Box<Referrer>>,
    source: Option<Box<dyn std::error::Error + Send + Sync>>,
}

impl Error {
    /// A new error about `path` at `location`.
    pub fn new(
        kind: ErrorKind,
        path: impl AsRef<Path>,
        location: Location,
        message: impl Into<String>,
    ) -> Error {
        Error {
            path: path.as_ref().to_path_buf(),
            location,
            kind,
            message: message.into(),
            referrer: None,
            source: None,
        }
    }

    /// An operating-system error on `path`.
    pub fn io(path: impl AsRef<Path>, e: std::io::Error) -> Error {
        let message = e.to_string();
        Error {
            source: Some(Box::new(e)),
            ..Error::new(ErrorKind::Io, path, Location::File, message)
        }
    }

    /// A malformed header line (1-based).
    pub fn header(path: impl AsRef<Path>, line: usize, message: impl Into<String>) -> Error {
        Error::new(ErrorKind::Header, path, Location::Line(line), message)
    }

    /// A problem at a byte offset.
    pub fn at_byte(
        kind: ErrorKind,
        path: impl AsRef<Path>,
        offset: u64,
        message: impl Into<String>,
    ) -> Error {
        Error::new(kind, path, Location::Byte(offset), message)
    }

    /// A problem with the file as a whole.
    pub fn file(kind: ErrorKind, path: impl AsRef<Path>, message: impl Into<String>) -> Error {
        Error::new(kind, path, Location::File, message)
    }

    /// Says the file was read because `field` of `header` named it (`header` may also be the folder
    /// of a series, `field` what the file is in it). Nothing changes if the error is about `header`
    /// itself or already names a referrer (the nearest one is the one worth reading).
    pub fn via(mut self, header: impl AsRef<Path>, field: impl Into<String>) -> Error {
        let header = header.as_ref();
        if self.referrer.is_none() && self.path != header {
            self.referrer = Some(Box::new(Referrer {
                path: header.to_path_buf(),
                field: field.into(),
            }));
        }
        self
    }

    /// Attaches the underlying error.
    pub fn with_source(mut self, source: impl std::error::Error + Send + Sync + 'static) -> Error {
        self.source = Some(Box::new(source));
        self
    }

    /// The file concerned.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The header (or series folder) that named [`path`](Error::path), and the field that named it.
    pub fn referrer(&self) -> Option<(&Path, &str)> {
        self.referrer
            .as_ref()
            .map(|r| (r.path.as_path(), r.field.as_str()))
    }

    /// The place in the file.
    pub fn location(&self) -> &Location {
        &self.location
    }

    /// The kind of failure.
    pub fn kind(&self) -> ErrorKind {
        self.kind
    }

    /// The message without the paths and location.
    pub fn message(&self) -> &str {
        &self.message
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(r) = &self.referrer {
            write!(f, "{}: {} ", r.path.display(), r.field)?;
        }
        write!(f, "{}", self.path.display())?;
        match &self.location {
            Location::File => {}
            Location::Line(n) => write!(f, ": line {n}")?,
            Location::Byte(b) => write!(f, ": byte {b}")?,
            Location::Element(e) => write!(f, ": element {e}")?,
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.source
            .as_deref()
            .map(|e| e as &(dyn std::error::Error + 'static))
    }
}

/// Shorthand for results of this crate.
pub type Result<T> = std::result::Result<T, Error>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_names_file_and_place() {
        let e = Error::header("a/b.nhdr", 4, "bad sizes");
        assert_eq!(e.to_string(), "a/b.nhdr: line 4: bad sizes");
        let e = Error::at_byte(ErrorKind::Truncated, "x.raw", 100, "ends early");
        assert_eq!(e.to_string(), "x.raw: byte 100: ends early");
        assert_eq!(e.kind(), ErrorKind::Truncated);
    }

    #[test]
    fn via_names_the_header_first_and_once() {
        let e = Error::at_byte(ErrorKind::Truncated, "d/x.raw.gz", 0, "ends early")
            .via("d/x.nhdr", "data file");
        assert_eq!(
            e.to_string(),
            "d/x.nhdr: data file d/x.raw.gz: byte 0: ends early"
        );
        assert_eq!(e.path(), Path::new("d/x.raw.gz"));
        assert_eq!(e.referrer(), Some((Path::new("d/x.nhdr"), "data file")));
        assert_eq!(e.kind(), ErrorKind::Truncated);
        // The nearest referrer stays; an error about the header itself is left as it is.
        let e = e.via("d", "series file");
        assert_eq!(e.referrer(), Some((Path::new("d/x.nhdr"), "data file")));
        let e = Error::header("a.mha", 3, "bad").via("a.mha", "ElementDataFile");
        assert_eq!(e.to_string(), "a.mha: line 3: bad");
        assert_eq!(e.referrer(), None);
    }
}
