//! Legacy VTK `DATASET STRUCTURED_POINTS` with point `SCALARS`, BINARY (big-endian, as the legacy
//! format specifies) or ASCII.
//!
//! The header is read line by line with hard limits (4 KiB a line, 64 lines) so that a file that is
//! not VTK fails fast; the payload goes through [`payload::read_bytes`](crate::payload::read_bytes)
//! or [`payload::read_ascii`](crate::payload::read_ascii), bounded by what the header declares.

use std::io::{BufRead, BufReader, Read};
use std::path::Path;

use vge_volume::{DType, Geometry, IDENTITY, Volume, VoxelData};

use crate::error::{Error, ErrorKind, Location, Result};
use crate::payload::{Codec, Placement, check_dims, read_ascii, read_bytes};
use crate::{Format, LoadOptions, Loaded, volume_error};

/// Longest header line accepted, in bytes.
const MAX_LINE: usize = 4096;
/// Most header lines read before the data must have started.
const MAX_LINES: usize = 64;

/// The parsed header: everything needed to read the scalars.
#[derive(Clone, Debug, PartialEq)]
struct Header {
    version: String,
    title: String,
    binary: bool,
    /// DIMENSIONS and its line.
    dims: [u64; 3],
    dims_line: usize,
    spacing: Option<[f64; 3]>,
    /// `ASPECT_RATIO` (VTK 1.0) rather than `SPACING`.
    aspect_ratio: bool,
    origin: Option<[f64; 3]>,
    scalars_name: String,
    dtype: DType,
    type_name: String,
    /// Byte offset of the first data byte.
    data_start: u64,
    /// Name of the lookup table, if the line was present.
    lookup_table: Option<String>,
}

/// Reads header lines with the limits above, keeping track of the byte offset.
struct Lines<R> {
    r: R,
    pos: u64,
    line: usize,
}

impl<R: BufRead> Lines<R> {
    /// The next line without its end-of-line bytes, or `None` at the end of the file.
    fn next(&mut self, path: &Path) -> Result<Option<String>> {
        let mut buf = Vec::new();
        let got = (&mut self.r)
            .take(MAX_LINE as u64 + 1)
            .read_until(b'\n', &mut buf)
            .map_err(|e| Error::io(path, e))?;
        if got == 0 {
            return Ok(None);
        }
        self.line += 1;
        if self.line > MAX_LINES {
            return Err(Error::header(
                path,
                self.line,
                format!(
                    "no SCALARS data in the first {MAX_LINES} lines; not a structured-points volume vge can read"
                ),
            ));
        }
        if buf.last() != Some(&b'\n') && got > MAX_LINE {
            return Err(Error::header(
                path,
                self.line,
                format!("header line longer than {MAX_LINE} bytes"),
            ));
        }
        if buf.last() != Some(&b'\n') {
            return Err(Error::new(
                ErrorKind::Truncated,
                path,
                Location::Line(self.line),
                "the file ends inside this header line",
            ));
        }
        self.pos += got as u64;
        while matches!(buf.last(), Some(b'\n' | b'\r')) {
            buf.pop();
        }
        Ok(Some(String::from_utf8_lossy(&buf).into_owned()))
    }

    /// The next line that is not blank, with its number.
    fn next_nonblank(&mut self, path: &Path) -> Result<Option<(usize, String)>> {
        loop {
            match self.next(path)? {
                None => return Ok(None),
                Some(l) if l.trim().is_empty() => continue,
                Some(l) => return Ok(Some((self.line, l))),
            }
        }
    }
}

fn numbers<T: std::str::FromStr>(
    path: &Path,
    line: usize,
    keyword: &str,
    args: &[&str],
    n: usize,
) -> Result<Vec<T>> {
    if args.len() != n {
        return Err(Error::header(
            path,
            line,
            format!("{keyword} needs {n} values, found {}", args.len()),
        ));
    }
    args.iter()
        .map(|a| {
            a.parse::<T>().map_err(|_| {
                Error::header(
                    path,
                    line,
                    format!(
                        "{keyword}: '{}' is not a valid number",
                        crate::payload::truncate(a, 40)
                    ),
                )
            })
        })
        .collect()
}

fn dtype_of(path: &Path, line: usize, name: &str) -> Result<DType> {
    Ok(match name.to_ascii_lowercase().as_str() {
        "unsigned_char" => DType::U8,
        "char" | "signed_char" => DType::I8,
        "unsigned_short" => DType::U16,
        "short" => DType::I16,
        "unsigned_int" => DType::U32,
        "int" => DType::I32,
        "float" => DType::F32,
        "double" => DType::F64,
        _ => {
            return Err(Error::new(
                ErrorKind::Unsupported,
                path,
                Location::Line(line),
                format!(
                    "SCALARS type '{}' is not supported; vge reads unsigned_char, char, short, unsigned_short, int, unsigned_int, float and double",
                    crate::payload::truncate(name, 40)
                ),
            ));
        }
    })
}

/// What the header has declared so far, before its SCALARS line.
#[derive(Default)]
struct Declared {
    dataset: bool,
    dims: Option<([u64; 3], usize)>,
    spacing: Option<[f64; 3]>,
    aspect_ratio: bool,
    origin: Option<[f64; 3]>,
    point_data: Option<(u64, usize)>,
}

impl Declared {
    /// Takes one DATASET, DIMENSIONS, SPACING/ASPECT_RATIO, ORIGIN or POINT_DATA line (`keyword`
    /// lowercased, `word` as written); false for any other keyword.
    fn take(
        &mut self,
        path: &Path,
        n: usize,
        keyword: &str,
        word: &str,
        args: &[&str],
    ) -> Result<bool> {
        match keyword {
            "dataset" => {
                let kind = args.first().copied().unwrap_or("");
                if !kind.eq_ignore_ascii_case("structured_points") {
                    return Err(Error::new(
                        ErrorKind::Unsupported,
                        path,
                        Location::Line(n),
                        format!(
                            "DATASET {} is not supported; vge reads STRUCTURED_POINTS volumes",
                            crate::payload::truncate(kind, 40)
                        ),
                    ));
                }
                if self.dataset {
                    return Err(Error::header(path, n, "a second DATASET line"));
                }
                self.dataset = true;
            }
            "dimensions" => {
                let v: Vec<i64> = numbers(path, n, "DIMENSIONS", args, 3)?;
                if v.iter().any(|&d| d < 1) {
                    return Err(Error::header(
                        path,
                        n,
                        format!(
                            "DIMENSIONS {} {} {}: sizes must be at least 1",
                            v[0], v[1], v[2]
                        ),
                    ));
                }
                self.dims = Some(([v[0] as u64, v[1] as u64, v[2] as u64], n));
            }
            "spacing" | "aspect_ratio" => {
                let v: Vec<f64> = numbers(path, n, word, args, 3)?;
                if v.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
                    return Err(Error::header(
                        path,
                        n,
                        format!(
                            "{} {} {} {}: spacing must be positive and finite",
                            word, v[0], v[1], v[2]
                        ),
                    ));
                }
                self.aspect_ratio = keyword == "aspect_ratio";
                self.spacing = Some([v[0], v[1], v[2]]);
            }
            "origin" => {
                let v: Vec<f64> = numbers(path, n, "ORIGIN", args, 3)?;
                if v.iter().any(|o| !o.is_finite()) {
                    return Err(Error::header(path, n, "ORIGIN must be finite"));
                }
                self.origin = Some([v[0], v[1], v[2]]);
            }
            "point_data" => {
                let v: Vec<u64> = numbers(path, n, "POINT_DATA", args, 1)?;
                self.point_data = Some((v[0], n));
            }
            _ => return Ok(false),
        }
        Ok(true)
    }
}

/// The first three lines: the magic with the version, the title, BINARY or ASCII.
fn read_preamble<R: BufRead>(path: &Path, lines: &mut Lines<R>) -> Result<(String, String, bool)> {
    const MAGIC: &str = "# vtk DataFile Version";
    let not_vtk = || {
        Error::new(
            ErrorKind::Format,
            path,
            Location::Line(1),
            "not a legacy VTK file (the first line is not '# vtk DataFile Version x.y')",
        )
    };
    // Decide on the first bytes, before any line-length rule can apply to a binary file.
    let head = lines.r.fill_buf().map_err(|e| Error::io(path, e))?;
    if !head.starts_with(MAGIC.as_bytes()) {
        return Err(not_vtk());
    }
    let first = lines.next(path)?.unwrap_or_default();
    let version = first
        .strip_prefix(MAGIC)
        .ok_or_else(not_vtk)?
        .trim()
        .to_string();
    let Some(title) = lines.next(path)? else {
        return Err(Error::new(
            ErrorKind::Truncated,
            path,
            Location::Line(2),
            "the file ends before the title line",
        ));
    };
    let binary = match lines.next_nonblank(path)? {
        Some((_, l)) if l.trim().eq_ignore_ascii_case("binary") => true,
        Some((_, l)) if l.trim().eq_ignore_ascii_case("ascii") => false,
        Some((n, l)) => {
            return Err(Error::header(
                path,
                n,
                format!(
                    "expected BINARY or ASCII, found '{}'",
                    crate::payload::truncate(l.trim(), 40)
                ),
            ));
        }
        None => {
            return Err(Error::new(
                ErrorKind::Truncated,
                path,
                Location::Line(lines.line + 1),
                "the file ends before the BINARY/ASCII line",
            ));
        }
    };
    Ok((version, title, binary))
}

fn parse_header<R: BufRead>(path: &Path, r: R) -> Result<Header> {
    let mut lines = Lines { r, pos: 0, line: 0 };
    let (version, title, binary) = read_preamble(path, &mut lines)?;
    let mut declared = Declared::default();
    loop {
        let Some((n, line)) = lines.next_nonblank(path)? else {
            return Err(Error::new(
                ErrorKind::Truncated,
                path,
                Location::Line(lines.line + 1),
                "the file ends before the SCALARS data",
            ));
        };
        let toks: Vec<&str> = line.split_ascii_whitespace().collect();
        let keyword = toks[0].to_ascii_lowercase();
        let args = &toks[1..];
        if !declared.dataset && keyword != "dataset" {
            return Err(Error::header(
                path,
                n,
                format!(
                    "expected DATASET, found '{}'",
                    crate::payload::truncate(toks[0], 40)
                ),
            ));
        }
        if keyword == "scalars" {
            let (dims, dims_line, dtype) = scalars(path, n, args, &declared)?;
            let (data_start, lookup_table) = lookup_table(path, &mut lines, binary);
            return Ok(Header {
                version,
                title,
                binary,
                dims,
                dims_line,
                spacing: declared.spacing,
                aspect_ratio: declared.aspect_ratio,
                origin: declared.origin,
                scalars_name: args[0].to_string(),
                dtype,
                type_name: args[1].to_ascii_lowercase(),
                data_start,
                lookup_table,
            });
        }
        if !declared.take(path, n, &keyword, toks[0], args)? {
            return Err(not_before_scalars(path, n, &keyword, toks[0]));
        }
    }
}

/// Checks a SCALARS line against what came before it: the dimensions, their line, the type.
fn scalars(
    path: &Path,
    n: usize,
    args: &[&str],
    declared: &Declared,
) -> Result<([u64; 3], usize, DType)> {
    let Some((p, pn)) = declared.point_data else {
        return Err(Error::header(path, n, "SCALARS before POINT_DATA"));
    };
    let Some((d, dn)) = declared.dims else {
        return Err(Error::header(path, n, "SCALARS before DIMENSIONS"));
    };
    if !(2..=3).contains(&args.len()) {
        return Err(Error::header(
            path,
            n,
            "SCALARS needs a name, a type and optionally the number of components",
        ));
    }
    let dtype = dtype_of(path, n, args[1])?;
    if let Some(c) = args.get(2)
        && c.parse::<u64>().ok() != Some(1)
    {
        return Err(Error::new(
            ErrorKind::Unsupported,
            path,
            Location::Line(n),
            format!(
                "SCALARS with {} components; vge reads one scalar per point",
                crate::payload::truncate(c, 20)
            ),
        ));
    }
    // The declared sizes are checked before anything else is believed.
    let count = check_dims(path, Location::Line(dn), d, u64::MAX)?;
    if p != count as u64 {
        return Err(Error::header(
            path,
            pn,
            format!(
                "POINT_DATA {p} does not match DIMENSIONS {} x {} x {} = {count}",
                d[0], d[1], d[2]
            ),
        ));
    }
    Ok((d, dn, dtype))
}

/// The optional LOOKUP_TABLE line after SCALARS: where the data starts and the table's name. In
/// binary files the data follows the newline.
fn lookup_table<R: BufRead>(
    path: &Path,
    lines: &mut Lines<R>,
    binary: bool,
) -> (u64, Option<String>) {
    let mut data_start = lines.pos;
    let mut lookup_table = None;
    let before = (lines.pos, lines.line);
    let next = if binary {
        lines.next(path).ok().flatten()
    } else {
        lines.next_nonblank(path).ok().flatten().map(|(_, l)| l)
    };
    match next {
        Some(l)
            if l.trim_start()
                .get(..12)
                .is_some_and(|k| k.eq_ignore_ascii_case("lookup_table")) =>
        {
            lookup_table = Some(l.trim_start()[12..].trim().to_string());
            data_start = lines.pos;
        }
        _ => (lines.pos, lines.line) = before,
    }
    (data_start, lookup_table)
}

/// The error for a keyword that may not come before the point SCALARS (`keyword` lowercased,
/// `word` as written).
fn not_before_scalars(path: &Path, n: usize, keyword: &str, word: &str) -> Error {
    match keyword {
        "cell_data" => Error::new(
            ErrorKind::Unsupported,
            path,
            Location::Line(n),
            "CELL_DATA before the point SCALARS; vge reads point scalars of structured points",
        ),
        "color_scalars"
        | "vectors"
        | "normals"
        | "tensors"
        | "texture_coordinates"
        | "field"
        | "lookup_table"
        | "global_ids"
        | "pedigree_ids" => Error::new(
            ErrorKind::Unsupported,
            path,
            Location::Line(n),
            format!("{word} before SCALARS is not supported; vge reads one SCALARS array per file"),
        ),
        "metadata" => Error::new(
            ErrorKind::Unsupported,
            path,
            Location::Line(n),
            "METADATA blocks before SCALARS are not supported",
        ),
        _ => Error::header(
            path,
            n,
            format!(
                "unexpected '{}' in a STRUCTURED_POINTS header",
                crate::payload::truncate(word, 40)
            ),
        ),
    }
}

/// Reads a legacy VTK STRUCTURED_POINTS file.
pub(crate) fn read(path: &Path, opts: &LoadOptions) -> Result<Loaded> {
    let f = vge_volume::open_regular(path).map_err(|e| Error::io(path, e))?;
    let h = parse_header(path, BufReader::new(f))?;
    let count = check_dims(path, Location::Line(h.dims_line), h.dims, opts.max_voxels)?;
    let layout = Placement::raw(h.data_start);
    let data = if h.binary {
        let bytes = read_bytes(path, &layout, count * h.dtype.size())?;
        VoxelData::from_bytes(h.dtype, &bytes, vge_volume::Endian::Big)
    } else {
        read_ascii(
            path,
            &Placement {
                codec: Codec::Ascii,
                ..layout
            },
            count,
            h.dtype,
        )?
    };
    let spacing = h.spacing.unwrap_or([1.0; 3]);
    let geometry = Geometry::new(h.dims.map(|d| d as usize), spacing);
    let mut volume =
        Volume::new(geometry, data).map_err(|e| volume_error(path, Location::File, e))?;
    volume
        .set_orientation(h.origin.unwrap_or([0.0; 3]), IDENTITY)
        .map_err(|e| volume_error(path, Location::File, e))?;
    let mut notes = vec![format!(
        "legacy VTK {} {} STRUCTURED_POINTS, SCALARS '{}' {} ({}), data at byte {}",
        h.version,
        if h.binary {
            "BINARY (big-endian)"
        } else {
            "ASCII"
        },
        crate::payload::truncate(&h.scalars_name, 40),
        h.type_name,
        h.dtype,
        h.data_start
    )];
    let title = h.title.trim();
    if !title.is_empty() {
        notes.push(format!("title: {}", crate::payload::truncate(title, 80)));
    }
    match (h.spacing, h.aspect_ratio) {
        (None, _) => notes.push("no SPACING in the header; 1, 1, 1 was used".into()),
        (Some(_), true) => notes.push("spacing from ASPECT_RATIO".into()),
        _ => {}
    }
    if let Some(t) = &h.lookup_table
        && !t.eq_ignore_ascii_case("default")
    {
        notes.push(format!(
            "LOOKUP_TABLE '{}' was ignored",
            crate::payload::truncate(t, 40)
        ));
    }
    Ok(Loaded {
        volume,
        format: Format::Vtk,
        files: vec![path.to_path_buf()],
        notes,
        region: None,
        series: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Header> {
        parse_header(Path::new("t.vtk"), text.as_bytes())
    }

    const GOOD: &str = "# vtk DataFile Version 3.0\nmy title\nBINARY\nDATASET STRUCTURED_POINTS\n\
                        DIMENSIONS 4 3 2\nSPACING 0.5 1 2\nORIGIN -1 0 3\nPOINT_DATA 24\n\
                        SCALARS density short 1\nLOOKUP_TABLE default\n";

    #[test]
    fn good_header() {
        let h = parse(GOOD).unwrap();
        assert_eq!(h.dims, [4, 3, 2]);
        assert_eq!(h.spacing, Some([0.5, 1.0, 2.0]));
        assert_eq!(h.origin, Some([-1.0, 0.0, 3.0]));
        assert_eq!(h.dtype, DType::I16);
        assert_eq!(h.data_start, GOOD.len() as u64);
        assert!(h.binary && !h.aspect_ratio);
        assert_eq!(h.version, "3.0");
        assert_eq!(h.lookup_table.as_deref(), Some("default"));
    }

    #[test]
    fn keywords_any_order_any_case_no_lookup_table() {
        let t = "# vtk DataFile Version 2.0\n\nascii\n\ndataset structured_points\r\norigin 0 0 0\r\n\
                 aspect_ratio 2 2 2\ndimensions 2 2 1\n\npoint_data 4\nscalars s float\n1 2 3 4\n";
        let h = parse(t).unwrap();
        assert!(!h.binary && h.aspect_ratio);
        assert_eq!(h.dtype, DType::F32);
        assert_eq!(h.lookup_table, None);
        assert_eq!(&t[h.data_start as usize..], "1 2 3 4\n");
        // Binary without LOOKUP_TABLE: data right after the SCALARS newline.
        let t = "# vtk DataFile Version 2.0\nx\nBINARY\nDATASET STRUCTURED_POINTS\nDIMENSIONS 2 1 1\n\
                 POINT_DATA 2\nSCALARS s unsigned_char\n\n\n";
        let h = parse(t).unwrap();
        assert_eq!(h.data_start as usize, t.len() - 2);
    }

    #[test]
    fn errors_name_the_line() {
        let e = parse(&GOOD.replace("DIMENSIONS 4 3 2", "DIMENSIONS 4 -3 2")).unwrap_err();
        assert_eq!(
            (e.kind(), e.location()),
            (ErrorKind::Header, &Location::Line(5))
        );
        let e = parse(&GOOD.replace("SPACING 0.5 1 2", "SPACING 0.5 0 2")).unwrap_err();
        assert_eq!(
            (e.kind(), e.location()),
            (ErrorKind::Header, &Location::Line(6))
        );
        let e = parse(&GOOD.replace("SPACING 0.5 1 2", "SPACING 0.5 nan 2")).unwrap_err();
        assert_eq!(e.location(), &Location::Line(6));
        let e = parse(&GOOD.replace("POINT_DATA 24", "POINT_DATA 25")).unwrap_err();
        assert_eq!(e.location(), &Location::Line(8));
        assert!(e.message().contains("does not match"));
        let e = parse(&GOOD.replace(" short 1", " bit")).unwrap_err();
        assert_eq!(
            (e.kind(), e.location()),
            (ErrorKind::Unsupported, &Location::Line(9))
        );
        let e = parse(&GOOD.replace(" short 1", " short 3")).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Unsupported);
        let e = parse(&GOOD.replace("STRUCTURED_POINTS", "POLYDATA")).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Unsupported);
        assert!(e.message().contains("POLYDATA"));
        let e = parse(&GOOD.replace("BINARY", "BINARI")).unwrap_err();
        assert_eq!(e.location(), &Location::Line(3));
        let e = parse(&GOOD.replace("ORIGIN -1 0 3", "ORIGIN -1 0")).unwrap_err();
        assert_eq!(e.location(), &Location::Line(7));
        let e = parse(&GOOD.replace("ORIGIN -1 0 3", "VECTORS v float")).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Unsupported);
        let e = parse(&GOOD.replace("ORIGIN -1 0 3", "BOGUS 1")).unwrap_err();
        assert_eq!(
            (e.kind(), e.location()),
            (ErrorKind::Header, &Location::Line(7))
        );
        let e = parse("hello\n").unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Format);
        let e = parse(&GOOD[..GOOD.find("SPACING").unwrap()]).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Truncated);
        let e = parse(&GOOD.replace("DIMENSIONS 4 3 2", "DIMENSIONS 100000 100000 100000"))
            .unwrap_err();
        assert_eq!(
            e.location(),
            &Location::Line(8),
            "POINT_DATA mismatch is reported: {e}"
        );
    }

    #[test]
    fn header_limits() {
        let long = format!("# vtk DataFile Version 3.0\n{}\nBINARY\n", "x".repeat(5000));
        let e = parse(&long).unwrap_err();
        assert!(e.message().contains("longer than"), "{e}");
        let many = format!(
            "# vtk DataFile Version 3.0\nt\nBINARY\nDATASET STRUCTURED_POINTS\n{}",
            "ORIGIN 0 0 0\n".repeat(100)
        );
        let e = parse(&many).unwrap_err();
        assert_eq!(e.location(), &Location::Line(65));
    }
}
