//! Pass 1, per file: what a file holds (its series, instance number and modality) and, for an
//! image, its size, sample format, geometry and rescale per frame, all checked against the pixel
//! data the scan found before anything is sized by them. A valid image vge cannot decode (colour,
//! a missing codec) is kept as an error of its own, fatal only if its series is the one read.

use std::fmt::Write as _;
use std::io::Read;
use std::path::{Path, PathBuf};

use dicom_dictionary_std::tags;
use vge_volume::Rescale;

use super::attributes::{
    Obj, Where, attr_err, element, find, float, float_n, floats, int, open_object, required, text,
    top,
};
use super::geometry::normal;
use super::scan::{PixelElem, Scan, Seen, not_an_image, scan, scan_header};
use super::short;
use super::syntax::{Encoding, Syntax};
use crate::LoadOptions;
use crate::error::{Error, ErrorKind, Result};
use crate::payload::check_dims;

/// Largest plausible expansion of compressed pixel data (blank JPEG 2000 tiles compress
/// extremely well); beyond this, a header declaring huge frames over a few bytes is refused.
const MAX_COMPRESSION_RATIO: u64 = 10_000;
/// Decoded bytes always allowed for compressed pixel data regardless of the ratio.
const COMPRESSED_SLACK: u64 = 16 << 20;

/// One frame of an image file.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Frame {
    pub(super) pos: Option<[f64; 3]>,
    /// Row and column direction cosines, normalised.
    pub(super) iop: Option<[f64; 6]>,
    pub(super) rescale: Option<Rescale>,
}

/// The image part of a file.
#[derive(Clone, Debug)]
pub(super) struct Image {
    pub(super) rows: usize,
    pub(super) cols: usize,
    pub(super) bits_allocated: u16,
    pub(super) bits_stored: u16,
    pub(super) high_bit: u16,
    pub(super) signed: bool,
    pub(super) photometric: String,
    pub(super) frames: Vec<Frame>,
    /// The file's own position (top level or first frame): the origin when frames have none.
    pub(super) ipp: Option<[f64; 3]>,
    pub(super) pixel_spacing: Option<[f64; 2]>,
    pub(super) imager_spacing: Option<[f64; 2]>,
    pub(super) thickness: Option<f64>,
    pub(super) between: Option<f64>,
    pub(super) rescale_type: Option<String>,
    pub(super) dose_units: Option<String>,
    pub(super) modality_lut: bool,
}

/// What pass 1 learns about a file.
#[derive(Debug)]
pub(super) struct FileInfo {
    pub(super) path: PathBuf,
    pub(super) syntax: &'static Syntax,
    pub(super) sop_class: Option<String>,
    pub(super) modality: Option<String>,
    pub(super) series_uid: Option<String>,
    pub(super) series_desc: Option<String>,
    pub(super) instance: Option<i64>,
    pub(super) image: Option<Image>,
    /// Why the pixel data cannot be read (colour, a codec vge lacks, ...): an error only if the
    /// file's series is the one read.
    pub(super) unsupported: Option<Error>,
    /// How a file without meta information was read.
    pub(super) headless_note: Option<String>,
}

impl FileInfo {
    /// The file holds pixel data (readable or not).
    pub(super) fn has_pixels(&self) -> bool {
        self.image.is_some() || self.unsupported.is_some()
    }

    /// Why this file is not an image, for errors.
    pub(super) fn not_image_message(&self) -> String {
        let what = not_an_image(&Seen {
            sop_class: self.sop_class.clone(),
            modality: self.modality.clone(),
            ..Seen::default()
        });
        match what {
            Some(w) => format!("holds no Pixel Data (7FE0,0010): it is {w}, not an image"),
            None => "holds no Pixel Data (7FE0,0010), so it is not an image".to_string(),
        }
    }
}

/// The whole file (a regular file of at most 4 GiB: DICOM's element lengths are 32-bit).
pub(super) fn read_bytes(path: &Path) -> Result<Vec<u8>> {
    vge_volume::read_regular(path, u32::MAX as u64).map_err(|e| Error::io(path, e))
}

/// Bytes of one frame of pixel data.
fn frame_bytes(img: &Image) -> u64 {
    let n = (img.rows * img.cols) as u64;
    if img.bits_allocated == 1 {
        n.div_ceil(8)
    } else {
        n * (img.bits_allocated / 8) as u64
    }
}

/// Bytes of `frames` frames of pixel data (1-bit frames are packed without padding).
pub(super) fn total_bytes(img: &Image, frames: usize) -> u64 {
    if img.bits_allocated == 1 {
        ((img.rows * img.cols * frames) as u64).div_ceil(8)
    } else {
        frame_bytes(img) * frames as u64
    }
}

/// The first bytes a header read takes of a file, growing fourfold while they fall short of the
/// pixel data, up to [`MAX_HEAD_BYTES`].
const HEAD_BYTES: u64 = 16 << 10;
const MAX_HEAD_BYTES: u64 = 1 << 20;

/// A region read's header read: the file's first bytes, up to its uncompressed pixel data, and
/// their scan; `None` when those bytes do not reach it (see [`scan_header`]), and the whole file
/// is read and scanned instead. The pixel data of a file read so is checked only if the region
/// needs it (pass 2 reads the file whole).
fn read_head(path: &Path) -> Result<Option<(Vec<u8>, Scan)>> {
    let io = |e| Error::io(path, e);
    let mut f = vge_volume::open_regular(path).map_err(io)?;
    let len = f.metadata().map_err(io)?.len();
    let mut head = Vec::new();
    let mut want = HEAD_BYTES;
    loop {
        (&mut f)
            .take(want - head.len() as u64)
            .read_to_end(&mut head)
            .map_err(io)?;
        if let Some(s) = scan_header(path, &head) {
            return Ok(Some((head, s)));
        }
        if head.len() as u64 >= len || want >= MAX_HEAD_BYTES {
            return Ok(None);
        }
        want *= 4;
    }
}

/// Pass 1: the header of one file (for a region, only its first bytes where they suffice).
pub(super) fn read_header(path: &Path, opts: &LoadOptions) -> Result<FileInfo> {
    let head = match opts.region {
        Some(_) => read_head(path)?,
        None => None,
    };
    let (bytes, scan) = match head {
        Some(h) => h,
        None => {
            let bytes = read_bytes(path)?;
            let scan = scan(path, &bytes)?;
            (bytes, scan)
        }
    };
    let unsupported_syntax = scan.syntax.missing.map(|why| {
        Error::new(
            ErrorKind::Unsupported,
            path,
            element(tags::TRANSFER_SYNTAX_UID),
            format!(
                "transfer syntax {} is not supported: {why}",
                scan.syntax.label()
            ),
        )
    });
    let obj = match open_object(path, &bytes, &scan, true) {
        Ok(o) => o,
        Err(e) => return Err(unsupported_syntax.unwrap_or(e)),
    };
    let lenient_int = |tag| int(path, top(&obj, tag), tag).ok().flatten();
    let mut info = FileInfo {
        path: path.to_path_buf(),
        syntax: scan.syntax,
        sop_class: text(&obj, tags::SOP_CLASS_UID),
        modality: text(&obj, tags::MODALITY),
        series_uid: text(&obj, tags::SERIES_INSTANCE_UID),
        series_desc: text(&obj, tags::SERIES_DESCRIPTION),
        instance: lenient_int(tags::INSTANCE_NUMBER),
        image: None,
        unsupported: None,
        headless_note: scan.headless.map(|skip| {
            let mut n = format!(
                "{} has no file meta information: read as {}",
                short(path),
                scan.syntax.name
            );
            if skip > 0 {
                let _ = write!(
                    n,
                    " after skipping {skip} stray padding byte(s) at its start"
                );
            }
            n
        }),
    };
    let image = if let Some(e) = unsupported_syntax {
        Err(e)
    } else if scan.seen.float_pixels && scan.seen.pixel.is_none() {
        Err(Error::new(
            ErrorKind::Unsupported,
            path,
            element(tags::FLOAT_PIXEL_DATA),
            "floating-point pixel data (parametric maps) is not supported",
        ))
    } else if let Some(px) = &scan.seen.pixel {
        image_info(path, &obj, &scan, px, &info, opts).map(Some)
    } else {
        Ok(None)
    };
    match image {
        Ok(image) => info.image = image,
        // Decided once the series is chosen: fatal only for the series read.
        Err(e) if e.kind() == ErrorKind::Unsupported => info.unsupported = Some(e),
        Err(e) => return Err(e),
    }
    Ok(info)
}

/// The image part of a file: sample format, frame count, pixel data size, spacing, units, then
/// position, orientation and rescale per frame (functional groups of enhanced objects, else the
/// top level).
fn image_info(
    path: &Path,
    obj: &Obj,
    scan: &Scan,
    px: &PixelElem,
    info: &FileInfo,
    opts: &LoadOptions,
) -> Result<Image> {
    let photometric = monochrome(path, obj)?;
    let mut img = sample_format(path, obj, photometric)?;
    let frames = number_of_frames(path, obj)?;
    check_dims(
        path,
        element(tags::ROWS),
        [img.cols as u64, img.rows as u64, frames],
        opts.max_voxels,
    )?;
    let frames = frames as usize;
    // The pixel data must be able to hold what the header declares before anything is sized by it.
    check_pixel_data_size(path, scan, px, &img, frames)?;
    read_spacing(path, obj, &mut img)?;
    let is_dose = info.modality.as_deref() == Some("RTDOSE");
    read_units(obj, is_dose, &mut img);
    let dose = read_dose_grid(path, obj, is_dose, frames)?;
    read_frames(path, obj, frames, &dose, &mut img)?;
    Ok(img)
}

/// The photometric interpretation of a scalar image; colour is unsupported.
fn monochrome(path: &Path, obj: &Obj) -> Result<String> {
    let samples = int(
        path,
        top(obj, tags::SAMPLES_PER_PIXEL),
        tags::SAMPLES_PER_PIXEL,
    )?
    .unwrap_or(1);
    let photometric =
        text(obj, tags::PHOTOMETRIC_INTERPRETATION).unwrap_or_else(|| "MONOCHROME2".into());
    if samples != 1 || !photometric.starts_with("MONOCHROME") {
        return Err(Error::new(
            ErrorKind::Unsupported,
            path,
            element(tags::SAMPLES_PER_PIXEL),
            format!(
                "colour images are not supported (SamplesPerPixel {samples}, PhotometricInterpretation \
                 {photometric}); vge renders scalar volumes"
            ),
        ));
    }
    Ok(photometric)
}

/// Rows, columns and how samples are stored (BitsAllocated, BitsStored, HighBit,
/// PixelRepresentation), checked against each other; the geometry is left empty.
fn sample_format(path: &Path, obj: &Obj, photometric: String) -> Result<Image> {
    let rows = required(path, obj, tags::ROWS, 1, 65535)? as usize;
    let cols = required(path, obj, tags::COLUMNS, 1, 65535)? as usize;
    let bits_allocated = required(path, obj, tags::BITS_ALLOCATED, 1, 64)? as u16;
    if !matches!(bits_allocated, 1 | 8 | 16 | 32) {
        return Err(Error::new(
            ErrorKind::Unsupported,
            path,
            element(tags::BITS_ALLOCATED),
            format!("BitsAllocated {bits_allocated} is not supported (1, 8, 16 or 32)"),
        ));
    }
    let bits_stored =
        int(path, top(obj, tags::BITS_STORED), tags::BITS_STORED)?.unwrap_or(bits_allocated as i64);
    if !(1..=bits_allocated as i64).contains(&bits_stored) {
        return Err(attr_err(
            path,
            Where::Top,
            tags::BITS_STORED,
            format!("{bits_stored} does not fit in BitsAllocated {bits_allocated}"),
        ));
    }
    let bits_stored = bits_stored as u16;
    let high_bit =
        int(path, top(obj, tags::HIGH_BIT), tags::HIGH_BIT)?.unwrap_or(bits_stored as i64 - 1);
    if high_bit < bits_stored as i64 - 1 || high_bit >= bits_allocated as i64 {
        return Err(attr_err(
            path,
            Where::Top,
            tags::HIGH_BIT,
            format!(
                "{high_bit} is inconsistent with BitsStored {bits_stored} and BitsAllocated {bits_allocated}"
            ),
        ));
    }
    let signed = match int(
        path,
        top(obj, tags::PIXEL_REPRESENTATION),
        tags::PIXEL_REPRESENTATION,
    )? {
        None | Some(0) => false,
        Some(1) => true,
        Some(v) => {
            return Err(attr_err(
                path,
                Where::Top,
                tags::PIXEL_REPRESENTATION,
                format!("{v} is neither 0 (unsigned) nor 1 (signed)"),
            ));
        }
    };
    Ok(Image {
        rows,
        cols,
        bits_allocated,
        bits_stored,
        high_bit: high_bit as u16,
        signed,
        photometric,
        frames: Vec::new(),
        ipp: None,
        pixel_spacing: None,
        imager_spacing: None,
        thickness: None,
        between: None,
        rescale_type: None,
        dose_units: None,
        modality_lut: obj.get(tags::MODALITY_LUT_SEQUENCE).is_some(),
    })
}

/// NumberOfFrames (1 if absent).
fn number_of_frames(path: &Path, obj: &Obj) -> Result<u64> {
    match int(
        path,
        top(obj, tags::NUMBER_OF_FRAMES),
        tags::NUMBER_OF_FRAMES,
    )? {
        None => Ok(1),
        Some(n) if n >= 1 => Ok(n as u64),
        Some(n) => Err(attr_err(
            path,
            Where::Top,
            tags::NUMBER_OF_FRAMES,
            format!("{n} frames: there must be at least one"),
        )),
    }
}

/// Checks that the pixel data can hold `frames` frames: native data byte for byte, compressed
/// data within a plausible compression ratio, and encapsulated exactly when the syntax says so.
fn check_pixel_data_size(
    path: &Path,
    scan: &Scan,
    px: &PixelElem,
    img: &Image,
    frames: usize,
) -> Result<()> {
    let (rows, cols, bits_allocated) = (img.rows, img.cols, img.bits_allocated);
    let need = total_bytes(img, frames);
    match (&px.native, scan.syntax.encoding) {
        (
            Some(range),
            Encoding::Implicit | Encoding::ExplicitLe | Encoding::ExplicitBe | Encoding::Deflated,
        ) => {
            let have = range.len() as u64;
            if have < need {
                return Err(Error::new(
                    ErrorKind::Truncated,
                    path,
                    element(tags::PIXEL_DATA),
                    format!(
                        "holds {have} bytes but {rows} rows x {cols} columns x {frames} frame(s) x \
                         {bits_allocated} bits need {need}"
                    ),
                ));
            }
        }
        (None, Encoding::Encapsulated) => {
            if bits_allocated == 1 {
                return Err(Error::new(
                    ErrorKind::Unsupported,
                    path,
                    element(tags::BITS_ALLOCATED),
                    "compressed 1-bit pixel data is not supported",
                ));
            }
            let have: u64 = px.fragments.iter().map(|f| f.len() as u64).sum();
            if px.fragments.is_empty() || have == 0 {
                return Err(Error::new(
                    ErrorKind::Truncated,
                    path,
                    element(tags::PIXEL_DATA),
                    "the encapsulated pixel data holds no fragments",
                ));
            }
            if need
                > have
                    .saturating_mul(MAX_COMPRESSION_RATIO)
                    .saturating_add(COMPRESSED_SLACK)
            {
                return Err(Error::new(
                    ErrorKind::Truncated,
                    path,
                    element(tags::PIXEL_DATA),
                    format!(
                        "declares {need} bytes of pixels ({rows}x{cols}x{frames}) but holds only {have} \
                         bytes of compressed data"
                    ),
                ));
            }
        }
        (Some(_), _) => {
            return Err(Error::new(
                ErrorKind::Format,
                path,
                element(tags::PIXEL_DATA),
                format!(
                    "is not encapsulated although the transfer syntax {} is a compressed one",
                    scan.syntax.label()
                ),
            ));
        }
        (None, _) => {
            return Err(Error::new(
                ErrorKind::Format,
                path,
                element(tags::PIXEL_DATA),
                format!(
                    "is encapsulated although the transfer syntax {} is not a compressed one",
                    scan.syntax.label()
                ),
            ));
        }
    }
    Ok(())
}

/// PixelSpacing (or ImagerPixelSpacing), which must be positive, SliceThickness and
/// SpacingBetweenSlices (of the first frame for enhanced objects).
fn read_spacing(path: &Path, obj: &Obj, img: &mut Image) -> Result<()> {
    let pm = tags::PIXEL_MEASURES_SEQUENCE;
    img.pixel_spacing = float_n::<2>(
        path,
        find(obj, 0, pm, tags::PIXEL_SPACING),
        tags::PIXEL_SPACING,
    )?;
    img.imager_spacing = float_n::<2>(
        path,
        top(obj, tags::IMAGER_PIXEL_SPACING),
        tags::IMAGER_PIXEL_SPACING,
    )?;
    for (spacing, tag) in [
        (img.pixel_spacing, tags::PIXEL_SPACING),
        (img.imager_spacing, tags::IMAGER_PIXEL_SPACING),
    ] {
        if let Some(s) = spacing
            && s.iter().any(|v| *v <= 0.0)
        {
            return Err(attr_err(
                path,
                find(obj, 0, pm, tag).map_or(Where::Top, |f| f.1),
                tag,
                format!("{}\\{} must be positive", s[0], s[1]),
            ));
        }
    }
    let positive = |v: Option<f64>| v.filter(|x| *x > 0.0);
    img.thickness = positive(float(
        path,
        find(obj, 0, pm, tags::SLICE_THICKNESS),
        tags::SLICE_THICKNESS,
    )?);
    img.between = positive(
        float(
            path,
            find(obj, 0, pm, tags::SPACING_BETWEEN_SLICES),
            tags::SPACING_BETWEEN_SLICES,
        )?
        .map(f64::abs),
    );
    Ok(())
}

/// RescaleType (unless "US", unspecified) and, for RT dose, DoseUnits.
fn read_units(obj: &Obj, is_dose: bool, img: &mut Image) {
    img.rescale_type = text(obj, tags::RESCALE_TYPE).filter(|t| t != "US");
    if is_dose {
        img.dose_units = text(obj, tags::DOSE_UNITS);
    }
}

/// What an RT dose object says about its frames instead of the usual attributes.
struct DoseGrid {
    /// DoseGridScaling: the rescale slope when there is no RescaleSlope.
    scaling: Option<f64>,
    /// GridFrameOffsetVector: each frame's offset along the normal, if there is one per frame.
    offsets: Option<Vec<f64>>,
}

fn read_dose_grid(path: &Path, obj: &Obj, is_dose: bool, frames: usize) -> Result<DoseGrid> {
    let scaling = if is_dose {
        float(
            path,
            top(obj, tags::DOSE_GRID_SCALING),
            tags::DOSE_GRID_SCALING,
        )?
    } else {
        None
    };
    let offsets = if is_dose && frames > 1 {
        floats(
            path,
            top(obj, tags::GRID_FRAME_OFFSET_VECTOR),
            tags::GRID_FRAME_OFFSET_VECTOR,
        )?
        .filter(|g| g.len() == frames)
    } else {
        None
    };
    Ok(DoseGrid { scaling, offsets })
}

/// Position, orientation and rescale of every frame; the first frame's position is also the
/// file's own (`img.ipp`).
fn read_frames(
    path: &Path,
    obj: &Obj,
    frames: usize,
    dose: &DoseGrid,
    img: &mut Image,
) -> Result<()> {
    for f in 0..frames {
        let found_pos = find(
            obj,
            f,
            tags::PLANE_POSITION_SEQUENCE,
            tags::IMAGE_POSITION_PATIENT,
        );
        let per_frame_pos = matches!(found_pos, Some((_, Where::PerFrame(..))));
        let pos = float_n::<3>(path, found_pos, tags::IMAGE_POSITION_PATIENT)?;
        if f == 0 {
            img.ipp = pos;
        }
        let iop = frame_orientation(path, obj, f)?;
        let pos = if per_frame_pos || frames == 1 {
            pos
        } else if let (Some(g), Some(p0), Some(o)) = (&dose.offsets, img.ipp, iop) {
            // RT dose: frame offsets along the normal from the first frame.
            let n = normal(&o);
            let d = g[f] - g[0];
            Some([p0[0] + d * n[0], p0[1] + d * n[1], p0[2] + d * n[2]])
        } else {
            // A multi-frame file with one position for all frames: frame positions unknown.
            None
        };
        let rescale = frame_rescale(path, obj, f, dose.scaling)?;
        img.frames.push(Frame { pos, iop, rescale });
    }
    Ok(())
}

/// ImageOrientationPatient of frame `f`, normalised.
fn frame_orientation(path: &Path, obj: &Obj, f: usize) -> Result<Option<[f64; 6]>> {
    let found_iop = find(
        obj,
        f,
        tags::PLANE_ORIENTATION_SEQUENCE,
        tags::IMAGE_ORIENTATION_PATIENT,
    );
    let w = found_iop.map_or(Where::Top, |x| x.1);
    float_n::<6>(path, found_iop, tags::IMAGE_ORIENTATION_PATIENT)?
        .map(|v| {
            normalise_iop(v).ok_or_else(|| {
                attr_err(
                    path,
                    w,
                    tags::IMAGE_ORIENTATION_PATIENT,
                    format!("{v:?} is not two orthogonal unit vectors"),
                )
            })
        })
        .transpose()
}

/// RescaleSlope and RescaleIntercept of frame `f` (DoseGridScaling standing in for a missing
/// slope); `None` if neither is given.
fn frame_rescale(
    path: &Path,
    obj: &Obj,
    f: usize,
    dose_scaling: Option<f64>,
) -> Result<Option<Rescale>> {
    let pv = tags::PIXEL_VALUE_TRANSFORMATION_SEQUENCE;
    let slope_at = find(obj, f, pv, tags::RESCALE_SLOPE);
    let slope = float(path, slope_at, tags::RESCALE_SLOPE)?;
    let intercept = float(
        path,
        find(obj, f, pv, tags::RESCALE_INTERCEPT),
        tags::RESCALE_INTERCEPT,
    )?;
    match (slope.or(dose_scaling), intercept) {
        (None, None) => Ok(None),
        (s, i) => {
            let r = Rescale {
                slope: s.unwrap_or(1.0),
                intercept: i.unwrap_or(0.0),
            };
            if r.slope == 0.0 {
                return Err(attr_err(
                    path,
                    slope_at.map_or(Where::Top, |x| x.1),
                    tags::RESCALE_SLOPE,
                    "is 0, which would map every value to the intercept",
                ));
            }
            Ok(Some(r))
        }
    }
}

/// Normalises the two direction cosines of ImageOrientationPatient; `None` if they are not
/// (nearly) orthogonal non-zero vectors.
fn normalise_iop(v: [f64; 6]) -> Option<[f64; 6]> {
    let len = |a: &[f64]| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    let (lr, lc) = (len(&v[0..3]), len(&v[3..6]));
    if lr < 1e-3 || lc < 1e-3 {
        return None;
    }
    let mut o = v;
    for x in &mut o[0..3] {
        *x /= lr;
    }
    for x in &mut o[3..6] {
        *x /= lc;
    }
    let dot = o[0] * o[3] + o[1] * o[4] + o[2] * o[5];
    (dot.abs() < 1e-3).then_some(o)
}
