//! NIfTI-1: single files (`.nii`, `.nii.gz`) and header/image pairs (`.hdr` + `.img`/`.img.gz`).
//!
//! The 348-byte header is parsed here (either byte order); every field that sizes or places the
//! voxels is checked before anything is allocated, and the payload goes through
//! [`payload::read_bytes`](crate::payload::read_bytes), which refuses sizes the file cannot hold.
//! NIfTI world coordinates are RAS; they are turned into vge's LPS by negating the x and y rows
//! of the affine.

use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

use vge_volume::{DType, Geometry, IDENTITY, Rescale, Volume, VoxelData};

use crate::error::{Error, ErrorKind, Location, Result};
use crate::payload::{Codec, Placement, Skip, check_dims, read_bytes};
use crate::{Format, LoadOptions, Loaded, Series, volume_error};

/// Size of a NIfTI-1 header.
const HDR: usize = 348;
/// Smallest `vox_offset` of a single-file NIfTI-1 (header plus the 4-byte extension flag).
const MIN_SINGLE_OFFSET: u64 = 352;

// Byte offsets of the header fields used here (NIfTI-1 `nifti1.h`).
const OFF_DIM: usize = 40;
const OFF_DATATYPE: usize = 70;
const OFF_BITPIX: usize = 72;
const OFF_PIXDIM: usize = 76;
const OFF_VOX_OFFSET: usize = 108;
const OFF_SCL_SLOPE: usize = 112;
const OFF_XYZT_UNITS: usize = 123;
const OFF_DESCRIP: usize = 148;
const OFF_QFORM_CODE: usize = 252;
const OFF_SFORM_CODE: usize = 254;
const OFF_QUATERN: usize = 256;
const OFF_QOFFSET: usize = 268;
const OFF_SROW: usize = 280;
const OFF_MAGIC: usize = 344;

/// True if `head` starts with a NIfTI-1 header (either byte order).
pub(crate) fn is_nifti_header(head: &[u8]) -> bool {
    if head.len() < HDR {
        return false;
    }
    let magic_ok =
        &head[OFF_MAGIC..OFF_MAGIC + 4] == b"n+1\0" || &head[OFF_MAGIC..OFF_MAGIC + 4] == b"ni1\0";
    let size = [head[0], head[1], head[2], head[3]];
    magic_ok && (i32::from_le_bytes(size) == HDR as i32 || i32::from_be_bytes(size) == HDR as i32)
}

/// The header fields vge uses, in native form.
#[derive(Clone, Debug, PartialEq)]
struct Header {
    big_endian: bool,
    /// `ni1`: the voxels are in a separate `.img` file.
    pair: bool,
    dim: [i16; 8],
    datatype: i16,
    bitpix: i16,
    pixdim: [f32; 8],
    vox_offset: f32,
    scl_slope: f32,
    scl_inter: f32,
    xyzt_units: u8,
    descrip: String,
    qform_code: i16,
    sform_code: i16,
    quatern: [f32; 3],
    qoffset: [f32; 3],
    srow: [[f32; 4]; 3],
}

/// Parses the 348 header bytes (`b.len() >= 348`).
fn parse_header(path: &Path, b: &[u8]) -> Result<Header> {
    if b.len() < HDR {
        return Err(Error::at_byte(
            ErrorKind::Truncated,
            path,
            b.len() as u64,
            format!(
                "the file ends after {} bytes, inside the {HDR}-byte NIfTI-1 header",
                b.len()
            ),
        ));
    }
    let size = [b[0], b[1], b[2], b[3]];
    let big_endian = if i32::from_le_bytes(size) == HDR as i32 {
        false
    } else if i32::from_be_bytes(size) == HDR as i32 {
        true
    } else if i32::from_le_bytes(size) == 540 || i32::from_be_bytes(size) == 540 {
        return Err(Error::at_byte(
            ErrorKind::Unsupported,
            path,
            0,
            "header field sizeof_hdr = 540: this is NIfTI-2, vge reads NIfTI-1",
        ));
    } else {
        return Err(Error::at_byte(
            ErrorKind::Format,
            path,
            0,
            format!(
                "header field sizeof_hdr = {} (expected 348 in either byte order): not a NIfTI-1 file",
                i32::from_le_bytes(size)
            ),
        ));
    };
    let magic = &b[OFF_MAGIC..OFF_MAGIC + 4];
    let pair = match magic {
        b"n+1\0" => false,
        b"ni1\0" => true,
        _ => {
            return Err(Error::at_byte(
                ErrorKind::Format,
                path,
                OFF_MAGIC as u64,
                format!(
                    "header field magic = {:?} (expected \"n+1\" or \"ni1\"): not NIfTI-1 (plain Analyze 7.5 is not read)",
                    String::from_utf8_lossy(magic).trim_end_matches('\0')
                ),
            ));
        }
    };
    let i16_at = |o: usize| {
        let v = [b[o], b[o + 1]];
        if big_endian {
            i16::from_be_bytes(v)
        } else {
            i16::from_le_bytes(v)
        }
    };
    let f32_at = |o: usize| {
        let v = [b[o], b[o + 1], b[o + 2], b[o + 3]];
        if big_endian {
            f32::from_be_bytes(v)
        } else {
            f32::from_le_bytes(v)
        }
    };
    let descrip = &b[OFF_DESCRIP..OFF_DESCRIP + 80];
    let descrip = &descrip[..descrip.iter().position(|&c| c == 0).unwrap_or(80)];
    Ok(Header {
        big_endian,
        pair,
        dim: std::array::from_fn(|i| i16_at(OFF_DIM + 2 * i)),
        datatype: i16_at(OFF_DATATYPE),
        bitpix: i16_at(OFF_BITPIX),
        pixdim: std::array::from_fn(|i| f32_at(OFF_PIXDIM + 4 * i)),
        vox_offset: f32_at(OFF_VOX_OFFSET),
        scl_slope: f32_at(OFF_SCL_SLOPE),
        scl_inter: f32_at(OFF_SCL_SLOPE + 4),
        xyzt_units: b[OFF_XYZT_UNITS],
        descrip: String::from_utf8_lossy(descrip).trim().to_string(),
        qform_code: i16_at(OFF_QFORM_CODE),
        sform_code: i16_at(OFF_SFORM_CODE),
        quatern: std::array::from_fn(|i| f32_at(OFF_QUATERN + 4 * i)),
        qoffset: std::array::from_fn(|i| f32_at(OFF_QOFFSET + 4 * i)),
        srow: std::array::from_fn(|r| std::array::from_fn(|c| f32_at(OFF_SROW + 16 * r + 4 * c))),
    })
}

/// The voxel type of a NIfTI datatype code, or an error naming the code.
fn dtype_of(path: &Path, code: i16) -> Result<DType> {
    let unsupported = |name: &str| {
        Err(Error::at_byte(
            ErrorKind::Unsupported,
            path,
            OFF_DATATYPE as u64,
            format!(
                "header field datatype = {code} ({name}) is not supported; vge reads scalar u8, i8, u16, i16, u32, i32, f32 and f64"
            ),
        ))
    };
    match code {
        2 => Ok(DType::U8),
        4 => Ok(DType::I16),
        8 => Ok(DType::I32),
        16 => Ok(DType::F32),
        64 => Ok(DType::F64),
        256 => Ok(DType::I8),
        512 => Ok(DType::U16),
        768 => Ok(DType::U32),
        1 => unsupported("binary"),
        32 => unsupported("complex64"),
        128 => unsupported("rgb24"),
        1024 => unsupported("int64"),
        1280 => unsupported("uint64"),
        1536 => unsupported("float128"),
        1792 => unsupported("complex128"),
        2048 => unsupported("complex256"),
        2304 => unsupported("rgba32"),
        _ => unsupported("unknown datatype code"),
    }
}

/// What the header says about the grid, after validation.
#[derive(Clone, Debug, PartialEq)]
struct Plan {
    dims: [u64; 3],
    dtype: DType,
    spacing: [f64; 3],
    /// Multiplier from the file's spatial unit to mm.
    unit_to_mm: f64,
    vox_offset: u64,
    /// Time points (`dim[4]`) and channels (`dim[5]`, NIfTI's vector components); the volumes
    /// lie time-major within a channel: volume `c * times + t`.
    times: u64,
    channels: u64,
    /// Seconds per `pixdim[4]` unit, and its name, from `xyzt_units`.
    time_unit: Option<&'static str>,
    notes: Vec<String>,
    warnings: Vec<String>,
}

fn plan(path: &Path, h: &Header) -> Result<Plan> {
    let mut notes = Vec::new();
    let mut warnings = Vec::new();
    let n = h.dim[0];
    if !(1..=7).contains(&n) {
        return Err(Error::at_byte(
            ErrorKind::Header,
            path,
            OFF_DIM as u64,
            format!("header field dim[0] = {n} (the number of dimensions must be 1..7)"),
        ));
    }
    let n = n as usize;
    for i in 1..=n {
        if h.dim[i] < 1 {
            return Err(Error::at_byte(
                ErrorKind::Header,
                path,
                (OFF_DIM + 2 * i) as u64,
                format!(
                    "header field dim[{i}] = {} (sizes must be at least 1)",
                    h.dim[i]
                ),
            ));
        }
    }
    let size = |i: usize| if i <= n { h.dim[i] as u64 } else { 1 };
    let dims = [size(1), size(2), size(3)];
    let (times, channels) = (size(4), size(5));
    // At most 32767^2: it fits, but saturate rather than rely on that.
    let extra: u64 = (6..=n).map(size).fold(1, u64::saturating_mul);
    if extra > 1 {
        let shape: Vec<String> = (6..=n)
            .map(|i| format!("dim[{i}] = {}", h.dim[i]))
            .collect();
        notes.push(format!(
            "the file has axes beyond time and channel ({}); only their first volume is read",
            shape.join(", ")
        ));
    }
    let time_unit = match h.xyzt_units & 0x38 {
        8 => Some("s"),
        16 => Some("ms"),
        24 => Some("us"),
        _ => None,
    };
    let dtype = dtype_of(path, h.datatype)?;
    if h.bitpix as i64 != 8 * dtype.size() as i64 {
        warnings.push(format!(
            "header field bitpix = {} does not match datatype {} ({}); the datatype was used",
            h.bitpix, h.datatype, dtype
        ));
    }
    let mut spacing = [1.0f64; 3];
    for (a, s) in spacing.iter_mut().enumerate() {
        let i = a + 1;
        let v = h.pixdim[i];
        if i > n {
            // Dimensions the file does not have: a missing (zero) spacing means nothing.
            if v.is_finite() && v > 0.0 {
                *s = v as f64;
            }
            continue;
        }
        if !(v.is_finite() && v > 0.0) {
            return Err(Error::at_byte(
                ErrorKind::Header,
                path,
                (OFF_PIXDIM + 4 * i) as u64,
                format!(
                    "header field pixdim[{i}] = {v} (voxel spacing must be positive and finite)"
                ),
            ));
        }
        *s = v as f64;
    }
    let unit_to_mm = match h.xyzt_units & 0x07 {
        1 => {
            notes.push("spatial unit is metres; converted to mm".into());
            1000.0
        }
        3 => {
            notes.push("spatial unit is micrometres; converted to mm".into());
            0.001
        }
        _ => 1.0,
    };
    for s in &mut spacing {
        *s *= unit_to_mm;
    }
    let vox_offset = vox_offset_of(path, h, &mut warnings)?;
    Ok(Plan {
        dims,
        dtype,
        spacing,
        unit_to_mm,
        vox_offset,
        times,
        channels,
        time_unit,
        notes,
        warnings,
    })
}

/// The checked byte offset of the voxels (`vox_offset`; a single file's zero is read as 352).
fn vox_offset_of(path: &Path, h: &Header, warnings: &mut Vec<String>) -> Result<u64> {
    let vo = h.vox_offset;
    if !(vo.is_finite() && vo >= 0.0 && vo.fract() == 0.0 && (vo as f64) < 1e15) {
        return Err(Error::at_byte(
            ErrorKind::Header,
            path,
            OFF_VOX_OFFSET as u64,
            format!(
                "header field vox_offset = {vo} (must be a non-negative whole number of bytes)"
            ),
        ));
    }
    let mut vox_offset = vo as u64;
    if !h.pair && vox_offset < MIN_SINGLE_OFFSET {
        if vox_offset == 0 {
            warnings.push(format!(
                "header field vox_offset = 0 in a single-file NIfTI; {MIN_SINGLE_OFFSET} was used"
            ));
            vox_offset = MIN_SINGLE_OFFSET;
        } else {
            return Err(Error::at_byte(
                ErrorKind::Header,
                path,
                OFF_VOX_OFFSET as u64,
                format!(
                    "header field vox_offset = {vo}: the voxels of a single-file NIfTI start at byte {MIN_SINGLE_OFFSET} or later"
                ),
            ));
        }
    }
    Ok(vox_offset)
}

/// An affine split into origin, unit direction columns and column lengths.
struct Split {
    origin: [f64; 3],
    direction: [[f64; 3]; 3],
    norms: [f64; 3],
}

/// Origin and unit direction columns (LPS) from a RAS affine `m` (3 rows of 4), or `None` if the
/// matrix is degenerate (zero or non-finite columns, singular, non-finite offset).
fn split_affine(m: [[f64; 4]; 3]) -> Option<Split> {
    // RAS -> LPS: negate the x and y rows.
    let sign = [-1.0, -1.0, 1.0];
    let mut dir = [[0.0; 3]; 3];
    let mut norms = [0.0; 3];
    for c in 0..3 {
        let n = (0..3).map(|r| m[r][c] * m[r][c]).sum::<f64>().sqrt();
        if !(n.is_finite() && n > 1e-12) {
            return None;
        }
        norms[c] = n;
        for r in 0..3 {
            // `+ 0.0` turns -0.0 into 0.0 for tidy output.
            dir[r][c] = sign[r] * m[r][c] / n + 0.0;
        }
    }
    let origin = [0, 1, 2].map(|r| sign[r] * m[r][3] + 0.0);
    if origin.iter().any(|o| !o.is_finite()) || det(&dir).abs() < 1e-6 {
        return None;
    }
    Some(Split {
        origin,
        direction: dir,
        norms,
    })
}

fn det(d: &[[f64; 3]; 3]) -> f64 {
    d[0][0] * (d[1][1] * d[2][2] - d[1][2] * d[2][1])
        - d[0][1] * (d[1][0] * d[2][2] - d[1][2] * d[2][0])
        + d[0][2] * (d[1][0] * d[2][1] - d[1][1] * d[2][0])
}

/// The RAS affine of the quaternion form (NIfTI-1 method 2), spacing folded into the columns.
fn qform_affine(h: &Header, spacing_file_units: [f64; 3]) -> [[f64; 4]; 3] {
    let [mut b, mut c, mut d] = h.quatern.map(|v| v as f64);
    let mut a = 1.0 - (b * b + c * c + d * d);
    if a < 1e-7 {
        // Slightly non-unit input: normalise (b, c, d) and use a 180-degree rotation.
        let s = (b * b + c * c + d * d).sqrt();
        if s > 0.0 {
            b /= s;
            c /= s;
            d /= s;
        }
        a = 0.0;
    } else {
        a = a.sqrt();
    }
    let r = [
        [
            a * a + b * b - c * c - d * d,
            2.0 * (b * c - a * d),
            2.0 * (b * d + a * c),
        ],
        [
            2.0 * (b * c + a * d),
            a * a + c * c - b * b - d * d,
            2.0 * (c * d - a * b),
        ],
        [
            2.0 * (b * d - a * c),
            2.0 * (c * d + a * b),
            a * a + d * d - c * c - b * b,
        ],
    ];
    let qfac = if h.pixdim[0] < 0.0 { -1.0 } else { 1.0 };
    let scale = [
        spacing_file_units[0],
        spacing_file_units[1],
        spacing_file_units[2] * qfac,
    ];
    let mut m = [[0.0; 4]; 3];
    for row in 0..3 {
        for col in 0..3 {
            m[row][col] = r[row][col] * scale[col];
        }
        m[row][3] = h.qoffset[row] as f64;
    }
    m
}

/// Origin (mm, LPS) and direction from sform, else qform, else identity; with what was used.
fn orientation(
    h: &Header,
    p: &Plan,
    warnings: &mut Vec<String>,
) -> ([f64; 3], [[f64; 3]; 3], String) {
    let spacing_file = p.spacing.map(|s| s / p.unit_to_mm);
    let scaled = |o: [f64; 3]| o.map(|v| v * p.unit_to_mm);
    let check_norms = |norms: [f64; 3], what: &str, warnings: &mut Vec<String>| {
        for a in 0..3 {
            let (n, s) = (norms[a], spacing_file[a]);
            if (n - s).abs() > 1e-3 * s.max(n) {
                warnings.push(format!(
                    "{what} column {a} has length {n} but pixdim[{}] = {s}; the spacing from pixdim was used",
                    a + 1
                ));
            }
        }
    };
    if h.sform_code > 0 {
        let m = h.srow.map(|row| row.map(|v| v as f64));
        match split_affine(m) {
            Some(Split {
                origin,
                direction,
                norms,
            }) => {
                check_norms(norms, "sform", warnings);
                return (
                    scaled(origin),
                    direction,
                    format!("orientation from sform (sform_code {})", h.sform_code),
                );
            }
            None => warnings.push(format!(
                "the sform (sform_code {}) is degenerate ({:?}); it was ignored",
                h.sform_code, h.srow
            )),
        }
    }
    if h.qform_code > 0 {
        match split_affine(qform_affine(h, spacing_file)) {
            Some(Split {
                origin, direction, ..
            }) => {
                return (scaled(origin), direction, format!("orientation from qform (qform_code {})", h.qform_code));
            }
            None => warnings.push(format!(
                "the qform (qform_code {}, quaternion {:?}, offset {:?}) is degenerate; it was ignored",
                h.qform_code, h.quatern, h.qoffset
            )),
        }
    }
    let what = if h.sform_code > 0 || h.qform_code > 0 {
        warnings.push(
            "no usable orientation in the header; identity direction and zero origin were used"
                .into(),
        );
        "identity orientation (sform and qform unusable)"
    } else {
        "no sform or qform: identity direction, origin 0"
    };
    ([0.0; 3], IDENTITY, what.to_string())
}

/// Reads the first `HDR` bytes of `path`, decompressing if it is gzip. Returns them and whether the
/// file is gzip.
fn read_header_bytes(path: &Path) -> Result<(Vec<u8>, bool)> {
    let f = vge_volume::open_regular(path).map_err(|e| Error::io(path, e))?;
    let mut r = BufReader::new(f);
    let mut magic = Vec::with_capacity(2);
    (&mut r)
        .take(2)
        .read_to_end(&mut magic)
        .map_err(|e| Error::io(path, e))?;
    let gz = magic == [0x1f, 0x8b];
    let f = vge_volume::open_regular(path).map_err(|e| Error::io(path, e))?;
    let mut head = Vec::with_capacity(HDR);
    if gz {
        let dec = flate2::read::MultiGzDecoder::new(BufReader::new(f));
        dec.take(HDR as u64).read_to_end(&mut head).map_err(|e| {
            let kind = if e.kind() == std::io::ErrorKind::UnexpectedEof {
                ErrorKind::Truncated
            } else {
                ErrorKind::Format
            };
            Error::at_byte(
                kind,
                path,
                0,
                format!("the gzip stream is corrupt or ends inside the NIfTI header: {e}"),
            )
        })?;
    } else {
        f.take(HDR as u64)
            .read_to_end(&mut head)
            .map_err(|e| Error::io(path, e))?;
    }
    Ok((head, gz))
}

fn is_gzip(path: &Path) -> Result<bool> {
    let f = vge_volume::open_regular(path).map_err(|e| Error::io(path, e))?;
    let mut magic = Vec::with_capacity(2);
    f.take(2)
        .read_to_end(&mut magic)
        .map_err(|e| Error::io(path, e))?;
    Ok(magic == [0x1f, 0x8b])
}

/// The `.img` (or `.img.gz`) beside a `.hdr` (or `.hdr.gz`).
fn image_file(path: &Path) -> Result<PathBuf> {
    let name = path
        .file_name()
        .unwrap_or_default()
        .to_string_lossy()
        .into_owned();
    let lower = name.to_ascii_lowercase();
    let stem_len = if lower.ends_with(".hdr.gz") {
        name.len() - 7
    } else if lower.ends_with(".hdr") {
        name.len() - 4
    } else {
        return Err(Error::at_byte(
            ErrorKind::Header,
            path,
            OFF_MAGIC as u64,
            "header field magic = \"ni1\" says the voxels are in a separate .img file, but this file is not named .hdr",
        ));
    };
    let stem = &name[..stem_len];
    let upper = name[stem_len..].starts_with(".HDR");
    let candidates = if upper {
        [".IMG", ".IMG.GZ", ".img", ".img.gz"]
    } else {
        [".img", ".img.gz", ".IMG", ".IMG.GZ"]
    };
    for ext in candidates {
        let p = path.with_file_name(format!("{stem}{ext}"));
        if p.is_file() {
            return Ok(p);
        }
    }
    Err(Error::file(
        ErrorKind::Io,
        path,
        format!("the image file {stem}.img (or {stem}.img.gz) beside this header is missing"),
    ))
}

/// Reads a `.nii`, `.nii.gz` or `.hdr` (with its `.img`) file.
pub(crate) fn read(path: &Path, opts: &LoadOptions) -> Result<Loaded> {
    let (head, gz) = read_header_bytes(path)?;
    let h = parse_header(path, &head)?;
    let p = plan(path, &h)?;
    let count = check_dims(
        path,
        Location::Byte(OFF_DIM as u64),
        p.dims,
        opts.max_voxels,
    )?;
    let (data_path, data_gz) = if h.pair {
        let img = image_file(path)?;
        let g = is_gzip(&img).map_err(|e| e.via(path, "image file"))?;
        (img, g)
    } else {
        (path.to_path_buf(), gz)
    };
    let series = series_of(path, &h, &p, opts)?;
    // The volume read: `channel * times + time` whole volumes after vox_offset.
    let index = (series.channel as u64) * p.times + series.time as u64;
    let start = (count as u64)
        .checked_mul(p.dtype.size() as u64)
        .and_then(|b| b.checked_mul(index))
        .and_then(|b| b.checked_add(p.vox_offset))
        .ok_or_else(|| {
            Error::at_byte(
                ErrorKind::TooLarge,
                path,
                OFF_DIM as u64,
                "the time point's byte offset overflows",
            )
        })?;
    let layout = if data_gz {
        Placement {
            skip: Skip::Bytes(start),
            codec: Codec::Gzip,
            field: "header field vox_offset",
            ..Placement::raw(0)
        }
    } else {
        Placement {
            field: "header field vox_offset",
            ..Placement::raw(start)
        }
    };
    // An error about the .img of a pair names the .hdr too (via is a no-op for a single file).
    let bytes = read_bytes(&data_path, &layout, count * p.dtype.size())
        .map_err(|e| e.via(path, "image file"))?;
    let data = VoxelData::from_bytes(p.dtype, &bytes, vge_volume::Endian::big_if(h.big_endian));
    drop(bytes);
    let geometry = Geometry::new(p.dims.map(|d| d as usize), p.spacing);
    let mut volume = Volume::new(geometry, data)
        .map_err(|e| volume_error(path, Location::Byte(OFF_PIXDIM as u64), e))?;

    let mut warnings = p.warnings.clone();
    let (origin, direction, how) = orientation(&h, &p, &mut warnings);
    let mut how = how;
    if let Err(e) = volume.set_orientation(origin, direction) {
        warnings.push(format!(
            "the orientation from the header is unusable ({e}); identity was used"
        ));
        how = "identity orientation (header orientation unusable)".into();
    }

    let (slope, inter) = (h.scl_slope as f64, h.scl_inter as f64);
    if slope != 0.0 && !(slope == 1.0 && inter == 0.0) {
        if slope.is_finite() && inter.is_finite() {
            volume = volume
                .rescaled(Rescale {
                    slope,
                    intercept: inter,
                })
                .map_err(|e| volume_error(path, Location::Byte(OFF_SCL_SLOPE as u64), e))?;
        } else {
            warnings.push(format!(
                "header fields scl_slope = {slope}, scl_inter = {inter} are not finite; no scaling was applied"
            ));
        }
    }
    volume.meta.warnings.extend(warnings);

    let mut notes = vec![format!(
        "NIfTI-1 {}{}, {}-endian, datatype {} ({}), vox_offset {}; {}",
        if h.pair {
            "header/image pair"
        } else {
            "single file"
        },
        if data_gz { ", gzip" } else { "" },
        if h.big_endian { "big" } else { "little" },
        h.datatype,
        p.dtype,
        p.vox_offset,
        how
    )];
    notes.extend(p.notes.iter().cloned());
    if p.times > 1 || p.channels > 1 {
        notes.push(format!(
            "the file holds {} time points and {} channels (dim[4], dim[5]); time point {}, channel {} was read",
            p.times, p.channels, series.time, series.channel
        ));
    }
    if !h.descrip.is_empty() {
        notes.push(format!(
            "description: {}",
            crate::payload::truncate(&h.descrip, 80)
        ));
    }
    let mut files = vec![path.to_path_buf()];
    if data_path != path {
        files.push(data_path);
    }
    Ok(Loaded {
        volume,
        format: Format::Nifti,
        files,
        notes,
        region: None,
        series: (p.times > 1 || p.channels > 1).then_some(series),
    })
}

/// The time point and channel to read, checked against `dim[4]` and `dim[5]`, with the time
/// step from `pixdim[4]` when the header gives a time unit.
fn series_of(path: &Path, h: &Header, p: &Plan, opts: &LoadOptions) -> Result<Series> {
    let pick = |asked: Option<usize>, n: u64, what: &str, field: usize| -> Result<usize> {
        let i = asked.unwrap_or(0);
        if i as u64 >= n {
            return Err(Error::at_byte(
                ErrorKind::Header,
                path,
                (OFF_DIM + 2 * field) as u64,
                format!(
                    "{what} {i} was asked for, but header field dim[{field}] = {n} ({what}s 0..{})",
                    n - 1
                ),
            ));
        }
        Ok(i)
    };
    let time = pick(opts.time, p.times, "time point", 4)?;
    let channel = pick(opts.channel, p.channels, "channel", 5)?;
    let step = h.pixdim[4] as f64;
    let known = p.times > 1 && p.time_unit.is_some() && step.is_finite() && step > 0.0;
    Ok(Series {
        times: p.times as usize,
        time,
        time_step: known.then_some(step),
        time_unit: known.then(|| p.time_unit.unwrap_or_default().to_string()),
        channels: p.channels as usize,
        channel,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A minimal valid little- or big-endian header: 4x3x2 i16, pixdim 1.
    fn header(big: bool) -> Vec<u8> {
        let mut b = vec![0u8; 352];
        let put_i16 = |b: &mut Vec<u8>, o: usize, v: i16| {
            let x = if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            };
            b[o..o + 2].copy_from_slice(&x);
        };
        let put_f32 = |b: &mut Vec<u8>, o: usize, v: f32| {
            let x = if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            };
            b[o..o + 4].copy_from_slice(&x);
        };
        let s = if big {
            348i32.to_be_bytes()
        } else {
            348i32.to_le_bytes()
        };
        b[0..4].copy_from_slice(&s);
        for (i, d) in [3i16, 4, 3, 2, 1, 1, 1, 1].iter().enumerate() {
            put_i16(&mut b, OFF_DIM + 2 * i, *d);
        }
        put_i16(&mut b, OFF_DATATYPE, 4);
        put_i16(&mut b, OFF_BITPIX, 16);
        for i in 0..8 {
            put_f32(&mut b, OFF_PIXDIM + 4 * i, 1.0);
        }
        put_f32(&mut b, OFF_VOX_OFFSET, 352.0);
        b[OFF_MAGIC..OFF_MAGIC + 4].copy_from_slice(b"n+1\0");
        b
    }

    fn p() -> &'static Path {
        Path::new("t.nii")
    }

    #[test]
    fn recognises_both_byte_orders() {
        assert!(is_nifti_header(&header(false)));
        assert!(is_nifti_header(&header(true)));
        let mut h = header(false);
        h[0] = 0;
        assert!(!is_nifti_header(&h));
        assert!(!is_nifti_header(&header(false)[..300]));
        let le = parse_header(p(), &header(false)).unwrap();
        let be = parse_header(p(), &header(true)).unwrap();
        assert!(be.big_endian && !le.big_endian);
        assert_eq!(
            Header {
                big_endian: false,
                ..be
            },
            le
        );
        assert_eq!(plan(p(), &le).unwrap().dims, [4, 3, 2]);
    }

    #[test]
    fn dim_fields_are_checked_and_named() {
        let mut b = header(false);
        b[OFF_DIM..OFF_DIM + 2].copy_from_slice(&9i16.to_le_bytes());
        let e = plan(p(), &parse_header(p(), &b).unwrap()).unwrap_err();
        assert_eq!(e.location(), &Location::Byte(40));
        assert!(e.message().contains("dim[0] = 9"), "{e}");
        let mut b = header(false);
        b[OFF_DIM + 2..OFF_DIM + 4].copy_from_slice(&(-5i16).to_le_bytes());
        let e = plan(p(), &parse_header(p(), &b).unwrap()).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Header);
        assert!(e.message().contains("dim[1] = -5"), "{e}");
        // A 4-D file has time points; a 6-D one says its sixth axis is not read.
        let mut b = header(false);
        b[OFF_DIM..OFF_DIM + 2].copy_from_slice(&4i16.to_le_bytes());
        b[OFF_DIM + 8..OFF_DIM + 10].copy_from_slice(&10i16.to_le_bytes());
        let pl = plan(p(), &parse_header(p(), &b).unwrap()).unwrap();
        assert_eq!((pl.times, pl.channels), (10, 1));
        assert!(pl.notes.is_empty(), "{:?}", pl.notes);
        b[OFF_DIM..OFF_DIM + 2].copy_from_slice(&6i16.to_le_bytes());
        b[OFF_DIM + 10..OFF_DIM + 12].copy_from_slice(&2i16.to_le_bytes());
        b[OFF_DIM + 12..OFF_DIM + 14].copy_from_slice(&3i16.to_le_bytes());
        let pl = plan(p(), &parse_header(p(), &b).unwrap()).unwrap();
        assert_eq!((pl.times, pl.channels), (10, 2));
        assert!(pl.notes[0].contains("dim[6] = 3"), "{:?}", pl.notes);
        // dims beyond dim[0] are ignored.
        let mut b = header(false);
        b[OFF_DIM..OFF_DIM + 2].copy_from_slice(&2i16.to_le_bytes());
        b[OFF_DIM + 6..OFF_DIM + 8].copy_from_slice(&0i16.to_le_bytes());
        assert_eq!(
            plan(p(), &parse_header(p(), &b).unwrap()).unwrap().dims,
            [4, 3, 1]
        );
    }

    #[test]
    fn pixdim_datatype_and_offset_errors() {
        for bad in [0.0f32, -2.0, f32::NAN, f32::INFINITY] {
            let mut b = header(false);
            b[OFF_PIXDIM + 8..OFF_PIXDIM + 12].copy_from_slice(&bad.to_le_bytes());
            let e = plan(p(), &parse_header(p(), &b).unwrap()).unwrap_err();
            assert_eq!(e.kind(), ErrorKind::Header);
            assert!(e.message().contains("pixdim[2]"), "{e}");
        }
        for (code, name) in [(128i16, "rgb24"), (1024, "int64"), (7, "unknown")] {
            let mut b = header(false);
            b[OFF_DATATYPE..OFF_DATATYPE + 2].copy_from_slice(&code.to_le_bytes());
            let e = plan(p(), &parse_header(p(), &b).unwrap()).unwrap_err();
            assert_eq!(e.kind(), ErrorKind::Unsupported);
            assert!(
                e.message().contains(&format!("datatype = {code}")) && e.message().contains(name)
            );
        }
        for bad in [-1.0f32, 100.5, f32::NAN, 10.0] {
            let mut b = header(false);
            b[OFF_VOX_OFFSET..OFF_VOX_OFFSET + 4].copy_from_slice(&bad.to_le_bytes());
            let e = plan(p(), &parse_header(p(), &b).unwrap()).unwrap_err();
            assert!(e.message().contains("vox_offset"), "{e}");
        }
        let mut b = header(false);
        b[OFF_VOX_OFFSET..OFF_VOX_OFFSET + 4].copy_from_slice(&0.0f32.to_le_bytes());
        let pl = plan(p(), &parse_header(p(), &b).unwrap()).unwrap();
        assert_eq!(pl.vox_offset, 352);
        assert_eq!(pl.warnings.len(), 1);
    }

    #[test]
    fn header_rejections() {
        let mut b = header(false);
        b[0..4].copy_from_slice(&540i32.to_le_bytes());
        assert_eq!(
            parse_header(p(), &b).unwrap_err().kind(),
            ErrorKind::Unsupported
        );
        b[0..4].copy_from_slice(&12i32.to_le_bytes());
        let e = parse_header(p(), &b).unwrap_err();
        assert_eq!(
            (e.kind(), e.location()),
            (ErrorKind::Format, &Location::Byte(0))
        );
        let mut b = header(false);
        b[OFF_MAGIC..OFF_MAGIC + 4].copy_from_slice(b"n+2\0");
        assert_eq!(
            parse_header(p(), &b).unwrap_err().location(),
            &Location::Byte(344)
        );
        assert_eq!(
            parse_header(p(), &b[..100]).unwrap_err().kind(),
            ErrorKind::Truncated
        );
    }

    #[test]
    fn qform_rotation_and_lps_flip() {
        let mut h = parse_header(p(), &header(false)).unwrap();
        h.qform_code = 1;
        // 90 degrees about z: b = c = 0, d = sin(45deg).
        let s = std::f32::consts::FRAC_1_SQRT_2;
        h.quatern = [0.0, 0.0, s];
        h.qoffset = [10.0, 20.0, 30.0];
        h.pixdim[0] = -1.0;
        let pl = plan(p(), &h).unwrap();
        let mut w = Vec::new();
        let (o, d, how) = orientation(&h, &pl, &mut w);
        assert!(how.contains("qform") && w.is_empty());
        assert_eq!(o, [-10.0, -20.0, 30.0]);
        // RAS: i -> +y, j -> -x, k -> -z (qfac -1). LPS negates rows x and y.
        let want = [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]];
        for r in 0..3 {
            for c in 0..3 {
                assert!((d[r][c] - want[r][c]).abs() < 1e-6, "{d:?}");
            }
        }
    }

    #[test]
    fn sform_wins_and_degenerate_falls_back() {
        let mut h = parse_header(p(), &header(false)).unwrap();
        h.sform_code = 2;
        h.qform_code = 1;
        h.srow = [
            [2.0, 0.0, 0.0, -5.0],
            [0.0, 1.0, 0.0, 6.0],
            [0.0, 0.0, 1.0, 7.0],
        ];
        let pl = plan(p(), &h).unwrap();
        let mut w = Vec::new();
        let (o, d, how) = orientation(&h, &pl, &mut w);
        assert!(how.contains("sform"));
        assert_eq!(o, [5.0, -6.0, 7.0]);
        assert_eq!(d, [[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]]);
        assert_eq!(
            w.len(),
            1,
            "column 0 length 2 vs pixdim 1 is reported: {w:?}"
        );
        h.srow = [[0.0; 4]; 3];
        h.quatern = [0.0; 3];
        let mut w = Vec::new();
        let (_, d, how) = orientation(&h, &pl, &mut w);
        assert!(how.contains("qform"), "{how}");
        assert_eq!(d, [[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]]);
        assert_eq!(w.len(), 1);
        h.qform_code = 0;
        let mut w = Vec::new();
        let (o, d, _) = orientation(&h, &pl, &mut w);
        assert_eq!((o, d), ([0.0; 3], IDENTITY));
        assert_eq!(w.len(), 2);
    }
}
