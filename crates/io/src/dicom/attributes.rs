//! Attributes: parsing a scanned file with dicom-rs and looking its attributes up, with the names
//! errors use (`(0028,0010) Rows`). Enhanced multi-frame objects keep per-frame values in
//! functional group sequences, so a lookup for a frame tries the per-frame group, then the shared
//! one, then the top level, and remembers where it found the value so an error can name that path.

use std::io::Read;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;

use dicom_core::Tag;
use dicom_core::dictionary::{DataDictionary, DataDictionaryEntry};
use dicom_dictionary_std::{StandardDataDictionary, tags};
use dicom_object::file::ReadPreamble;
use dicom_object::mem::InMemElement;
use dicom_object::{DefaultDicomObject, FileMetaTableBuilder, InMemDicomObject, OpenFileOptions};

use super::scan::Scan;
use crate::error::{Error, ErrorKind, Location, Result};

/// `(0028,0010) Rows`.
pub(super) fn tag_name(tag: Tag) -> String {
    match StandardDataDictionary.by_tag(tag) {
        Some(e) => format!("({:04X},{:04X}) {}", tag.0, tag.1, e.alias()),
        None => format!("({:04X},{:04X})", tag.0, tag.1),
    }
}

/// An error and its causes on one line.
pub(super) fn chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut src = e.source();
    while let Some(c) = src {
        let m = c.to_string();
        if !s.contains(&m) {
            s.push_str(": ");
            s.push_str(&m);
        }
        src = c.source();
    }
    s
}

/// The location of a top-level element, for errors.
pub(super) fn element(tag: Tag) -> Location {
    Location::Element(tag_name(tag))
}

/// Parses the file with dicom-rs (up to the pixel data, or through it), after the scan has
/// checked its structure; a made-up file meta group stands in for a missing one.
pub(super) fn open_object(
    path: &Path,
    bytes: &[u8],
    scan: &Scan,
    until_pixels: bool,
) -> Result<DefaultDicomObject> {
    let parsed = catch_unwind(AssertUnwindSafe(
        || -> std::result::Result<DefaultDicomObject, String> {
            // Nothing after the pixel data is needed (trailing padding is never parsed).
            let o = if until_pixels {
                OpenFileOptions::new().read_until(tags::PIXEL_DATA)
            } else {
                OpenFileOptions::new().read_to(tags::PIXEL_DATA)
            };
            if let Some(start) = scan.headless {
                // dicom-rs needs file meta information to know the encoding: make one up.
                let meta = FileMetaTableBuilder::new()
                    .transfer_syntax(scan.syntax.uid)
                    .media_storage_sop_class_uid(scan.seen.sop_class.clone().unwrap_or_default())
                    .media_storage_sop_instance_uid("")
                    .build()
                    .map_err(|e| chain(&e))?;
                let mut head = b"DICM".to_vec();
                meta.write(&mut head).map_err(|e| chain(&e))?;
                o.read_preamble(ReadPreamble::Never)
                    .from_reader(head.as_slice().chain(&bytes[start..]))
                    .map_err(|e| chain(&e))
            } else {
                o.from_reader(bytes).map_err(|e| chain(&e))
            }
        },
    ));
    match parsed {
        Ok(Ok(obj)) => Ok(obj),
        Ok(Err(msg)) => Err(Error::file(
            ErrorKind::Format,
            path,
            format!("the DICOM parser rejected the file: {msg}"),
        )),
        Err(_) => Err(Error::file(
            ErrorKind::Format,
            path,
            "the DICOM parser failed on malformed data (it panicked)",
        )),
    }
}

pub(super) type Obj = InMemDicomObject<StandardDataDictionary>;
type Elem = InMemElement<StandardDataDictionary>;

/// Where an attribute was found, for messages.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Where {
    Top,
    Shared(Tag),
    PerFrame(Tag, usize),
}

impl Where {
    fn location(self, tag: Tag) -> Location {
        let path = match self {
            Where::Top => String::new(),
            Where::Shared(m) => format!(
                "{} > {} > ",
                tag_name(tags::SHARED_FUNCTIONAL_GROUPS_SEQUENCE),
                tag_name(m)
            ),
            Where::PerFrame(m, f) => format!(
                "{} item {} > {} > ",
                tag_name(tags::PER_FRAME_FUNCTIONAL_GROUPS_SEQUENCE),
                f + 1,
                tag_name(m)
            ),
        };
        Location::Element(format!("{path}{}", tag_name(tag)))
    }
}

/// An attribute with where it came from.
pub(super) type Found<'a> = Option<(&'a Elem, Where)>;

fn seq_item(obj: &Obj, seq: Tag, i: usize) -> Option<&Obj> {
    obj.get(seq)?.items()?.get(i)
}

/// Looks `tag` up for `frame`: in the per-frame functional group `macro_seq`, then the shared
/// one, then the top level.
pub(super) fn find(obj: &Obj, frame: usize, macro_seq: Tag, tag: Tag) -> Found<'_> {
    let per_frame = seq_item(obj, tags::PER_FRAME_FUNCTIONAL_GROUPS_SEQUENCE, frame)
        .and_then(|f| seq_item(f, macro_seq, 0))
        .and_then(|m| m.get(tag));
    if let Some(e) = per_frame {
        return Some((e, Where::PerFrame(macro_seq, frame)));
    }
    let shared = seq_item(obj, tags::SHARED_FUNCTIONAL_GROUPS_SEQUENCE, 0)
        .and_then(|s| seq_item(s, macro_seq, 0))
        .and_then(|m| m.get(tag));
    if let Some(e) = shared {
        return Some((e, Where::Shared(macro_seq)));
    }
    top(obj, tag)
}

/// Looks `tag` up at the top level.
pub(super) fn top(obj: &Obj, tag: Tag) -> Found<'_> {
    obj.get(tag).map(|e| (e, Where::Top))
}

/// An error about the attribute `tag` found at `w`.
pub(super) fn attr_err(path: &Path, w: Where, tag: Tag, msg: impl Into<String>) -> Error {
    Error::new(ErrorKind::Header, path, w.location(tag), msg)
}

/// The backslash-separated values as trimmed text; `None` if absent or empty.
fn values(path: &Path, found: Found<'_>, tag: Tag) -> Result<Option<(Vec<String>, Where)>> {
    let Some((e, w)) = found else {
        return Ok(None);
    };
    let s = e
        .to_str()
        .map_err(|_| attr_err(path, w, tag, "holds a sequence or binary data, not a value"))?;
    let parts: Vec<String> = s
        .split('\\')
        .map(|p| p.trim_matches(|c: char| c == ' ' || c == '\0').to_string())
        .collect();
    if parts.iter().all(|p| p.is_empty()) {
        Ok(None)
    } else {
        Ok(Some((parts, w)))
    }
}

/// The attribute as trimmed text; `None` if absent, empty or not text.
pub(super) fn text(obj: &Obj, tag: Tag) -> Option<String> {
    let s = obj.get(tag)?.to_str().ok()?;
    let s = s.trim_matches(|c: char| c == ' ' || c == '\0');
    (!s.is_empty()).then(|| s.to_string())
}

/// The attribute as numbers; `None` if absent or empty.
pub(super) fn floats(path: &Path, found: Found<'_>, tag: Tag) -> Result<Option<Vec<f64>>> {
    let Some((parts, w)) = values(path, found, tag)? else {
        return Ok(None);
    };
    parts
        .iter()
        .map(|p| match p.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(attr_err(
                path,
                w,
                tag,
                format!("'{}' is not a number", crate::payload::truncate(p, 40)),
            )),
        })
        .collect::<Result<Vec<_>>>()
        .map(Some)
}

/// Exactly `N` numbers.
pub(super) fn float_n<const N: usize>(
    path: &Path,
    found: Found<'_>,
    tag: Tag,
) -> Result<Option<[f64; N]>> {
    let w = found.map_or(Where::Top, |f| f.1);
    match floats(path, found, tag)? {
        None => Ok(None),
        Some(v) => <[f64; N]>::try_from(v.as_slice()).map(Some).map_err(|_| {
            attr_err(
                path,
                w,
                tag,
                format!("has {} values where {N} are expected", v.len()),
            )
        }),
    }
}

/// The first number.
pub(super) fn float(path: &Path, found: Found<'_>, tag: Tag) -> Result<Option<f64>> {
    Ok(floats(path, found, tag)?.map(|v| v[0]))
}

/// The first value as an integer.
pub(super) fn int(path: &Path, found: Found<'_>, tag: Tag) -> Result<Option<i64>> {
    let Some((parts, w)) = values(path, found, tag)? else {
        return Ok(None);
    };
    parts[0].parse::<i64>().map(Some).map_err(|_| {
        attr_err(
            path,
            w,
            tag,
            format!(
                "'{}' is not a valid integer",
                crate::payload::truncate(&parts[0], 40)
            ),
        )
    })
}

/// A required unsigned attribute within `lo..=hi`.
pub(super) fn required(path: &Path, obj: &Obj, tag: Tag, lo: i64, hi: i64) -> Result<i64> {
    match int(path, top(obj, tag), tag)? {
        Some(v) if (lo..=hi).contains(&v) => Ok(v),
        Some(v) => Err(attr_err(
            path,
            Where::Top,
            tag,
            format!("{v} is out of range ({lo}..{hi})"),
        )),
        None => Err(attr_err(
            path,
            Where::Top,
            tag,
            "is missing; an image needs it",
        )),
    }
}
