//! Which reader to use: by content first, by extension second; folders by what they hold.

use std::collections::BTreeMap;
use std::fs;
use std::io::Read;
use std::path::{Path, PathBuf};

use crate::error::{Error, ErrorKind, Result};
use crate::{Format, LoadOptions, Loaded, dicom, metaimage, nifti, nrrd, raw, tiff, vtk, zarr};

/// Bytes read from the start of a file to recognise it.
const HEAD: usize = 1024;

pub(crate) fn load(path: &Path, opts: &LoadOptions) -> Result<Loaded> {
    let meta = fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if meta.is_dir() {
        return load_dir(path, opts);
    }
    if let Some(p) = &opts.raw {
        return raw::read_file(path, p, opts);
    }
    let head = read_head(path)?;
    match sniff(path, &head) {
        Some(f) => load_as(f, path, opts),
        None => Err(Error::file(
            ErrorKind::Format,
            path,
            "not a volume format vge recognises (NRRD, MetaImage, NIfTI-1, DICOM, legacy VTK, \
             TIFF); for headerless data give --raw-dims, --raw-type and --raw-endian",
        )),
    }
}

pub(crate) fn load_with(f: Format, path: &Path, opts: &LoadOptions) -> Result<Loaded> {
    match (f, &opts.raw) {
        (Format::Raw, Some(p)) => return raw::read_file(path, p, opts),
        (Format::RawSlices, Some(_)) => return load_dir(path, opts),
        (Format::Raw | Format::RawSlices, None) => {
            return Err(Error::file(
                ErrorKind::Header,
                path,
                "raw data needs --raw-dims, --raw-type and --raw-endian",
            ));
        }
        _ => {}
    }
    load_as(f, path, opts)
}

fn load_as(f: Format, path: &Path, opts: &LoadOptions) -> Result<Loaded> {
    match f {
        Format::Nrrd => nrrd::read(path, opts),
        Format::MetaImage => metaimage::read(path, opts),
        Format::Nifti => nifti::read(path, opts),
        Format::Dicom => dicom::read_files(&[path.to_path_buf()], opts),
        Format::Vtk => vtk::read(path, opts),
        Format::Tiff => tiff::read(path, opts),
        Format::OmeZarr => zarr::read_level(path, opts.level.unwrap_or(0), opts),
        Format::Raw | Format::RawSlices => unreachable!("raw data is never sniffed"),
    }
}

pub(crate) fn read_head(path: &Path) -> Result<Vec<u8>> {
    let f = vge_volume::open_regular(path).map_err(|e| Error::io(path, e))?;
    let mut head = Vec::with_capacity(HEAD);
    f.take(HEAD as u64)
        .read_to_end(&mut head)
        .map_err(|e| Error::io(path, e))?;
    Ok(head)
}

/// Recognises a file from its first bytes, then from its extension.
pub(crate) fn sniff(path: &Path, head: &[u8]) -> Option<Format> {
    by_content(head).or_else(|| by_extension(path))
}

fn by_content(head: &[u8]) -> Option<Format> {
    if head.starts_with(b"NRRD000") {
        return Some(Format::Nrrd);
    }
    if head.starts_with(b"# vtk DataFile") {
        return Some(Format::Vtk);
    }
    if head.len() >= 132 && &head[128..132] == b"DICM" {
        return Some(Format::Dicom);
    }
    if head.starts_with(b"II*\0")
        || head.starts_with(b"MM\0*")
        || head.starts_with(b"II+\0")
        || head.starts_with(b"MM\0+")
    {
        return Some(Format::Tiff);
    }
    if nifti::is_nifti_header(head) {
        return Some(Format::Nifti);
    }
    if head.starts_with(&[0x1f, 0x8b]) {
        let mut inner = Vec::with_capacity(352);
        let mut gz = flate2::read::MultiGzDecoder::new(head);
        let _ = (&mut gz).take(352).read_to_end(&mut inner);
        if nifti::is_nifti_header(&inner) {
            return Some(Format::Nifti);
        }
        return None;
    }
    if metaimage::looks_like(head) {
        return Some(Format::MetaImage);
    }
    if dicom::looks_like_headless(head) {
        return Some(Format::Dicom);
    }
    None
}

fn by_extension(path: &Path) -> Option<Format> {
    let name = path.file_name()?.to_string_lossy().to_ascii_lowercase();
    let ext = |e: &str| name.ends_with(e);
    if ext(".nrrd") || ext(".nhdr") {
        Some(Format::Nrrd)
    } else if ext(".mha") || ext(".mhd") {
        Some(Format::MetaImage)
    } else if ext(".nii") || ext(".nii.gz") {
        Some(Format::Nifti)
    } else if ext(".dcm") || ext(".dicom") || ext(".ima") {
        Some(Format::Dicom)
    } else if ext(".vtk") {
        Some(Format::Vtk)
    } else if ext(".tif") || ext(".tiff") {
        Some(Format::Tiff)
    } else {
        None
    }
}

/// The regular, non-hidden files of a folder, sorted by name.
pub(crate) fn list_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for entry in fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        let name = entry.file_name();
        if name.to_string_lossy().starts_with('.') {
            continue;
        }
        let p = entry.path();
        if p.is_file() {
            files.push(p);
        }
    }
    files.sort();
    Ok(files)
}

/// Splits a file name into (prefix, trailing number, suffix-free), e.g. `CThead.12` -> ("CThead.", 12).
/// The number may also sit just before a final alphabetic extension (`slice12.tif` -> ("slice", 12),
/// grouped apart from other extensions).
fn numbered(path: &Path) -> Option<(String, u64)> {
    let name = path.file_name()?.to_string_lossy().into_owned();
    let (stem, ext) = match name.rfind('.') {
        Some(i) if i + 1 < name.len() && name[i + 1..].bytes().all(|b| b.is_ascii_alphabetic()) => {
            name.split_at(i)
        }
        _ => (name.as_str(), ""),
    };
    let digits = stem.bytes().rev().take_while(u8::is_ascii_digit).count();
    if digits == 0 || digits > 18 {
        return None;
    }
    let (prefix, num) = stem.split_at(stem.len() - digits);
    Some((format!("{prefix}\0{ext}"), num.parse().ok()?))
}

/// The largest group of files named `<prefix><number>`, in numeric (not lexicographic) order.
pub(crate) fn numbered_slices(files: &[PathBuf]) -> Vec<PathBuf> {
    let mut groups: BTreeMap<String, Vec<(u64, PathBuf)>> = BTreeMap::new();
    for f in files {
        if let Some((prefix, n)) = numbered(f) {
            groups.entry(prefix).or_default().push((n, f.clone()));
        }
    }
    let Some((_, mut best)) = groups.into_iter().max_by_key(|(_, v)| v.len()) else {
        return Vec::new();
    };
    best.sort();
    best.into_iter().map(|(_, p)| p).collect()
}

fn load_dir(dir: &Path, opts: &LoadOptions) -> Result<Loaded> {
    if opts.raw.is_none() && zarr::is_ome_zarr(dir) {
        return zarr::read_level(dir, opts.level.unwrap_or(0), opts);
    }
    let files = list_files(dir)?;
    if let Some(p) = &opts.raw {
        let slices = numbered_slices(&files);
        if slices.is_empty() {
            return Err(Error::file(
                ErrorKind::Format,
                dir,
                "the folder holds no numbered slice files (like name.1, name.2, ...) to read as raw data",
            ));
        }
        return raw::read_slices(dir, &slices, p, opts);
    }
    let mut by_format: BTreeMap<&'static str, (Format, Vec<PathBuf>)> = BTreeMap::new();
    for f in &files {
        let head = read_head(f)?;
        if let Some(fmt) = by_content(&head).or_else(|| by_extension(f)) {
            by_format
                .entry(fmt.name())
                .or_insert((fmt, Vec::new()))
                .1
                .push(f.clone());
        }
    }
    if let Some((_, dcm)) = by_format.remove("dicom") {
        let mut loaded = dicom::read_files(&dcm, opts)?;
        let skipped = files.len() - dcm.len();
        if skipped > 0 {
            loaded.notes.push(format!(
                "{skipped} non-DICOM file(s) in the folder were ignored"
            ));
        }
        return Ok(loaded);
    }
    if let Some((_, tifs)) = by_format.remove("tiff") {
        if tifs.len() > 1 {
            let ordered = numbered_slices(&tifs);
            let ordered = if ordered.len() == tifs.len() {
                ordered
            } else {
                tifs
            };
            return tiff::read_stack(dir, &ordered, opts);
        }
        by_format.insert("tiff", (Format::Tiff, tifs));
    }
    let singles: Vec<(Format, PathBuf)> = by_format
        .into_values()
        .flat_map(|(f, v)| v.into_iter().map(move |p| (f, p)))
        .collect();
    match singles.as_slice() {
        [(f, p)] => {
            let mut loaded = load_as(*f, p, opts)?;
            loaded
                .notes
                .push(format!("the folder holds one volume file, {}", p.display()));
            Ok(loaded)
        }
        [] => {
            let slices = numbered_slices(&files);
            if slices.len() > 1 {
                Err(Error::file(
                    ErrorKind::Format,
                    dir,
                    format!(
                        "the folder holds {} numbered files without a header ({} ...); to read them as \
                         raw slices give --raw-dims X,Y,Z --raw-type T --raw-endian little|big",
                        slices.len(),
                        slices[0].file_name().unwrap_or_default().to_string_lossy()
                    ),
                ))
            } else {
                Err(Error::file(
                    ErrorKind::Format,
                    dir,
                    "the folder holds no images vge recognises (DICOM, TIFF, NRRD, MetaImage, NIfTI, VTK, \
                     OME-Zarr)",
                ))
            }
        }
        many => Err(Error::file(
            ErrorKind::Format,
            dir,
            format!(
                "the folder holds several volumes ({}); name the one to read",
                many.iter()
                    .map(|(_, p)| p
                        .file_name()
                        .unwrap_or_default()
                        .to_string_lossy()
                        .into_owned())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numeric_not_lexicographic() {
        let files: Vec<PathBuf> = [
            "a/CThead.10",
            "a/CThead.2",
            "a/CThead.1",
            "a/SOURCE.md",
            "a/x.9",
        ]
        .iter()
        .map(PathBuf::from)
        .collect();
        let s = numbered_slices(&files);
        let names: Vec<_> = s
            .iter()
            .map(|p| p.file_name().unwrap().to_str().unwrap())
            .collect();
        assert_eq!(names, ["CThead.1", "CThead.2", "CThead.10"]);
        let files: Vec<PathBuf> = ["s10.tif", "s9.tif", "s1.tif", "s2.png", "notes.txt"]
            .iter()
            .map(PathBuf::from)
            .collect();
        let s = numbered_slices(&files);
        assert_eq!(s, ["s1.tif", "s9.tif", "s10.tif"].map(PathBuf::from));
    }

    #[test]
    fn content_before_extension() {
        assert_eq!(sniff(Path::new("x.mha"), b"NRRD0004\n"), Some(Format::Nrrd));
        assert_eq!(sniff(Path::new("x.nhdr"), b"garbage"), Some(Format::Nrrd));
        assert_eq!(sniff(Path::new("x.bin"), b"garbage"), None);
        assert_eq!(
            sniff(Path::new("x"), b"ObjectType = Image\nNDims = 3\n"),
            Some(Format::MetaImage)
        );
    }
}
