//! Writers: NRRD (gzip) and MetaImage, atomic, never overwriting without `force`.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use vge_volume::{DType, Geometry, Volume};

use crate::error::{Error, ErrorKind, Result};
use crate::{metaimage, nrrd};

/// The formats vge writes, chosen from the output file's extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SaveFormat {
    /// `.nrrd`: attached header, gzip-compressed data.
    Nrrd,
    /// `.nhdr`: detached header beside a gzip-compressed `.raw.gz` data file.
    NrrdDetached,
    /// `.mha`: attached header, zlib-compressed data.
    Mha,
    /// `.mhd`: header beside an uncompressed `.raw` data file.
    Mhd,
}

impl SaveFormat {
    /// The format for a file name, or `None` for an extension vge does not write.
    pub fn from_path(path: &Path) -> Option<SaveFormat> {
        let name = path.file_name()?.to_string_lossy().to_ascii_lowercase();
        if name.ends_with(".nrrd") {
            Some(SaveFormat::Nrrd)
        } else if name.ends_with(".nhdr") {
            Some(SaveFormat::NrrdDetached)
        } else if name.ends_with(".mha") {
            Some(SaveFormat::Mha)
        } else if name.ends_with(".mhd") {
            Some(SaveFormat::Mhd)
        } else {
            None
        }
    }
}

/// Shortest text that parses back to the same `f64`.
fn num(v: f64) -> String {
    let s = format!("{v}");
    if s == "-0" { "0".into() } else { s }
}

pub(crate) fn data_name(path: &Path, ext: &str) -> PathBuf {
    let stem = path
        .file_stem()
        .unwrap_or_default()
        .to_string_lossy()
        .into_owned();
    path.with_file_name(format!("{stem}{ext}"))
}

/// What a writer does with a file that is already there.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Existing {
    /// Refuses to write (the default: vge never overwrites without `--force`).
    Refuse,
    /// Replaces it.
    Replace,
}

/// Writes `volume` to `path` in the format its extension names, atomically (each file is written
/// beside its target and renamed into place). Refuses to replace existing files unless `existing` is [`Existing::Replace`].
/// Returns the files written (header first).
pub fn save(volume: &Volume, path: &Path, existing: Existing) -> Result<Vec<PathBuf>> {
    let format = SaveFormat::from_path(path).ok_or_else(|| {
        Error::file(
            ErrorKind::Unsupported,
            path,
            "vge writes .nrrd, .nhdr, .mha and .mhd files; choose one of these extensions",
        )
    })?;
    let mut outputs: Vec<(PathBuf, Vec<u8>)> = Vec::new();
    let raw = volume.data().to_le_bytes();
    match format {
        SaveFormat::Nrrd | SaveFormat::NrrdDetached => {
            let gz = gzip(&raw);
            if format == SaveFormat::Nrrd {
                let mut h = nrrd_header(volume, None).into_bytes();
                h.extend_from_slice(&gz);
                outputs.push((path.to_path_buf(), h));
            } else {
                let data = data_name(path, ".raw.gz");
                let name = data
                    .file_name()
                    .unwrap_or_default()
                    .to_string_lossy()
                    .into_owned();
                outputs.push((
                    path.to_path_buf(),
                    nrrd_header(volume, Some(&name)).into_bytes(),
                ));
                outputs.push((data, gz));
            }
        }
        SaveFormat::Mha => {
            let z = zlib(&raw);
            let mut h = mha_header(volume, "LOCAL", Some(z.len())).into_bytes();
            h.extend_from_slice(&z);
            outputs.push((path.to_path_buf(), h));
        }
        SaveFormat::Mhd => {
            let data = data_name(path, ".raw");
            let name = data
                .file_name()
                .unwrap_or_default()
                .to_string_lossy()
                .into_owned();
            outputs.push((
                path.to_path_buf(),
                mha_header(volume, &name, None).into_bytes(),
            ));
            outputs.push((data, raw));
        }
    }
    if existing == Existing::Refuse {
        for (p, _) in &outputs {
            if p.exists() {
                return Err(Error::file(
                    ErrorKind::Exists,
                    p,
                    "exists already; vge does not overwrite files without --force",
                ));
            }
        }
    }
    // Data files first, so a header never points at a missing data file.
    for (p, bytes) in outputs.iter().rev() {
        write_atomic(p, bytes)?;
    }
    Ok(outputs.into_iter().map(|(p, _)| p).collect())
}

fn gzip(raw: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::new(6));
    e.write_all(raw).expect("writing to memory");
    e.finish().expect("writing to memory")
}

fn zlib(raw: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::new(6));
    e.write_all(raw).expect("writing to memory");
    e.finish().expect("writing to memory")
}

/// Writes `bytes` to a temporary file beside `path`, syncs it and renames it into place.
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let mut tmp = tempfile_in(&dir, path)?;
    let res = (|| -> std::io::Result<()> {
        tmp.1.write_all(bytes)?;
        tmp.1.sync_all()?;
        Ok(())
    })();
    if let Err(e) = res {
        let _ = fs::remove_file(&tmp.0);
        return Err(Error::io(&tmp.0, e));
    }
    drop(tmp.1);
    fs::rename(&tmp.0, path).map_err(|e| {
        let _ = fs::remove_file(&tmp.0);
        Error::io(path, e)
    })
}

pub(crate) fn tempfile_in(dir: &Path, target: &Path) -> Result<(PathBuf, fs::File)> {
    let name = target
        .file_name()
        .unwrap_or_default()
        .to_string_lossy()
        .into_owned();
    for i in 0..1000u32 {
        let p = dir.join(format!(".{name}.{}.{i}.tmp", std::process::id()));
        match fs::OpenOptions::new().write(true).create_new(true).open(&p) {
            Ok(f) => return Ok((p, f)),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(Error::io(&p, e)),
        }
    }
    Err(Error::file(
        ErrorKind::Io,
        target,
        "could not create a temporary file beside it",
    ))
}

fn nrrd_header(v: &Volume, data_file: Option<&str>) -> String {
    nrrd_header_of(
        v.geometry(),
        v.dtype(),
        v.meta.units.as_deref(),
        "gzip",
        data_file,
    )
}

/// A NRRD header for voxels of `dtype` on grid `g` in `encoding` (`raw` or `gzip`), attached
/// (ending in the blank line the data follows) or pointing at `data_file`.
pub(crate) fn nrrd_header_of(
    g: &Geometry,
    dtype: DType,
    units: Option<&str>,
    encoding: &str,
    data_file: Option<&str>,
) -> String {
    let mut h = String::from("NRRD0005\n# written by vge\n");
    h += &format!("type: {}\n", nrrd::type_name(dtype));
    h += "dimension: 3\n";
    h += "space: left-posterior-superior\n";
    h += &format!("sizes: {} {} {}\n", g.dims[0], g.dims[1], g.dims[2]);
    let dirs: Vec<String> = (0..3)
        .map(|a| {
            let d = [0, 1, 2].map(|r| num(g.direction[r][a] * g.spacing[a]));
            format!("({},{},{})", d[0], d[1], d[2])
        })
        .collect();
    h += &format!("space directions: {}\n", dirs.join(" "));
    h += "kinds: domain domain domain\n";
    h += "endian: little\n";
    h += &format!("encoding: {encoding}\n");
    h += &format!(
        "space origin: ({},{},{})\n",
        num(g.origin[0]),
        num(g.origin[1]),
        num(g.origin[2])
    );
    if let Some(u) = units {
        h += &format!("sample units: {u}\n");
    }
    match data_file {
        Some(f) => h += &format!("data file: {f}\n"),
        None => h += "\n",
    }
    h
}

fn mha_header(v: &Volume, data_file: &str, compressed: Option<usize>) -> String {
    let g = v.geometry();
    let mut h = String::from(
        "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = False\n",
    );
    match compressed {
        Some(n) => h += &format!("CompressedData = True\nCompressedDataSize = {n}\n"),
        None => h += "CompressedData = False\n",
    }
    // MetaIO stores axis i's direction as values i*3 .. i*3+3.
    let m: Vec<String> = (0..3)
        .flat_map(|a| (0..3).map(move |r| (a, r)))
        .map(|(a, r)| num(g.direction[r][a]))
        .collect();
    h += &format!("TransformMatrix = {}\n", m.join(" "));
    h += &format!(
        "Offset = {} {} {}\n",
        num(g.origin[0]),
        num(g.origin[1]),
        num(g.origin[2])
    );
    h += &format!(
        "ElementSpacing = {} {} {}\n",
        num(g.spacing[0]),
        num(g.spacing[1]),
        num(g.spacing[2])
    );
    h += &format!("DimSize = {} {} {}\n", g.dims[0], g.dims[1], g.dims[2]);
    h += &format!("ElementType = {}\n", metaimage::type_name(v.dtype()));
    // vge's own key (MetaImage has none for units): other readers skip it.
    if let Some(u) = &v.meta.units {
        h += &format!("SampleUnits = {u}\n");
    }
    h += &format!("ElementDataFile = {data_file}\n");
    h
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::LoadOptions;
    use vge_volume::{Geometry, VoxelData};

    fn sample() -> Volume {
        let g = Geometry {
            dims: [3, 2, 2],
            spacing: [0.7, 1.3, 2.5],
            origin: [-12.5, 3.25, 100.0],
            direction: [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
        };
        Volume::new(g, VoxelData::I16((0..12).map(|i| i * 300 - 1024).collect())).unwrap()
    }

    #[test]
    fn round_trips_every_format() {
        let d = tempfile::tempdir().unwrap();
        let mut v = sample();
        v.meta.units = Some("HU".into());
        for name in ["a.nrrd", "b.nhdr", "c.mha", "d.mhd"] {
            let p = d.path().join(name);
            let files = save(&v, &p, Existing::Refuse).unwrap();
            assert!(files.iter().all(|f| f.exists()));
            let back = crate::load(&p, &LoadOptions::default()).unwrap().volume;
            assert_eq!(back.data(), v.data(), "{name}");
            assert_eq!(back.geometry(), v.geometry(), "{name}");
            assert_eq!(
                back.meta.units.as_deref(),
                Some("HU"),
                "{name}: the units kept"
            );
        }
    }

    #[test]
    fn never_overwrites_without_force() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("x.nhdr");
        std::fs::write(d.path().join("x.raw.gz"), b"precious").unwrap();
        let e = save(&sample(), &p, Existing::Refuse).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Exists);
        assert!(!p.exists(), "nothing written when one output exists");
        assert_eq!(
            std::fs::read(d.path().join("x.raw.gz")).unwrap(),
            b"precious"
        );
        save(&sample(), &p, Existing::Replace).unwrap();
        let left: Vec<_> = std::fs::read_dir(d.path()).unwrap().collect();
        assert_eq!(left.len(), 2, "no temporary files left behind");
    }
}
