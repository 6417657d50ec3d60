//! TIFF: a multi-page file (one z slice per page) or a folder of 2D files (one slice each).
//!
//! Grey images only (u8, i8, u16, i16, u32, i32, f32, f64 from BitsPerSample and SampleFormat).
//! Every page is described and checked before any is decoded: all pages the same size and type,
//! the total within `--max-voxels`, every strip or tile inside the file, uncompressed strips large
//! enough and compressed ones not claiming more than their codec can expand to. Reduced-resolution
//! pages (thumbnails, `NewSubfileType` bit 0) are skipped.

use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use ::tiff::decoder::{Decoder, DecodingResult, Limits, ifd::Value};
use ::tiff::tags::Tag;
use ::tiff::{ColorType, TiffError};
use vge_volume::{DType, Geometry, Volume, VoxelData};

use crate::error::{Error, ErrorKind, Location, Result};
use crate::payload::check_dims;
use crate::{Format, LoadOptions, Loaded, progress, volume_error};

type Dec = Decoder<BufReader<File>>;

/// Slices above which a progress bar is shown.
const PROGRESS_MIN: usize = 50;

/// What one page (IFD) holds, read from its tags before decoding.
#[derive(Clone, Debug, PartialEq)]
struct Page {
    /// Index of the IFD in the file's chain.
    index: usize,
    /// Byte offset of the IFD.
    ifd: u64,
    width: u32,
    height: u32,
    dtype: DType,
}

impl Page {
    fn describe(&self) -> String {
        format!("{} x {} {}", self.width, self.height, self.dtype)
    }
}

fn kind_of(e: &TiffError) -> ErrorKind {
    match e {
        TiffError::UnsupportedError(_) => ErrorKind::Unsupported,
        TiffError::IoError(io) if io.kind() == std::io::ErrorKind::UnexpectedEof => {
            ErrorKind::Truncated
        }
        TiffError::IoError(_) => ErrorKind::Io,
        TiffError::LimitsExceeded => ErrorKind::TooLarge,
        _ => ErrorKind::Format,
    }
}

fn tiff_error(path: &Path, location: Location, what: &str, e: TiffError) -> Error {
    Error::new(kind_of(&e), path, location, format!("{what}: {e}")).with_source(e)
}

fn open(path: &Path, opts: &LoadOptions) -> Result<(Dec, u64)> {
    let f = vge_volume::open_regular(path).map_err(|e| Error::io(path, e))?;
    let len = f.metadata().map_err(|e| Error::io(path, e))?.len();
    let mut limits = Limits::default();
    // One page may be as large as the whole volume guard allows (the guard is checked first).
    limits.decoding_buffer_size =
        usize::try_from(opts.max_voxels.saturating_mul(8)).unwrap_or(usize::MAX);
    let dec = Decoder::new(BufReader::new(f))
        .map_err(|e| {
            tiff_error(
                path,
                Location::Byte(0),
                "cannot read the TIFF header or first directory",
                e,
            )
        })?
        .with_limits(limits);
    Ok((dec, len))
}

/// The compression methods vge reads, with how many decoded bytes each can make of one stored
/// byte (generous bounds: a header claiming more is lying).
fn expansion(compression: u16) -> Option<u64> {
    match compression {
        1 => Some(1),
        // PackBits: a 2-byte run expands to 128 bytes.
        32773 => Some(64),
        // LZW: a code of at least 9 bits stands for at most 4096 bytes.
        5 => Some(4096),
        // Deflate, as in payload.rs.
        8 | 32946 => Some(1032),
        // JPEG: every 8x8 block costs at least a few bits.
        6 | 7 => Some(1024),
        _ => None,
    }
}

fn unsupported(path: &Path, loc: Location, what: &str, msg: String) -> Error {
    Error::new(
        ErrorKind::Unsupported,
        path,
        loc,
        format!("{what}: {msg}; vge reads grey-scale images"),
    )
}

/// Describes and checks the current page of `dec`.
/// `None` for a reduced-resolution page (a thumbnail), which is skipped unchecked.
fn describe(
    path: &Path,
    dec: &mut Dec,
    index: usize,
    file_len: u64,
    max_voxels: u64,
    what: &str,
) -> Result<Option<Page>> {
    let ifd = dec.ifd_pointer().map_or(0, |p| p.0);
    let loc = Location::Byte(ifd);
    let err = |e| tiff_error(path, Location::Byte(ifd), what, e);
    let reduced = dec
        .find_tag_unsigned::<u32>(Tag::NewSubfileType)
        .ok()
        .flatten()
        .is_some_and(|v| v & 1 == 1);
    if reduced {
        // A thumbnail: skipped whatever it holds.
        return Ok(None);
    }
    let (width, height) = dec.dimensions().map_err(err)?;
    let bits = grey_bits(path, &loc, what, dec.colortype().map_err(err)?)?;
    let format = dec
        .find_tag_unsigned::<u16>(Tag::SampleFormat)
        .map_err(err)?
        .unwrap_or(1);
    let dtype = sample_type(path, &loc, what, format, bits)?;
    let compression = dec
        .find_tag_unsigned::<u16>(Tag::Compression)
        .map_err(err)?
        .unwrap_or(1);
    let (stored, unit) = stored_bytes(path, dec, ifd, file_len, what)?;
    // The size guard comes before any claim about the file is believed.
    check_dims(
        path,
        loc.clone(),
        [width as u64, height as u64, 1],
        max_voxels,
    )?;
    let page = Page {
        index,
        ifd,
        width,
        height,
        dtype,
    };
    check_stored_size(path, &page, compression, stored, unit, what)?;
    Ok(Some(page))
}

/// Bits per sample of a grey page; any other colour type is unsupported.
fn grey_bits(path: &Path, loc: &Location, what: &str, color: ColorType) -> Result<u8> {
    let why = match color {
        ColorType::Gray(b) => return Ok(b),
        ColorType::Palette(b) => format!("{b}-bit palette colour"),
        ColorType::GrayA(b) => format!("{b}-bit grey with alpha"),
        ColorType::Multiband {
            bit_depth,
            num_samples,
        } => format!("{num_samples} samples of {bit_depth} bits per pixel"),
        other => format!("colour image ({other:?})"),
    };
    Err(unsupported(path, loc.clone(), what, why))
}

/// The voxel type of SampleFormat `format` with `bits` bits per sample.
fn sample_type(path: &Path, loc: &Location, what: &str, format: u16, bits: u8) -> Result<DType> {
    Ok(match (format, bits) {
        (1, 8) => DType::U8,
        (1, 16) => DType::U16,
        (1, 32) => DType::U32,
        (2, 8) => DType::I8,
        (2, 16) => DType::I16,
        (2, 32) => DType::I32,
        (3, 32) => DType::F32,
        (3, 64) => DType::F64,
        _ => {
            let f = match format {
                1 => "unsigned integer",
                2 => "signed integer",
                3 => "floating-point",
                _ => "unknown-format",
            };
            return Err(Error::new(
                ErrorKind::Unsupported,
                path,
                loc.clone(),
                format!(
                    "{what}: {bits}-bit {f} samples (SampleFormat {format}) are not supported; vge reads 8/16/32-bit integers and 32/64-bit floats"
                ),
            ));
        }
    })
}

/// The bytes the page's strips (or tiles) hold, each checked to lie inside the file, and which
/// of the two the page uses.
fn stored_bytes(
    path: &Path,
    dec: &mut Dec,
    ifd: u64,
    file_len: u64,
    what: &str,
) -> Result<(u64, &'static str)> {
    let err = |e| tiff_error(path, Location::Byte(ifd), what, e);
    let (offsets_tag, counts_tag, unit) = if dec.find_tag(Tag::TileOffsets).map_err(err)?.is_some()
    {
        (Tag::TileOffsets, Tag::TileByteCounts, "tile")
    } else {
        (Tag::StripOffsets, Tag::StripByteCounts, "strip")
    };
    let offsets = dec
        .find_tag_unsigned_vec::<u64>(offsets_tag)
        .map_err(err)?
        .unwrap_or_default();
    let counts = dec
        .find_tag_unsigned_vec::<u64>(counts_tag)
        .map_err(err)?
        .unwrap_or_default();
    if offsets.is_empty() || offsets.len() != counts.len() {
        return Err(Error::new(
            ErrorKind::Format,
            path,
            Location::Byte(ifd),
            format!(
                "{what}: {} {unit} offsets but {} {unit} byte counts",
                offsets.len(),
                counts.len()
            ),
        ));
    }
    let mut stored = 0u64;
    for (i, (&o, &c)) in offsets.iter().zip(&counts).enumerate() {
        if o.checked_add(c).is_none_or(|end| end > file_len) {
            return Err(Error::at_byte(
                ErrorKind::Truncated,
                path,
                o,
                format!(
                    "{what}: {unit} {i} ({c} bytes at byte {o}) lies past the end of the file ({file_len} bytes)"
                ),
            ));
        }
        stored = stored.saturating_add(c);
    }
    Ok((stored, unit))
}

/// Refuses a compression vge cannot read, and a page whose `stored` bytes cannot hold its
/// pixels (uncompressed) or cannot expand to them (compressed).
fn check_stored_size(
    path: &Path,
    page: &Page,
    compression: u16,
    stored: u64,
    unit: &str,
    what: &str,
) -> Result<()> {
    let (width, height, dtype) = (page.width, page.height, page.dtype);
    let loc = Location::Byte(page.ifd);
    // The caller's check_dims bounds width x height, but saturate rather than rely on that.
    let needed = u64::from(width)
        .saturating_mul(u64::from(height))
        .saturating_mul(dtype.size() as u64);
    let Some(r) = expansion(compression) else {
        return Err(Error::new(
            ErrorKind::Unsupported,
            path,
            loc,
            format!(
                "{what}: compression method {compression} is not supported (vge reads none, LZW, Deflate, PackBits and JPEG)"
            ),
        ));
    };
    if needed
        > stored
            .saturating_mul(r)
            .saturating_add(if r == 1 { 0 } else { 4096 })
    {
        return Err(Error::new(
            ErrorKind::Truncated,
            path,
            loc,
            if r == 1 {
                format!(
                    "{what}: {width} x {height} {dtype} needs {needed} bytes but its uncompressed {unit}s hold only {stored}"
                )
            } else {
                format!(
                    "{what}: {width} x {height} {dtype} ({needed} bytes) cannot come from {stored} bytes compressed with method {compression}"
                )
            },
        ));
    }
    Ok(())
}

/// Appends a decoded page to the volume's voxels; false if the types differ.
fn append(acc: &mut VoxelData, page: DecodingResult) -> bool {
    match (acc, page) {
        (VoxelData::U8(a), DecodingResult::U8(p)) => a.extend_from_slice(&p),
        (VoxelData::I8(a), DecodingResult::I8(p)) => a.extend_from_slice(&p),
        (VoxelData::U16(a), DecodingResult::U16(p)) => a.extend_from_slice(&p),
        (VoxelData::I16(a), DecodingResult::I16(p)) => a.extend_from_slice(&p),
        (VoxelData::U32(a), DecodingResult::U32(p)) => a.extend_from_slice(&p),
        (VoxelData::I32(a), DecodingResult::I32(p)) => a.extend_from_slice(&p),
        (VoxelData::F32(a), DecodingResult::F32(p)) => a.extend_from_slice(&p),
        (VoxelData::F64(a), DecodingResult::F64(p)) => a.extend_from_slice(&p),
        _ => return false,
    }
    true
}

fn empty(dtype: DType, capacity: usize) -> VoxelData {
    match dtype {
        DType::U8 => VoxelData::U8(Vec::with_capacity(capacity)),
        DType::I8 => VoxelData::I8(Vec::with_capacity(capacity)),
        DType::U16 => VoxelData::U16(Vec::with_capacity(capacity)),
        DType::I16 => VoxelData::I16(Vec::with_capacity(capacity)),
        DType::U32 => VoxelData::U32(Vec::with_capacity(capacity)),
        DType::I32 => VoxelData::I32(Vec::with_capacity(capacity)),
        DType::F32 => VoxelData::F32(Vec::with_capacity(capacity)),
        DType::F64 => VoxelData::F64(Vec::with_capacity(capacity)),
    }
}

/// Decodes the current page of `dec` (described by `page`) onto `acc`.
fn decode_page(
    path: &Path,
    dec: &mut Dec,
    page: &Page,
    acc: &mut VoxelData,
    what: &str,
) -> Result<()> {
    let loc = Location::Byte(page.ifd);
    let before = acc.len();
    let img = dec
        .read_image()
        .map_err(|e| tiff_error(path, loc.clone(), what, e))?;
    if !append(acc, img) {
        return Err(Error::new(
            ErrorKind::Format,
            path,
            loc,
            format!(
                "{what}: decoded to a different type than its tags ({}) declare",
                page.dtype
            ),
        ));
    }
    let want = page.width as usize * page.height as usize;
    if acc.len() - before != want {
        return Err(Error::new(
            ErrorKind::Format,
            path,
            loc,
            format!(
                "{what}: decoded {} values for {} x {} pixels",
                acc.len() - before,
                page.width,
                page.height
            ),
        ));
    }
    Ok(())
}

/// Parses `key=value` lines of an ImageJ ImageDescription.
fn imagej_field<'a>(desc: &'a str, key: &str) -> Option<&'a str> {
    desc.lines().find_map(|l| {
        let (k, v) = l.split_once('=')?;
        (k.trim() == key).then_some(v.trim())
    })
}

/// Millimetres per ImageJ length unit.
fn imagej_unit_mm(unit: &str) -> Option<f64> {
    match unit {
        "micron" | "microns" | "um" | "µm" | "\\u00B5m" => Some(0.001),
        "nm" | "nanometer" => Some(1e-6),
        "mm" | "millimeter" => Some(1.0),
        "cm" | "centimeter" => Some(10.0),
        "m" | "meter" => Some(1000.0),
        "inch" | "in" => Some(25.4),
        _ => None,
    }
}

fn rational(v: Value) -> Option<f64> {
    let x = match v {
        Value::Rational(n, d) if d != 0 => n as f64 / d as f64,
        Value::Float(f) => f as f64,
        Value::Double(f) => f,
        Value::Unsigned(u) => u as f64,
        Value::Short(u) => u as f64,
        Value::List(l) => return l.into_iter().next().and_then(rational),
        _ => return None,
    };
    (x.is_finite() && x > 0.0).then_some(x)
}

/// Spacing from the current page's resolution tags (and an ImageJ description), with a note.
fn spacing(dec: &mut Dec) -> ([f64; 3], String) {
    let xres = dec
        .find_tag(Tag::XResolution)
        .ok()
        .flatten()
        .and_then(rational);
    let yres = dec
        .find_tag(Tag::YResolution)
        .ok()
        .flatten()
        .and_then(rational)
        .or(xres);
    let unit = dec
        .find_tag_unsigned::<u16>(Tag::ResolutionUnit)
        .ok()
        .flatten();
    let desc = dec
        .find_tag(Tag::ImageDescription)
        .ok()
        .flatten()
        .and_then(|v| v.into_string().ok())
        .filter(|d| d.starts_with("ImageJ="));
    let ij_unit = desc
        .as_deref()
        .and_then(|d| imagej_field(d, "unit"))
        .and_then(imagej_unit_mm);
    let ij_z = desc
        .as_deref()
        .and_then(|d| imagej_field(d, "spacing"))
        .and_then(|s| s.parse::<f64>().ok())
        .filter(|s| s.is_finite() && *s > 0.0);
    let (unit_mm, source) = match (unit, ij_unit) {
        (Some(2), _) => (Some(25.4), "ResolutionUnit inch"),
        (Some(3), _) => (Some(10.0), "ResolutionUnit centimetre"),
        (_, Some(u)) => (Some(u), "the ImageJ unit"),
        _ => (None, ""),
    };
    let (sx, sy, xy_note) = match (unit_mm, xres, yres) {
        (Some(u), Some(x), Some(y)) => (
            u / x,
            u / y,
            format!("x/y spacing from XResolution/YResolution and {source}"),
        ),
        _ => (
            1.0,
            1.0,
            "no resolution with an absolute unit; x/y spacing 1, 1".to_string(),
        ),
    };
    let (sz, z_note) = match (ij_z, ij_unit) {
        (Some(z), Some(u)) => (z * u, "z spacing from the ImageJ description".to_string()),
        _ => (1.0, "z spacing unknown; 1 used".to_string()),
    };
    ([sx, sy, sz], format!("{xy_note}; {z_note}"))
}

/// The z slices `z0..z1` a region asks of a volume of `n` slices (all of them without one).
fn slices(path: &Path, opts: &LoadOptions, n: usize) -> Result<(usize, usize)> {
    match &opts.region {
        None => Ok((0, n)),
        Some(r) if r.lo[2] < n.min(r.hi[2]) => Ok((r.lo[2], n.min(r.hi[2]))),
        Some(r) => Err(Error::file(
            ErrorKind::Header,
            path,
            format!(
                "the region's slices {}..{} lie outside the volume's {n} slices",
                r.lo[2], r.hi[2]
            ),
        )),
    }
}

/// The volume of `dims` voxels whose slices `z0..` are `data` (all of them without a region),
/// cut to the region's x and y.
fn build(
    path: &Path,
    (dims, z0): ([usize; 3], usize),
    spacing: [f64; 3],
    data: VoxelData,
    (files, notes): (Vec<PathBuf>, Vec<String>),
    opts: &LoadOptions,
) -> Result<Loaded> {
    let whole = Geometry::new(dims, spacing);
    let Some(r) = &opts.region else {
        let volume = Volume::new(whole, data).map_err(|e| volume_error(path, Location::File, e))?;
        return Ok(Loaded {
            volume,
            format: Format::Tiff,
            files,
            notes,
            region: None,
            series: None,
        });
    };
    // Only the region's pages were decoded: a slab of whole slices, cut to its x and y.
    let r = crate::clamp_region(path, r, dims)?;
    let mut slab = whole.clone();
    slab.dims[2] = r.hi[2] - r.lo[2];
    slab.origin = whole.index_to_world([0.0, 0.0, z0 as f64]);
    let slab = Volume::new(slab, data).map_err(|e| volume_error(path, Location::File, e))?;
    let volume = slab
        .region([r.lo[0], r.lo[1], 0], [r.hi[0], r.hi[1], r.hi[2] - r.lo[2]])
        .expect("the region lies in the slab");
    Ok(Loaded {
        volume,
        format: Format::Tiff,
        files,
        notes,
        region: Some(crate::RegionRead { whole, lo: r.lo }),
        series: None,
    })
}

/// Reads a multi-page TIFF.
pub(crate) fn read(path: &Path, opts: &LoadOptions) -> Result<Loaded> {
    let (mut dec, len) = open(path, opts)?;
    // First pass: describe every page, stopping as soon as the total is too large.
    let mut pages: Vec<Page> = Vec::new();
    let mut reduced = 0usize;
    let mut index = 0usize;
    loop {
        let what = format!("page {index}");
        if let Some(page) = describe(path, &mut dec, index, len, opts.max_voxels, &what)? {
            if let Some(first) = pages.first()
                && (first.width, first.height, first.dtype) != (page.width, page.height, page.dtype)
            {
                return Err(Error::new(
                    ErrorKind::Header,
                    path,
                    Location::Byte(page.ifd),
                    format!(
                        "page {index} is {} but page {} is {}; all pages of a volume must match",
                        page.describe(),
                        first.index,
                        first.describe()
                    ),
                ));
            }
            pages.push(page);
            let p = &pages[0];
            check_dims(
                path,
                Location::Byte(pages[pages.len() - 1].ifd),
                [p.width as u64, p.height as u64, pages.len() as u64],
                opts.max_voxels,
            )?;
        } else {
            reduced += 1;
        }
        if !dec.more_images() {
            break;
        }
        index += 1;
        dec.next_image().map_err(|e| {
            tiff_error(
                path,
                Location::File,
                &format!("cannot read the directory of page {index}"),
                e,
            )
        })?;
    }
    let Some(first) = pages.first().cloned() else {
        return Err(Error::file(
            ErrorKind::Format,
            path,
            "the file holds only reduced-resolution (thumbnail) pages",
        ));
    };
    let dims = [first.width as usize, first.height as usize, pages.len()];
    let count = check_dims(
        path,
        Location::Byte(first.ifd),
        dims.map(|d| d as u64),
        opts.max_voxels,
    )?;
    // A region decodes only its pages.
    let (z0, z1) = slices(path, opts, pages.len())?;
    let count = count / pages.len() * (z1 - z0);
    // Every page's size is bounded by the bytes it occupies in the file (checked above).
    let mut data = empty(first.dtype, count);

    dec.seek_to_image(first.index)
        .map_err(|e| tiff_error(path, Location::Byte(first.ifd), "page 0", e))?;
    let (spacing, spacing_note) = spacing(&mut dec);
    let pb = progress::bar(
        pages.len() as u64,
        "pages",
        opts.progress && pages.len() > PROGRESS_MIN,
    );
    for p in &pages[z0..z1] {
        let what = format!("page {}", p.index);
        dec.seek_to_image(p.index)
            .map_err(|e| tiff_error(path, Location::Byte(p.ifd), &what, e))?;
        decode_page(path, &mut dec, p, &mut data, &what)?;
        pb.inc(1);
    }
    pb.finish_and_clear();

    let mut notes = vec![format!(
        "TIFF with {} page(s) of {}, one z slice each",
        pages.len(),
        first.describe()
    )];
    if reduced > 0 {
        notes.push(format!(
            "{reduced} reduced-resolution (thumbnail) page(s) skipped"
        ));
    }
    notes.push(spacing_note);
    let files = vec![path.to_path_buf()];
    build(path, (dims, z0), spacing, data, (files, notes), opts)
}

/// Reads a folder of 2D TIFFs in the given order.
pub(crate) fn read_stack(dir: &Path, files: &[PathBuf], opts: &LoadOptions) -> Result<Loaded> {
    if files.is_empty() {
        return Err(Error::file(
            ErrorKind::Format,
            dir,
            "the folder holds no TIFF files",
        ));
    }
    let mut data: Option<VoxelData> = None;
    let mut first: Option<(Page, PathBuf)> = None;
    let mut spacing_info = None;
    let mut multi = 0usize;
    let pb = progress::bar(
        files.len() as u64,
        "slices",
        opts.progress && files.len() > PROGRESS_MIN,
    );
    // A region reads only its slices' files.
    let (z0, z1) = slices(dir, opts, files.len())?;
    for file in &files[z0..z1] {
        let (mut dec, len) = open(file, opts)?;
        // The first full-resolution page of the file.
        let mut index = 0usize;
        let page = loop {
            if let Some(page) = describe(
                file,
                &mut dec,
                index,
                len,
                opts.max_voxels,
                &format!("page {index}"),
            )? {
                break page;
            }
            if !dec.more_images() {
                return Err(Error::file(
                    ErrorKind::Format,
                    file,
                    "the file holds only reduced-resolution (thumbnail) pages",
                ));
            }
            index += 1;
            dec.next_image()
                .map_err(|e| tiff_error(file, Location::File, &format!("page {index}"), e))?;
        };
        if dec.more_images() {
            multi += 1;
        }
        match &first {
            None => {
                let dims = [page.width as u64, page.height as u64, files.len() as u64];
                let count = check_dims(file, Location::Byte(page.ifd), dims, opts.max_voxels)?;
                let count = count / files.len() * (z1 - z0);
                // Bounded by the first slice's bytes in its file; the other files must match it.
                data = Some(empty(page.dtype, count));
                spacing_info = Some(spacing(&mut dec));
                first = Some((page.clone(), file.clone()));
            }
            Some((f, fp)) => {
                if (f.width, f.height, f.dtype) != (page.width, page.height, page.dtype) {
                    return Err(Error::new(
                        ErrorKind::Header,
                        file,
                        Location::Byte(page.ifd),
                        format!(
                            "this slice is {} but the first one, {}, is {}; all slices must match",
                            page.describe(),
                            fp.file_name().unwrap_or_default().to_string_lossy(),
                            f.describe()
                        ),
                    ));
                }
            }
        }
        let acc = data.as_mut().expect("set with the first file");
        decode_page(file, &mut dec, &page, acc, &format!("page {}", page.index))?;
        pb.inc(1);
    }
    pb.finish_and_clear();
    let (Some((page, _)), Some(data), Some((spacing, spacing_note))) = (first, data, spacing_info)
    else {
        unreachable!("files is not empty");
    };
    let dims = [page.width as usize, page.height as usize, files.len()];
    let mut notes = vec![format!(
        "{} TIFF files of {} read as z slices in numeric order",
        files.len(),
        page.describe()
    )];
    if multi > 0 {
        notes.push(format!(
            "{multi} file(s) hold more than one page; only the first page of each was read"
        ));
    }
    notes.push(spacing_note);
    build(
        dir,
        (dims, z0),
        spacing,
        data,
        (files.to_vec(), notes),
        opts,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use ::tiff::encoder::{Rational, TiffEncoder, colortype};
    use ::tiff::tags::ResolutionUnit;

    fn opts() -> LoadOptions {
        LoadOptions {
            progress: false,
            ..Default::default()
        }
    }

    #[test]
    fn imagej_description() {
        let d = "ImageJ=1.53t\nimages=5\nslices=5\nunit=micron\nspacing=2.5\nloop=false\n";
        assert_eq!(imagej_field(d, "unit"), Some("micron"));
        assert_eq!(imagej_field(d, "spacing"), Some("2.5"));
        assert_eq!(imagej_field(d, "frames"), None);
        assert_eq!(imagej_unit_mm("micron"), Some(0.001));
        assert_eq!(imagej_unit_mm("pixel"), None);
    }

    #[test]
    fn rationals() {
        assert_eq!(rational(Value::Rational(300, 1)), Some(300.0));
        assert_eq!(rational(Value::Rational(1, 0)), None);
        assert_eq!(rational(Value::Rational(0, 5)), None);
        assert_eq!(
            rational(Value::List(vec![Value::Rational(5, 2)])),
            Some(2.5)
        );
        assert_eq!(rational(Value::Ascii("x".into())), None);
    }

    #[test]
    fn resolution_units_give_mm_spacing() {
        let dir = tempfile::tempdir().unwrap();
        for (unit, res, want) in [
            (ResolutionUnit::Centimeter, 40u32, 0.25),
            (ResolutionUnit::Inch, 254, 0.1),
            (ResolutionUnit::None, 4, 1.0),
        ] {
            let p = dir.path().join("r.tif");
            let mut buf = std::io::Cursor::new(Vec::new());
            {
                let mut enc = TiffEncoder::new(&mut buf).unwrap();
                let mut img = enc.new_image::<colortype::Gray8>(3, 2).unwrap();
                img.resolution(unit, Rational { n: res, d: 1 });
                img.write_data(&[1, 2, 3, 4, 5, 6]).unwrap();
            }
            std::fs::write(&p, buf.into_inner()).unwrap();
            let l = read(&p, &opts()).unwrap();
            let s = l.volume.spacing();
            assert!(
                (s[0] - want).abs() < 1e-12 && (s[1] - want).abs() < 1e-12,
                "{s:?}"
            );
            assert_eq!(s[2], 1.0);
            assert_eq!(l.volume.data(), &VoxelData::U8(vec![1, 2, 3, 4, 5, 6]));
        }
    }

    #[test]
    fn codec_bounds() {
        assert_eq!(expansion(1), Some(1));
        assert_eq!(expansion(8), Some(1032));
        assert_eq!(expansion(7), Some(1024));
        assert_eq!(expansion(34712), None);
    }
}
