//! NRRD: attached (`.nrrd`) and detached (`.nhdr`) headers; raw, gzip, bzip2 and ASCII encodings;
//! `data file` as one file, a `%d` pattern with min/max/step, or `LIST`; `byte skip`, `line skip`.
//!
//! Written here because no maintained Rust crate reads NRRD (the format is a short text header;
//! see <http://teem.sourceforge.net/nrrd/format.html>).

use std::path::{Path, PathBuf};

use vge_volume::{DType, Geometry, IDENTITY, Volume, VoxelData};

use crate::error::{Error, ErrorKind, Location, Result};
use crate::header::{self, Line};
use crate::payload::{
    Codec, Numbered, Placement, Skip, check_dims, read_ascii, read_bytes, read_region,
};
use crate::{Format, LoadOptions, Loaded, Series, progress, volume_error};

/// Maps a NRRD type name to a voxel type.
pub(crate) fn parse_type(s: &str) -> Option<std::result::Result<DType, &'static str>> {
    let t = match s.trim() {
        "signed char" | "int8" | "int8_t" => DType::I8,
        "uchar" | "unsigned char" | "uint8" | "uint8_t" => DType::U8,
        "short" | "short int" | "signed short" | "signed short int" | "int16" | "int16_t" => {
            DType::I16
        }
        "ushort" | "unsigned short" | "unsigned short int" | "uint16" | "uint16_t" => DType::U16,
        "int" | "signed int" | "int32" | "int32_t" => DType::I32,
        "uint" | "unsigned int" | "uint32" | "uint32_t" => DType::U32,
        "float" => DType::F32,
        "double" => DType::F64,
        "longlong"
        | "long long"
        | "long long int"
        | "signed long long"
        | "signed long long int"
        | "int64"
        | "int64_t"
        | "ulonglong"
        | "unsigned long long"
        | "unsigned long long int"
        | "uint64"
        | "uint64_t" => return Some(Err("64-bit integers")),
        "block" => return Some(Err("block")),
        _ => return None,
    };
    Some(Ok(t))
}

/// The NRRD type name vge writes for a voxel type.
pub(crate) fn type_name(t: DType) -> &'static str {
    match t {
        DType::U8 => "uint8",
        DType::I8 => "int8",
        DType::U16 => "uint16",
        DType::I16 => "int16",
        DType::U32 => "uint32",
        DType::I32 => "int32",
        DType::F32 => "float",
        DType::F64 => "double",
    }
}

/// The data files named by `data file`, in order, each holding an equal share of the data.
#[derive(Debug)]
enum DataFiles {
    /// Names given one by one: a single name, or a `LIST`.
    Names(Vec<PathBuf>),
    /// A `%d` pattern and its checked indices, expanded only once the sizes have bounded the
    /// number of files.
    Pattern(String, Numbered),
}

impl DataFiles {
    /// How many files.
    fn len(&self) -> usize {
        match self {
            DataFiles::Names(v) => v.len(),
            DataFiles::Pattern(_, n) => n.len(),
        }
    }

    /// The file paths (`line`: the `data file` line of the header `path`).
    fn into_paths(self, path: &Path, line: usize) -> Result<Vec<PathBuf>> {
        match self {
            DataFiles::Names(v) => Ok(v),
            DataFiles::Pattern(pattern, n) => {
                header::pattern_files(path, line, "data file", &pattern, n)
            }
        }
    }
}

/// The fields vge uses, with the line each came from.
#[derive(Default)]
struct Fields {
    dimension: Option<(usize, usize)>,
    dtype: Option<(DType, usize)>,
    encoding: Option<(Codec, usize)>,
    sizes: Option<(Vec<u64>, usize)>,
    big_endian: Option<bool>,
    spacings: Option<(Vec<f64>, usize)>,
    directions: Option<(Vec<Option<[f64; 3]>>, usize)>,
    origin: Option<([f64; 3], usize)>,
    space_flip: [f64; 3],
    data: Option<(DataFiles, usize)>,
    byte_skip: Skip,
    line_skip: usize,
    sample_units: Option<String>,
    /// `kinds`: one per axis.
    kinds: Option<(Vec<String>, usize)>,
}

fn parse_vector(path: &Path, line: usize, field: &str, s: &str) -> Result<[f64; 3]> {
    let inner = s.trim().strip_prefix('(').and_then(|t| t.strip_suffix(')'));
    let Some(inner) = inner else {
        return Err(Error::header(
            path,
            line,
            format!(
                "{field}: '{}' is not a vector like (1,0,0)",
                crate::payload::truncate(s, 40)
            ),
        ));
    };
    let v: Vec<f64> = header::n_numbers(path, line, field, inner, 3)?;
    if v.iter().any(|x| !x.is_finite()) {
        return Err(Error::header(
            path,
            line,
            format!("{field}: {s} is not finite"),
        ));
    }
    Ok([v[0], v[1], v[2]])
}

/// Splits a `space directions` value into its vectors and `none`s.
fn parse_directions(path: &Path, line: usize, s: &str) -> Result<Vec<Option<[f64; 3]>>> {
    let mut out = Vec::new();
    let mut rest = s.trim();
    while !rest.is_empty() {
        if let Some(r) = rest.strip_prefix("none") {
            out.push(None);
            rest = r.trim_start();
        } else if rest.starts_with('(') {
            let end = rest
                .find(')')
                .ok_or_else(|| Error::header(path, line, "space directions: unclosed '('"))?;
            out.push(Some(parse_vector(
                path,
                line,
                "space directions",
                &rest[..=end],
            )?));
            rest = rest[end + 1..].trim_start();
        } else {
            return Err(Error::header(
                path,
                line,
                format!(
                    "space directions: unexpected '{}'",
                    crate::payload::truncate(rest, 30)
                ),
            ));
        }
    }
    Ok(out)
}

fn parse_data_file(
    path: &Path,
    line: usize,
    value: &str,
    rest: &[Line],
) -> Result<(DataFiles, usize)> {
    let parts: Vec<&str> = value.split_whitespace().collect();
    let files = match parts.as_slice() {
        ["LIST", ..] => {
            let v: Vec<PathBuf> = rest
                .iter()
                .filter(|l| !l.text.trim().is_empty())
                .map(|l| header::relative_to(path, l.text.trim()))
                .collect();
            if v.is_empty() {
                return Err(Error::header(
                    path,
                    line,
                    "data file: LIST is followed by no file names",
                ));
            }
            DataFiles::Names(v)
        }
        [pattern, min, max, step, ..] if pattern.contains('%') => {
            let num = |s: &str, what: &str| {
                s.parse::<i64>().map_err(|_| {
                    Error::header(
                        path,
                        line,
                        format!("data file: {what} '{s}' is not an integer"),
                    )
                })
            };
            let range = [num(min, "min")?, num(max, "max")?, num(step, "step")?];
            // NRRD allows a negative step (counting down from min to max).
            let n = header::numbered_pattern(path, line, "data file", pattern, range)?;
            DataFiles::Pattern((*pattern).to_string(), n)
        }
        [name] => DataFiles::Names(vec![header::relative_to(path, name)]),
        _ => {
            return Err(Error::header(
                path,
                line,
                format!(
                    "data file: cannot parse '{value}' (one name, 'pattern min max step' or LIST)"
                ),
            ));
        }
    };
    Ok((files, line))
}

fn parse_fields(path: &Path, lines: &[Line]) -> Result<Fields> {
    let mut f = Fields {
        space_flip: [1.0; 3],
        byte_skip: Skip::Bytes(0),
        ..Default::default()
    };
    for (idx, l) in lines.iter().enumerate().skip(1) {
        let n = l.number;
        let text = l.text.as_str();
        if text.starts_with('#') || text.trim().is_empty() {
            continue;
        }
        if let Some((_, _)) = text.split_once(":=") {
            continue; // key/value pairs carry no geometry
        }
        let Some((key, value)) = text.split_once(": ") else {
            return Err(Error::header(
                path,
                n,
                format!(
                    "'{}' is not a 'field: value' line",
                    crate::payload::truncate(text, 60)
                ),
            ));
        };
        let value = value.trim();
        parse_field(&mut f, path, n, key.trim(), value, &lines[idx + 1..])?;
        let is_data = matches!(key.trim(), "data file" | "datafile");
        if is_data && value.split_whitespace().next() == Some("LIST") {
            break; // the rest of the header is the file list
        }
    }
    Ok(f)
}

/// Takes one `key: value` field at header line `n` into `f` (`rest`: the lines after it).
fn parse_field(
    f: &mut Fields,
    path: &Path,
    n: usize,
    key: &str,
    value: &str,
    rest: &[Line],
) -> Result<()> {
    match key {
        "dimension" => {
            let d: usize = value.parse().map_err(|_| {
                Error::header(path, n, format!("dimension '{value}' is not a number"))
            })?;
            if !(1..=16).contains(&d) {
                return Err(Error::header(
                    path,
                    n,
                    format!("dimension {d} is out of range"),
                ));
            }
            f.dimension = Some((d, n));
        }
        "type" => match parse_type(value) {
            Some(Ok(t)) => f.dtype = Some((t, n)),
            Some(Err(what)) => {
                return Err(Error::new(
                    ErrorKind::Unsupported,
                    path,
                    Location::Line(n),
                    format!("type '{value}' ({what}) is not supported"),
                ));
            }
            None => return Err(Error::header(path, n, format!("unknown type '{value}'"))),
        },
        "encoding" => f.encoding = Some((parse_encoding(path, n, value)?, n)),
        "sizes" => f.sizes = Some((header::numbers(path, n, "sizes", value)?, n)),
        "endian" => {
            f.big_endian = Some(match value {
                "little" => false,
                "big" => true,
                _ => {
                    return Err(Error::header(
                        path,
                        n,
                        format!("endian '{value}' is not little or big"),
                    ));
                }
            })
        }
        "spacings" => f.spacings = Some((parse_spacings(path, n, value)?, n)),
        "space directions" => f.directions = Some((parse_directions(path, n, value)?, n)),
        "space origin" => f.origin = Some((parse_vector(path, n, "space origin", value)?, n)),
        "space" => f.space_flip = parse_space(path, n, value)?,
        "space dimension" if value != "3" => {
            return Err(Error::new(
                ErrorKind::Unsupported,
                path,
                Location::Line(n),
                format!("space dimension {value} (only 3 is supported)"),
            ));
        }
        "data file" | "datafile" => f.data = Some(parse_data_file(path, n, value, rest)?),
        "byte skip" | "byteskip" => {
            f.byte_skip = match value.parse::<i64>() {
                Ok(-1) => Skip::FromEnd,
                Ok(b) if b >= 0 => Skip::Bytes(b as u64),
                _ => {
                    return Err(Error::header(
                        path,
                        n,
                        format!("byte skip '{value}' must be -1 or a count"),
                    ));
                }
            }
        }
        "line skip" | "lineskip" => {
            f.line_skip = value
                .parse::<usize>()
                .ok()
                .filter(|&v| v < 1_000_000)
                .ok_or_else(|| {
                    Error::header(path, n, format!("line skip '{value}' is not a count"))
                })?
        }
        "sample units" | "sampleunits" => {
            f.sample_units = Some(value.trim_matches('"').to_string())
        }
        "kinds" => {
            let k = value
                .split_whitespace()
                .map(|k| k.trim_matches('"').to_string());
            f.kinds = Some((k.collect(), n))
        }
        _ => {} // content, centers, units, min, max, labels, ...: nothing to do
    }
    Ok(())
}

fn parse_encoding(path: &Path, n: usize, value: &str) -> Result<Codec> {
    Ok(match value {
        "raw" => Codec::Raw,
        "gz" | "gzip" => Codec::Gzip,
        "bz2" | "bzip2" => Codec::Bzip2,
        "txt" | "text" | "ascii" => Codec::Ascii,
        "hex" | "zrl" => {
            return Err(Error::new(
                ErrorKind::Unsupported,
                path,
                Location::Line(n),
                format!("encoding '{value}' is not supported"),
            ));
        }
        _ => {
            return Err(Error::header(
                path,
                n,
                format!("unknown encoding '{value}'"),
            ));
        }
    })
}

/// `spacings`, where `nan` marks an axis without one.
fn parse_spacings(path: &Path, n: usize, value: &str) -> Result<Vec<f64>> {
    value
        .split_whitespace()
        .map(|s| {
            if s.eq_ignore_ascii_case("nan") {
                Ok(f64::NAN)
            } else {
                s.parse::<f64>()
                    .map_err(|_| Error::header(path, n, format!("spacings: '{s}' is not a number")))
            }
        })
        .collect()
}

/// The sign flips that take `space` to vge's LPS world.
fn parse_space(path: &Path, n: usize, value: &str) -> Result<[f64; 3]> {
    Ok(match value.to_ascii_lowercase().as_str() {
        "left-posterior-superior"
        | "lps"
        | "3d-right-handed"
        | "3d-left-handed"
        | "scanner-xyz"
        | "3d-right-handed-time"
        | "3d-left-handed-time"
        | "left-posterior-superior-time" => [1.0, 1.0, 1.0],
        "right-anterior-superior" | "ras" | "right-anterior-superior-time" => [-1.0, -1.0, 1.0],
        "left-anterior-superior" | "las" | "left-anterior-superior-time" => [1.0, -1.0, 1.0],
        _ => {
            return Err(Error::new(
                ErrorKind::Unsupported,
                path,
                Location::Line(n),
                format!("space '{value}' is not a 3D space vge knows"),
            ));
        }
    })
}

/// The axes vge keeps and the volume they describe, from the required fields.
struct Shape {
    dimension: usize,
    dtype: DType,
    codec: Codec,
    /// The (at most three) axes kept: those longer than 1 of a higher-dimensional NRRD.
    kept: Vec<usize>,
    dims: [u64; 3],
    count: usize,
    /// Time points: the size of a 4-D NRRD's last axis when it is a time axis (its kind
    /// `time`, `none` or `???`, or no kinds given), else 1. The time axis is the slowest: time
    /// point `t` is the `t`-th whole volume of the data.
    times: usize,
}

/// Reads the required fields (`last`: the last header line, named when one is missing) and
/// checks the sizes against the dimension and the `--max-voxels` guard.
fn shape(path: &Path, f: &Fields, last: usize, opts: &LoadOptions) -> Result<Shape> {
    let missing =
        |what: &str| Error::header(path, last, format!("required field '{what}' is missing"));
    let (dimension, dim_line) = f.dimension.ok_or_else(|| missing("dimension"))?;
    let (dtype, _) = f.dtype.ok_or_else(|| missing("type"))?;
    let (codec, _) = f.encoding.ok_or_else(|| missing("encoding"))?;
    let (sizes, sizes_line) = f.sizes.clone().ok_or_else(|| missing("sizes"))?;
    if sizes.len() != dimension {
        return Err(Error::header(
            path,
            sizes_line,
            format!(
                "sizes has {} values but dimension (line {dim_line}) is {dimension}",
                sizes.len()
            ),
        ));
    }
    // Every size is checked before axes of size 1 are dropped: a 0 anywhere is no volume.
    if let Some(a) = sizes.iter().position(|&n| n == 0) {
        return Err(Error::header(
            path,
            sizes_line,
            format!("sizes {sizes:?}: axis {a} has size 0"),
        ));
    }
    // A component axis (colour, vector, tensor, ...) is not a spatial one: vge reads scalars.
    if let Some((kinds, kinds_line)) = &f.kinds {
        if kinds.len() != dimension {
            return Err(Error::header(
                path,
                *kinds_line,
                format!(
                    "kinds has {} values but dimension (line {dim_line}) is {dimension}",
                    kinds.len()
                ),
            ));
        }
        const SPATIAL: [&str; 6] = ["domain", "space", "time", "???", "none", "scalar"];
        if let Some((a, k)) = kinds
            .iter()
            .enumerate()
            .find(|(a, k)| !SPATIAL.contains(&k.to_ascii_lowercase().as_str()) && sizes[*a] > 1)
        {
            return Err(Error::new(
                ErrorKind::Unsupported,
                path,
                Location::Line(*kinds_line),
                format!(
                    "kinds: axis {a} is '{k}' ({} components per voxel): vge reads scalar volumes",
                    sizes[a]
                ),
            ));
        }
    }
    // A 4-D NRRD whose last axis is time: the first three are space.
    let timed = dimension == 4
        && sizes[3] > 1
        && f.kinds.as_ref().is_none_or(|(k, _)| {
            matches!(k[3].to_ascii_lowercase().as_str(), "time" | "none" | "???")
        });
    let times = if timed { sizes[3] as usize } else { 1 };
    // Keep the (at most three) axes longer than 1; pad to three.
    let kept: Vec<usize> = if dimension <= 3 || timed {
        (0..dimension.min(3)).collect()
    } else {
        (0..dimension).filter(|&a| sizes[a] > 1).collect()
    };
    if kept.len() > 3 {
        return Err(Error::new(
            ErrorKind::Unsupported,
            path,
            Location::Line(sizes_line),
            format!(
                "sizes {sizes:?}: a {dimension}-D or multi-component NRRD is not a scalar volume"
            ),
        ));
    }
    let mut dims = [1u64; 3];
    for (i, &a) in kept.iter().enumerate() {
        dims[i] = sizes[a];
    }
    let count = check_dims(path, Location::Line(sizes_line), dims, opts.max_voxels)?;
    Ok(Shape {
        dimension,
        dtype,
        codec,
        kept,
        dims,
        count,
        times,
    })
}

/// Spacing and direction of the kept axes: space directions win over spacings (the spec forbids
/// both).
fn axes(
    path: &Path,
    f: &Fields,
    shape: &Shape,
    notes: &mut Vec<String>,
) -> Result<([f64; 3], [[f64; 3]; 3])> {
    let (dimension, kept) = (shape.dimension, &shape.kept);
    let mut spacing = [1.0f64; 3];
    let mut direction = IDENTITY;
    if let Some((dirs, line)) = &f.directions {
        if dirs.len() != dimension {
            return Err(Error::header(
                path,
                *line,
                format!(
                    "space directions has {} entries but dimension is {dimension}",
                    dirs.len()
                ),
            ));
        }
        for (i, &a) in kept.iter().enumerate() {
            let Some(v) = dirs[a] else {
                return Err(Error::header(
                    path,
                    *line,
                    format!("space direction of axis {a} is 'none'"),
                ));
            };
            let v = [
                v[0] * f.space_flip[0],
                v[1] * f.space_flip[1],
                v[2] * f.space_flip[2],
            ];
            let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            if !(len > 0.0 && len.is_finite()) {
                return Err(Error::header(
                    path,
                    *line,
                    format!("space direction of axis {a} has zero length"),
                ));
            }
            spacing[i] = len;
            for r in 0..3 {
                direction[r][i] = v[r] / len;
            }
        }
    } else if let Some((sp, line)) = &f.spacings {
        if sp.len() != dimension {
            return Err(Error::header(
                path,
                *line,
                format!(
                    "spacings has {} values but dimension is {dimension}",
                    sp.len()
                ),
            ));
        }
        for (i, &a) in kept.iter().enumerate() {
            let s = sp[a];
            if s.is_nan() {
                notes.push(format!("spacing of axis {a} is nan; 1 was used"));
                continue;
            }
            if !(s.is_finite() && s > 0.0) {
                return Err(Error::header(
                    path,
                    *line,
                    format!("spacing {s} of axis {a} must be positive"),
                ));
            }
            spacing[i] = s;
        }
    }
    Ok((spacing, direction))
}

/// Reads a NRRD file (attached or detached header).
pub(crate) fn read(path: &Path, opts: &LoadOptions) -> Result<Loaded> {
    let (lines, header_end) = header::read_lines(path, |l| l.is_empty())?;
    match lines.first() {
        Some(l) if l.text.starts_with("NRRD000") => {}
        _ => return Err(Error::header(path, 1, "missing the NRRD000x magic line")),
    }
    let f = parse_fields(path, &lines)?;
    let last = lines.len();
    let shape = shape(path, &f, last, opts)?;
    let mut notes = Vec::new();
    let (spacing, direction) = axes(path, &f, &shape, &mut notes)?;
    let origin = f.origin.map_or([0.0; 3], |(o, _)| {
        [
            o[0] * f.space_flip[0],
            o[1] * f.space_flip[1],
            o[2] * f.space_flip[2],
        ]
    });
    let big_endian = match f.big_endian {
        Some(b) => b,
        None => {
            if shape.dtype.size() > 1 && shape.codec != Codec::Ascii {
                notes.push("no 'endian' field; little-endian was assumed".into());
            }
            false
        }
    };
    let data_line = f.data.as_ref().map_or(last, |(_, l)| *l);
    let (files, start) = match f.data {
        None => (DataFiles::Names(vec![path.to_path_buf()]), header_end),
        Some((v, _)) => (v, 0),
    };
    // Checked before a pattern is expanded: no more files than the volume has voxels.
    let all = shape.count.checked_mul(shape.times).ok_or_else(|| {
        Error::new(
            ErrorKind::TooLarge,
            path,
            Location::Line(data_line),
            format!(
                "{} time points of {} voxels overflow",
                shape.times, shape.count
            ),
        )
    })?;
    let per_file = header::per_file(path, data_line, all, files.len())?;
    let files = files.into_paths(path, data_line)?;
    let layout = Placement {
        start,
        line_skip: f.line_skip,
        skip: f.byte_skip,
        codec: shape.codec,
        field: "byte skip",
    };
    let time = opts.time.unwrap_or(0);
    let (files, layout, per_file) =
        time_point(path, data_line, &shape, time, files, layout, per_file)?;
    let whole = Geometry {
        dims: shape.dims.map(|d| d as usize),
        spacing,
        origin,
        direction,
    };
    // A region of one binary data file is read by itself; anything else whole (and cut).
    let region = match &opts.region {
        Some(r) if files.len() == 1 && shape.codec != Codec::Ascii => {
            Some(crate::clamp_region(path, r, whole.dims)?)
        }
        _ => None,
    };
    let (geometry, data) = match region {
        None => (
            whole.clone(),
            read_data(path, &files, &layout, per_file, &shape, big_endian, opts)?,
        ),
        Some(r) => {
            let box_ = (r.lo.map(|x| x as u64), r.hi.map(|x| x as u64));
            let bytes = read_region(&files[0], &layout, shape.dims, shape.dtype.size(), box_)
                .map_err(|e| e.via(path, "data file"))?;
            let mut g = whole.clone();
            g.dims = [0, 1, 2].map(|a| r.hi[a] - r.lo[a]);
            g.origin = whole.index_to_world(r.lo.map(|x| x as f64));
            (
                g,
                VoxelData::from_bytes(shape.dtype, &bytes, vge_volume::Endian::big_if(big_endian)),
            )
        }
    };
    let mut volume =
        Volume::new(geometry, data).map_err(|e| volume_error(path, Location::Line(last), e))?;
    volume.meta.units = f.sample_units;
    if files.len() > 1 {
        notes.push(format!("data read from {} files", files.len()));
    }
    Ok(Loaded {
        volume,
        format: Format::Nrrd,
        files,
        notes,
        region: region.map(|r| crate::RegionRead { whole, lo: r.lo }),
        series: (shape.times > 1).then(|| Series {
            time_step: f
                .spacings
                .as_ref()
                .and_then(|(sp, _)| sp.get(3).copied())
                .filter(|s| s.is_finite() && *s > 0.0),
            ..Series::of_times(shape.times, time)
        }),
    })
}

/// The data files and placement of time point `time` of a NRRD with a time axis (the
/// slowest: each time point one whole volume of `shape.count` voxels), and the voxels read from
/// each: one file's volumes past a byte skip grown by the earlier points, or the files of that
/// point when each holds less than a volume. Without a time axis, what was given.
fn time_point(
    path: &Path,
    line: usize,
    shape: &Shape,
    time: usize,
    files: Vec<PathBuf>,
    layout: Placement,
    per_file: usize,
) -> Result<(Vec<PathBuf>, Placement, usize)> {
    if shape.times <= 1 {
        return Ok((files, layout, per_file));
    }
    if time >= shape.times {
        return Err(Error::header(
            path,
            line,
            format!(
                "time point {time} was asked for, but the time axis (sizes) has {} (0..{})",
                shape.times,
                shape.times - 1
            ),
        ));
    }
    let refuse = |why: &str| {
        Err(Error::new(
            ErrorKind::Unsupported,
            path,
            Location::Line(line),
            format!("a time axis with {why} is not read: convert the file to raw or gzip data"),
        ))
    };
    if shape.codec == Codec::Ascii {
        return refuse("ASCII data");
    }
    if per_file < shape.count {
        // Several files a time point.
        let n = shape.count / per_file;
        if !shape.count.is_multiple_of(per_file) {
            return refuse("data files that split a time point");
        }
        let Some(point) = files.get(time * n..(time + 1) * n) else {
            return refuse("fewer data files than time points");
        };
        return Ok((point.to_vec(), layout, per_file));
    }
    // Whole time points a file: this point's file, past the points before it in that file.
    // (A skip past the file's end is the payload reader's named error.)
    let k = per_file / shape.count;
    let before = ((time % k) as u64)
        .saturating_mul(shape.count as u64)
        .saturating_mul(shape.dtype.size() as u64);
    let skip = match layout.skip {
        Skip::None => Skip::Bytes(before),
        Skip::Bytes(b) => Skip::Bytes(b.saturating_add(before)),
        Skip::FromEnd if k == 1 => Skip::FromEnd,
        Skip::FromEnd => return refuse("byte skip: -1 in a file of several time points"),
    };
    let Some(file) = files.get(time / k) else {
        return refuse("fewer data files than time points");
    };
    Ok((
        vec![file.clone()],
        Placement { skip, ..layout },
        shape.count,
    ))
}

/// Reads `per_file` voxels from each of `files` (the header itself for attached data), in order;
/// an error about a data file also names the header `path`.
fn read_data(
    path: &Path,
    files: &[PathBuf],
    layout: &Placement,
    per_file: usize,
    shape: &Shape,
    big_endian: bool,
    opts: &LoadOptions,
) -> Result<VoxelData> {
    let dtype = shape.dtype;
    let pb = progress::bar(
        files.len() as u64,
        "files",
        opts.progress && files.len() > 200,
    );
    let data = if shape.codec == Codec::Ascii {
        let mut all: Option<VoxelData> = None;
        for file in files {
            let part =
                read_ascii(file, layout, per_file, dtype).map_err(|e| e.via(path, "data file"))?;
            all = Some(match all {
                None => part,
                Some(prev) => concat(prev, part),
            });
            pb.inc(1);
        }
        all.expect("at least one data file")
    } else {
        let mut bytes = Vec::with_capacity(shape.count * dtype.size());
        for file in files {
            let part = read_bytes(file, layout, per_file * dtype.size())
                .map_err(|e| e.via(path, "data file"))?;
            bytes.extend_from_slice(&part);
            pb.inc(1);
        }
        VoxelData::from_bytes(dtype, &bytes, vge_volume::Endian::big_if(big_endian))
    };
    pb.finish_and_clear();
    Ok(data)
}

fn concat(a: VoxelData, b: VoxelData) -> VoxelData {
    match (a, b) {
        (VoxelData::F64(mut x), VoxelData::F64(y)) => {
            x.extend(y);
            VoxelData::F64(x)
        }
        (a, b) => {
            let dt = a.dtype();
            let mut x = match a.map_to(DType::F64, |v| v) {
                VoxelData::F64(x) => x,
                _ => unreachable!(),
            };
            if let VoxelData::F64(y) = b.map_to(DType::F64, |v| v) {
                x.extend(y);
            }
            VoxelData::F64(x).map_to(dt, |v| v)
        }
    }
}

#[cfg(test)]
mod tests {

    #[test]
    fn a_zero_size_or_a_component_axis_is_refused() {
        let d = tempfile::tempdir().unwrap();
        let read = |name: &str, header: &str, bytes: usize| {
            let p = d.path().join(name);
            let mut b = header.as_bytes().to_vec();
            b.extend(std::iter::repeat_n(7u8, bytes));
            std::fs::write(&p, b).unwrap();
            crate::load(&p, &LoadOptions::default())
                .unwrap_err()
                .to_string()
        };
        let e = read(
            "z.nrrd",
            "NRRD0004\ntype: uint8\ndimension: 4\nsizes: 4 4 4 0\nencoding: raw\n\n",
            64,
        );
        assert!(
            e.contains("axis 3 has size 0") && e.contains("line 4"),
            "{e}"
        );
        let e = read(
            "c.nrrd",
            "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 3 4 4\nkinds: RGB-color domain domain\nencoding: raw\n\n",
            48,
        );
        assert!(e.contains("axis 0 is 'RGB-color' (3 components"), "{e}");
        let e = read(
            "k.nrrd",
            "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nkinds: domain domain\nencoding: raw\n\n",
            64,
        );
        assert!(e.contains("kinds has 2 values"), "{e}");
        // Spatial kinds are fine.
        let p = d.path().join("ok.nrrd");
        let mut b = b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nkinds: domain space domain\nencoding: raw\n\n".to_vec();
        b.extend([1u8; 64]);
        std::fs::write(&p, b).unwrap();
        assert_eq!(
            crate::load(&p, &LoadOptions::default())
                .unwrap()
                .volume
                .dims(),
            [4, 4, 4]
        );
    }
    use super::*;

    fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    }

    #[test]
    fn attached_raw_with_directions_and_ras() {
        let d = tempfile::tempdir().unwrap();
        let mut b = b"NRRD0004\n# comment\ntype: int16\ndimension: 3\nsizes: 2 1 2\nspace: RAS\n\
space directions: (2,0,0) (0,3,0) (0,0,4)\nspace origin: (10,20,30)\nendian: big\nencoding: raw\n\n"
            .to_vec();
        b.extend_from_slice(&[0, 1, 0, 2, 0xff, 0xff, 1, 0]);
        let p = write(d.path(), "a.nrrd", &b);
        let l = read(&p, &LoadOptions::default()).unwrap();
        let v = &l.volume;
        assert_eq!(v.dims(), [2, 1, 2]);
        assert_eq!(v.spacing(), [2.0, 3.0, 4.0]);
        assert_eq!(v.geometry().origin, [-10.0, -20.0, 30.0]);
        assert_eq!(v.geometry().direction[0][0], -1.0);
        assert_eq!(v.data(), &VoxelData::I16(vec![1, 2, -1, 256]));
    }

    #[test]
    fn errors_name_the_line() {
        let d = tempfile::tempdir().unwrap();
        let p = write(
            d.path(),
            "b.nhdr",
            b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2\nencoding: raw\n",
        );
        let e = read(&p, &LoadOptions::default()).unwrap_err();
        assert_eq!(e.location(), &Location::Line(4), "{e}");
        let p = write(d.path(), "c.nhdr", b"NRRD0004\ntype: quaternion\n");
        assert_eq!(
            read(&p, &LoadOptions::default()).unwrap_err().location(),
            &Location::Line(2)
        );
        let p = write(
            d.path(),
            "d.nhdr",
            b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nspacings: 1 0 1\nencoding: raw\ndata file: x.raw\n",
        );
        let e = read(&p, &LoadOptions::default()).unwrap_err();
        assert_eq!(e.location(), &Location::Line(5), "{e}");
    }

    #[test]
    fn list_and_pattern_and_ascii() {
        let d = tempfile::tempdir().unwrap();
        write(d.path(), "s1.txt", b"1 2\n3 4\n");
        write(d.path(), "s2.txt", b"5 6 7 8");
        let p = write(
            d.path(),
            "l.nhdr",
            b"NRRD0004\ntype: float\ndimension: 3\nsizes: 2 2 2\nencoding: ascii\ndata file: LIST\ns1.txt\ns2.txt\n",
        );
        let l = read(&p, &LoadOptions::default()).unwrap();
        assert_eq!(
            l.volume.data(),
            &VoxelData::F32(vec![1., 2., 3., 4., 5., 6., 7., 8.])
        );
        write(d.path(), "r001.raw", &[1, 2]);
        write(d.path(), "r003.raw", &[3, 4]);
        let p = write(
            d.path(),
            "p.nhdr",
            b"NRRD0004\ntype: uint8\ndimension: 2\nsizes: 2 2\nencoding: raw\ndata file: r%03d.raw 1 3 2\n",
        );
        let l = read(&p, &LoadOptions::default()).unwrap();
        assert_eq!(l.volume.dims(), [2, 2, 1]);
        assert_eq!(l.volume.data(), &VoxelData::U8(vec![1, 2, 3, 4]));
    }

    #[test]
    fn four_d_with_unit_axis_is_3d() {
        let d = tempfile::tempdir().unwrap();
        let mut b = b"NRRD0005\ntype: uint8\ndimension: 4\nsizes: 1 2 2 1\nspacings: nan 1 2 3\nencoding: raw\n\n".to_vec();
        b.extend_from_slice(&[1, 2, 3, 4]);
        let p = write(d.path(), "e.nrrd", &b);
        let l = read(&p, &LoadOptions::default()).unwrap();
        assert_eq!(l.volume.dims(), [2, 2, 1]);
        assert_eq!(l.volume.spacing(), [1.0, 2.0, 1.0]);
    }

    /// Numbered `data file` patterns with min, max and step near the i64 limits: an error naming
    /// the field, never an overflow or an endless loop.
    #[test]
    fn extreme_data_file_patterns() {
        let d = tempfile::tempdir().unwrap();
        let header = |range: &str| {
            format!(
                "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n\
                 data file: slice%d.raw {range}\n"
            )
        };
        for range in [
            "-9223372036854775808 9223372036854775807 1",
            "9223372036854775807 -9223372036854775808 -1",
            "-9223372036854775808 9223372036854775807 -1",
            "0 9223372036854775807 0",
            "0 1000000 1",
            "0 9223372036854775808 1",
        ] {
            let p = write(d.path(), "x.nhdr", header(range).as_bytes());
            let e = read(&p, &LoadOptions::default()).unwrap_err();
            assert_eq!(e.location(), &Location::Line(6), "{range}: {e}");
            assert!(e.message().starts_with("data file: "), "{range}: {e}");
            assert_eq!(e.path(), p);
        }
        // Two files, 0 and i64::MAX: both are named (the step past max used to overflow).
        write(d.path(), "slice0.raw", &[1, 2, 3, 4]);
        let p = write(
            d.path(),
            "x.nhdr",
            header("0 9223372036854775807 9223372036854775807").as_bytes(),
        );
        let e = read(&p, &LoadOptions::default()).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Io, "{e}");
        assert_eq!(e.path(), d.path().join("slice9223372036854775807.raw"));
        assert_eq!(e.referrer(), Some((p.as_path(), "data file")));
        // More files than voxels is refused before a name is made.
        let p = write(d.path(), "x.nhdr", header("1 9 1").as_bytes());
        let e = read(&p, &LoadOptions::default()).unwrap_err();
        assert!(e.message().contains("over 9 data files"), "{e}");
        // Counting down works, to i64::MIN included.
        write(d.path(), "slice-9223372036854775807.raw", &[5, 6, 7, 8]);
        write(d.path(), "slice-9223372036854775808.raw", &[9, 10, 11, 12]);
        let p = write(
            d.path(),
            "x.nhdr",
            header("-9223372036854775807 -9223372036854775808 -1").as_bytes(),
        );
        let l = read(&p, &LoadOptions::default()).unwrap();
        assert_eq!(
            l.volume.data(),
            &VoxelData::U8(vec![5, 6, 7, 8, 9, 10, 11, 12])
        );
    }

    #[test]
    fn extreme_skips_name_the_field() {
        let d = tempfile::tempdir().unwrap();
        for (skip, enc) in [
            ("9223372036854775807", "raw"),
            ("9223372036854775807", "gzip"),
            ("9223372036854775808", "raw"),
            ("-9223372036854775808", "raw"),
            ("-2", "raw"),
        ] {
            let mut b = format!(
                "NRRD0004\ntype: uint8\ndimension: 1\nsizes: 4\nencoding: {enc}\nbyte skip: {skip}\n\n"
            )
            .into_bytes();
            b.extend([1u8; 8]);
            let p = write(d.path(), "s.nrrd", &b);
            let e = read(&p, &LoadOptions::default()).unwrap_err();
            assert!(e.message().contains("byte skip"), "{skip} {enc}: {e}");
        }
        for skip in ["18446744073709551615", "-1", "1000000"] {
            let p = write(
                d.path(),
                "l.nrrd",
                format!("NRRD0004\ntype: uint8\ndimension: 1\nsizes: 4\nencoding: raw\nline skip: {skip}\n\nab\n").as_bytes(),
            );
            let e = read(&p, &LoadOptions::default()).unwrap_err();
            assert!(e.message().contains("line skip"), "{skip}: {e}");
        }
    }
}
