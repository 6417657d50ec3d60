//! Reading the text header lines of NRRD and MetaImage files, bounded so that random bytes or a
//! huge binary file fail fast instead of being slurped.

use std::io::{BufRead, BufReader, Read};
use std::path::Path;

use crate::error::{Error, ErrorKind, Result};

/// The longest header line accepted.
const MAX_LINE: usize = 64 * 1024;
/// The most header bytes accepted (a NRRD `LIST` of many slice files needs room).
const MAX_HEADER: u64 = 8 * 1024 * 1024;

/// One header line: its 1-based number, its text without the line ending.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Line {
    pub number: usize,
    pub text: String,
}

/// Reads header lines of `path` until `stop` says a line ends the header (that line is included)
/// or the file ends. Returns the lines and the byte offset just after the last one read.
pub(crate) fn read_lines(
    path: &Path,
    mut stop: impl FnMut(&str) -> bool,
) -> Result<(Vec<Line>, u64)> {
    let f = vge_volume::open_regular(path).map_err(|e| Error::io(path, e))?;
    let mut r = BufReader::new(f);
    let mut lines = Vec::new();
    let mut offset = 0u64;
    let mut buf = Vec::new();
    loop {
        buf.clear();
        let got = (&mut r)
            .take(MAX_LINE as u64 + 1)
            .read_until(b'\n', &mut buf)
            .map_err(|e| Error::io(path, e))?;
        if got == 0 {
            break;
        }
        let number = lines.len() + 1;
        if got > MAX_LINE {
            return Err(Error::header(
                path,
                number,
                format!("header line is longer than {MAX_LINE} bytes; this is not a text header"),
            ));
        }
        offset += got as u64;
        if offset > MAX_HEADER {
            return Err(Error::header(
                path,
                number,
                format!("header is longer than {MAX_HEADER} bytes"),
            ));
        }
        while matches!(buf.last(), Some(b'\n' | b'\r')) {
            buf.pop();
        }
        let text = match std::str::from_utf8(&buf) {
            Ok(t) => t.to_string(),
            Err(_) => {
                return Err(Error::new(
                    ErrorKind::Format,
                    path,
                    crate::Location::Line(number),
                    "header line is not text",
                ));
            }
        };
        let done = stop(&text);
        lines.push(Line { number, text });
        if done {
            break;
        }
    }
    Ok((lines, offset))
}

/// Parses whitespace- or comma-separated numbers, naming the field on failure.
pub(crate) fn numbers<T: std::str::FromStr>(
    path: &Path,
    line: usize,
    field: &str,
    value: &str,
) -> Result<Vec<T>> {
    value
        .split(|c: char| c.is_whitespace() || c == ',')
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse::<T>().map_err(|_| {
                Error::header(
                    path,
                    line,
                    format!(
                        "{field}: '{}' is not a valid number",
                        crate::payload::truncate(s, 40)
                    ),
                )
            })
        })
        .collect()
}

/// Parses exactly `n` numbers.
pub(crate) fn n_numbers<T: std::str::FromStr>(
    path: &Path,
    line: usize,
    field: &str,
    value: &str,
    n: usize,
) -> Result<Vec<T>> {
    let v = numbers(path, line, field, value)?;
    if v.len() != n {
        return Err(Error::header(
            path,
            line,
            format!("{field} has {} values, {n} expected", v.len()),
        ));
    }
    Ok(v)
}

/// Resolves a data file name relative to the header's folder.
pub(crate) fn relative_to(header: &Path, name: &str) -> std::path::PathBuf {
    let p = Path::new(name);
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        header.parent().unwrap_or(Path::new(".")).join(p)
    }
}

/// The voxels each of `files` holds when `count` voxels are split evenly over them, or an error
/// at header line `line` of `path`.
pub(crate) fn per_file(path: &Path, line: usize, count: usize, files: usize) -> Result<usize> {
    if files == 0 || !count.is_multiple_of(files) {
        return Err(Error::header(
            path,
            line,
            format!("{count} voxels cannot be split evenly over {files} data files"),
        ));
    }
    Ok(count / files)
}

/// Checks the `min max step` of a numbered data-file pattern with
/// [`numbered`](crate::payload::numbered), and that `pattern` holds a `%d` conversion; errors
/// name `field` and header line `line` of `path`.
pub(crate) fn numbered_pattern(
    path: &Path,
    line: usize,
    field: &str,
    pattern: &str,
    [min, max, step]: [i64; 3],
) -> Result<crate::payload::Numbered> {
    let n = crate::payload::numbered(min, max, step)
        .map_err(|m| Error::header(path, line, format!("{field}: {m}")))?;
    // Whether a conversion is there does not depend on the index.
    if crate::payload::format_index(pattern, min).is_none() {
        return Err(no_conversion(path, line, field, pattern));
    }
    Ok(n)
}

fn no_conversion(path: &Path, line: usize, field: &str, pattern: &str) -> Error {
    Error::header(
        path,
        line,
        format!(
            "{field}: '{}' has no %d conversion",
            crate::payload::truncate(pattern, 60)
        ),
    )
}

/// The files a numbered pattern names, relative to the header `path` (errors at `line`, naming
/// `field`). Check the count (`n.len()`) against the volume first: this allocates a name per file.
pub(crate) fn pattern_files(
    path: &Path,
    line: usize,
    field: &str,
    pattern: &str,
    n: crate::payload::Numbered,
) -> Result<Vec<std::path::PathBuf>> {
    n.indices()
        .map(|i| {
            crate::payload::format_index(pattern, i)
                .map(|name| relative_to(path, &name))
                .ok_or_else(|| no_conversion(path, line, field, pattern))
        })
        .collect()
}
