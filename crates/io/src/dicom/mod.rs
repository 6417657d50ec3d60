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
//! A region ([`LoadOptions::region`], a brick of a distributed render) reads every file's header
//! from its first bytes only, up to the pixel data (the whole file where they do not reach it),
//! and decodes only the files of the box's slices, cutting their x and y; the result is the whole
//! series read and cut, voxel for voxel. The voxel type after the rescale is the whole series'
//! even so: settled by the headers and the box where they agree, else by every slice's values,
//! the other slices then decoded for their range only (`rescale` says why and when). Files a
//! region does not decode are checked only up to their pixel data.
//!
//! Decisions worth knowing:
//! - Irregular slice gaps are loaded with the median gap as spacing and an explicit warning in
//!   `meta.warnings` naming the gaps; duplicate positions are an error.
//! - Slices whose RescaleSlope/RescaleIntercept differ are each rescaled by their own values into
//!   f32 (noted in `meta.warnings`; `meta.rescale` is then `None` since no single map applies).
//! - Files without pixel data in a folder (DICOMDIR, RT plans, reports) are skipped with a note; a
//!   file that cannot be read at all (truncated, malformed) is an error naming it, even in a
//!   folder and even in another series (for a region: damage past a file's header only if the
//!   region decodes the file). A valid file vge cannot decode (colour, a codec it lacks)
//!   is an error only when its series is the one read; other such series are named in a note.
//! - Colour images give [`ErrorKind::Unsupported`]; so do JPEG-LS, 12-bit lossy JPEG and other
//!   codecs without a pure-Rust decoder, with a message naming the transfer syntax and its UID.
//!
//! Where things are: `syntax` (transfer syntaxes), `walk` (the structural walk over elements),
//! `scan` (one file before parsing: magic, meta, headless detection, inflation), `attributes`
//! (dicom-rs parsing and attribute lookup), `header` (pass 1 per file), `pixels` (pass 2 per
//! file), `geometry` (placing the slices), `series` (grouping, choosing, building the volume),
//! `rescale` (the modality rescale, and the type a region must share with the whole), `region`
//! (a box of a series); this file drives them.

mod attributes;
mod elements;
mod geometry;
mod header;
mod pixels;
mod region;
mod rescale;
mod scan;
mod series;
mod syntax;

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use self::header::{FileInfo, read_header};
use self::series::{build, set_path};
use crate::error::{Error, ErrorKind, Result};
use crate::{LoadOptions, Loaded, progress};

/// Show progress bars above this many files.
const PROGRESS_FILES: usize = 50;

/// True if `head` looks like DICOM without the 128-byte preamble and `DICM` magic.
pub(crate) fn looks_like_headless(head: &[u8]) -> bool {
    scan::headless_syntax(head).is_some()
}

/// The file name of `p`, for notes.
fn short(p: &Path) -> String {
    p.file_name()
        .unwrap_or(p.as_os_str())
        .to_string_lossy()
        .into_owned()
}

/// Reads DICOM files as one series set.
pub(crate) fn read_files(files: &[PathBuf], opts: &LoadOptions) -> Result<Loaded> {
    if files.is_empty() {
        return Err(Error::file(ErrorKind::Format, "", "no DICOM files to read"));
    }
    let mut notes = Vec::new();
    let mut infos = read_headers(files, opts)?;
    skip_files_without_pixels(files, &infos, &mut notes)?;
    let series = series::group(&infos);
    let chosen = series::choose(&series, &infos, files, opts)?;
    series::note_series(&series, chosen, &infos, opts, &mut notes);
    let (uid, members) = series[chosen].clone();
    // An error about one file of the series read also names the folder and the series.
    let set = set_path(files);
    let in_series = |e: Error| e.via(&set, format!("series {}, file", series::uid_label(&uid)));
    // The series read must be readable throughout.
    if let Some(&i) = members.iter().find(|&&i| infos[i].unsupported.is_some()) {
        return Err(in_series(
            infos[i].unsupported.take().expect("checked above"),
        ));
    }
    build(files, &infos, &members, opts, notes).map_err(in_series)
}

/// Pass 1: the headers of all files, in parallel; the first failing file in order is the error.
fn read_headers(files: &[PathBuf], opts: &LoadOptions) -> Result<Vec<FileInfo>> {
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
    results.into_iter().collect()
}

/// Files without pixel data (DICOMDIR, RT plans, reports) are skipped with a note; if no file
/// holds an image, that is the error.
fn skip_files_without_pixels(
    files: &[PathBuf],
    infos: &[FileInfo],
    notes: &mut Vec<String>,
) -> Result<()> {
    let others: Vec<&FileInfo> = infos.iter().filter(|i| !i.has_pixels()).collect();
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
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dicom::elements::long_vr;
    use dicom_core::VR;

    /// An explicit VR little endian element.
    pub(super) fn ele(group: u16, elem: u16, vr: &[u8; 2], value: &[u8]) -> Vec<u8> {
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
    pub(super) fn iele(group: u16, elem: u16, value: &[u8]) -> Vec<u8> {
        let mut b = Vec::new();
        b.extend_from_slice(&group.to_le_bytes());
        b.extend_from_slice(&elem.to_le_bytes());
        b.extend_from_slice(&(value.len() as u32).to_le_bytes());
        b.extend_from_slice(value);
        b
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
}
