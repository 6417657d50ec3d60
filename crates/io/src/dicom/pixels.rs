//! Pass 2, per file: the stored values of every frame. Uncompressed pixel data is taken from the
//! bytes the scan located; encapsulated data is first checked against the header (JPEG frame
//! headers, RLE segment tables, JPEG 2000 sizes: the decoders in dicom-rs trust the header and
//! panic when a stream disagrees) and then decoded. Either way values are masked to BitsStored and
//! sign-extended into the native type of BitsAllocated and PixelRepresentation.

use std::ops::Range;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;

use dicom_dictionary_std::tags;
use dicom_pixeldata::PixelDecoder;
use vge_volume::VoxelData;

use super::attributes::{chain, element, open_object};
use super::header::{FileInfo, Image, read_bytes, total_bytes};
use super::scan::scan;
use super::syntax::{Encoding, Syntax};
use crate::error::{Error, ErrorKind, Result};

/// How stored values sit in their bytes.
#[derive(Clone, Copy, Debug)]
struct SampleLayout {
    /// Bytes per sample (1, 2 or 4).
    width: usize,
    big: bool,
    /// Right shift to bring the high bit to `bits - 1`.
    shift: u32,
    /// BitsStored.
    bits: u32,
    signed: bool,
}

trait Sample: Copy {
    fn from_i64(v: i64) -> Self;
}

macro_rules! impl_sample {
    ($($t:ty),*) => {$(
        impl Sample for $t {
            #[inline]
            fn from_i64(v: i64) -> Self {
                v as $t
            }
        }
    )*};
}
impl_sample!(u8, i8, u16, i16, u32, i32);

/// Decodes `n` samples: mask to BitsStored, sign-extend signed data.
fn convert<T: Sample>(bytes: &[u8], n: usize, l: SampleLayout) -> Vec<T> {
    let mask: u64 = (1u64 << l.bits) - 1;
    let sign: u64 = 1u64 << (l.bits - 1);
    let full = 1i64 << l.bits;
    let fix = move |raw: u64| -> T {
        let v = (raw >> l.shift) & mask;
        let v = if l.signed && v & sign != 0 {
            v as i64 - full
        } else {
            v as i64
        };
        T::from_i64(v)
    };
    let chunks = bytes.chunks_exact(l.width).take(n);
    match (l.width, l.big) {
        (1, _) => chunks.map(|c| fix(c[0] as u64)).collect(),
        (2, false) => chunks
            .map(|c| fix(u16::from_le_bytes([c[0], c[1]]) as u64))
            .collect(),
        (2, true) => chunks
            .map(|c| fix(u16::from_be_bytes([c[0], c[1]]) as u64))
            .collect(),
        (_, false) => chunks
            .map(|c| fix(u32::from_le_bytes([c[0], c[1], c[2], c[3]]) as u64))
            .collect(),
        (_, true) => chunks
            .map(|c| fix(u32::from_be_bytes([c[0], c[1], c[2], c[3]]) as u64))
            .collect(),
    }
}

/// The byte order of samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum ByteOrder {
    Little,
    Big,
}

/// Where the BitsStored bits of a sample sit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum StoredBits {
    /// Ending at HighBit, as in native pixel data: shifted down before they are masked.
    EndAtHighBit,
    /// At the bottom of the sample, as the decoders deliver them: masked only.
    AtBottom,
}

/// How the samples handed to [`to_voxels`] are packed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Packing {
    order: ByteOrder,
    bits: StoredBits,
}

impl Packing {
    /// What the decoders in dicom-rs produce: little-endian samples, stored bits at the bottom.
    const DECODED: Packing = Packing {
        order: ByteOrder::Little,
        bits: StoredBits::AtBottom,
    };

    /// Native (uncompressed) pixel data as the file stores it, in the file's byte order.
    fn native(order: ByteOrder) -> Packing {
        Packing {
            order,
            bits: StoredBits::EndAtHighBit,
        }
    }
}

/// Stored values of `n` samples as the native type of BitsAllocated and PixelRepresentation
/// (1-bit data becomes 0/1 bytes).
fn to_voxels(bytes: &[u8], n: usize, img: &Image, packing: Packing) -> VoxelData {
    if img.bits_allocated == 1 {
        return VoxelData::U8((0..n).map(|i| (bytes[i / 8] >> (i % 8)) & 1).collect());
    }
    let l = SampleLayout {
        width: (img.bits_allocated / 8) as usize,
        big: packing.order == ByteOrder::Big,
        shift: match packing.bits {
            StoredBits::EndAtHighBit => (img.high_bit + 1 - img.bits_stored) as u32,
            StoredBits::AtBottom => 0,
        },
        bits: img.bits_stored as u32,
        signed: img.signed,
    };
    match (img.bits_allocated, img.signed) {
        (8, false) => VoxelData::U8(convert(bytes, n, l)),
        (8, true) => VoxelData::I8(convert(bytes, n, l)),
        (16, false) => VoxelData::U16(convert(bytes, n, l)),
        (16, true) => VoxelData::I16(convert(bytes, n, l)),
        (_, false) => VoxelData::U32(convert(bytes, n, l)),
        (_, true) => VoxelData::I32(convert(bytes, n, l)),
    }
}

/// The frame header (SOF) of a JPEG stream.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct JpegFrame {
    marker: u8,
    precision: u8,
    height: u16,
    width: u16,
    components: u8,
}

/// The SOF of a JPEG stream, if found before the scan data.
fn jpeg_frame_header(data: &[u8]) -> Option<JpegFrame> {
    if data.len() < 4 || data[0] != 0xFF || data[1] != 0xD8 {
        return None;
    }
    let mut p = 2;
    while p + 4 < data.len() {
        if data[p] != 0xFF {
            p += 1;
            continue;
        }
        let m = data[p + 1];
        if m == 0xFF {
            p += 1;
            continue;
        }
        if m == 0x01 || (0xD0..=0xD7).contains(&m) {
            p += 2;
            continue;
        }
        if (0xC0..=0xCF).contains(&m) && !matches!(m, 0xC4 | 0xC8 | 0xCC) {
            let h = data.get(p + 4..p + 10)?;
            return Some(JpegFrame {
                marker: m,
                precision: h[0],
                height: u16::from_be_bytes([h[1], h[2]]),
                width: u16::from_be_bytes([h[3], h[4]]),
                components: h[5],
            });
        }
        if m == 0xDA {
            return None;
        }
        p += 2 + u16::from_be_bytes([data[p + 2], data[p + 3]]) as usize;
    }
    None
}

/// Refuses a JPEG stream the pure-Rust decoder cannot decode (naming the syntax), or one whose
/// frame disagrees with the DICOM header (which would make the decoder overrun its buffer).
fn check_jpeg(path: &Path, syntax: &Syntax, img: &Image, stream: &[u8]) -> Result<()> {
    let Some(f) = jpeg_frame_header(stream) else {
        return Ok(());
    };
    let precision = f.precision;
    let problem = match f.marker {
        0xC5..=0xC7 | 0xCD..=0xCF => Some("hierarchical JPEG".to_string()),
        0xC9..=0xCB => Some("arithmetic-coded JPEG".to_string()),
        0xC3 if !(2..=16).contains(&precision) => Some(format!("{precision}-bit lossless JPEG")),
        0xC3 => None,
        _ if precision != 8 => Some(format!("{precision}-bit lossy JPEG")),
        _ => None,
    };
    if let Some(p) = problem {
        return Err(Error::new(
            ErrorKind::Unsupported,
            path,
            element(tags::PIXEL_DATA),
            format!(
                "transfer syntax {} is not supported for this image: it is {p}, which the pure-Rust \
                 JPEG decoder (jpeg-decoder) cannot decode (it decodes 8-bit lossy and 2-16-bit \
                 lossless JPEG)",
                syntax.label()
            ),
        ));
    }
    let bits = if precision > 8 { 16 } else { 8 };
    if f.width as usize != img.cols
        || f.height as usize != img.rows
        || f.components != 1
        || bits != img.bits_allocated
    {
        return Err(Error::new(
            ErrorKind::Format,
            path,
            element(tags::PIXEL_DATA),
            format!(
                "the {} stream is {}x{} with {} component(s) of {precision} bits, but the header \
                 declares {}x{} with 1 sample of {} bits allocated",
                syntax.name,
                f.width,
                f.height,
                f.components,
                img.cols,
                img.rows,
                img.bits_allocated
            ),
        ));
    }
    Ok(())
}

/// Width, height and component count of a JPEG 2000 codestream (raw or in a JP2 file).
fn j2k_size(data: &[u8]) -> Option<(u32, u32, u16)> {
    let q = data
        .windows(4)
        .position(|w| w == [0xFF, 0x4F, 0xFF, 0x51])?;
    let h = data.get(q + 8..q + 42)?;
    let u = |i: usize| u32::from_be_bytes([h[i], h[i + 1], h[i + 2], h[i + 3]]);
    let (xsiz, ysiz, xo, yo) = (u(0), u(4), u(8), u(12));
    Some((
        xsiz.checked_sub(xo)?,
        ysiz.checked_sub(yo)?,
        u16::from_be_bytes([h[32], h[33]]),
    ))
}

/// Output bytes of one RLE segment, decoded as dicom-rs does; `None` if a run is cut short.
fn packbits_len(seg: &[u8]) -> Option<usize> {
    let (mut p, mut out) = (0usize, 0usize);
    while p < seg.len() {
        let h = seg[p] as i8;
        p += 1;
        if h >= 0 {
            let n = h as usize + 1;
            out += n.min(seg.len() - p);
            p += n;
        } else if h != -128 {
            seg.get(p)?;
            out += (1 - h as isize) as usize;
            p += 1;
        }
    }
    Some(out)
}

/// Checks one RLE frame: a header with enough segments, each inside the fragment and decoding to
/// a full plane.
fn check_rle_frame(frame: &[u8], img: &Image) -> std::result::Result<(), String> {
    let needed = (img.bits_allocated / 8) as usize;
    if frame.len() < 64 {
        return Err(format!(
            "{} bytes cannot hold the 64-byte RLE header",
            frame.len()
        ));
    }
    let word = |i: usize| {
        u32::from_le_bytes([
            frame[4 * i],
            frame[4 * i + 1],
            frame[4 * i + 2],
            frame[4 * i + 3],
        ])
    };
    let segments = word(0) as usize;
    if !(needed..=15).contains(&segments) {
        return Err(format!(
            "the RLE header declares {segments} segments; {needed} are needed"
        ));
    }
    let plane = img.rows * img.cols;
    for k in 0..needed {
        let start = word(k + 1) as usize;
        let end = if k + 1 < segments {
            word(k + 2) as usize
        } else {
            frame.len()
        };
        if start < 64 || start > end || end > frame.len() {
            return Err(format!(
                "RLE segment {} spans bytes {start}..{end} of a {}-byte fragment",
                k + 1,
                frame.len()
            ));
        }
        match packbits_len(&frame[start..end]) {
            Some(n) if n >= plane => {}
            Some(n) => {
                return Err(format!(
                    "RLE segment {} decodes to {n} bytes, {plane} expected",
                    k + 1
                ));
            }
            None => return Err(format!("RLE segment {} ends inside a run", k + 1)),
        }
    }
    Ok(())
}

/// Checks encapsulated codestreams against the header before a decoder sees them: the decoders in
/// dicom-rs index their output by the header's size and panic when a stream disagrees.
fn check_codestreams(
    path: &Path,
    syntax: &Syntax,
    img: &Image,
    data: &[u8],
    fragments: &[Range<usize>],
) -> Result<()> {
    let bad = |msg: String| {
        Error::new(
            ErrorKind::Format,
            path,
            element(tags::PIXEL_DATA),
            format!("{} pixel data: {msg}", syntax.label()),
        )
    };
    let frames = img.frames.len();
    if syntax.uid == "1.2.840.10008.1.2.5" {
        if fragments.len() != frames {
            return Err(bad(format!(
                "{} fragments for {frames} frame(s); RLE needs one per frame",
                fragments.len()
            )));
        }
        for (k, f) in fragments.iter().enumerate() {
            check_rle_frame(&data[f.clone()], img)
                .map_err(|m| bad(format!("frame {}: {m}", k + 1)))?;
        }
    } else if syntax.is_jpeg() {
        for f in fragments {
            let stream = &data[f.clone()];
            if stream.starts_with(&[0xFF, 0xD8]) {
                check_jpeg(path, syntax, img, stream)?;
            }
        }
    } else if syntax.uid.starts_with("1.2.840.10008.1.2.4.9")
        || syntax.uid.starts_with("1.2.840.10008.1.2.4.20")
    {
        for f in fragments {
            if let Some((w, h, c)) = j2k_size(&data[f.clone()])
                && (w as usize != img.cols || h as usize != img.rows || c != 1)
            {
                return Err(bad(format!(
                    "the codestream is {w}x{h} with {c} component(s), but the header declares {}x{} with 1 sample",
                    img.cols, img.rows
                )));
            }
        }
    }
    Ok(())
}

/// Pass 2: the stored values of every frame of one file, in file order.
pub(super) fn read_pixels(info: &FileInfo, img: &Image) -> Result<VoxelData> {
    let path = info.path.as_path();
    let bytes = read_bytes(path)?;
    let scan = scan(path, &bytes)?;
    let Some(px) = &scan.seen.pixel else {
        return Err(Error::file(
            ErrorKind::Format,
            path,
            "the Pixel Data element is gone (the file changed while it was read)",
        ));
    };
    let frames = img.frames.len();
    let n = img.rows * img.cols * frames;
    let need = total_bytes(img, frames) as usize;
    if let Some(range) = &px.native {
        let data = &scan.dataset(&bytes)[range.clone()];
        if data.len() < need {
            return Err(Error::new(
                ErrorKind::Truncated,
                path,
                element(tags::PIXEL_DATA),
                format!(
                    "holds {} bytes but {need} are needed (the file changed while it was read)",
                    data.len()
                ),
            ));
        }
        let order = if scan.syntax.encoding == Encoding::ExplicitBe {
            ByteOrder::Big
        } else {
            ByteOrder::Little
        };
        return Ok(to_voxels(data, n, img, Packing::native(order)));
    }
    let syntax = scan.syntax;
    check_codestreams(path, syntax, img, scan.dataset(&bytes), &px.fragments)?;
    let obj = open_object(path, &bytes, &scan, false)?;
    drop(bytes);
    let decoded = catch_unwind(AssertUnwindSafe(|| {
        obj.decode_pixel_data()
            .map(|d| d.into_data())
            .map_err(|e| chain(&e))
    }));
    let data = match decoded {
        Ok(Ok(d)) => d,
        Ok(Err(msg)) => {
            let kind = if msg.to_ascii_lowercase().contains("unsupported") {
                ErrorKind::Unsupported
            } else {
                ErrorKind::Format
            };
            return Err(Error::new(
                kind,
                path,
                element(tags::PIXEL_DATA),
                format!("cannot decode {} pixel data: {msg}", syntax.label()),
            ));
        }
        Err(_) => {
            return Err(Error::new(
                ErrorKind::Format,
                path,
                element(tags::PIXEL_DATA),
                format!(
                    "the {} decoder failed on malformed data (it panicked)",
                    syntax.label()
                ),
            ));
        }
    };
    if data.len() < need {
        return Err(Error::new(
            ErrorKind::Truncated,
            path,
            element(tags::PIXEL_DATA),
            format!(
                "the {} decoder produced {} bytes but {} rows x {} columns x {frames} frame(s) need {need}",
                syntax.label(),
                data.len(),
                img.rows,
                img.cols
            ),
        ));
    }
    Ok(to_voxels(&data, n, img, Packing::DECODED))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dicom::header::Frame;
    use crate::dicom::syntax::syntax;

    #[test]
    fn samples_are_masked_and_sign_extended() {
        // 12 bits stored in 16, signed, with junk in the top 4 bits.
        let l = SampleLayout {
            width: 2,
            big: false,
            shift: 0,
            bits: 12,
            signed: true,
        };
        let bytes: Vec<u8> = [0xF800u16, 0x07FF, 0xA001, 0x0FFF]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let v: Vec<i16> = convert(&bytes, 4, l);
        assert_eq!(v, [-2048, 2047, 1, -1]);
        let u: Vec<u16> = convert(&bytes, 4, SampleLayout { signed: false, ..l });
        assert_eq!(u, [0x800, 0x7FF, 0x001, 0xFFF]);
        // Big endian, high bit not at the top of BitsStored (shifted).
        let be = [0x12u8, 0x34];
        let s: Vec<u16> = convert(
            &be,
            1,
            SampleLayout {
                big: true,
                shift: 4,
                bits: 12,
                signed: false,
                width: 2,
            },
        );
        assert_eq!(s, [0x123]);
        // Full 16-bit signed is plain two's complement.
        let f: Vec<i16> = convert(&(-1024i16).to_le_bytes(), 1, SampleLayout { bits: 16, ..l });
        assert_eq!(f, [-1024]);
    }

    fn test_image(rows: usize, cols: usize, bits: u16) -> Image {
        Image {
            rows,
            cols,
            bits_allocated: bits,
            bits_stored: bits,
            high_bit: bits - 1,
            signed: false,
            photometric: "MONOCHROME2".into(),
            frames: vec![Frame {
                pos: None,
                iop: None,
                rescale: None,
            }],
            ipp: None,
            pixel_spacing: None,
            imager_spacing: None,
            thickness: None,
            between: None,
            rescale_type: None,
            dose_units: None,
            modality_lut: false,
        }
    }

    #[test]
    fn jpeg_frames_are_checked_before_decoding() {
        // SOI, APP0 (length 4), SOF1 with precision 12, 2 rows, 3 columns, 1 component.
        let j = [
            0xFF, 0xD8, 0xFF, 0xE0, 0x00, 0x04, 0, 0, 0xFF, 0xC1, 0x00, 0x0B, 12, 0, 2, 0, 3, 1,
        ];
        let f = jpeg_frame_header(&j).unwrap();
        assert_eq!(
            (f.marker, f.precision, f.height, f.width, f.components),
            (0xC1, 12, 2, 3, 1)
        );
        let s = syntax("1.2.840.10008.1.2.4.51").unwrap();
        let img = test_image(2, 3, 8);
        let e = check_jpeg(Path::new("x"), s, &img, &j).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Unsupported);
        assert!(
            e.message().contains("12-bit lossy") && e.message().contains("1.2.840.10008.1.2.4.51")
        );
        let mut baseline = j;
        baseline[9] = 0xC0;
        baseline[12] = 8;
        assert!(check_jpeg(Path::new("x"), s, &img, &baseline).is_ok());
        // A stream larger than the header says is refused (the decoder would overrun).
        let e = check_jpeg(Path::new("x"), s, &test_image(2, 2, 8), &baseline).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Format);
        assert!(e.message().contains("3x2"), "{e}");
        assert_eq!(jpeg_frame_header(b"not a jpeg"), None);
    }

    #[test]
    fn rle_frames_are_checked_before_decoding() {
        let img = test_image(2, 2, 16);
        // Two segments (MSB, LSB planes) of 4 bytes each: a repeat run and a literal run.
        let mut frame = vec![0u8; 64];
        frame[0..4].copy_from_slice(&2u32.to_le_bytes());
        frame[4..8].copy_from_slice(&64u32.to_le_bytes());
        frame[8..12].copy_from_slice(&66u32.to_le_bytes());
        frame.extend([0xFD, 0x00]); // repeat 0x00 four times
        frame.extend([0x03, 1, 2, 3, 4]); // four literal bytes
        assert_eq!(check_rle_frame(&frame, &img), Ok(()));
        assert_eq!(packbits_len(&[0xFD, 0x00]), Some(4));
        assert_eq!(packbits_len(&[0xFD]), None);
        assert_eq!(packbits_len(&[0x03, 1, 2]), Some(2));
        // Short plane, bad segment count, offsets past the end, truncated header.
        let short = &frame[..frame.len() - 2];
        assert!(
            check_rle_frame(short, &img)
                .unwrap_err()
                .contains("decodes to 2 bytes")
        );
        let mut one = frame.clone();
        one[0] = 1;
        assert!(
            check_rle_frame(&one, &img)
                .unwrap_err()
                .contains("1 segments")
        );
        let mut far = frame.clone();
        far[8..12].copy_from_slice(&500u32.to_le_bytes());
        assert!(check_rle_frame(&far, &img).unwrap_err().contains("spans"));
        assert!(check_rle_frame(&frame[..10], &img).is_err());
    }

    #[test]
    fn j2k_size_is_read_from_the_siz_marker() {
        let mut c = vec![0x00, 0x00, 0xFF, 0x4F, 0xFF, 0x51, 0x00, 0x29, 0x00, 0x00];
        for v in [70u32, 50, 6, 0, 70, 50, 0, 0] {
            c.extend(v.to_be_bytes());
        }
        c.extend(1u16.to_be_bytes());
        c.extend([7, 1, 1]);
        assert_eq!(j2k_size(&c), Some((64, 50, 1)));
        assert_eq!(j2k_size(&c[..20]), None);
    }
}
