//! Scanning one file before any parser sees it: the `DICM` magic and file meta information (or,
//! for a bare data set, which transfer syntax its first elements fit), inflating a deflated data
//! set, then the structural walk over every element. The result says where the pixel data is and
//! what the file is; a file that fails the walk and is known not to be an image says so. A header
//! read (for a region) scans only a file's first bytes, up to the pixel data ([`scan_header`]).

use std::fmt::Write as _;
use std::io::Read;
use std::ops::Range;
use std::path::Path;

use dicom_core::dictionary::{DataDictionary, DataDictionaryEntry, VirtualVr};
use dicom_core::{Tag, VR};
use dicom_dictionary_std::{StandardDataDictionary, tags};

use super::attributes::element;
use super::elements::{ElementCoding, ElementWalker, UNDEFINED, long_vr};
use super::syntax::{Encoding, Syntax, syntax};
use crate::error::{Error, ErrorKind, Result};

/// The pixel data element as located by the scan (ranges index the data set bytes).
#[derive(Clone, Debug)]
pub(super) struct PixelElem {
    /// Uncompressed value, or `None` for encapsulated data.
    pub(super) native: Option<Range<usize>>,
    /// Encapsulated fragments after the basic offset table.
    pub(super) fragments: Vec<Range<usize>>,
}

/// What the scan noticed in the top-level data set.
#[derive(Clone, Debug, Default)]
pub(super) struct Seen {
    pub(super) pixel: Option<PixelElem>,
    pub(super) float_pixels: bool,
    pub(super) sop_class: Option<String>,
    pub(super) modality: Option<String>,
}

/// The result of scanning one file.
pub(super) struct Scan {
    pub(super) syntax: &'static Syntax,
    /// No file meta information: the data set starts at this byte (0, or after stray padding).
    pub(super) headless: Option<usize>,
    /// The inflated data set of a deflated file.
    pub(super) inflated: Option<Vec<u8>>,
    pub(super) seen: Seen,
}

impl Scan {
    /// The bytes the pixel ranges index.
    pub(super) fn dataset<'a>(&'a self, file: &'a [u8]) -> &'a [u8] {
        match &self.inflated {
            Some(v) => v,
            None => file,
        }
    }
}

/// Storage classes that hold no image, by UID (the dictionary's SOP class table is behind a
/// feature of dicom-dictionary-std that vge does not enable).
static NON_IMAGE_CLASSES: &[(&str, &str)] = &[
    ("1.2.840.10008.1.3.10", "Media Storage Directory (DICOMDIR)"),
    ("1.2.840.10008.5.1.4.1.1.481.3", "RT Structure Set Storage"),
    (
        "1.2.840.10008.5.1.4.1.1.481.4",
        "RT Beams Treatment Record Storage",
    ),
    ("1.2.840.10008.5.1.4.1.1.481.5", "RT Plan Storage"),
    (
        "1.2.840.10008.5.1.4.1.1.481.6",
        "RT Brachy Treatment Record Storage",
    ),
    (
        "1.2.840.10008.5.1.4.1.1.481.7",
        "RT Treatment Summary Record Storage",
    ),
    ("1.2.840.10008.5.1.4.1.1.481.8", "RT Ion Plan Storage"),
    (
        "1.2.840.10008.5.1.4.1.1.481.9",
        "RT Ion Beams Treatment Record Storage",
    ),
    (
        "1.2.840.10008.5.1.4.1.1.11.1",
        "Grayscale Softcopy Presentation State Storage",
    ),
    ("1.2.840.10008.5.1.4.1.1.88.11", "Basic Text SR Storage"),
    ("1.2.840.10008.5.1.4.1.1.88.22", "Enhanced SR Storage"),
    ("1.2.840.10008.5.1.4.1.1.88.33", "Comprehensive SR Storage"),
    (
        "1.2.840.10008.5.1.4.1.1.88.59",
        "Key Object Selection Document Storage",
    ),
    ("1.2.840.10008.5.1.4.1.1.104.1", "Encapsulated PDF Storage"),
    ("1.2.840.10008.5.1.4.1.1.66", "Raw Data Storage"),
    (
        "1.2.840.10008.5.1.4.1.1.66.1",
        "Spatial Registration Storage",
    ),
    (
        "1.2.840.10008.5.1.4.1.1.66.3",
        "Deformable Spatial Registration Storage",
    ),
];

/// Modalities of objects that hold no image.
const NON_IMAGE_MODALITIES: &[&str] = &[
    "RTPLAN", "RTSTRUCT", "RTRECORD", "SR", "KO", "PR", "DOC", "REG", "PLAN",
];

/// Checks the first elements of `b` as a data set in `coding` starting with group 0x0008: known
/// tags (implicit) or valid VRs (explicit), ascending order, sane lengths.
fn plausible_dataset(b: &[u8], coding: ElementCoding, need: usize) -> bool {
    let u16_at = |p: usize| {
        let x = [b[p], b[p + 1]];
        if coding.big {
            u16::from_be_bytes(x)
        } else {
            u16::from_le_bytes(x)
        }
    };
    let u32_at = |p: usize| {
        let x = [b[p], b[p + 1], b[p + 2], b[p + 3]];
        if coding.big {
            u32::from_be_bytes(x)
        } else {
            u32::from_le_bytes(x)
        }
    };
    let mut p = 0usize;
    let mut count = 0;
    let mut last: Option<Tag> = None;
    while count < 4 && p + 8 <= b.len() {
        let tag = Tag(u16_at(p), u16_at(p + 2));
        if (count == 0 && tag.0 != 0x0008) || tag.0 < 0x0008 || tag.0 == 0xFFFE {
            return false;
        }
        if last.is_some_and(|l| tag <= l) {
            return false;
        }
        let dict = StandardDataDictionary.by_tag(tag);
        let (len, value_at, sq) = if coding.explicit {
            let Some(vr) = VR::from_binary([b[p + 4], b[p + 5]]) else {
                return false;
            };
            if long_vr(vr) {
                if p + 12 > b.len() {
                    break;
                }
                if b[p + 6] != 0 || b[p + 7] != 0 {
                    return false;
                }
                (u32_at(p + 8), p + 12, vr == VR::SQ)
            } else {
                (u16_at(p + 6) as u32, p + 8, false)
            }
        } else {
            // Implicit VR carries no check of its own: every tag must be a standard one.
            let Some(entry) = dict else {
                return false;
            };
            let sq = matches!(entry.vr(), VirtualVr::Exact(VR::SQ));
            let len = u32_at(p + 4);
            if !sq && len > 0xFFFF {
                return false;
            }
            (len, p + 8, sq)
        };
        count += 1;
        last = Some(tag);
        if len == UNDEFINED {
            if !sq {
                return false;
            }
            break;
        }
        p = value_at + len as usize;
    }
    count >= need || (count >= 1 && p >= b.len() && need == 2)
}

/// The transfer syntax of a data set without file meta information and where it starts, if `b`
/// looks like one. Up to 3 padding bytes (NUL or space, e.g. left over from a cut-off file meta
/// group) may come first; the data set must then look right for 3 elements instead of 2.
pub(super) fn headless_syntax(b: &[u8]) -> Option<(&'static str, usize)> {
    for skip in 0..=3usize {
        if skip > 0 && !b.get(skip - 1).is_some_and(|&c| c == 0 || c == b' ') {
            break;
        }
        let rest = &b[skip.min(b.len())..];
        let need = if skip == 0 { 2 } else { 3 };
        for (coding, uid) in [
            (ElementCoding::LE, "1.2.840.10008.1.2.1"),
            (ElementCoding::BE, "1.2.840.10008.1.2.2"),
            (ElementCoding::IMPLICIT, "1.2.840.10008.1.2"),
        ] {
            if plausible_dataset(rest, coding, need) {
                return Some((uid, skip));
            }
        }
    }
    None
}

fn inflate(path: &Path, data: &[u8], at: usize) -> Result<Vec<u8>> {
    let limit = (data.len() as u64)
        .saturating_mul(1032)
        .saturating_add(1 << 16);
    let mut out = Vec::new();
    flate2::read::DeflateDecoder::new(data)
        .take(limit)
        .read_to_end(&mut out)
        .map_err(|e| {
            Error::at_byte(
                ErrorKind::Format,
                path,
                at as u64,
                format!("the deflated data set starting here is corrupt: {e}"),
            )
        })?;
    Ok(out)
}

/// Scans a whole file: meta information, transfer syntax and every element's length.
pub(super) fn scan(path: &Path, bytes: &[u8]) -> Result<Scan> {
    let (syntax, start, headless) = begin(path, bytes)?;
    let inflated = if syntax.encoding == Encoding::Deflated {
        Some(inflate(path, &bytes[start..], start)?)
    } else {
        None
    };
    let mut seen = Seen::default();
    let walked = match &inflated {
        Some(data) => ElementWalker {
            path,
            buf: data,
            inflated: true,
            until_pixels: false,
        }
        .dataset(0, data.len(), syntax.coding(), 0, false, Some(&mut seen)),
        None => ElementWalker {
            path,
            buf: bytes,
            inflated: false,
            until_pixels: false,
        }
        .dataset(
            start,
            bytes.len(),
            syntax.coding(),
            0,
            false,
            Some(&mut seen),
        ),
    };
    if let Err(e) = walked {
        // Say what the file is when that explains more than the damage does.
        if seen.pixel.is_none()
            && let Some(what) = not_an_image(&seen)
        {
            return Err(Error::new(
                e.kind(),
                e.path(),
                e.location().clone(),
                format!("{}; the file is {what}, which is not an image", e.message()),
            ));
        }
        return Err(e);
    }
    Ok(Scan {
        syntax,
        headless,
        inflated,
        seen,
    })
}

/// Scans the first bytes `head` of a file up to its pixel data, whose value is left unread (the
/// range [`PixelElem::native`] gives may reach past `head`). `None` unless the walk reaches
/// uncompressed pixel data within `head` without a fault: the whole file's scan then decides (a
/// deflated data set, encapsulated pixel data, no pixel data, damage, or too few bytes read). Up
/// to the pixel data the walk is the whole file's, element for element, so what it sees is the
/// same.
pub(super) fn scan_header(path: &Path, head: &[u8]) -> Option<Scan> {
    let (syntax, start, headless) = begin(path, head).ok()?;
    if syntax.encoding == Encoding::Deflated {
        return None;
    }
    let mut seen = Seen::default();
    ElementWalker {
        path,
        buf: head,
        inflated: false,
        until_pixels: true,
    }
    .dataset(
        start,
        head.len(),
        syntax.coding(),
        0,
        false,
        Some(&mut seen),
    )
    .ok()?;
    seen.pixel.as_ref()?.native.as_ref()?;
    Some(Scan {
        syntax,
        headless,
        inflated: None,
        seen,
    })
}

/// The start of a file: its transfer syntax, where the data set starts, and for a file without
/// meta information the padding skipped before it.
fn begin(path: &Path, bytes: &[u8]) -> Result<(&'static Syntax, usize, Option<usize>)> {
    let w = ElementWalker {
        path,
        buf: bytes,
        inflated: false,
        until_pixels: false,
    };
    let (uid, start, headless) = if bytes.len() >= 132 && &bytes[128..132] == b"DICM" {
        let (uid, start) = w.meta(132)?;
        (uid, start, None)
    } else if bytes.starts_with(b"DICM") {
        let (uid, start) = w.meta(4)?;
        (uid, start, None)
    } else if let Some((uid, skip)) = headless_syntax(bytes) {
        (uid.to_string(), skip, Some(skip))
    } else {
        return Err(Error::file(
            ErrorKind::Format,
            path,
            "not a DICOM file: no 'DICM' magic at byte 128 and no data set at the start",
        ));
    };
    let Some(syntax) = syntax(&uid) else {
        return Err(Error::new(
            ErrorKind::Unsupported,
            path,
            element(tags::TRANSFER_SYNTAX_UID),
            format!("unknown transfer syntax UID '{uid}'; vge cannot decode it"),
        ));
    };
    Ok((syntax, start, headless))
}

/// "an RT Plan Storage (1.2...) object of modality RTPLAN" for files known not to be images.
pub(super) fn not_an_image(seen: &Seen) -> Option<String> {
    let class = seen.sop_class.as_deref().filter(|s| !s.is_empty());
    let modality = seen.modality.as_deref().filter(|m| !m.is_empty());
    let named = class.and_then(|c| NON_IMAGE_CLASSES.iter().find(|(u, _)| *u == c));
    if named.is_none() && !modality.is_some_and(|m| NON_IMAGE_MODALITIES.contains(&m)) {
        return None;
    }
    let mut s = match (named, class) {
        (Some((uid, name)), _) => format!("an object of SOP class {name} ({uid})"),
        (None, Some(c)) => format!("an object of SOP class {c}"),
        (None, None) => "an object".to_string(),
    };
    if let Some(m) = modality {
        let _ = write!(s, " of modality {m}");
    }
    Some(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dicom::looks_like_headless;
    use crate::dicom::tests::{ele, iele};
    use crate::error::Location;

    #[test]
    fn headless_sniffing() {
        let mut explicit = ele(0x0008, 0x0005, b"CS", b"ISO_IR 100");
        explicit.extend(ele(0x0008, 0x0008, b"CS", b"ORIGINAL\\PRIMARY"));
        explicit.extend(ele(0x0008, 0x0016, b"UI", b"1.2.840.10008.5.1.4.1.1.2\0"));
        assert!(looks_like_headless(&explicit));
        assert_eq!(headless_syntax(&explicit), Some(("1.2.840.10008.1.2.1", 0)));
        // A stray padding byte before the data set (as in pydicom's no_meta.dcm).
        let mut padded = vec![b' '];
        padded.extend(&explicit);
        assert_eq!(headless_syntax(&padded), Some(("1.2.840.10008.1.2.1", 1)));
        let mut junk = vec![b'x'];
        junk.extend(&explicit);
        assert_eq!(headless_syntax(&junk), None);

        let mut implicit = iele(0x0008, 0x0005, b"ISO_IR 100");
        implicit.extend(iele(0x0008, 0x0016, b"1.2.840.10008.5.1.4.1.1.2\0"));
        implicit.extend(iele(0x0010, 0x0010, b"Doe^John"));
        assert_eq!(headless_syntax(&implicit), Some(("1.2.840.10008.1.2", 0)));

        // Not DICOM: text, zeros, a DICOM-looking start whose tags go backwards, a bad VR,
        // an unknown implicit tag, and a start in another group.
        assert!(!looks_like_headless(b"ObjectType = Image\nNDims = 3\n"));
        assert!(!looks_like_headless(&[0u8; 1024]));
        assert!(!looks_like_headless(b""));
        let mut backwards = ele(0x0008, 0x0016, b"UI", b"1.2\0");
        backwards.extend(ele(0x0008, 0x0005, b"CS", b"ISO_IR 100"));
        assert!(!looks_like_headless(&backwards));
        let mut bad_vr = explicit.clone();
        bad_vr[4] = b'Z';
        bad_vr[5] = b'Z';
        assert!(!looks_like_headless(&bad_vr));
        let mut unknown = iele(0x0008, 0x7777, b"xx");
        unknown.extend(iele(0x0008, 0x7778, b"yy"));
        assert!(!looks_like_headless(&unknown));
        assert!(!looks_like_headless(&ele(
            0x0010,
            0x0010,
            b"PN",
            b"Doe^John"
        )));
        // Pseudo-random bytes starting like group 8 with a tiny length.
        let mut x: u32 = 12345;
        let mut random: Vec<u8> = (0..1024)
            .map(|_| {
                x = x.wrapping_mul(1_103_515_245).wrapping_add(12345);
                (x >> 16) as u8
            })
            .collect();
        random[0..4].copy_from_slice(&[8, 0, 5, 0]);
        assert!(!looks_like_headless(&random));
    }

    #[test]
    fn scan_reports_truncation_and_bad_vr_with_offsets() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.dcm");
        let mut file = vec![0u8; 128];
        file.extend_from_slice(b"DICM");
        file.extend(ele(0x0002, 0x0010, b"UI", b"1.2.840.10008.1.2.1\0"));
        let ds_start = file.len();
        file.extend(ele(0x0008, 0x0060, b"CS", b"CT"));
        file.extend(ele(0x0028, 0x0010, b"US", &4u16.to_le_bytes()));
        let px_at = file.len();
        file.extend(ele(0x7FE0, 0x0010, b"OW", &[1, 0, 2, 0, 3, 0, 4, 0]));
        let s = scan(&path, &file).unwrap();
        assert_eq!(s.seen.modality.as_deref(), Some("CT"));
        let px = s.seen.pixel.unwrap();
        assert_eq!(px.native, Some(px_at + 12..px_at + 20));

        // A header read stops at the pixel data, which may lie past the bytes read; bytes that
        // end before it, or that a whole file's scan would reject, leave it to that scan.
        let head = &file[..px_at + 13];
        let h = scan_header(&path, head).unwrap();
        assert_eq!(h.seen.pixel.unwrap().native, Some(px_at + 12..px_at + 20));
        assert_eq!(h.seen.modality.as_deref(), Some("CT"));
        assert!(scan_header(&path, &file[..px_at + 4]).is_none());
        assert!(scan_header(&path, &file[..px_at]).is_none());
        let mut bad_vr = head.to_vec();
        bad_vr[ds_start + 4] = b'?';
        assert!(scan_header(&path, &bad_vr).is_none());

        let cut = &file[..file.len() - 3];
        let e = scan(&path, cut).err().unwrap();
        assert_eq!(e.kind(), ErrorKind::Truncated);
        assert_eq!(e.location(), &Location::Byte(px_at as u64));
        assert!(e.message().contains("(7FE0,0010) PixelData"), "{e}");

        let mut bad = file.clone();
        bad[ds_start + 4] = b'?';
        let e = scan(&path, &bad).err().unwrap();
        assert_eq!(e.kind(), ErrorKind::Format);
        assert!(e.message().contains("invalid value representation"), "{e}");

        // A lying length inside a sequence item is caught too (not just at the top level).
        let mut item = ele(0x0008, 0x1150, b"UI", b"1.2\0");
        item[6..8].copy_from_slice(&200u16.to_le_bytes());
        let mut seq_value = vec![0xFE, 0xFF, 0x00, 0xE0];
        seq_value.extend_from_slice(&(item.len() as u32).to_le_bytes());
        seq_value.extend(item);
        let mut nested = file[..ds_start].to_vec();
        nested.extend(ele(0x0008, 0x1140, b"SQ", &seq_value));
        nested.extend(ele(0x0010, 0x0010, b"PN", b"Doe^John"));
        let e = scan(&path, &nested).err().unwrap();
        assert_eq!(e.kind(), ErrorKind::Format, "{e}");
        assert!(e.message().contains("enclosing item"), "{e}");
    }
}
