//! The structural walk: element by element over a whole data set, into every sequence and item,
//! checking each declared length against the bytes that are there before anything trusts it. A
//! lying length is reported at its byte offset (as truncation when it runs past the end of the
//! data, as a malformed structure when it runs past its enclosing item), so dicom-rs is only ever
//! given files whose structure holds; on the way the walk notes what the scan needs (the pixel
//! data's location, the SOP class and modality). A header read walks a file's first bytes only up
//! to the pixel data and leaves its value unchecked ([`ElementWalker::until_pixels`]).

use std::ops::Range;
use std::path::Path;

use dicom_core::dictionary::{DataDictionary, DataDictionaryEntry, VirtualVr};
use dicom_core::{Tag, VR};
use dicom_dictionary_std::{StandardDataDictionary, tags};

use super::attributes::{element, tag_name};
use super::scan::{PixelElem, Seen};
use crate::error::{Error, ErrorKind, Result};

/// Deepest sequence nesting the walk follows (real files stay below 10).
const MAX_DEPTH: u32 = 32;

/// How data elements are coded: explicit or implicit VR, and the byte order of tags, lengths and
/// values. (A transfer syntax's [`Encoding`](super::syntax::Encoding) says more: whether the data
/// set is deflated or the pixel data encapsulated; this is all the walk needs.)
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct ElementCoding {
    /// Each element header carries its VR (else the dictionary gives it).
    pub(super) explicit: bool,
    /// Big endian (else little endian).
    pub(super) big: bool,
}

impl ElementCoding {
    pub(super) const LE: ElementCoding = ElementCoding {
        explicit: true,
        big: false,
    };
    pub(super) const BE: ElementCoding = ElementCoding {
        explicit: true,
        big: true,
    };
    pub(super) const IMPLICIT: ElementCoding = ElementCoding {
        explicit: false,
        big: false,
    };
}

const ITEM: Tag = Tag(0xFFFE, 0xE000);
const ITEM_END: Tag = Tag(0xFFFE, 0xE00D);
const SEQUENCE_END: Tag = Tag(0xFFFE, 0xE0DD);
pub(super) const UNDEFINED: u32 = 0xFFFF_FFFF;

/// VRs with a 2-byte reserved field and a 4-byte length in explicit encodings.
pub(super) fn long_vr(vr: VR) -> bool {
    use VR::*;
    matches!(
        vr,
        OB | OD | OF | OL | OV | OW | SQ | SV | UC | UN | UR | UT | UV
    )
}

/// A structural walk over the elements of one buffer.
pub(super) struct ElementWalker<'a> {
    pub(super) path: &'a Path,
    pub(super) buf: &'a [u8],
    /// The buffer is an inflated data set, so offsets are not file offsets.
    pub(super) inflated: bool,
    /// Stop at the top-level pixel data of defined length, leaving its value unread: the buffer
    /// holds the file's first bytes only, and the value may lie past them (a header read).
    pub(super) until_pixels: bool,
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

impl ElementWalker<'_> {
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

    fn tag(&self, p: usize, coding: ElementCoding) -> Tag {
        Tag(self.u16(p, coding.big), self.u16(p + 2, coding.big))
    }

    fn head(&self, p: usize, end: usize, coding: ElementCoding) -> Result<Head> {
        if end - p < 8 {
            return Err(self.overrun(p, end, "an element header starts here".into()));
        }
        let tag = self.tag(p, coding);
        if tag.0 == 0xFFFE {
            return Ok(Head {
                tag,
                vr: None,
                len: self.u32(p + 4, coding.big),
                value_at: p + 8,
            });
        }
        if !coding.explicit {
            let vr = match StandardDataDictionary.by_tag(tag).map(|e| e.vr()) {
                Some(VirtualVr::Exact(vr)) => Some(vr),
                _ => None,
            };
            return Ok(Head {
                tag,
                vr,
                len: self.u32(p + 4, coding.big),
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
                len: self.u32(p + 8, coding.big),
                value_at: p + 12,
            })
        } else {
            Ok(Head {
                tag,
                vr: Some(vr),
                len: self.u16(p + 6, coding.big) as u32,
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
    pub(super) fn dataset(
        &self,
        mut p: usize,
        end: usize,
        coding: ElementCoding,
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
            let h = self.head(p, end, coding)?;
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
            if self.until_pixels && top && h.tag == tags::PIXEL_DATA && h.len != UNDEFINED {
                if let Some(s) = seen.as_deref_mut() {
                    s.pixel = Some(PixelElem {
                        native: Some(h.value_at..h.value_at + h.len as usize),
                        fragments: Vec::new(),
                    });
                }
                return Ok(p);
            }
            if h.len == UNDEFINED {
                if h.tag == tags::PIXEL_DATA && top {
                    let mut fragments = Vec::new();
                    p = self.fragments(h.value_at, end, coding, &mut fragments)?;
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
                    Some(VR::UN) if coding.explicit => {
                        p =
                            self.items(h.value_at, end, ElementCoding::IMPLICIT, depth + 1, false)?
                    }
                    Some(VR::SQ) | Some(VR::UN) | None => {
                        p = self.items(h.value_at, end, coding, depth + 1, false)?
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
                self.items(h.value_at, vend, coding, depth + 1, true)?;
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
        coding: ElementCoding,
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
            let tag = self.tag(p, coding);
            let len = self.u32(p + 4, coding.big);
            match tag {
                ITEM if len == UNDEFINED => {
                    p = self.dataset(p + 8, end, coding, depth, true, None)?;
                }
                ITEM => {
                    let h = Head {
                        tag,
                        vr: None,
                        len,
                        value_at: p + 8,
                    };
                    let vend = self.value_end(p, &h, end)?;
                    self.dataset(p + 8, vend, coding, depth, false, None)?;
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
        coding: ElementCoding,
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
            let tag = self.tag(p, coding);
            let len = self.u32(p + 4, coding.big);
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
    pub(super) fn meta(&self, mut p: usize) -> Result<(String, usize)> {
        let mut ts = None;
        while self.buf.len() - p >= 8 && self.u16(p, false) == 0x0002 {
            let h = self.head(p, self.buf.len(), ElementCoding::LE)?;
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
