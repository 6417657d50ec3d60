//! Reading voxel payloads: raw, gzip, zlib, bzip2 and ASCII, bounded by what the header declares
//! and by what the file can hold, so a lying header never causes a giant allocation.

use std::fs::File;
use std::io::{BufRead, BufReader, Read, Seek, SeekFrom};
use std::path::Path;

use vge_volume::{DType, VoxelData};

use crate::error::{Error, ErrorKind, Location, Result};

/// Largest expansion ratio deflate can reach (a 258-byte match per ~1/4 byte); anything that
/// claims more than this many output bytes per input byte is lying.
const DEFLATE_MAX_RATIO: u64 = 1032;
/// bzip2 can expand runs enormously; bound it generously but finitely.
const BZIP2_MAX_RATIO: u64 = 50_000;

/// How the payload bytes are encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Codec {
    /// Plain bytes.
    Raw,
    /// A gzip stream (one or more members).
    Gzip,
    /// A zlib stream (MetaImage's `CompressedData = True`).
    Zlib,
    /// A bzip2 stream.
    Bzip2,
    /// Whitespace-separated numbers.
    Ascii,
}

/// How many bytes to skip before the data.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) enum Skip {
    /// No skip.
    #[default]
    None,
    /// Skip this many bytes (in the decoded stream for compressed codecs).
    Bytes(u64),
    /// The data is the last bytes of the file (NRRD `byte skip: -1`, MetaImage `HeaderSize = -1`).
    FromEnd,
}

/// Where one file's data starts and how it is laid out.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Placement {
    /// Byte offset where the data part of the file begins (after an attached header).
    pub start: u64,
    /// Lines to skip first (NRRD `line skip`).
    pub line_skip: usize,
    /// Bytes to skip after the lines.
    pub skip: Skip,
    /// The encoding.
    pub codec: Codec,
    /// The header field (or option) that sets `start` or `skip` (`byte skip`, `HeaderSize`,
    /// `vox_offset`, `--raw-offset`), named when it points past the data; empty if none does.
    pub field: &'static str,
}

impl Placement {
    /// Raw data starting at `start`.
    pub fn raw(start: u64) -> Placement {
        Placement {
            start,
            line_skip: 0,
            skip: Skip::Bytes(0),
            codec: Codec::Raw,
            field: "",
        }
    }

    /// ` (from X)` for messages, or nothing.
    fn set_by(&self) -> String {
        if self.field.is_empty() {
            String::new()
        } else {
            format!(" (from {})", self.field)
        }
    }
}

/// Checks declared dimensions before anything is allocated: no zero, no overflow, within the
/// `max_voxels` guard. Returns the voxel count.
pub(crate) fn check_dims(
    path: &Path,
    location: Location,
    dims: [u64; 3],
    max_voxels: u64,
) -> Result<usize> {
    if dims.contains(&0) {
        return Err(Error::new(
            ErrorKind::Header,
            path,
            location,
            format!(
                "dimensions {}x{}x{} contain a zero",
                dims[0], dims[1], dims[2]
            ),
        ));
    }
    let n = dims
        .iter()
        .try_fold(1u64, |a, &d| a.checked_mul(d))
        .filter(|&n| n <= usize::MAX as u64 / 8);
    match n {
        Some(n) if n <= max_voxels => Ok(n as usize),
        _ => Err(Error::new(
            ErrorKind::TooLarge,
            path,
            location,
            format!(
                "dimensions {}x{}x{} are {} voxels, more than the limit of {} (raise it with --max-voxels)",
                dims[0],
                dims[1],
                dims[2],
                n.map_or("too many".to_string(), |n| n.to_string()),
                max_voxels
            ),
        )),
    }
}

fn open(path: &Path) -> Result<(File, u64)> {
    let f = vge_volume::open_regular(path).map_err(|e| Error::io(path, e))?;
    let len = f.metadata().map_err(|e| Error::io(path, e))?.len();
    Ok((f, len))
}

/// Positions a reader at the start of the data: after `start`, `line_skip` lines and (for raw
/// data) the byte skip. Returns the reader, the offset reached and the bytes left in the file.
fn seek_to_data(
    path: &Path,
    layout: &Placement,
    expected: u64,
) -> Result<(BufReader<File>, u64, u64)> {
    let (f, len) = open(path)?;
    let mut r = BufReader::new(f);
    let mut pos = layout.start;
    let past_end = |pos: u64| {
        Error::at_byte(
            ErrorKind::Truncated,
            path,
            len,
            format!(
                "data should start at byte {pos}{} but the file has only {len} bytes",
                layout.set_by()
            ),
        )
    };
    if pos > len {
        return Err(past_end(pos));
    }
    r.seek(SeekFrom::Start(pos))
        .map_err(|e| Error::io(path, e))?;
    let mut line = Vec::new();
    for n in 0..layout.line_skip {
        line.clear();
        let got = (&mut r)
            .take(1 << 20)
            .read_until(b'\n', &mut line)
            .map_err(|e| Error::io(path, e))?;
        if got == 0 {
            return Err(Error::at_byte(
                ErrorKind::Truncated,
                path,
                pos,
                format!(
                    "file ends after {n} of the {} lines to skip",
                    layout.line_skip
                ),
            ));
        }
        pos += got as u64;
    }
    if layout.codec == Codec::Raw {
        match layout.skip {
            Skip::None => {}
            Skip::Bytes(b) => pos = pos.saturating_add(b),
            Skip::FromEnd => pos = len.saturating_sub(expected).max(pos),
        }
        if pos > len {
            return Err(past_end(pos));
        }
        r.seek(SeekFrom::Start(pos))
            .map_err(|e| Error::io(path, e))?;
    }
    Ok((r, pos, len - pos))
}

/// Reads exactly `expected` decoded bytes of binary data from one file.
pub(crate) fn read_bytes(path: &Path, layout: &Placement, expected: usize) -> Result<Vec<u8>> {
    let expected64 = expected as u64;
    let (r, pos, left) = seek_to_data(path, layout, expected64)?;
    let truncated = |got: u64, what: &str| {
        Error::at_byte(
            ErrorKind::Truncated,
            path,
            pos,
            format!(
                "the header declares {expected} bytes of data here but the {what} holds only {got}"
            ),
        )
    };
    match layout.codec {
        Codec::Raw => {
            if left < expected64 {
                return Err(truncated(left, "file"));
            }
            let mut out = vec![0u8; expected];
            let mut r = r;
            r.read_exact(&mut out).map_err(|e| Error::io(path, e))?;
            Ok(out)
        }
        Codec::Gzip | Codec::Zlib | Codec::Bzip2 => {
            let ratio = if layout.codec == Codec::Bzip2 {
                BZIP2_MAX_RATIO
            } else {
                DEFLATE_MAX_RATIO
            };
            let skip = match layout.skip {
                Skip::None => 0,
                Skip::Bytes(b) => b,
                Skip::FromEnd => {
                    return Err(Error::at_byte(
                        ErrorKind::Header,
                        path,
                        pos,
                        "a byte skip of -1 (data at the end) is only valid for raw data",
                    ));
                }
            };
            let want = expected64.saturating_add(skip);
            if want > left.saturating_mul(ratio).saturating_add(64) {
                return Err(Error::at_byte(
                    ErrorKind::Truncated,
                    path,
                    pos,
                    format!(
                        "the header declares {want} bytes of data{} but {left} compressed bytes cannot hold that much",
                        if skip > 0 {
                            layout.set_by()
                        } else {
                            String::new()
                        }
                    ),
                ));
            }
            let mut dec: Box<dyn Read> = match layout.codec {
                Codec::Gzip => Box::new(flate2::bufread::MultiGzDecoder::new(r)),
                Codec::Zlib => Box::new(flate2::bufread::ZlibDecoder::new(r)),
                _ => Box::new(bzip2::bufread::MultiBzDecoder::new(r)),
            };
            let name = match layout.codec {
                Codec::Gzip => "gzip",
                Codec::Zlib => "zlib",
                _ => "bzip2",
            };
            if skip > 0 {
                let skipped = std::io::copy(&mut (&mut dec).take(skip), &mut std::io::sink())
                    .map_err(|e| corrupt(path, pos, name, e))?;
                if skipped < skip {
                    return Err(truncated(0, &format!("{name} stream")));
                }
            }
            let mut out = Vec::with_capacity(expected);
            (&mut dec)
                .take(expected64)
                .read_to_end(&mut out)
                .map_err(|e| corrupt(path, pos, name, e))?;
            if out.len() < expected {
                return Err(truncated(out.len() as u64, &format!("{name} stream")));
            }
            // Read on to the end of the stream so its checksum (gzip CRC-32, zlib Adler-32, bzip2
            // CRC) is verified: a corrupt stream can inflate to the right length. Any data beyond the
            // declared size is decoded into a sink, never kept.
            std::io::copy(&mut dec, &mut std::io::sink())
                .map_err(|e| corrupt(path, pos, name, e))?;
            Ok(out)
        }
        Codec::Ascii => unreachable!("ASCII data is read with read_ascii"),
    }
}

fn corrupt(path: &Path, pos: u64, name: &str, e: std::io::Error) -> Error {
    // A stream cut short (a truncated file) is reported as such, not as corruption.
    let (kind, what) = if e.kind() == std::io::ErrorKind::UnexpectedEof {
        (ErrorKind::Truncated, "ends early (is the file truncated?)")
    } else {
        (ErrorKind::Format, "is corrupt")
    };
    Error::at_byte(
        kind,
        path,
        pos,
        format!("the {name} stream starting here {what}: {e}"),
    )
    .with_source(e)
}

/// Reads `count` whitespace-separated numbers as voxels of `dtype`.
pub(crate) fn read_ascii(
    path: &Path,
    layout: &Placement,
    count: usize,
    dtype: DType,
) -> Result<VoxelData> {
    let (mut r, pos, left) = seek_to_data(path, layout, 0)?;
    // Every number needs at least one character and one separator.
    if (count as u64).saturating_mul(2) > left.saturating_add(1) {
        return Err(Error::at_byte(
            ErrorKind::Truncated,
            path,
            pos,
            format!("the header declares {count} values but {left} bytes of text cannot hold them"),
        ));
    }
    let mut text = String::new();
    r.read_to_string(&mut text).map_err(|e| {
        Error::at_byte(
            ErrorKind::Format,
            path,
            pos,
            format!("ASCII data is not valid text: {e}"),
        )
    })?;
    let mut values = Vec::with_capacity(count);
    let mut offset = 0usize;
    for tok in text.split_ascii_whitespace().take(count) {
        let at = text[offset..].find(tok).map_or(offset, |i| offset + i);
        offset = at + tok.len();
        let v: f64 = tok.parse().map_err(|_| {
            Error::at_byte(
                ErrorKind::Format,
                path,
                pos + at as u64,
                format!("'{}' is not a number", truncate(tok, 40)),
            )
        })?;
        values.push(v);
    }
    if values.len() < count {
        return Err(Error::at_byte(
            ErrorKind::Truncated,
            path,
            pos + text.len() as u64,
            format!(
                "the header declares {count} values but the file holds only {}",
                values.len()
            ),
        ));
    }
    Ok(VoxelData::F64(values).map_to(dtype, |v| v))
}

/// Cuts `s` to at most `n` characters for messages.
pub(crate) fn truncate(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.to_string()
    } else {
        let mut t: String = s.chars().take(n).collect();
        t.push('…');
        t
    }
}

/// The most data files a numbered pattern (NRRD `data file: name%d.raw min max step`, MetaImage
/// `ElementDataFile = name%d.raw min max step`) may name.
pub(crate) const MAX_DATA_FILES: u64 = 1_000_000;

/// The indices of a numbered data-file pattern: `min`, `min + step`, ... up to and including `max`
/// (down to it for a negative step), as [`numbered`] checked them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Numbered {
    min: i64,
    step: i64,
    count: usize,
}

impl Numbered {
    /// How many indices (files) there are: at least 1, at most [`MAX_DATA_FILES`].
    pub fn len(self) -> usize {
        self.count
    }

    /// The indices, in order. None overflows: every one lies between `min` and `max`.
    pub fn indices(self) -> impl ExactSizeIterator<Item = i64> {
        let (min, step) = (i128::from(self.min), i128::from(self.step));
        (0..self.count).map(move |k| {
            let i = min + step * k as i128;
            i64::try_from(i).expect("an index between min and max fits in i64")
        })
    }
}

/// Checks the `min max step` of a numbered data-file pattern, whatever their values (the count is
/// computed in `i128`, so nothing wraps): refuses a step of 0, a step that goes away from `max`,
/// and more than [`MAX_DATA_FILES`] files. The message names no field: the caller adds its own.
pub(crate) fn numbered(min: i64, max: i64, step: i64) -> std::result::Result<Numbered, String> {
    let span = i128::from(max) - i128::from(min);
    if step == 0 || (span != 0 && span.signum() != i128::from(step.signum())) {
        return Err(format!("step {step} never gets from {min} to {max}"));
    }
    let count = span / i128::from(step) + 1;
    if count > i128::from(MAX_DATA_FILES) {
        return Err(format!(
            "{min} to {max} in steps of {step} is {count} files, more than the limit of {MAX_DATA_FILES}"
        ));
    }
    Ok(Numbered {
        min,
        step,
        count: usize::try_from(count).expect("at most MAX_DATA_FILES"),
    })
}

/// Formats one C-printf integer conversion (`%d`, `%03d`, `%i`, `%u`) in `pattern` with `i`.
/// Returns `None` if the pattern holds no such conversion.
pub(crate) fn format_index(pattern: &str, i: i64) -> Option<String> {
    let start = pattern.find('%')?;
    let rest = &pattern[start + 1..];
    let conv = rest.find(|c: char| !(c.is_ascii_digit() || c == '-' || c == '+'))?;
    let spec = &rest[..conv];
    if !matches!(rest.as_bytes()[conv], b'd' | b'i' | b'u') {
        return None;
    }
    let zero = spec.starts_with('0');
    let width: usize = match spec.trim_start_matches(['0', '-', '+']) {
        "" => 0,
        w => w.parse().ok().filter(|&w| w <= 64)?,
    };
    let num = if zero {
        if i < 0 {
            // `unsigned_abs`: `-i` overflows for i64::MIN.
            format!("-{:0w$}", i.unsigned_abs(), w = width.saturating_sub(1))
        } else {
            format!("{i:0width$}")
        }
    } else {
        format!("{i:width$}")
    };
    Some(format!("{}{}{}", &pattern[..start], num, &rest[conv + 1..]))
}

/// Skips forward in a payload: by seeking in a raw file, by decoding into a sink in a stream.
trait Forward: Read {
    fn forward(&mut self, n: u64) -> std::io::Result<()>;
}

impl Forward for BufReader<File> {
    fn forward(&mut self, n: u64) -> std::io::Result<()> {
        self.seek_relative(i64::try_from(n).map_err(std::io::Error::other)?)
    }
}

impl Forward for Box<dyn Read + '_> {
    fn forward(&mut self, n: u64) -> std::io::Result<()> {
        let got = std::io::copy(&mut (&mut **self).take(n), &mut std::io::sink())?;
        if got < n {
            return Err(std::io::ErrorKind::UnexpectedEof.into());
        }
        Ok(())
    }
}

/// Reads the voxels of the box `lo..hi` (exclusive, x fastest) of a `dims` volume of
/// `vsize`-byte voxels from one file: z slab by z slab, each slab's rows `lo[1]..hi[1]` read
/// at once and their x range kept, so no more than one slab's rows are held. Raw data is
/// reached by seeking; compressed data is decoded from the start and past what lies between
/// (it stops at the box's last byte, so the stream's checksum is not verified).
pub(crate) fn read_region(
    path: &Path,
    layout: &Placement,
    dims: [u64; 3],
    vsize: usize,
    (lo, hi): ([u64; 3], [u64; 3]),
) -> Result<Vec<u8>> {
    let v = vsize as u64;
    let total = dims[0] * dims[1] * dims[2] * v;
    let (r, pos, left) = seek_to_data(path, layout, total)?;
    let truncated = |got: u64, what: &str| {
        Error::at_byte(
            ErrorKind::Truncated,
            path,
            pos,
            format!(
                "the header declares {total} bytes of data here but the {what} holds only {got}"
            ),
        )
    };
    let row = dims[0] * v;
    let rows = hi[1] - lo[1];
    let keep = ((hi[0] - lo[0]) * v) as usize;
    let n = (hi[0] - lo[0]) * (hi[1] - lo[1]) * (hi[2] - lo[2]);
    let mut out = Vec::with_capacity((n * v) as usize);
    let mut slab = vec![0u8; (rows * row) as usize];
    let mut copy = |r: &mut dyn Forward, name: &str| -> Result<()> {
        let io = |e: std::io::Error| corrupt(path, pos, name, e);
        let mut at = 0u64;
        for z in lo[2]..hi[2] {
            let first = (z * dims[1] + lo[1]) * row;
            r.forward(first - at).map_err(io)?;
            r.read_exact(&mut slab).map_err(io)?;
            at = first + rows * row;
            for y in 0..rows as usize {
                let s = y * row as usize + (lo[0] * v) as usize;
                out.extend_from_slice(&slab[s..s + keep]);
            }
        }
        Ok(())
    };
    match layout.codec {
        Codec::Raw => {
            if left < total {
                return Err(truncated(left, "file"));
            }
            let mut r = r;
            copy(&mut r, "raw")?;
        }
        Codec::Gzip | Codec::Zlib | Codec::Bzip2 => {
            let (name, mut dec): (&str, Box<dyn Read>) = match layout.codec {
                Codec::Gzip => ("gzip", Box::new(flate2::bufread::MultiGzDecoder::new(r))),
                Codec::Zlib => ("zlib", Box::new(flate2::bufread::ZlibDecoder::new(r))),
                _ => ("bzip2", Box::new(bzip2::bufread::MultiBzDecoder::new(r))),
            };
            if let Skip::Bytes(b) = layout.skip
                && b > 0
            {
                dec.forward(b).map_err(|e| corrupt(path, pos, name, e))?;
            }
            copy(&mut dec, name)?;
        }
        Codec::Ascii => unreachable!("ASCII data has no region read"),
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    #[test]
    fn printf_patterns() {
        assert_eq!(format_index("quarter.%d", 7).unwrap(), "quarter.7");
        assert_eq!(format_index("s%03d.raw", 7).unwrap(), "s007.raw");
        assert_eq!(format_index("s%3d", 7).unwrap(), "s  7");
        assert!(format_index("plain", 1).is_none());
        assert!(format_index("bad%s", 1).is_none());
        // Found by fuzzing: an absurd field width is refused, not a panic.
        assert!(format_index("q.%0000000000007368716760379526712d", 1).is_none());
    }

    #[test]
    fn printf_patterns_at_the_limits() {
        assert_eq!(
            format_index("s%05d", i64::MIN).unwrap(),
            "s-9223372036854775808"
        );
        assert_eq!(format_index("s%05d", -7).unwrap(), "s-0007");
        assert_eq!(
            format_index("s%d", i64::MIN).unwrap(),
            "s-9223372036854775808"
        );
        assert_eq!(
            format_index("s%03d", i64::MAX).unwrap(),
            "s9223372036854775807"
        );
    }

    #[test]
    fn numbered_ranges() {
        let all =
            |min, max, step| numbered(min, max, step).map(|n| n.indices().collect::<Vec<_>>());
        assert_eq!(all(1, 3, 2).unwrap(), [1, 3]);
        assert_eq!(all(1, 4, 2).unwrap(), [1, 3]);
        assert_eq!(all(3, 1, -1).unwrap(), [3, 2, 1]);
        assert_eq!(all(5, 5, 7).unwrap(), [5]);
        assert_eq!(all(5, 5, -7).unwrap(), [5]);
        assert_eq!(all(0, i64::MAX, i64::MAX).unwrap(), [0, i64::MAX]);
        assert_eq!(
            all(i64::MIN, i64::MAX, i64::MAX).unwrap(),
            [i64::MIN, -1, i64::MAX - 1]
        );
        assert_eq!(all(i64::MAX, i64::MIN, i64::MIN).unwrap(), [i64::MAX, -1]);
        assert_eq!(
            all(i64::MAX - 1, i64::MAX, 1).unwrap(),
            [i64::MAX - 1, i64::MAX]
        );
        assert_eq!(
            all(i64::MIN + 1, i64::MIN, -1).unwrap(),
            [i64::MIN + 1, i64::MIN]
        );
        assert_eq!(numbered(1, 1_000_000, 1).unwrap().len(), 1_000_000);
        for (min, max, step) in [
            (i64::MIN, i64::MAX, 1),
            (i64::MAX, i64::MIN, -1),
            (0, 1_000_000, 1),
            (0, 1, 0),
            (0, 0, 0),
            (0, 1, -1),
            (1, 0, 1),
            (i64::MIN, i64::MAX, -1),
            (i64::MAX, i64::MIN, i64::MAX),
        ] {
            let e = numbered(min, max, step).unwrap_err();
            assert!(e.contains(&step.to_string()), "{min} {max} {step}: {e}");
        }
    }

    #[test]
    fn lying_gzip_header_is_refused_before_allocating() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.gz");
        let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
        e.write_all(&[7u8; 1000]).unwrap();
        std::fs::write(&p, e.finish().unwrap()).unwrap();
        let l = Placement {
            codec: Codec::Gzip,
            ..Placement::raw(0)
        };
        assert_eq!(read_bytes(&p, &l, 1000).unwrap(), vec![7u8; 1000]);
        let err = read_bytes(&p, &l, 1 << 40).unwrap_err();
        assert_eq!(err.kind(), ErrorKind::Truncated);
        let err = read_bytes(&p, &l, 2000).unwrap_err();
        assert_eq!(err.kind(), ErrorKind::Truncated, "{err}");
    }

    #[test]
    fn raw_from_end_and_line_skip() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.raw");
        std::fs::write(&p, b"junk line\nmore\nABCD").unwrap();
        let mut l = Placement::raw(0);
        l.skip = Skip::FromEnd;
        assert_eq!(read_bytes(&p, &l, 2).unwrap(), b"CD");
        l.skip = Skip::Bytes(0);
        l.line_skip = 2;
        assert_eq!(read_bytes(&p, &l, 4).unwrap(), b"ABCD");
        assert_eq!(
            read_bytes(&p, &l, 5).unwrap_err().kind(),
            ErrorKind::Truncated
        );
    }

    #[test]
    fn ascii_values() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.txt");
        std::fs::write(&p, "1 2\n3.0 -4").unwrap();
        let l = Placement {
            codec: Codec::Ascii,
            ..Placement::raw(0)
        };
        assert_eq!(
            read_ascii(&p, &l, 4, DType::I16).unwrap(),
            VoxelData::I16(vec![1, 2, 3, -4])
        );
        assert!(read_ascii(&p, &l, 5, DType::I16).is_err());
        std::fs::write(&p, "1 x 3 4").unwrap();
        let e = read_ascii(&p, &l, 4, DType::I16).unwrap_err();
        assert_eq!(e.location(), &Location::Byte(2));
    }

    #[test]
    fn dims_guard() {
        let p = Path::new("v");
        assert!(check_dims(p, Location::File, [100_000; 3], 1 << 30).is_err());
        assert!(check_dims(p, Location::File, [u64::MAX, 2, 2], u64::MAX).is_err());
        assert!(check_dims(p, Location::File, [0, 2, 2], 1 << 30).is_err());
        assert_eq!(
            check_dims(p, Location::File, [2, 3, 4], 1 << 30).unwrap(),
            24
        );
    }
}
