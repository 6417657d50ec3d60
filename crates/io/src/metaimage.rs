//! MetaImage (ITK): `.mha` with the data attached, `.mhd` with a data file; `CompressedData = True`
//! (zlib); `ElementDataFile` as `LOCAL`, one file, `LIST` or a `%d` pattern with min/max/step.
//!
//! Written here because no maintained Rust crate reads MetaImage (the header is `Key = Value` text;
//! see <https://itk.org/Wiki/ITK/MetaIO/Documentation>).

use std::path::{Path, PathBuf};

use vge_volume::{DType, Geometry, IDENTITY, Volume, VoxelData};

use crate::error::{Error, ErrorKind, Location, Result};
use crate::header::{self, Line};
use crate::payload::{Codec, Placement, Skip, check_dims, read_ascii, read_bytes};
use crate::{Format, LoadOptions, Loaded, progress, volume_error};

/// Keys that may open a MetaImage header.
const FIRST_KEYS: &[&str] = &[
    "ObjectType",
    "ObjectSubType",
    "NDims",
    "Comment",
    "Name",
    "TransformType",
    "ID",
    "ParentID",
    "FormTypeName",
];

/// True if the first line of `head` is a MetaImage `Key = Value` line with a key that opens headers.
pub(crate) fn looks_like(head: &[u8]) -> bool {
    let end = head.iter().position(|&b| b == b'\n').unwrap_or(head.len());
    let Ok(first) = std::str::from_utf8(&head[..end]) else {
        return false;
    };
    match first.split_once('=') {
        Some((k, _)) => FIRST_KEYS.iter().any(|f| k.trim().eq_ignore_ascii_case(f)),
        None => false,
    }
}

/// Maps a `MET_*` element type to a voxel type.
pub(crate) fn parse_type(s: &str) -> Option<std::result::Result<DType, &'static str>> {
    Some(Ok(match s {
        "MET_UCHAR" | "MET_UINT8" => DType::U8,
        "MET_CHAR" | "MET_INT8" => DType::I8,
        "MET_USHORT" | "MET_UINT16" => DType::U16,
        "MET_SHORT" | "MET_INT16" => DType::I16,
        "MET_UINT" | "MET_UINT32" => DType::U32,
        "MET_INT" | "MET_INT32" => DType::I32,
        "MET_FLOAT" => DType::F32,
        "MET_DOUBLE" => DType::F64,
        // MetaIO's LONG is 4 bytes on every platform ITK writes it from.
        "MET_ULONG" => DType::U32,
        "MET_LONG" => DType::I32,
        "MET_LONG_LONG" | "MET_ULONG_LONG" | "MET_INT64" | "MET_UINT64" => {
            return Some(Err("64-bit integers"));
        }
        t if t.ends_with("_ARRAY") => return Some(Err("vector elements")),
        _ => return None,
    }))
}

/// The `MET_*` name vge writes for a voxel type.
pub(crate) fn type_name(t: DType) -> &'static str {
    match t {
        DType::U8 => "MET_UCHAR",
        DType::I8 => "MET_CHAR",
        DType::U16 => "MET_USHORT",
        DType::I16 => "MET_SHORT",
        DType::U32 => "MET_UINT",
        DType::I32 => "MET_INT",
        DType::F32 => "MET_FLOAT",
        DType::F64 => "MET_DOUBLE",
    }
}

fn bool_value(path: &Path, line: usize, key: &str, v: &str) -> Result<bool> {
    match v.to_ascii_lowercase().as_str() {
        "true" | "1" | "yes" => Ok(true),
        "false" | "0" | "no" => Ok(false),
        _ => Err(Error::header(
            path,
            line,
            format!("{key} = '{v}' is not True or False"),
        )),
    }
}

/// The header fields vge uses, with the line each came from.
struct Fields {
    ndims: Option<(usize, usize)>,
    dim_size: Option<(Vec<u64>, usize)>,
    dtype: Option<DType>,
    spacing: Option<(Vec<f64>, usize)>,
    elem_size: Option<(Vec<f64>, usize)>,
    origin: Option<(Vec<f64>, usize)>,
    matrix: Option<(Vec<f64>, usize)>,
    big: bool,
    binary: bool,
    compressed: bool,
    header_size: Skip,
    /// `ElementDataFile`: its value, its line and the index of that line in the header.
    data: Option<(String, usize, usize)>,
    /// `SampleUnits` (vge's own key, as NRRD's `sample units`; other readers skip it).
    units: Option<String>,
}

/// Parses the `Key = Value` lines up to `ElementDataFile` (which must be the last field).
fn parse_fields(path: &Path, lines: &[Line]) -> Result<Fields> {
    let mut f = Fields {
        ndims: None,
        dim_size: None,
        dtype: None,
        spacing: None,
        elem_size: None,
        origin: None,
        matrix: None,
        big: false,
        binary: true,
        compressed: false,
        header_size: Skip::None,
        data: None,
        units: None,
    };
    for (idx, Line { number: n, text }) in lines.iter().enumerate() {
        let n = *n;
        if text.trim().is_empty() {
            continue;
        }
        let Some((k, v)) = text.split_once('=') else {
            return Err(Error::header(
                path,
                n,
                format!(
                    "'{}' is not a 'Key = Value' line",
                    crate::payload::truncate(text, 60)
                ),
            ));
        };
        let (k, v) = (k.trim(), v.trim());
        if k == "ElementDataFile" {
            f.data = Some((v.to_string(), n, idx));
            break;
        }
        parse_field(&mut f, path, n, k, v)?;
    }
    Ok(f)
}

/// Takes one `Key = Value` field at header line `n` into `f`.
fn parse_field(f: &mut Fields, path: &Path, n: usize, k: &str, v: &str) -> Result<()> {
    match k {
        "ObjectType" if !v.eq_ignore_ascii_case("Image") => {
            return Err(Error::new(
                ErrorKind::Unsupported,
                path,
                Location::Line(n),
                format!("ObjectType {v} is not an image"),
            ));
        }
        "NDims" => {
            let d: usize = v
                .parse()
                .ok()
                .filter(|d| (1..=4).contains(d))
                .ok_or_else(|| Error::header(path, n, format!("NDims = '{v}' must be 1 to 4")))?;
            f.ndims = Some((d, n));
        }
        "DimSize" => f.dim_size = Some((header::numbers(path, n, k, v)?, n)),
        "ElementType" => match parse_type(v) {
            Some(Ok(t)) => f.dtype = Some(t),
            Some(Err(what)) => {
                return Err(Error::new(
                    ErrorKind::Unsupported,
                    path,
                    Location::Line(n),
                    format!("ElementType {v} ({what}) is not supported"),
                ));
            }
            None => return Err(Error::header(path, n, format!("unknown ElementType '{v}'"))),
        },
        "ElementNumberOfChannels" if v != "1" => {
            return Err(Error::new(
                ErrorKind::Unsupported,
                path,
                Location::Line(n),
                format!("ElementNumberOfChannels = {v}: only scalar images are supported"),
            ));
        }
        "ElementSpacing" => f.spacing = Some((header::numbers(path, n, k, v)?, n)),
        "ElementSize" => f.elem_size = Some((header::numbers(path, n, k, v)?, n)),
        "Offset" | "Position" | "Origin" => f.origin = Some((header::numbers(path, n, k, v)?, n)),
        "TransformMatrix" | "Rotation" | "Orientation" => {
            f.matrix = Some((header::numbers(path, n, k, v)?, n))
        }
        "ElementByteOrderMSB" | "BinaryDataByteOrderMSB" => f.big = bool_value(path, n, k, v)?,
        "BinaryData" => f.binary = bool_value(path, n, k, v)?,
        "CompressedData" => f.compressed = bool_value(path, n, k, v)?,
        "SampleUnits" if !v.is_empty() => f.units = Some(v.to_string()),
        "HeaderSize" => {
            f.header_size = match v.parse::<i64>() {
                Ok(-1) => Skip::FromEnd,
                Ok(b) if b >= 0 => Skip::Bytes(b as u64),
                _ => {
                    return Err(Error::header(
                        path,
                        n,
                        format!("HeaderSize = '{v}' must be -1 or a count"),
                    ));
                }
            }
        }
        _ => {}
    }
    Ok(())
}

/// Reads a `.mha` or `.mhd` file.
pub(crate) fn read(path: &Path, opts: &LoadOptions) -> Result<Loaded> {
    // ElementDataFile is the last field; a LIST is followed by file names to the end of the file.
    let mut list = false;
    let (lines, header_end) = header::read_lines(path, |l| match l.split_once('=') {
        Some((k, v)) if k.trim() == "ElementDataFile" => {
            let v = v.trim();
            list = v.split_whitespace().next() == Some("LIST");
            !list
        }
        _ => false,
    })?;
    let f = parse_fields(path, &lines)?;
    let last = lines.len().max(1);
    let missing =
        |what: &str| Error::header(path, last, format!("required field '{what}' is missing"));
    let (ndims, nd_line) = f.ndims.ok_or_else(|| missing("NDims"))?;
    let (sizes, size_line) = f.dim_size.clone().ok_or_else(|| missing("DimSize"))?;
    let dtype = f.dtype.ok_or_else(|| missing("ElementType"))?;
    let (data_value, data_line, data_idx) =
        f.data.clone().ok_or_else(|| missing("ElementDataFile"))?;
    if sizes.len() != ndims {
        return Err(Error::header(
            path,
            size_line,
            format!(
                "DimSize has {} values but NDims (line {nd_line}) is {ndims}",
                sizes.len()
            ),
        ));
    }
    if ndims == 4 && sizes[3] != 1 {
        return Err(Error::new(
            ErrorKind::Unsupported,
            path,
            Location::Line(size_line),
            "a 4-D MetaImage with more than one time point is not a scalar volume",
        ));
    }
    let mut dims = [1u64; 3];
    dims[..ndims.min(3)].copy_from_slice(&sizes[..ndims.min(3)]);
    let count = check_dims(path, Location::Line(size_line), dims, opts.max_voxels)?;
    let geometry = geometry(path, &f, ndims, dims, last)?;

    let codec = match (f.binary, f.compressed) {
        (false, _) => Codec::Ascii,
        (true, true) => Codec::Zlib,
        (true, false) => Codec::Raw,
    };
    let rest = &lines[data_idx + 1..];
    let (files, start) = data_files(path, &data_value, data_line, rest, header_end, count)?;
    let per_file = header::per_file(path, data_line, count, files.len())?;
    let layout = Placement {
        start,
        line_skip: 0,
        skip: if start > 0 { Skip::None } else { f.header_size },
        codec,
        field: "HeaderSize",
    };
    // A region of one binary data file is read by itself; anything else whole (and cut).
    let whole = geometry;
    let region = match &opts.region {
        Some(r) if files.len() == 1 && codec != Codec::Ascii => {
            Some(crate::clamp_region(path, r, whole.dims)?)
        }
        _ => None,
    };
    let (geometry, voxels) = match region {
        None => (
            whole.clone(),
            read_data(path, &files, &layout, per_file, dtype, f.big, opts)?,
        ),
        Some(r) => {
            let box_ = (r.lo.map(|x| x as u64), r.hi.map(|x| x as u64));
            let bytes = crate::payload::read_region(&files[0], &layout, dims, dtype.size(), box_)
                .map_err(|e| e.via(path, "ElementDataFile"))?;
            let mut g = whole.clone();
            g.dims = [0, 1, 2].map(|a| r.hi[a] - r.lo[a]);
            g.origin = whole.index_to_world(r.lo.map(|x| x as f64));
            (
                g,
                vge_volume::VoxelData::from_bytes(dtype, &bytes, vge_volume::Endian::big_if(f.big)),
            )
        }
    };
    let mut volume =
        Volume::new(geometry, voxels).map_err(|e| volume_error(path, Location::Line(last), e))?;
    volume.meta.units = f.units.clone();
    let mut notes = Vec::new();
    if files.len() > 1 {
        notes.push(format!("data read from {} files", files.len()));
    }
    Ok(Loaded {
        volume,
        format: Format::MetaImage,
        files,
        notes,
        region: region.map(|r| crate::RegionRead { whole, lo: r.lo }),
        series: None,
    })
}

/// The geometry of a volume of `dims`: spacing (ElementSpacing, else ElementSize), origin and
/// direction of the first three axes.
fn geometry(
    path: &Path,
    f: &Fields,
    ndims: usize,
    dims: [u64; 3],
    last: usize,
) -> Result<Geometry> {
    let geo_vec =
        |v: &Option<(Vec<f64>, usize)>, what: &str, fill: f64| -> Result<Option<[f64; 3]>> {
            let Some((vals, line)) = v else {
                return Ok(None);
            };
            if vals.len() < ndims.min(3) {
                return Err(Error::header(
                    path,
                    *line,
                    format!("{what} has {} values, {ndims} expected", vals.len()),
                ));
            }
            let mut out = [fill; 3];
            out[..ndims.min(3)].copy_from_slice(&vals[..ndims.min(3)]);
            Ok(Some(out))
        };
    let sp = geo_vec(&f.spacing, "ElementSpacing", 1.0)?
        .or(geo_vec(&f.elem_size, "ElementSize", 1.0)?)
        .unwrap_or([1.0; 3]);
    if let Some(bad) = sp.iter().find(|s| !(s.is_finite() && **s > 0.0)) {
        let line = f
            .spacing
            .as_ref()
            .or(f.elem_size.as_ref())
            .map_or(last, |(_, l)| *l);
        return Err(Error::header(
            path,
            line,
            format!("spacing {bad} must be positive and finite"),
        ));
    }
    let org = geo_vec(&f.origin, "Offset", 0.0)?.unwrap_or([0.0; 3]);
    let mut direction = IDENTITY;
    if let Some((m, line)) = &f.matrix {
        let n = ndims.min(3);
        if m.len() != ndims * ndims {
            return Err(Error::header(
                path,
                *line,
                format!(
                    "TransformMatrix has {} values, {} expected",
                    m.len(),
                    ndims * ndims
                ),
            ));
        }
        // MetaIO stores the direction of axis i as values i*N .. i*N+N (ITK's MetaImageIO).
        for axis in 0..n {
            for r in 0..n {
                direction[r][axis] = m[axis * ndims + r];
            }
        }
    }
    Ok(Geometry {
        dims: dims.map(|d| d as usize),
        spacing: sp,
        origin: org,
        direction,
    })
}

/// The files `ElementDataFile` names (`LOCAL`: this one, data after the header at
/// `header_end`; `LIST`: the names on the `rest` of the lines; a `%d` pattern with min, max and
/// step; else one file name), and where their data starts. `count`: the voxels, which bound the
/// number of files of a pattern before their names are made.
fn data_files(
    path: &Path,
    data_value: &str,
    data_line: usize,
    rest: &[Line],
    header_end: u64,
    count: usize,
) -> Result<(Vec<PathBuf>, u64)> {
    let parts: Vec<&str> = data_value.split_whitespace().collect();
    Ok(match parts.as_slice() {
        ["LOCAL"] => (vec![path.to_path_buf()], header_end),
        ["LIST", ..] => {
            let v: Vec<PathBuf> = rest
                .iter()
                .map(|l| l.text.trim())
                .filter(|t| !t.is_empty())
                .map(|t| header::relative_to(path, t))
                .collect();
            if v.is_empty() {
                return Err(Error::header(
                    path,
                    data_line,
                    "ElementDataFile = LIST is followed by no file names",
                ));
            }
            (v, 0)
        }
        [pattern, min, max, step] if pattern.contains('%') => {
            let num = |s: &str| {
                s.parse::<i64>().map_err(|_| {
                    Error::header(
                        path,
                        data_line,
                        format!("ElementDataFile: '{s}' is not an integer"),
                    )
                })
            };
            let (min, max, step) = (num(min)?, num(max)?, num(step)?);
            // MetaIO counts up only.
            if step <= 0 {
                return Err(Error::header(
                    path,
                    data_line,
                    format!("ElementDataFile: step {step} must be positive"),
                ));
            }
            let n = header::numbered_pattern(
                path,
                data_line,
                "ElementDataFile",
                pattern,
                [min, max, step],
            )?;
            // No more files than the volume has voxels, checked before a name is made.
            header::per_file(path, data_line, count, n.len())?;
            (
                header::pattern_files(path, data_line, "ElementDataFile", pattern, n)?,
                0,
            )
        }
        _ => (vec![header::relative_to(path, data_value)], 0),
    })
}

/// Reads `per_file` voxels from each of `files` in order (zlib data may turn out to be gzip); an
/// error about a data file also names the header `path`.
fn read_data(
    path: &Path,
    files: &[PathBuf],
    layout: &Placement,
    per_file: usize,
    dtype: DType,
    big: bool,
    opts: &LoadOptions,
) -> Result<VoxelData> {
    let pb = progress::bar(
        files.len() as u64,
        "files",
        opts.progress && files.len() > 200,
    );
    let mut bytes = Vec::new();
    let mut ascii: Vec<f64> = Vec::new();
    for f in files {
        let mut read_one = || -> Result<()> {
            let mut layout = *layout;
            if layout.codec == Codec::Zlib && is_gzip(f, layout.start)? {
                layout.codec = Codec::Gzip;
            }
            if layout.codec == Codec::Ascii {
                if let VoxelData::F64(v) = read_ascii(f, &layout, per_file, DType::F64)? {
                    ascii.extend(v);
                }
            } else {
                bytes.extend_from_slice(&read_bytes(f, &layout, per_file * dtype.size())?);
            }
            Ok(())
        };
        read_one().map_err(|e| e.via(path, "ElementDataFile"))?;
        pb.inc(1);
    }
    pb.finish_and_clear();
    Ok(if layout.codec == Codec::Ascii {
        VoxelData::F64(ascii).map_to(dtype, |v| v)
    } else {
        VoxelData::from_bytes(dtype, &bytes, vge_volume::Endian::big_if(big))
    })
}

/// MetaIO inflates with automatic zlib/gzip detection; so do we.
fn is_gzip(path: &Path, start: u64) -> Result<bool> {
    use std::io::{Read, Seek, SeekFrom};
    let mut f = vge_volume::open_regular(path).map_err(|e| Error::io(path, e))?;
    f.seek(SeekFrom::Start(start))
        .map_err(|e| Error::io(path, e))?;
    let mut magic = [0u8; 2];
    Ok(f.read_exact(&mut magic).is_ok() && magic == [0x1f, 0x8b])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sniffing() {
        assert!(looks_like(b"ObjectType = Image\n"));
        assert!(looks_like(b"NDims=3\n"));
        assert!(!looks_like(b"DimSize = 3\n"));
        assert!(!looks_like(b"hello world"));
    }

    #[test]
    fn mhd_with_pattern_and_matrix() {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("s1.raw"), [0u8, 1, 0, 2]).unwrap();
        std::fs::write(d.path().join("s2.raw"), [0u8, 3, 0, 4]).unwrap();
        let p = d.path().join("v.mhd");
        std::fs::write(
            &p,
            "ObjectType = Image\nNDims = 3\nDimSize = 2 1 2\nElementType = MET_SHORT\n\
             ElementSpacing = 0.5 0.5 2\nOffset = 1 2 3\nTransformMatrix = 0 1 0 -1 0 0 0 0 1\n\
             ElementByteOrderMSB = True\nElementDataFile = s%d.raw 1 2 1\n",
        )
        .unwrap();
        let l = read(&p, &LoadOptions::default()).unwrap();
        assert_eq!(l.volume.data(), &VoxelData::I16(vec![1, 2, 3, 4]));
        let g = l.volume.geometry();
        assert_eq!(g.origin, [1.0, 2.0, 3.0]);
        // axis 0 points along +y, axis 1 along -x
        assert_eq!(g.direction[1][0], 1.0);
        assert_eq!(g.direction[0][1], -1.0);
        assert_eq!(l.files.len(), 2);
    }

    #[test]
    fn bad_fields_name_the_line() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("b.mha");
        std::fs::write(
            &p,
            "NDims = 3\nDimSize = 2 2\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n",
        )
        .unwrap();
        assert_eq!(
            read(&p, &LoadOptions::default()).unwrap_err().location(),
            &Location::Line(2)
        );
        std::fs::write(
            &p,
            "NDims = 3\nDimSize = 2 2 2\nElementType = MET_QUAT\nElementDataFile = LOCAL\n",
        )
        .unwrap();
        assert_eq!(
            read(&p, &LoadOptions::default()).unwrap_err().location(),
            &Location::Line(3)
        );
        std::fs::write(&p, "NDims = 3\nDimSize = 2 2 2\nElementSpacing = 1 -1 1\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n").unwrap();
        assert_eq!(
            read(&p, &LoadOptions::default()).unwrap_err().location(),
            &Location::Line(3)
        );
    }

    /// Numbered `ElementDataFile` patterns near the i64 limits: an error naming the field, never
    /// an overflow or an endless loop.
    #[test]
    fn extreme_data_file_patterns() {
        let d = tempfile::tempdir().unwrap();
        let header = |range: &str| {
            format!(
                "NDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\n\
                 ElementDataFile = s%d.raw {range}\n"
            )
        };
        let p = d.path().join("x.mhd");
        for range in [
            "-9223372036854775808 9223372036854775807 1",
            "9223372036854775807 -9223372036854775808 -1",
            "9223372036854775807 -9223372036854775808 1",
            "0 9223372036854775807 0",
            "0 1000000 1",
            "1 9 1",
            "0 -1 9223372036854775807",
        ] {
            std::fs::write(&p, header(range)).unwrap();
            let e = read(&p, &LoadOptions::default()).unwrap_err();
            assert_eq!(e.location(), &Location::Line(4), "{range}: {e}");
            assert!(
                e.message().starts_with("ElementDataFile: ") || e.message().contains("data files"),
                "{range}: {e}"
            );
            assert_eq!(e.path(), p);
        }
        // Two files, 0 and i64::MAX: both are named (the step past max used to overflow).
        std::fs::write(d.path().join("s0.raw"), [1u8, 2, 3, 4]).unwrap();
        std::fs::write(&p, header("0 9223372036854775807 9223372036854775807")).unwrap();
        let e = read(&p, &LoadOptions::default()).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Io, "{e}");
        assert_eq!(e.path(), d.path().join("s9223372036854775807.raw"));
        assert_eq!(e.referrer(), Some((p.as_path(), "ElementDataFile")));
        // Up to i64::MAX included.
        std::fs::write(d.path().join("s9223372036854775806.raw"), [5u8, 6, 7, 8]).unwrap();
        std::fs::write(d.path().join("s9223372036854775807.raw"), [9u8, 10, 11, 12]).unwrap();
        std::fs::write(&p, header("9223372036854775806 9223372036854775807 1")).unwrap();
        let l = read(&p, &LoadOptions::default()).unwrap();
        assert_eq!(
            l.volume.data(),
            &VoxelData::U8(vec![5, 6, 7, 8, 9, 10, 11, 12])
        );
    }

    #[test]
    fn extreme_header_size_names_the_field() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("x.mhd");
        std::fs::write(d.path().join("x.raw"), [1u8; 8]).unwrap();
        for (size, compressed) in [
            ("9223372036854775807", false),
            ("9223372036854775807", true),
            ("9223372036854775808", false),
            ("-9223372036854775808", false),
        ] {
            std::fs::write(
                &p,
                format!(
                    "NDims = 1\nDimSize = 4\nElementType = MET_UCHAR\nCompressedData = {compressed}\n\
                     HeaderSize = {size}\nElementDataFile = x.raw\n"
                ),
            )
            .unwrap();
            let e = read(&p, &LoadOptions::default()).unwrap_err();
            assert!(e.message().contains("HeaderSize"), "{size}: {e}");
        }
    }
}
