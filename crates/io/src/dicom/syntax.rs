//! Transfer syntaxes: every standard UID with its name, how its data set is encoded (implicit or
//! explicit VR, byte order, deflated, encapsulated pixel data) and, for the ones vge cannot decode,
//! why not, so that an unsupported file is refused with a message naming its syntax.

use super::elements::ElementCoding;

/// How the data set is encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Encoding {
    Implicit,
    ExplicitLe,
    ExplicitBe,
    Deflated,
    Encapsulated,
}

/// A transfer syntax and whether vge can decode it.
#[derive(Debug)]
pub(super) struct Syntax {
    pub(super) uid: &'static str,
    pub(super) name: &'static str,
    pub(super) encoding: Encoding,
    /// Why it cannot be decoded, or `None` if it can.
    pub(super) missing: Option<&'static str>,
}

impl Syntax {
    pub(super) fn label(&self) -> String {
        format!("{} ({})", self.name, self.uid)
    }

    pub(super) fn coding(&self) -> ElementCoding {
        match self.encoding {
            Encoding::Implicit => ElementCoding::IMPLICIT,
            Encoding::ExplicitBe => ElementCoding::BE,
            _ => ElementCoding::LE,
        }
    }

    pub(super) fn is_jpeg(&self) -> bool {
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

/// The transfer syntax with this UID, if it is a standard one.
pub(super) fn syntax(uid: &str) -> Option<&'static Syntax> {
    SYNTAXES.iter().find(|s| s.uid == uid)
}
