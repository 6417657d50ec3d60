//! DICOM: a folder of slices (grouped by series), a single file, or a multi-frame file.
//!
//! Reading takes two passes over the files, each in parallel and in a deterministic order:
//!
//! 1. Headers. Every file is read whole and first *scanned*: a structural walk over all its
//!    elements (sequences and items included) that checks every declared length against the bytes
//!    that are there, so a lying length can never make dicom-rs allocate or read past the end, and
//!    truncation is reported at its byte offset. dicom-rs then parses the elements up to the pixel
//!    data. Files are grouped by SeriesInstanceUID and a series is chosen (the largest, or
//!    [`LoadOptions::series`]); its slices (files, or frames of multi-frame files) are sorted by
//!    ImagePositionPatient projected on the slice normal, and checked for equal size, sample type,
//!    orientation and pixel spacing.
//! 2. Pixels of the chosen series. Uncompressed pixel data is taken from the element's bytes as
//!    located by the scan (that *is* the stored values); encapsulated pixel data is decoded by
//!    dicom-pixeldata (RLE, JPEG through jpeg-decoder, JPEG 2000 through openjp2), whose output is
//!    also stored values since none of its modality LUT or windowing is applied. Values are masked
//!    to BitsStored and sign-extended, kept in their native type, and the modality rescale is
//!    applied last with [`Volume::rescaled`] (so CT comes out in HU, in the smallest lossless type).
//!
//! Decisions worth knowing:
//! - Irregular slice gaps are loaded with the median gap as spacing and an explicit warning in
//!   `meta.warnings` naming the gaps; duplicate positions are an error.
//! - Slices whose RescaleSlope/RescaleIntercept differ are each rescaled by their own values into
//!   f32 (noted in `meta.warnings`; `meta.rescale` is then `None` since no single map applies).
//! - Files without pixel data in a folder (DICOMDIR, RT plans, reports) are skipped with a note; a
//!   file that cannot be read at all (truncated, malformed) is an error naming it, even in a
//!   folder and even in another series. A valid file vge cannot decode (colour, a codec it lacks)
//!   is an error only when its series is the one read; other such series are named in a note.
//! - Colour images give [`ErrorKind::Unsupported`]; so do JPEG-LS, 12-bit lossy JPEG and other
//!   codecs without a pure-Rust decoder, with a message naming the transfer syntax and its UID.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::Read;
use std::ops::Range;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

use dicom_core::dictionary::{DataDictionary, DataDictionaryEntry, VirtualVr};
use dicom_core::{Tag, VR};
use dicom_dictionary_std::{StandardDataDictionary, tags};
use dicom_object::file::ReadPreamble;
use dicom_object::mem::InMemElement;
use dicom_object::{DefaultDicomObject, FileMetaTableBuilder, InMemDicomObject, OpenFileOptions};
use dicom_pixeldata::PixelDecoder;
use rayon::prelude::*;
use vge_volume::{Geometry, Rescale, Volume, Voxel, VoxelData, with_voxels};

use crate::error::{Error, ErrorKind, Location, Result};
use crate::payload::check_dims;
use crate::{Format, LoadOptions, Loaded, progress, volume_error};

/// Show progress bars above this many files.
const PROGRESS_FILES: usize = 50;
/// Deepest sequence nesting the scan follows (real files stay below 10).
const MAX_DEPTH: u32 = 32;
/// Largest plausible expansion of compressed pixel data (blank JPEG 2000 tiles compress
/// extremely well); beyond this, a header declaring huge frames over a few bytes is refused.
const MAX_COMPRESSION_RATIO: u64 = 10_000;
/// Decoded bytes always allowed for compressed pixel data regardless of the ratio.
const COMPRESSED_SLACK: u64 = 16 << 20;
/// Tolerance on orientation cosines and pixel spacing when comparing slices.
const GEOMETRY_TOLERANCE: f64 = 1e-4;
/// Positions closer than this along the normal (mm) are duplicates.
const DUPLICATE_MM: f64 = 1e-3;

// ---------------------------------------------------------------------------------------------
// Transfer syntaxes

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Encoding {
    Implicit,
    ExplicitLe,
    ExplicitBe,
    Deflated,
    Encapsulated,
}

/// A transfer syntax and whether vge can decode it.
#[derive(Debug)]
struct Syntax {
    uid: &'static str,
    name: &'static str,
    encoding: Encoding,
    /// Why it cannot be decoded, or `None` if it can.
    missing: Option<&'static str>,
}

impl Syntax {
    fn label(&self) -> String {
        format!("{} ({})", self.name, self.uid)
    }

    fn mode(&self) -> Mode {
        match self.encoding {
            Encoding::Implicit => Mode::IMPLICIT,
            Encoding::ExplicitBe => Mode::BE,
            _ => Mode::LE,
        }
    }

    fn is_jpeg(&self) -> bool {
        self.uid.starts_with("1.2.840.10008.1.2.4.5") || self.uid == "1.2.840.10008.1.2.4.70"
    }
}

const fn ts(
    uid: &'static str,
    name: &'static str,
    encoding: Encoding,
    missing: Option<&'static str>,
) -> Syntax {
    Syntax {
        uid,
        name,
        encoding,
        missing,
    }
}

const NO_JPEG_LS: Option<&str> =
    Some("vge has no JPEG-LS decoder (dicom-rs decodes it only with the CharLS C library)");
const NO_JPEG_XL: Option<&str> = Some("vge is built without a JPEG XL decoder");
const RETIRED_JPEG: Option<&str> = Some("this retired JPEG process has no decoder in dicom-rs");
const VIDEO: Option<&str> = Some("video encodings are not read by vge");
const JPIP: Option<&str> = Some("the pixel data is not in the file but on a JPIP server");
const NOT_IMAGE: Option<&str> = Some("this encoding does not hold images vge can read");

use Encoding::{Deflated, Encapsulated, ExplicitBe, ExplicitLe, Implicit};

/// The standard transfer syntaxes. `missing: None` marks the ones dicom-rs decodes with the
/// features vge enables (native: RLE, JPEG via jpeg-decoder, deflate; openjp2: JPEG 2000 and
/// HTJ2K in pure Rust).
static SYNTAXES: &[Syntax] = &[
    ts(
        "1.2.840.10008.1.2",
        "Implicit VR Little Endian",
        Implicit,
        None,
    ),
    ts(
        "1.2.840.10008.1.2.1",
        "Explicit VR Little Endian",
        ExplicitLe,
        None,
    ),
    ts(
        "1.2.840.10008.1.2.1.98",
        "Encapsulated Uncompressed Explicit VR Little Endian",
        Encapsulated,
        None,
    ),
    ts(
        "1.2.840.10008.1.2.1.99",
        "Deflated Explicit VR Little Endian",
        Deflated,
        None,
    ),
    ts(
        "1.2.840.10008.1.2.2",
        "Explicit VR Big Endian",
        ExplicitBe,
        None,
    ),
    ts("1.2.840.10008.1.2.5", "RLE Lossless", Encapsulated, None),
    ts(
        "1.2.840.10008.1.2.4.50",
        "JPEG Baseline (Process 1)",
        Encapsulated,
        None,
    ),
    ts(
        "1.2.840.10008.1.2.4.51",
        "JPEG Extended (Process 2 & 4)",
        Encapsulated,
        None,
    ),
    ts(
        "1.2.840.10008.1.2.4.52",
        "JPEG Extended (Process 3 & 5) (Retired)",
        Encapsulated,
        RETIRED_JPEG,
    ),
    ts(
        "1.2.840.10008.1.2.4.53",
        "JPEG Spectral Selection, Non-Hierarchical (Process 6 & 8) (Retired)",
        Encapsulated,
        RETIRED_JPEG,
    ),
    ts(
        "1.2.840.10008.1.2.4.54",
        "JPEG Spectral Selection, Non-Hierarchical (Process 7 & 9) (Retired)",
        Encapsulated,
        RETIRED_JPEG,
    ),
    ts(
        "1.2.840.10008.1.2.4.55",
        "JPEG Full Progression, Non-Hierarchical (Process 10 & 12) (Retired)",
        Encapsulated,
        RETIRED_JPEG,
    ),
    ts(
        "1.2.840.10008.1.2.4.56",
        "JPEG Full Progression, Non-Hierarchical (Process 11 & 13) (Retired)",
        Encapsulated,
        RETIRED_JPEG,
    ),
    ts(
        "1.2.840.10008.1.2.4.57",
        "JPEG Lossless, Non-Hierarchical (Process 14)",
        Encapsulated,
        None,
    ),
    ts(
        "1.2.840.10008.1.2.4.58",
        "JPEG Lossless, Non-Hierarchical (Process 15) (Retired)",
        Encapsulated,
        RETIRED_JPEG,
    ),
    ts(
        "1.2.840.10008.1.2.4.59",
        "JPEG Extended, Hierarchical (Process 16 & 18) (Retired)",
        Encapsulated,
        RETIRED_JPEG,
    ),
    ts(
        "1.2.840.10008.1.2.4.60",
        "JPEG Extended, Hierarchical (Process 17 & 19) (Retired)",
        Encapsulated,
        RETIRED_JPEG,
    ),
    ts(
        "1.2.840.10008.1.2.4.61",
        "JPEG Spectral Selection, Hierarchical (Process 20 & 22) (Retired)",
        Encapsulated,
        RETIRED_JPEG,
    ),
    ts(
        "1.2.840.10008.1.2.4.62",
        "JPEG Spectral Selection, Hierarchical (Process 21 & 23) (Retired)",
        Encapsulated,
        RETIRED_JPEG,
    ),
    ts(
        "1.2.840.10008.1.2.4.63",
        "JPEG Full Progression, Hierarchical (Process 24 & 26) (Retired)",
        Encapsulated,
        RETIRED_JPEG,
    ),
    ts(
        "1.2.840.10008.1.2.4.64",
        "JPEG Full Progression, Hierarchical (Process 25 & 27) (Retired)",
        Encapsulated,
        RETIRED_JPEG,
    ),
    ts(
        "1.2.840.10008.1.2.4.65",
        "JPEG Lossless, Hierarchical (Process 28) (Retired)",
        Encapsulated,
        RETIRED_JPEG,
    ),
    ts(
        "1.2.840.10008.1.2.4.66",
        "JPEG Lossless, Hierarchical (Process 29) (Retired)",
        Encapsulated,
        RETIRED_JPEG,
    ),
    ts(
        "1.2.840.10008.1.2.4.70",
        "JPEG Lossless, Non-Hierarchical, First-Order Prediction (Process 14 [Selection Value 1])",
        Encapsulated,
        None,
    ),
    ts(
        "1.2.840.10008.1.2.4.80",
        "JPEG-LS Lossless Image Compression",
        Encapsulated,
        NO_JPEG_LS,
    ),
    ts(
        "1.2.840.10008.1.2.4.81",
        "JPEG-LS Lossy (Near-Lossless) Image Compression",
        Encapsulated,
        NO_JPEG_LS,
    ),
    ts(
        "1.2.840.10008.1.2.4.90",
        "JPEG 2000 Image Compression (Lossless Only)",
        Encapsulated,
        None,
    ),
    ts(
        "1.2.840.10008.1.2.4.91",
        "JPEG 2000 Image Compression",
        Encapsulated,
        None,
    ),
    ts(
        "1.2.840.10008.1.2.4.92",
        "JPEG 2000 Part 2 Multi-component Image Compression (Lossless Only)",
        Encapsulated,
        None,
    ),
    ts(
        "1.2.840.10008.1.2.4.93",
        "JPEG 2000 Part 2 Multi-component Image Compression",
        Encapsulated,
        None,
    ),
    ts(
        "1.2.840.10008.1.2.4.94",
        "JPIP Referenced",
        ExplicitLe,
        JPIP,
    ),
    ts(
        "1.2.840.10008.1.2.4.95",
        "JPIP Referenced Deflate",
        Deflated,
        JPIP,
    ),
    ts(
        "1.2.840.10008.1.2.4.100",
        "MPEG2 Main Profile / Main Level",
        Encapsulated,
        VIDEO,
    ),
    ts(
        "1.2.840.10008.1.2.4.100.1",
        "Fragmentable MPEG2 Main Profile / Main Level",
        Encapsulated,
        VIDEO,
    ),
    ts(
        "1.2.840.10008.1.2.4.101",
        "MPEG2 Main Profile / High Level",
        Encapsulated,
        VIDEO,
    ),
    ts(
        "1.2.840.10008.1.2.4.101.1",
        "Fragmentable MPEG2 Main Profile / High Level",
        Encapsulated,
        VIDEO,
    ),
    ts(
        "1.2.840.10008.1.2.4.102",
        "MPEG-4 AVC/H.264 High Profile / Level 4.1",
        Encapsulated,
        VIDEO,
    ),
    ts(
        "1.2.840.10008.1.2.4.102.1",
        "Fragmentable MPEG-4 AVC/H.264 High Profile / Level 4.1",
        Encapsulated,
        VIDEO,
    ),
    ts(
        "1.2.840.10008.1.2.4.103",
        "MPEG-4 AVC/H.264 BD-compatible High Profile / Level 4.1",
        Encapsulated,
        VIDEO,
    ),
    ts(
        "1.2.840.10008.1.2.4.103.1",
        "Fragmentable MPEG-4 AVC/H.264 BD-compatible High Profile / Level 4.1",
        Encapsulated,
        VIDEO,
    ),
    ts(
        "1.2.840.10008.1.2.4.104",
        "MPEG-4 AVC/H.264 High Profile / Level 4.2 For 2D Video",
        Encapsulated,
        VIDEO,
    ),
    ts(
        "1.2.840.10008.1.2.4.104.1",
        "Fragmentable MPEG-4 AVC/H.264 High Profile / Level 4.2 For 2D Video",
        Encapsulated,
        VIDEO,
    ),
    ts(
        "1.2.840.10008.1.2.4.105",
        "MPEG-4 AVC/H.264 High Profile / Level 4.2 For 3D Video",
        Encapsulated,
        VIDEO,
    ),
    ts(
        "1.2.840.10008.1.2.4.105.1",
        "Fragmentable MPEG-4 AVC/H.264 High Profile / Level 4.2 For 3D Video",
        Encapsulated,
        VIDEO,
    ),
    ts(
        "1.2.840.10008.1.2.4.106",
        "MPEG-4 AVC/H.264 Stereo High Profile / Level 4.2",
        Encapsulated,
        VIDEO,
    ),
    ts(
        "1.2.840.10008.1.2.4.106.1",
        "Fragmentable MPEG-4 AVC/H.264 Stereo High Profile / Level 4.2",
        Encapsulated,
        VIDEO,
    ),
    ts(
        "1.2.840.10008.1.2.4.107",
        "HEVC/H.265 Main Profile / Level 5.1",
        Encapsulated,
        VIDEO,
    ),
    ts(
        "1.2.840.10008.1.2.4.108",
        "HEVC/H.265 Main 10 Profile / Level 5.1",
        Encapsulated,
        VIDEO,
    ),
    ts(
        "1.2.840.10008.1.2.4.110",
        "JPEG XL Lossless",
        Encapsulated,
        NO_JPEG_XL,
    ),
    ts(
        "1.2.840.10008.1.2.4.111",
        "JPEG XL JPEG Recompression",
        Encapsulated,
        NO_JPEG_XL,
    ),
    ts(
        "1.2.840.10008.1.2.4.112",
        "JPEG XL",
        Encapsulated,
        NO_JPEG_XL,
    ),
    ts(
        "1.2.840.10008.1.2.4.201",
        "High-Throughput JPEG 2000 Image Compression (Lossless Only)",
        Encapsulated,
        None,
    ),
    ts(
        "1.2.840.10008.1.2.4.202",
        "High-Throughput JPEG 2000 with RPCL Options Image Compression (Lossless Only)",
        Encapsulated,
        None,
    ),
    ts(
        "1.2.840.10008.1.2.4.203",
        "High-Throughput JPEG 2000 Image Compression",
        Encapsulated,
        None,
    ),
    ts(
        "1.2.840.10008.1.2.4.204",
        "JPIP HTJ2K Referenced",
        ExplicitLe,
        JPIP,
    ),
    ts(
        "1.2.840.10008.1.2.4.205",
        "JPIP HTJ2K Referenced Deflate",
        Deflated,
        JPIP,
    ),
    ts(
        "1.2.840.10008.1.2.6.1",
        "RFC 2557 MIME encapsulation (Retired)",
        ExplicitLe,
        NOT_IMAGE,
    ),
    ts(
        "1.2.840.10008.1.2.6.2",
        "XML Encoding (Retired)",
        ExplicitLe,
        NOT_IMAGE,
    ),
    ts(
        "1.2.840.10008.1.2.7.1",
        "SMPTE ST 2110-20 Uncompressed Progressive Active Video",
        ExplicitLe,
        VIDEO,
    ),
    ts(
        "1.2.840.10008.1.2.7.2",
        "SMPTE ST 2110-20 Uncompressed Interlaced Active Video",
        ExplicitLe,
        VIDEO,
    ),
    ts(
        "1.2.840.10008.1.2.7.3",
        "SMPTE ST 2110-30 PCM Digital Audio",
        ExplicitLe,
        NOT_IMAGE,
    ),
    ts(
        "1.2.840.10008.1.2.8.1",
        "Deflated Image Frame Compression",
        Encapsulated,
        None,
    ),
];

fn syntax(uid: &str) -> Option<&'static Syntax> {
    SYNTAXES.iter().find(|s| s.uid == uid)
}

// ---------------------------------------------------------------------------------------------
// Names for messages

/// `(0028,0010) Rows`.
fn tag_name(tag: Tag) -> String {
    match StandardDataDictionary.by_tag(tag) {
        Some(e) => format!("({:04X},{:04X}) {}", tag.0, tag.1, e.alias()),
        None => format!("({:04X},{:04X})", tag.0, tag.1),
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

/// An error and its causes on one line.
fn chain(e: &dyn std::error::Error) -> String {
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

fn element(tag: Tag) -> Location {
    Location::Element(tag_name(tag))
}

// ---------------------------------------------------------------------------------------------
// Structural scan

/// How elements are encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Mode {
    explicit: bool,
    big: bool,
}

impl Mode {
    const LE: Mode = Mode {
        explicit: true,
        big: false,
    };
    const BE: Mode = Mode {
        explicit: true,
        big: true,
    };
    const IMPLICIT: Mode = Mode {
        explicit: false,
        big: false,
    };
}

const ITEM: Tag = Tag(0xFFFE, 0xE000);
const ITEM_END: Tag = Tag(0xFFFE, 0xE00D);
const SEQUENCE_END: Tag = Tag(0xFFFE, 0xE0DD);
const UNDEFINED: u32 = 0xFFFF_FFFF;

/// VRs with a 2-byte reserved field and a 4-byte length in explicit encodings.
fn long_vr(vr: VR) -> bool {
    use VR::*;
    matches!(
        vr,
        OB | OD | OF | OL | OV | OW | SQ | SV | UC | UN | UR | UT | UV
    )
}

/// The pixel data element as located by the scan (ranges index the data set bytes).
#[derive(Clone, Debug)]
struct PixelElem {
    /// Uncompressed value, or `None` for encapsulated data.
    native: Option<Range<usize>>,
    /// Encapsulated fragments after the basic offset table.
    fragments: Vec<Range<usize>>,
}

/// What the scan noticed in the top-level data set.
#[derive(Clone, Debug, Default)]
struct Seen {
    pixel: Option<PixelElem>,
    float_pixels: bool,
    sop_class: Option<String>,
    modality: Option<String>,
}

/// The result of scanning one file.
struct Scan {
    syntax: &'static Syntax,
    /// No file meta information: the data set starts at this byte (0, or after stray padding).
    headless: Option<usize>,
    /// The inflated data set of a deflated file.
    inflated: Option<Vec<u8>>,
    seen: Seen,
}

impl Scan {
    /// The bytes the pixel ranges index.
    fn dataset<'a>(&'a self, file: &'a [u8]) -> &'a [u8] {
        match &self.inflated {
            Some(v) => v,
            None => file,
        }
    }
}

struct Walker<'a> {
    path: &'a Path,
    buf: &'a [u8],
    /// The buffer is an inflated data set, so offsets are not file offsets.
    inflated: bool,
}

/// An element header.
struct Head {
    tag: Tag,
    vr: Option<VR>,
    len: u32,
    value_at: usize,
}

fn vr_text(b: [u8; 2]) -> String {
    if b.iter().all(|c| c.is_ascii_graphic()) {
        format!("'{}'", String::from_utf8_lossy(&b))
    } else {
        format!("0x{:02X}{:02X}", b[0], b[1])
    }
}

fn trimmed_text(b: &[u8]) -> String {
    String::from_utf8_lossy(b)
        .trim_matches(|c: char| c == '\0' || c == ' ')
        .to_string()
}

impl Walker<'_> {
    fn u16(&self, p: usize, big: bool) -> u16 {
        let b = [self.buf[p], self.buf[p + 1]];
        if big {
            u16::from_be_bytes(b)
        } else {
            u16::from_le_bytes(b)
        }
    }

    fn u32(&self, p: usize, big: bool) -> u32 {
        let b = [
            self.buf[p],
            self.buf[p + 1],
            self.buf[p + 2],
            self.buf[p + 3],
        ];
        if big {
            u32::from_be_bytes(b)
        } else {
            u32::from_le_bytes(b)
        }
    }

    fn err(&self, kind: ErrorKind, p: usize, msg: String) -> Error {
        let msg = if self.inflated {
            format!("{msg} (offset in the inflated data set)")
        } else {
            msg
        };
        Error::at_byte(kind, self.path, p as u64, msg)
    }

    /// An error for something that runs past `end`: truncation if `end` is the end of the data,
    /// a malformed structure if it is the end of an enclosing item.
    fn overrun(&self, p: usize, end: usize, what: String) -> Error {
        if end == self.buf.len() {
            self.err(
                ErrorKind::Truncated,
                p,
                format!("{what}, but the data ends at byte {end}: the file is truncated"),
            )
        } else {
            self.err(
                ErrorKind::Format,
                p,
                format!("{what}, past the end of its enclosing item (byte {end})"),
            )
        }
    }

    fn tag(&self, p: usize, mode: Mode) -> Tag {
        Tag(self.u16(p, mode.big), self.u16(p + 2, mode.big))
    }

    fn head(&self, p: usize, end: usize, mode: Mode) -> Result<Head> {
        if end - p < 8 {
            return Err(self.overrun(p, end, "an element header starts here".into()));
        }
        let tag = self.tag(p, mode);
        if tag.0 == 0xFFFE {
            return Ok(Head {
                tag,
                vr: None,
                len: self.u32(p + 4, mode.big),
                value_at: p + 8,
            });
        }
        if !mode.explicit {
            let vr = match StandardDataDictionary.by_tag(tag).map(|e| e.vr()) {
                Some(VirtualVr::Exact(vr)) => Some(vr),
                _ => None,
            };
            return Ok(Head {
                tag,
                vr,
                len: self.u32(p + 4, mode.big),
                value_at: p + 8,
            });
        }
        let code = [self.buf[p + 4], self.buf[p + 5]];
        let Some(vr) = VR::from_binary(code) else {
            return Err(self.err(
                ErrorKind::Format,
                p,
                format!(
                    "element {} has an invalid value representation {} (the file is corrupt or not \
                     in its declared transfer syntax)",
                    tag_name(tag),
                    vr_text(code)
                ),
            ));
        };
        if long_vr(vr) {
            if end - p < 12 {
                return Err(self.overrun(
                    p,
                    end,
                    format!("the header of element {} starts here", tag_name(tag)),
                ));
            }
            Ok(Head {
                tag,
                vr: Some(vr),
                len: self.u32(p + 8, mode.big),
                value_at: p + 12,
            })
        } else {
            Ok(Head {
                tag,
                vr: Some(vr),
                len: self.u16(p + 6, mode.big) as u32,
                value_at: p + 8,
            })
        }
    }

    /// The end of a defined-length value, checked against `end`.
    fn value_end(&self, p: usize, h: &Head, end: usize) -> Result<usize> {
        let len = h.len as usize;
        match h.value_at.checked_add(len) {
            Some(e) if e <= end => Ok(e),
            _ => Err(self.overrun(
                p,
                end,
                format!(
                    "element {} at byte {p} declares {len} bytes of value, {} more than remain",
                    tag_name(h.tag),
                    (h.value_at + len).saturating_sub(end)
                ),
            )),
        }
    }

    /// Walks data set elements from `p` to `end`, or to an item delimiter when `delimited`.
    /// Records what it sees in `seen` at the top level. Returns the position after.
    fn dataset(
        &self,
        mut p: usize,
        end: usize,
        mode: Mode,
        depth: u32,
        delimited: bool,
        mut seen: Option<&mut Seen>,
    ) -> Result<usize> {
        if depth > MAX_DEPTH {
            return Err(self.err(
                ErrorKind::Format,
                p,
                format!("sequences are nested more than {MAX_DEPTH} deep"),
            ));
        }
        loop {
            if p >= end {
                if delimited {
                    return Err(self.overrun(
                        p,
                        end,
                        "a sequence item of undefined length has no item delimiter".into(),
                    ));
                }
                return Ok(p);
            }
            // Zero padding after the pixel data (some writers round files up) is not an element.
            if seen.as_deref().is_some_and(|s| s.pixel.is_some())
                && self.buf[p..end].iter().all(|&b| b == 0)
            {
                return Ok(end);
            }
            let h = self.head(p, end, mode)?;
            if h.tag.0 == 0xFFFE {
                if delimited && h.tag == ITEM_END {
                    return Ok(h.value_at);
                }
                return Err(self.err(
                    ErrorKind::Format,
                    p,
                    format!(
                        "unexpected item tag ({:04X},{:04X}) among data elements",
                        h.tag.0, h.tag.1
                    ),
                ));
            }
            let top = seen.is_some();
            if h.len == UNDEFINED {
                if h.tag == tags::PIXEL_DATA && top {
                    let mut fragments = Vec::new();
                    p = self.fragments(h.value_at, end, mode, &mut fragments)?;
                    if let Some(s) = seen.as_deref_mut() {
                        s.pixel = Some(PixelElem {
                            native: None,
                            fragments,
                        });
                    }
                    continue;
                }
                match h.vr {
                    // An undefined-length UN holds an implicit VR little endian sequence.
                    Some(VR::UN) if mode.explicit => {
                        p = self.items(h.value_at, end, Mode::IMPLICIT, depth + 1, false)?
                    }
                    Some(VR::SQ) | Some(VR::UN) | None => {
                        p = self.items(h.value_at, end, mode, depth + 1, false)?
                    }
                    Some(vr) => {
                        return Err(self.err(
                            ErrorKind::Format,
                            p,
                            format!(
                                "element {} has an undefined length, which its VR {vr:?} does not allow",
                                tag_name(h.tag)
                            ),
                        ));
                    }
                }
                continue;
            }
            let vend = self.value_end(p, &h, end)?;
            if h.vr == Some(VR::SQ) {
                self.items(h.value_at, vend, mode, depth + 1, true)?;
            }
            if let Some(s) = seen.as_deref_mut() {
                let value = &self.buf[h.value_at..vend];
                match h.tag {
                    tags::SOP_CLASS_UID => s.sop_class = Some(trimmed_text(value)),
                    tags::MODALITY => s.modality = Some(trimmed_text(value)),
                    tags::FLOAT_PIXEL_DATA | tags::DOUBLE_FLOAT_PIXEL_DATA => s.float_pixels = true,
                    tags::PIXEL_DATA => {
                        s.pixel = Some(PixelElem {
                            native: Some(h.value_at..vend),
                            fragments: Vec::new(),
                        })
                    }
                    _ => {}
                }
            }
            p = vend;
        }
    }

    /// Walks sequence items from `p`: up to `end` for a defined-length sequence, else up to the
    /// sequence delimiter. Returns the position after.
    fn items(
        &self,
        mut p: usize,
        end: usize,
        mode: Mode,
        depth: u32,
        defined: bool,
    ) -> Result<usize> {
        loop {
            if defined && p == end {
                return Ok(p);
            }
            if end - p < 8 {
                return Err(self.overrun(
                    p,
                    end,
                    if defined {
                        "a sequence item header starts here".into()
                    } else {
                        "a sequence of undefined length has no sequence delimiter".into()
                    },
                ));
            }
            let tag = self.tag(p, mode);
            let len = self.u32(p + 4, mode.big);
            match tag {
                ITEM if len == UNDEFINED => {
                    p = self.dataset(p + 8, end, mode, depth, true, None)?;
                }
                ITEM => {
                    let h = Head {
                        tag,
                        vr: None,
                        len,
                        value_at: p + 8,
                    };
                    let vend = self.value_end(p, &h, end)?;
                    self.dataset(p + 8, vend, mode, depth, false, None)?;
                    p = vend;
                }
                SEQUENCE_END if !defined => return Ok(p + 8),
                _ => {
                    return Err(self.err(
                        ErrorKind::Format,
                        p,
                        format!(
                            "expected a sequence item (FFFE,E000) but found ({:04X},{:04X})",
                            tag.0, tag.1
                        ),
                    ));
                }
            }
        }
    }

    /// Walks the fragments of encapsulated pixel data; the first item (basic offset table) is
    /// not recorded. Returns the position after the sequence delimiter.
    fn fragments(
        &self,
        mut p: usize,
        end: usize,
        mode: Mode,
        out: &mut Vec<Range<usize>>,
    ) -> Result<usize> {
        let mut first = true;
        loop {
            if end - p < 8 {
                return Err(self.overrun(
                    p,
                    end,
                    "the encapsulated Pixel Data has no sequence delimiter".into(),
                ));
            }
            let tag = self.tag(p, mode);
            let len = self.u32(p + 4, mode.big);
            match tag {
                ITEM if len != UNDEFINED => {
                    let h = Head {
                        tag,
                        vr: None,
                        len,
                        value_at: p + 8,
                    };
                    let vend = self.value_end(p, &h, end)?;
                    if !first {
                        out.push(p + 8..vend);
                    }
                    first = false;
                    p = vend;
                }
                SEQUENCE_END => return Ok(p + 8),
                _ => {
                    return Err(self.err(
                        ErrorKind::Format,
                        p,
                        format!(
                            "expected a pixel data fragment (FFFE,E000) of defined length but found \
                             ({:04X},{:04X}) with length {len:#X}",
                            tag.0, tag.1
                        ),
                    ));
                }
            }
        }
    }

    /// Walks the file meta group (explicit VR little endian) from `p`. Returns the transfer
    /// syntax UID and where the data set starts.
    fn meta(&self, mut p: usize) -> Result<(String, usize)> {
        let mut ts = None;
        while self.buf.len() - p >= 8 && self.u16(p, false) == 0x0002 {
            let h = self.head(p, self.buf.len(), Mode::LE)?;
            if h.len == UNDEFINED {
                return Err(self.err(
                    ErrorKind::Format,
                    p,
                    format!(
                        "file meta element {} has an undefined length",
                        tag_name(h.tag)
                    ),
                ));
            }
            let vend = self.value_end(p, &h, self.buf.len())?;
            if h.tag == tags::TRANSFER_SYNTAX_UID {
                ts = Some(trimmed_text(&self.buf[h.value_at..vend]));
            }
            p = vend;
        }
        match ts {
            Some(t) if !t.is_empty() => Ok((t, p)),
            _ => Err(Error::new(
                ErrorKind::Header,
                self.path,
                element(tags::TRANSFER_SYNTAX_UID),
                "the file meta information has no Transfer Syntax UID",
            )),
        }
    }
}

/// Checks the first elements of `b` as a data set in `mode` starting with group 0x0008: known
/// tags (implicit) or valid VRs (explicit), ascending order, sane lengths.
fn plausible_dataset(b: &[u8], mode: Mode, need: usize) -> bool {
    let u16_at = |p: usize| {
        let x = [b[p], b[p + 1]];
        if mode.big {
            u16::from_be_bytes(x)
        } else {
            u16::from_le_bytes(x)
        }
    };
    let u32_at = |p: usize| {
        let x = [b[p], b[p + 1], b[p + 2], b[p + 3]];
        if mode.big {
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
        let (len, value_at, sq) = if mode.explicit {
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
fn headless_syntax(b: &[u8]) -> Option<(&'static str, usize)> {
    for skip in 0..=3usize {
        if skip > 0 && !b.get(skip - 1).is_some_and(|&c| c == 0 || c == b' ') {
            break;
        }
        let rest = &b[skip.min(b.len())..];
        let need = if skip == 0 { 2 } else { 3 };
        for (mode, uid) in [
            (Mode::LE, "1.2.840.10008.1.2.1"),
            (Mode::BE, "1.2.840.10008.1.2.2"),
            (Mode::IMPLICIT, "1.2.840.10008.1.2"),
        ] {
            if plausible_dataset(rest, mode, need) {
                return Some((uid, skip));
            }
        }
    }
    None
}

/// True if `head` looks like DICOM without the 128-byte preamble and `DICM` magic.
pub(crate) fn looks_like_headless(head: &[u8]) -> bool {
    headless_syntax(head).is_some()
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
fn scan(path: &Path, bytes: &[u8]) -> Result<Scan> {
    let w = Walker {
        path,
        buf: bytes,
        inflated: false,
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
    let inflated = if syntax.encoding == Encoding::Deflated {
        Some(inflate(path, &bytes[start..], start)?)
    } else {
        None
    };
    let mut seen = Seen::default();
    let walked = match &inflated {
        Some(data) => Walker {
            path,
            buf: data,
            inflated: true,
        }
        .dataset(0, data.len(), syntax.mode(), 0, false, Some(&mut seen)),
        None => w.dataset(start, bytes.len(), syntax.mode(), 0, false, Some(&mut seen)),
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

/// "an RT Plan Storage (1.2...) object of modality RTPLAN" for files known not to be images.
fn not_an_image(seen: &Seen) -> Option<String> {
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

// ---------------------------------------------------------------------------------------------
// Parsing with dicom-rs

fn open_object(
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

type Obj = InMemDicomObject<StandardDataDictionary>;
type Elem = InMemElement<StandardDataDictionary>;

/// Where an attribute was found, for messages.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Where {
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
type Found<'a> = Option<(&'a Elem, Where)>;

fn seq_item(obj: &Obj, seq: Tag, i: usize) -> Option<&Obj> {
    obj.get(seq)?.items()?.get(i)
}

/// Looks `tag` up for `frame`: in the per-frame functional group `macro_seq`, then the shared
/// one, then the top level.
fn find(obj: &Obj, frame: usize, macro_seq: Tag, tag: Tag) -> Found<'_> {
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

fn top(obj: &Obj, tag: Tag) -> Found<'_> {
    obj.get(tag).map(|e| (e, Where::Top))
}

fn attr_err(path: &Path, w: Where, tag: Tag, msg: impl Into<String>) -> Error {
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

fn text(obj: &Obj, tag: Tag) -> Option<String> {
    let s = obj.get(tag)?.to_str().ok()?;
    let s = s.trim_matches(|c: char| c == ' ' || c == '\0');
    (!s.is_empty()).then(|| s.to_string())
}

fn floats(path: &Path, found: Found<'_>, tag: Tag) -> Result<Option<Vec<f64>>> {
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

fn float_n<const N: usize>(path: &Path, found: Found<'_>, tag: Tag) -> Result<Option<[f64; N]>> {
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

fn float(path: &Path, found: Found<'_>, tag: Tag) -> Result<Option<f64>> {
    Ok(floats(path, found, tag)?.map(|v| v[0]))
}

fn int(path: &Path, found: Found<'_>, tag: Tag) -> Result<Option<i64>> {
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
fn required(path: &Path, obj: &Obj, tag: Tag, lo: i64, hi: i64) -> Result<i64> {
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

// ---------------------------------------------------------------------------------------------
// Per-file information

/// One frame of an image file.
#[derive(Clone, Debug, PartialEq)]
struct Frame {
    pos: Option<[f64; 3]>,
    /// Row and column direction cosines, normalised.
    iop: Option<[f64; 6]>,
    rescale: Option<Rescale>,
}

/// The image part of a file.
#[derive(Clone, Debug)]
struct Image {
    rows: usize,
    cols: usize,
    bits_allocated: u16,
    bits_stored: u16,
    high_bit: u16,
    signed: bool,
    photometric: String,
    frames: Vec<Frame>,
    /// The file's own position (top level or first frame): the origin when frames have none.
    ipp: Option<[f64; 3]>,
    pixel_spacing: Option<[f64; 2]>,
    imager_spacing: Option<[f64; 2]>,
    thickness: Option<f64>,
    between: Option<f64>,
    rescale_type: Option<String>,
    dose_units: Option<String>,
    modality_lut: bool,
}

/// What pass 1 learns about a file.
#[derive(Debug)]
struct FileInfo {
    path: PathBuf,
    syntax: &'static Syntax,
    sop_class: Option<String>,
    modality: Option<String>,
    series_uid: Option<String>,
    series_desc: Option<String>,
    instance: Option<i64>,
    image: Option<Image>,
    /// Why the pixel data cannot be read (colour, a codec vge lacks, ...): an error only if the
    /// file's series is the one read.
    unsupported: Option<Error>,
    /// How a file without meta information was read.
    headless_note: Option<String>,
}

impl FileInfo {
    /// Why this file is not an image, for errors.
    fn not_image_message(&self) -> String {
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

fn read_bytes(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|e| Error::io(path, e))
}

fn frame_bytes(img: &Image) -> u64 {
    let n = (img.rows * img.cols) as u64;
    if img.bits_allocated == 1 {
        n.div_ceil(8)
    } else {
        n * (img.bits_allocated / 8) as u64
    }
}

fn total_bytes(img: &Image, frames: usize) -> u64 {
    if img.bits_allocated == 1 {
        ((img.rows * img.cols * frames) as u64).div_ceil(8)
    } else {
        frame_bytes(img) * frames as u64
    }
}

/// Pass 1: the header of one file.
fn read_header(path: &Path, opts: &LoadOptions) -> Result<FileInfo> {
    let bytes = read_bytes(path)?;
    let scan = scan(path, &bytes)?;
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

fn image_info(
    path: &Path,
    obj: &Obj,
    scan: &Scan,
    px: &PixelElem,
    info: &FileInfo,
    opts: &LoadOptions,
) -> Result<Image> {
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
    let frames = match int(
        path,
        top(obj, tags::NUMBER_OF_FRAMES),
        tags::NUMBER_OF_FRAMES,
    )? {
        None => 1,
        Some(n) if n >= 1 => n as u64,
        Some(n) => {
            return Err(attr_err(
                path,
                Where::Top,
                tags::NUMBER_OF_FRAMES,
                format!("{n} frames: there must be at least one"),
            ));
        }
    };
    check_dims(
        path,
        element(tags::ROWS),
        [cols as u64, rows as u64, frames],
        opts.max_voxels,
    )?;
    let frames = frames as usize;

    let mut img = Image {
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
    };

    // The pixel data must be able to hold what the header declares before anything is sized by it.
    let need = total_bytes(&img, frames);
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

    // Geometry and rescale, per frame (functional groups of enhanced objects, else top level).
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
    img.rescale_type = text(obj, tags::RESCALE_TYPE).filter(|t| t != "US");
    let is_dose = info.modality.as_deref() == Some("RTDOSE");
    if is_dose {
        img.dose_units = text(obj, tags::DOSE_UNITS);
    }
    let dose_scaling = if is_dose {
        float(
            path,
            top(obj, tags::DOSE_GRID_SCALING),
            tags::DOSE_GRID_SCALING,
        )?
    } else {
        None
    };
    let grid = if is_dose && frames > 1 {
        floats(
            path,
            top(obj, tags::GRID_FRAME_OFFSET_VECTOR),
            tags::GRID_FRAME_OFFSET_VECTOR,
        )?
        .filter(|g| g.len() == frames)
    } else {
        None
    };

    let pp = tags::PLANE_POSITION_SEQUENCE;
    let po = tags::PLANE_ORIENTATION_SEQUENCE;
    let pv = tags::PIXEL_VALUE_TRANSFORMATION_SEQUENCE;
    let ipp_tag = tags::IMAGE_POSITION_PATIENT;
    for f in 0..frames {
        let found_pos = find(obj, f, pp, ipp_tag);
        let per_frame_pos = matches!(found_pos, Some((_, Where::PerFrame(..))));
        let pos = float_n::<3>(path, found_pos, ipp_tag)?;
        if f == 0 {
            img.ipp = pos;
        }
        let found_iop = find(obj, f, po, tags::IMAGE_ORIENTATION_PATIENT);
        let w = found_iop.map_or(Where::Top, |x| x.1);
        let iop = float_n::<6>(path, found_iop, tags::IMAGE_ORIENTATION_PATIENT)?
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
            .transpose()?;
        let pos = if per_frame_pos || frames == 1 {
            pos
        } else if let (Some(g), Some(p0), Some(o)) = (&grid, img.ipp, iop) {
            // RT dose: frame offsets along the normal from the first frame.
            let n = normal(&o);
            let d = g[f] - g[0];
            Some([p0[0] + d * n[0], p0[1] + d * n[1], p0[2] + d * n[2]])
        } else {
            // A multi-frame file with one position for all frames: frame positions unknown.
            None
        };
        let slope_at = find(obj, f, pv, tags::RESCALE_SLOPE);
        let slope = float(path, slope_at, tags::RESCALE_SLOPE)?;
        let intercept = float(
            path,
            find(obj, f, pv, tags::RESCALE_INTERCEPT),
            tags::RESCALE_INTERCEPT,
        )?;
        let rescale = match (slope.or(dose_scaling), intercept) {
            (None, None) => None,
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
                Some(r)
            }
        };
        img.frames.push(Frame { pos, iop, rescale });
    }
    Ok(img)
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

// ---------------------------------------------------------------------------------------------
// Pixel decoding (pass 2)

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

/// Stored values of `n` samples as the native type of BitsAllocated and PixelRepresentation
/// (1-bit data becomes 0/1 bytes).
fn to_voxels(bytes: &[u8], n: usize, img: &Image, big: bool, shift: bool) -> VoxelData {
    if img.bits_allocated == 1 {
        return VoxelData::U8((0..n).map(|i| (bytes[i / 8] >> (i % 8)) & 1).collect());
    }
    let l = SampleLayout {
        width: (img.bits_allocated / 8) as usize,
        big,
        shift: if shift {
            (img.high_bit + 1 - img.bits_stored) as u32
        } else {
            0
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
fn read_pixels(info: &FileInfo, img: &Image) -> Result<VoxelData> {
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
        let big = scan.syntax.encoding == Encoding::ExplicitBe;
        return Ok(to_voxels(data, n, img, big, true));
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
    // Decoders give little-endian samples with the stored bits at the bottom.
    Ok(to_voxels(&data, n, img, false, false))
}

// ---------------------------------------------------------------------------------------------
// Slice order and spacing (pure logic)

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The slice normal: row direction x column direction.
fn normal(iop: &[f64; 6]) -> [f64; 3] {
    cross([iop[0], iop[1], iop[2]], [iop[3], iop[4], iop[5]])
}

/// Indices of `positions` sorted by their projection on `normal` (ties keep input order), and
/// the sorted projections.
fn sort_by_projection(positions: &[[f64; 3]], normal: [f64; 3]) -> (Vec<usize>, Vec<f64>) {
    let d: Vec<f64> = positions.iter().map(|p| dot(*p, normal)).collect();
    let mut order: Vec<usize> = (0..positions.len()).collect();
    order.sort_by(|&a, &b| d[a].total_cmp(&d[b]));
    let sorted = order.iter().map(|&i| d[i]).collect();
    (order, sorted)
}

/// The first pair of (sorted) projections that coincide, as indices into the sorted list.
fn duplicate(sorted: &[f64]) -> Option<(usize, usize)> {
    sorted
        .windows(2)
        .position(|w| (w[1] - w[0]).abs() < DUPLICATE_MM)
        .map(|i| (i, i + 1))
}

/// Gaps between sorted slice projections and how regular they are.
#[derive(Clone, Debug, PartialEq)]
struct SliceSpacing {
    /// The median gap: the spacing used.
    median: f64,
    gaps: Vec<f64>,
    /// Indices of gaps that differ from the median by more than max(1 %, 0.01 mm).
    irregular: Vec<usize>,
}

fn slice_spacing(sorted: &[f64]) -> SliceSpacing {
    let gaps: Vec<f64> = sorted.windows(2).map(|w| w[1] - w[0]).collect();
    let mut s = gaps.clone();
    s.sort_by(f64::total_cmp);
    let m = s.len();
    let median = if m == 0 {
        0.0
    } else if m % 2 == 1 {
        s[m / 2]
    } else {
        (s[m / 2 - 1] + s[m / 2]) / 2.0
    };
    // (1e-9: rounding of the subtraction must not tip a gap over the limit.)
    let tol = (0.01 * median).max(0.01) + 1e-9;
    let irregular = gaps
        .iter()
        .enumerate()
        .filter(|(_, g)| (*g - median).abs() > tol)
        .map(|(i, _)| i)
        .collect();
    SliceSpacing {
        median,
        gaps,
        irregular,
    }
}

/// The warning for irregular gaps: which gaps, where, and what spacing was used.
fn irregular_warning(sorted: &[f64], s: &SliceSpacing) -> String {
    let mut w = format!(
        "irregular slice spacing: {} of the {} gaps between slice positions along the slice normal \
         differ from the median gap of {:.3} mm:",
        s.irregular.len(),
        s.gaps.len(),
        s.median
    );
    for &i in s.irregular.iter().take(8) {
        let _ = write!(
            w,
            " {:.3} mm between slices {} and {} (at {:.2} and {:.2} mm);",
            s.gaps[i],
            i,
            i + 1,
            sorted[i],
            sorted[i + 1]
        );
    }
    if s.irregular.len() > 8 {
        let _ = write!(w, " and {} more;", s.irregular.len() - 8);
    }
    if sorted.len() <= 16 {
        let list: Vec<String> = sorted.iter().map(|d| format!("{d:.2}")).collect();
        let _ = write!(w, " positions {} mm;", list.join(", "));
    }
    let _ = write!(
        w,
        " the volume uses a uniform spacing of {:.3} mm (the median), so distances across the \
         irregular gaps are wrong",
        s.median
    );
    w
}

// ---------------------------------------------------------------------------------------------
// The series

/// One z slice: a frame of a file.
#[derive(Clone, Copy, Debug)]
struct SliceRef {
    /// Index into the file infos.
    file: usize,
    frame: usize,
}

fn short(p: &Path) -> String {
    p.file_name()
        .unwrap_or(p.as_os_str())
        .to_string_lossy()
        .into_owned()
}

/// The path to name in errors about the set of files.
fn set_path(files: &[PathBuf]) -> PathBuf {
    if files.len() == 1 {
        files[0].clone()
    } else {
        files[0]
            .parent()
            .map_or_else(|| files[0].clone(), Path::to_path_buf)
    }
}

/// Series summary for notes: `1.2.3 (113 files, CT, "HEAD")`.
fn series_label(uid: &str, members: &[usize], infos: &[FileInfo]) -> String {
    let first = &infos[members[0]];
    let mut s = format!(
        "{} ({} file{}",
        if uid.is_empty() {
            "(no SeriesInstanceUID)"
        } else {
            uid
        },
        members.len(),
        if members.len() == 1 { "" } else { "s" }
    );
    if let Some(m) = &first.modality {
        let _ = write!(s, ", {m}");
    }
    if let Some(d) = &first.series_desc {
        let _ = write!(s, ", \"{d}\"");
    }
    s.push(')');
    s
}

/// Reads DICOM files as one series set.
pub(crate) fn read_files(files: &[PathBuf], opts: &LoadOptions) -> Result<Loaded> {
    if files.is_empty() {
        return Err(Error::file(ErrorKind::Format, "", "no DICOM files to read"));
    }
    let mut notes = Vec::new();

    // Pass 1: headers, in parallel, errors reported for the first failing file in order.
    let pb = progress::bar(
        files.len() as u64,
        "DICOM headers",
        opts.progress && files.len() > PROGRESS_FILES,
    );
    let results: Vec<Result<FileInfo>> = files
        .par_iter()
        .map(|f| {
            let r = read_header(f, opts);
            pb.inc(1);
            r
        })
        .collect();
    pb.finish_and_clear();
    let mut infos = results.into_iter().collect::<Result<Vec<FileInfo>>>()?;

    let has_pixels = |i: &FileInfo| i.image.is_some() || i.unsupported.is_some();
    let others: Vec<&FileInfo> = infos.iter().filter(|i| !has_pixels(i)).collect();
    if others.len() == infos.len() {
        if infos.len() == 1 {
            return Err(Error::file(
                ErrorKind::Format,
                &infos[0].path,
                infos[0].not_image_message(),
            ));
        }
        return Err(Error::file(
            ErrorKind::Format,
            set_path(files),
            format!(
                "none of the {} DICOM files holds an image (e.g. {} {})",
                infos.len(),
                short(&infos[0].path),
                infos[0].not_image_message()
            ),
        ));
    }
    if !others.is_empty() {
        let names: Vec<String> = others.iter().take(5).map(|i| short(&i.path)).collect();
        notes.push(format!(
            "{} DICOM file(s) without pixel data were ignored ({}{})",
            others.len(),
            names.join(", "),
            if others.len() > 5 { ", ..." } else { "" }
        ));
    }

    // Series: grouped by UID, in order of first appearance.
    let mut series: Vec<(String, Vec<usize>)> = Vec::new();
    for (i, info) in infos.iter().enumerate() {
        if !has_pixels(info) {
            continue;
        }
        let uid = info.series_uid.clone().unwrap_or_default();
        match series.iter_mut().find(|(u, _)| *u == uid) {
            Some((_, v)) => v.push(i),
            None => series.push((uid, vec![i])),
        }
    }
    // Readable series first, then the most slices (an unreadable file counts as one).
    let rank = |members: &[usize]| -> (bool, usize) {
        let readable = members.iter().all(|&i| infos[i].unsupported.is_none());
        let slices = members
            .iter()
            .map(|&i| infos[i].image.as_ref().map_or(1, |im| im.frames.len()))
            .sum();
        (readable, slices)
    };
    let listing = || {
        series
            .iter()
            .map(|(u, m)| series_label(u, m, &infos))
            .collect::<Vec<_>>()
            .join("; ")
    };
    let chosen = match &opts.series {
        Some(want) => match series.iter().position(|(u, _)| u == want.trim()) {
            Some(i) => i,
            None => {
                return Err(Error::file(
                    ErrorKind::Header,
                    set_path(files),
                    format!(
                        "no series with SeriesInstanceUID '{want}'; the files hold {} series: {}",
                        series.len(),
                        listing()
                    ),
                ));
            }
        },
        None => {
            let mut best = 0;
            for (i, (_, m)) in series.iter().enumerate() {
                if rank(m) > rank(&series[best].1) {
                    best = i;
                }
            }
            best
        }
    };
    if series.len() > 1 {
        notes.push(format!(
            "the files hold {} series: {}; read {}{}",
            series.len(),
            listing(),
            if series[chosen].0.is_empty() {
                "(no SeriesInstanceUID)"
            } else {
                &series[chosen].0
            },
            if opts.series.is_some() {
                " as asked"
            } else {
                ", the largest readable one (choose another with --series UID)"
            }
        ));
        for (k, (uid, m)) in series.iter().enumerate() {
            if let Some(e) = m.iter().find_map(|&i| infos[i].unsupported.as_ref())
                && k != chosen
            {
                notes.push(format!("series {uid} cannot be read: {e}"));
            }
        }
    }
    let members = series[chosen].1.clone();
    // The series read must be readable throughout.
    if let Some(&i) = members.iter().find(|&&i| infos[i].unsupported.is_some()) {
        return Err(infos[i].unsupported.take().expect("checked above"));
    }
    build(files, &infos, &members, opts, notes)
}

/// Checks the series, orders its slices, decodes them and builds the volume.
fn build(
    files: &[PathBuf],
    infos: &[FileInfo],
    members: &[usize],
    opts: &LoadOptions,
    mut notes: Vec<String>,
) -> Result<Loaded> {
    let img = |i: usize| infos[i].image.as_ref().expect("series members are images");
    let first = &infos[members[0]];
    let r = img(members[0]);

    // Same image size and sample type everywhere.
    for &i in &members[1..] {
        let m = img(i);
        let checks: [(Tag, i64, i64); 4] = [
            (tags::ROWS, m.rows as i64, r.rows as i64),
            (tags::COLUMNS, m.cols as i64, r.cols as i64),
            (
                tags::BITS_ALLOCATED,
                m.bits_allocated as i64,
                r.bits_allocated as i64,
            ),
            (tags::PIXEL_REPRESENTATION, m.signed as i64, r.signed as i64),
        ];
        for (tag, got, want) in checks {
            if got != want {
                return Err(Error::new(
                    ErrorKind::Header,
                    &infos[i].path,
                    element(tag),
                    format!(
                        "is {got} here but {want} in {} of the same series; slices of different \
                         size or type cannot be stacked",
                        short(&first.path)
                    ),
                ));
            }
        }
    }

    let slices: Vec<SliceRef> = members
        .iter()
        .flat_map(|&file| (0..img(file).frames.len()).map(move |frame| SliceRef { file, frame }))
        .collect();
    let frame_of = |s: &SliceRef| &img(s.file).frames[s.frame];
    let mut warnings = Vec::new();

    // Orientation: one for all slices.
    let iop = slices.iter().find_map(|s| frame_of(s).iop);
    if let Some(o) = iop {
        for s in &slices {
            if let Some(x) = frame_of(s).iop
                && x.iter()
                    .zip(o.iter())
                    .any(|(a, b)| (a - b).abs() > GEOMETRY_TOLERANCE)
            {
                return Err(Error::new(
                    ErrorKind::Header,
                    &infos[s.file].path,
                    element(tags::IMAGE_ORIENTATION_PATIENT),
                    format!(
                        "{x:?} differs from {o:?} elsewhere in the series (frame {}); slices of \
                         different orientation cannot be stacked",
                        s.frame + 1
                    ),
                ));
            }
        }
    }

    // Pixel spacing: one for all files.
    let spacing_of = |i: usize| img(i).pixel_spacing.or(img(i).imager_spacing);
    let ps = spacing_of(members[0]);
    for &i in members {
        if let (Some(a), Some(b)) = (spacing_of(i), ps)
            && ((a[0] - b[0]).abs() > GEOMETRY_TOLERANCE * b[0]
                || (a[1] - b[1]).abs() > GEOMETRY_TOLERANCE * b[1])
        {
            return Err(Error::new(
                ErrorKind::Header,
                &infos[i].path,
                element(tags::PIXEL_SPACING),
                format!(
                    "{}\\{} differs from {}\\{} in {}",
                    a[0],
                    a[1],
                    b[0],
                    b[1],
                    short(&first.path)
                ),
            ));
        }
    }
    let ps = match (r.pixel_spacing, r.imager_spacing) {
        (Some(p), _) => p,
        (None, Some(p)) => {
            warnings.push(format!(
                "no PixelSpacing: ImagerPixelSpacing {}\\{} mm used (measured at the detector, not \
                 corrected for magnification)",
                p[0], p[1]
            ));
            p
        }
        (None, None) => {
            warnings.push("no PixelSpacing: 1 x 1 mm pixels assumed".to_string());
            [1.0, 1.0]
        }
    };

    // Order along the normal.
    let n_dir = iop.map(|o| normal(&o));
    let positions: Option<Vec<[f64; 3]>> = slices.iter().map(|s| frame_of(s).pos).collect();
    let slice_label = |s: &SliceRef| {
        if img(s.file).frames.len() > 1 {
            format!("frame {} of {}", s.frame + 1, short(&infos[s.file].path))
        } else {
            short(&infos[s.file].path)
        }
    };
    let (order, dz, origin) = match (&positions, n_dir) {
        (Some(pos), Some(nv)) if slices.len() > 1 => {
            let (order, sorted) = sort_by_projection(pos, nv);
            if let Some((a, b)) = duplicate(&sorted) {
                let (sa, sb) = (&slices[order[a]], &slices[order[b]]);
                return Err(Error::new(
                    ErrorKind::Header,
                    &infos[sb.file].path,
                    element(tags::IMAGE_POSITION_PATIENT),
                    format!(
                        "{} is at the same position along the slice normal ({:.3} mm) as {}; \
                         duplicate slices (or a series of several phases or echoes) cannot be stacked",
                        slice_label(sb),
                        sorted[b],
                        slice_label(sa)
                    ),
                ));
            }
            let sp = slice_spacing(&sorted);
            if !sp.irregular.is_empty() {
                warnings.push(irregular_warning(&sorted, &sp));
            }
            // In-plane drift of the positions (gantry tilt): the box would be sheared.
            let (p0, p1) = (pos[order[0]], pos[order[order.len() - 1]]);
            let d = [p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]];
            let along = dot(d, nv);
            let drift = [
                d[0] - along * nv[0],
                d[1] - along * nv[1],
                d[2] - along * nv[2],
            ];
            let drift = dot(drift, drift).sqrt();
            if drift > 0.5 * ps[0].min(ps[1]) {
                warnings.push(format!(
                    "the slice positions shift by {drift:.2} mm within the slice plane across the \
                     stack (gantry tilt or a sheared acquisition); the volume is built as an \
                     unsheared box, so it is distorted by that much"
                ));
            }
            let origin = pos[order[0]];
            (order, sp.median, origin)
        }
        _ => {
            let mut order: Vec<usize> = (0..slices.len()).collect();
            if slices.len() > 1 {
                // Files by InstanceNumber (then name), frames in file order.
                order.sort_by_key(|&k| {
                    let s = &slices[k];
                    (infos[s.file].instance.unwrap_or(i64::MAX), s.file, s.frame)
                });
                notes.push(if positions.is_none() {
                    if members.len() > 1 {
                        "some slices have no ImagePositionPatient: slices ordered by InstanceNumber"
                            .to_string()
                    } else {
                        "the frames have no positions of their own: frames taken in file order"
                            .to_string()
                    }
                } else {
                    "no ImageOrientationPatient: slices ordered by InstanceNumber".to_string()
                });
            }
            let dz = r.between.or(r.thickness);
            let dz = match dz {
                Some(d) => d,
                None if slices.len() > 1 => {
                    warnings.push(
                        "no slice positions, SpacingBetweenSlices or SliceThickness: 1 mm slice \
                         spacing assumed"
                            .to_string(),
                    );
                    1.0
                }
                None => 1.0,
            };
            let s0 = &slices[order[0]];
            let origin = frame_of(s0).pos.or(img(s0.file).ipp).unwrap_or([0.0; 3]);
            (order, dz, origin)
        }
    };
    let dz = if slices.len() == 1 {
        r.thickness.or(r.between).unwrap_or(1.0)
    } else {
        dz
    };
    let direction = match (iop, n_dir) {
        (Some(o), Some(nv)) => [
            [o[0], o[3], nv[0]],
            [o[1], o[4], nv[1]],
            [o[2], o[5], nv[2]],
        ],
        _ => {
            notes.push("no ImageOrientationPatient: axis-aligned orientation assumed".to_string());
            vge_volume::IDENTITY
        }
    };
    let sorted: Vec<SliceRef> = order.iter().map(|&k| slices[k]).collect();

    let set = set_path(files);
    let dims = [r.cols as u64, r.rows as u64, sorted.len() as u64];
    let total = check_dims(&set, Location::File, dims, opts.max_voxels)?;

    // Pass 2: pixels of the files used, in parallel.
    let mut used: Vec<usize> = Vec::new();
    for s in &sorted {
        if !used.contains(&s.file) {
            used.push(s.file);
        }
    }
    let pb = progress::bar(
        used.len() as u64,
        "DICOM slices",
        opts.progress && used.len() > PROGRESS_FILES,
    );
    let decoded: Vec<Result<VoxelData>> = used
        .par_iter()
        .map(|&i| {
            let r = read_pixels(&infos[i], img(i));
            pb.inc(1);
            r
        })
        .collect();
    pb.finish_and_clear();
    let mut parts: BTreeMap<usize, VoxelData> = BTreeMap::new();
    for (&i, d) in used.iter().zip(decoded) {
        parts.insert(i, d?);
    }
    let frame_len = r.rows * r.cols;
    let data = assemble(&parts, &sorted, frame_len, total);

    let geometry = Geometry {
        dims: [r.cols, r.rows, sorted.len()],
        spacing: [ps[1], ps[0], dz],
        origin,
        direction,
    };
    let mut volume =
        Volume::new(geometry, data).map_err(|e| volume_error(&set, Location::File, e))?;

    // Rescale: one for all slices, else each slice its own into f32.
    let rescales: Vec<Rescale> = sorted
        .iter()
        .map(|s| frame_of(s).rescale.unwrap_or(Rescale::IDENTITY))
        .collect();
    let any_rescale = sorted.iter().any(|s| frame_of(s).rescale.is_some());
    if rescales.iter().all(|x| *x == rescales[0]) {
        if !rescales[0].is_identity() {
            volume = volume.rescaled(rescales[0]).map_err(|e| {
                volume_error(&infos[sorted[0].file].path, element(tags::RESCALE_SLOPE), e)
            })?;
        }
    } else {
        let (lo, hi) = rescales
            .iter()
            .fold((rescales[0], rescales[0]), |(lo, hi), x| {
                (
                    if x.slope < lo.slope { *x } else { lo },
                    if x.slope > hi.slope { *x } else { hi },
                )
            });
        let data = per_slice_rescale(volume.data(), frame_len, &rescales);
        let geometry = volume.geometry().clone();
        volume = Volume::new(geometry, data).map_err(|e| volume_error(&set, Location::File, e))?;
        warnings.push(format!(
            "the slices have different RescaleSlope/RescaleIntercept (e.g. {} / {} and {} / {}); \
             each slice was rescaled by its own values into f32",
            lo.slope, lo.intercept, hi.slope, hi.intercept
        ));
    }
    if r.modality_lut && !any_rescale {
        warnings.push(
            "a Modality LUT Sequence (0028,3000) is present but not applied: values are stored values"
                .to_string(),
        );
    }
    if r.photometric == "MONOCHROME1" {
        notes.push(
            "MONOCHROME1: viewers show higher values darker; the values are kept as stored"
                .to_string(),
        );
    }
    let modality = first.modality.clone();
    volume.meta.units = if let Some(t) = &r.rescale_type {
        Some(t.clone())
    } else if modality.as_deref() == Some("CT") {
        Some("HU".to_string())
    } else if r.dose_units.as_deref() == Some("GY") {
        Some("Gy".to_string())
    } else {
        None
    };
    volume.meta.modality = modality;
    volume.meta.warnings.extend(warnings);

    let headless: Vec<&String> = used
        .iter()
        .filter_map(|&i| infos[i].headless_note.as_ref())
        .collect();
    if let Some(n) = headless.first() {
        notes.push(if headless.len() > 1 {
            format!("{n} (and {} more such files)", headless.len() - 1)
        } else {
            n.to_string()
        });
    }
    let mut names: Vec<&str> = Vec::new();
    for &i in &used {
        if !names.contains(&infos[i].syntax.name) {
            names.push(infos[i].syntax.name);
        }
    }
    notes.push(format!(
        "{} slice(s) from {} DICOM file(s) of series {}; transfer syntax {}",
        sorted.len(),
        used.len(),
        series_label(first.series_uid.as_deref().unwrap_or(""), members, infos),
        names.join(", ")
    ));
    Ok(Loaded {
        volume,
        format: Format::Dicom,
        files: used.iter().map(|&i| infos[i].path.clone()).collect(),
        notes,
    })
}

/// Copies the frames of the decoded files into one volume in slice order.
fn assemble(
    parts: &BTreeMap<usize, VoxelData>,
    sorted: &[SliceRef],
    frame_len: usize,
    total: usize,
) -> VoxelData {
    macro_rules! gather {
        ($variant:ident) => {{
            let mut out = Vec::with_capacity(total);
            for s in sorted {
                if let Some(VoxelData::$variant(v)) = parts.get(&s.file) {
                    out.extend_from_slice(&v[s.frame * frame_len..(s.frame + 1) * frame_len]);
                }
            }
            VoxelData::$variant(out)
        }};
    }
    // All parts share one type: BitsAllocated and PixelRepresentation were checked equal.
    match parts.get(&sorted[0].file) {
        Some(VoxelData::U8(_)) | None => gather!(U8),
        Some(VoxelData::I8(_)) => gather!(I8),
        Some(VoxelData::U16(_)) => gather!(U16),
        Some(VoxelData::I16(_)) => gather!(I16),
        Some(VoxelData::U32(_)) => gather!(U32),
        Some(VoxelData::I32(_)) => gather!(I32),
        Some(VoxelData::F32(_)) => gather!(F32),
        Some(VoxelData::F64(_)) => gather!(F64),
    }
}

/// Rescales each slice by its own slope and intercept into f32.
fn per_slice_rescale(data: &VoxelData, frame_len: usize, rescales: &[Rescale]) -> VoxelData {
    fn go<T: Voxel>(v: &[T], frame_len: usize, rs: &[Rescale]) -> Vec<f32> {
        v.chunks(frame_len)
            .zip(rs)
            .flat_map(|(c, r)| {
                c.iter()
                    .map(move |x| (x.to_f64() * r.slope + r.intercept) as f32)
            })
            .collect()
    }
    VoxelData::F32(with_voxels!(data, v => go(v, frame_len, rescales)))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An explicit VR little endian element.
    fn ele(group: u16, elem: u16, vr: &[u8; 2], value: &[u8]) -> Vec<u8> {
        let mut b = Vec::new();
        b.extend_from_slice(&group.to_le_bytes());
        b.extend_from_slice(&elem.to_le_bytes());
        b.extend_from_slice(vr);
        if long_vr(VR::from_binary(*vr).unwrap()) {
            b.extend_from_slice(&[0, 0]);
            b.extend_from_slice(&(value.len() as u32).to_le_bytes());
        } else {
            b.extend_from_slice(&(value.len() as u16).to_le_bytes());
        }
        b.extend_from_slice(value);
        b
    }

    /// An implicit VR little endian element.
    fn iele(group: u16, elem: u16, value: &[u8]) -> Vec<u8> {
        let mut b = Vec::new();
        b.extend_from_slice(&group.to_le_bytes());
        b.extend_from_slice(&elem.to_le_bytes());
        b.extend_from_slice(&(value.len() as u32).to_le_bytes());
        b.extend_from_slice(value);
        b
    }

    #[test]
    fn sorts_by_projected_position_not_input_order() {
        // Axial: z decides, whatever the x/y jitter.
        let pos = [[0.0, 0.0, 4.0], [5.0, 1.0, -2.0], [0.0, 0.0, 1.0]];
        let (order, sorted) = sort_by_projection(&pos, [0.0, 0.0, 1.0]);
        assert_eq!(order, [1, 2, 0]);
        assert_eq!(sorted, [-2.0, 1.0, 4.0]);
        // Oblique: rows along x, columns along (0, cos, -sin) -> normal (0, sin, cos).
        let a = 30f64.to_radians();
        let iop = [1.0, 0.0, 0.0, 0.0, a.cos(), -a.sin()];
        let n = normal(&iop);
        assert!((n[1] - a.sin()).abs() < 1e-12 && (n[2] - a.cos()).abs() < 1e-12);
        let at = |t: f64| [3.0, t * n[1], t * n[2]];
        let pos = [at(2.5), at(-1.0), at(0.0), at(7.0)];
        let (order, sorted) = sort_by_projection(&pos, n);
        assert_eq!(order, [1, 2, 0, 3]);
        assert!((sorted[3] - 7.0).abs() < 1e-9);
        // Reversed normal reverses the order.
        let (order, _) = sort_by_projection(&pos, [-n[0], -n[1], -n[2]]);
        assert_eq!(order, [3, 0, 2, 1]);
    }

    #[test]
    fn irregular_spacing_is_detected_and_named() {
        let sorted = [-99.48, 103.02, 104.27, 105.52];
        let s = slice_spacing(&sorted);
        assert!((s.median - 1.25).abs() < 1e-9);
        assert_eq!(s.irregular, [0]);
        let w = irregular_warning(&sorted, &s);
        assert!(w.contains("202.500 mm"), "{w}");
        assert!(w.contains("-99.48") && w.contains("103.02"), "{w}");
        assert!(w.contains("uniform spacing of 1.250 mm"), "{w}");
        // Rounding noise far below 1 % is regular; a missing slice is not.
        let noisy = [0.0, 2.0004, 3.9998, 6.0003, 8.0];
        assert!(slice_spacing(&noisy).irregular.is_empty());
        let missing = [0.0, 2.0, 4.0, 8.0, 10.0];
        assert_eq!(slice_spacing(&missing).irregular, [2]);
        // 0.01 mm absolute tolerance for thin slices written with 2 decimals.
        let thin = [0.0, 0.5, 1.01, 1.5];
        assert!(slice_spacing(&thin).irregular.is_empty());
        assert_eq!(duplicate(&[0.0, 1.0, 1.0, 2.0]), Some((1, 2)));
        assert_eq!(duplicate(&[0.0, 1.0, 2.0]), None);
    }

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

    #[test]
    fn unsupported_syntax_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.dcm");
        let opts = LoadOptions {
            progress: false,
            ..LoadOptions::default()
        };
        let mut file = vec![0u8; 128];
        file.extend_from_slice(b"DICM");
        file.extend(ele(0x0002, 0x0010, b"UI", b"1.2.840.10008.1.2.4.81\0"));
        file.extend(ele(0x0008, 0x0060, b"CS", b"CT"));
        std::fs::write(&path, &file).unwrap();
        let e = read_files(std::slice::from_ref(&path), &opts).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Unsupported, "{e}");
        assert!(
            e.message().contains("JPEG-LS Lossy") && e.message().contains("1.2.840.10008.1.2.4.81"),
            "{e}"
        );
        let mut file = vec![0u8; 128];
        file.extend_from_slice(b"DICM");
        file.extend(ele(0x0002, 0x0010, b"UI", b"1.2.3.4\0"));
        std::fs::write(&path, &file).unwrap();
        let e = read_files(std::slice::from_ref(&path), &opts).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Unsupported);
        assert!(e.message().contains("1.2.3.4"), "{e}");
    }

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
