//! A NRRD written as it is made ([`NrrdStream`]): the header first, then the voxels in file order
//! (x fastest), so that a volume larger than memory can be written slice by slice. Like
//! [`crate::save`] it never replaces a file without `force`, and it is atomic: every file is
//! written beside its target and renamed into place only when the last voxel is in (data file
//! first, so a header never points at a missing one); an unfinished stream leaves nothing behind.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use vge_volume::{DType, Geometry};

use crate::error::{Error, ErrorKind, Result};
use crate::write::{Existing, data_name, nrrd_header_of, tempfile_in};

/// Where the voxels go: the file as it is, or through gzip.
enum Sink {
    Raw(BufWriter<File>),
    Gzip(flate2::write::GzEncoder<BufWriter<File>>),
}

impl Sink {
    fn write_all(&mut self, bytes: &[u8]) -> std::io::Result<()> {
        match self {
            Sink::Raw(w) => w.write_all(bytes),
            Sink::Gzip(w) => w.write_all(bytes),
        }
    }

    /// Flushes, ends the gzip stream, syncs the file.
    fn finish(self) -> std::io::Result<()> {
        let w = match self {
            Sink::Raw(w) => w,
            Sink::Gzip(w) => w.finish()?,
        };
        let f = w.into_inner().map_err(|e| e.into_error())?;
        f.sync_all()
    }
}

/// A NRRD file being written voxel by voxel (see the module doc).
pub struct NrrdStream {
    /// The files' temporaries and targets, the data's first (one entry when attached).
    files: Vec<(PathBuf, PathBuf)>,
    sink: Option<Sink>,
    /// Bytes of voxels still to come.
    remaining: u64,
}

impl NrrdStream {
    /// Starts `path` (`.nrrd`: attached; `.nhdr`: a header beside a `.raw` data file, `.raw.gz`
    /// with `gzip`) for the voxels of `dtype` on grid `geometry`, in `units` if given. Refuses
    /// another extension, and a file that exists unless `existing` is [`Existing::Replace`].
    pub fn create(
        path: &Path,
        geometry: &Geometry,
        dtype: DType,
        units: Option<&str>,
        gzip: bool,
        existing: Existing,
    ) -> Result<NrrdStream> {
        let name = path
            .file_name()
            .unwrap_or_default()
            .to_string_lossy()
            .to_ascii_lowercase();
        let detached = if name.ends_with(".nhdr") {
            true
        } else if name.ends_with(".nrrd") {
            false
        } else {
            return Err(Error::file(
                ErrorKind::Unsupported,
                path,
                "a stream is written as .nrrd (attached) or .nhdr (detached); choose one of these extensions",
            ));
        };
        let remaining = geometry
            .dims
            .iter()
            .try_fold(dtype.size() as u64, |n, &d| n.checked_mul(d as u64))
            .ok_or_else(|| Error::file(ErrorKind::TooLarge, path, "the volume's size overflows"))?;
        let encoding = if gzip { "gzip" } else { "raw" };
        let data = detached.then(|| data_name(path, if gzip { ".raw.gz" } else { ".raw" }));
        let targets: Vec<PathBuf> = data.iter().cloned().chain([path.to_path_buf()]).collect();
        if existing == Existing::Refuse {
            for t in &targets {
                if t.exists() || t.is_symlink() {
                    return Err(Error::file(
                        ErrorKind::Exists,
                        t,
                        "exists already; vge does not overwrite files without --force",
                    ));
                }
            }
        }
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let mut s = NrrdStream {
            files: Vec::new(),
            sink: None,
            remaining,
        };
        let data_file = data.as_ref().map(|d| {
            d.file_name()
                .unwrap_or_default()
                .to_string_lossy()
                .into_owned()
        });
        let header = nrrd_header_of(geometry, dtype, units, encoding, data_file.as_deref());
        // The data's file: the data file when detached, else the header's own file after it.
        let (tmp, mut f) = tempfile_in(&dir, &targets[0])?;
        s.files.push((tmp.clone(), targets[0].clone()));
        if detached {
            let (htmp, mut hf) = tempfile_in(&dir, path)?;
            s.files.push((htmp.clone(), path.to_path_buf()));
            hf.write_all(header.as_bytes())
                .and_then(|()| hf.sync_all())
                .map_err(|e| Error::io(&htmp, e))?;
        } else {
            f.write_all(header.as_bytes())
                .map_err(|e| Error::io(&tmp, e))?;
        }
        let w = BufWriter::with_capacity(1 << 20, f);
        s.sink = Some(if gzip {
            Sink::Gzip(flate2::write::GzEncoder::new(
                w,
                flate2::Compression::new(6),
            ))
        } else {
            Sink::Raw(w)
        });
        Ok(s)
    }

    /// The bytes of voxels still to come.
    pub fn remaining(&self) -> u64 {
        self.remaining
    }

    /// Appends voxels, as little-endian bytes in file order. Refuses more than the volume holds.
    pub fn write(&mut self, bytes: &[u8]) -> Result<()> {
        let target = &self.files[0].1;
        if bytes.len() as u64 > self.remaining {
            return Err(Error::file(
                ErrorKind::Header,
                target,
                format!(
                    "{} bytes of voxels written past the volume's end ({} left)",
                    bytes.len(),
                    self.remaining
                ),
            ));
        }
        let tmp = &self.files[0].0;
        let sink = self
            .sink
            .as_mut()
            .expect("a stream being written has its sink");
        sink.write_all(bytes).map_err(|e| Error::io(tmp, e))?;
        self.remaining -= bytes.len() as u64;
        Ok(())
    }

    /// Ends the stream once every voxel is in: syncs and renames the files into place (the data
    /// first). Returns them, the header first.
    pub fn finish(mut self) -> Result<Vec<PathBuf>> {
        if self.remaining > 0 {
            return Err(Error::file(
                ErrorKind::Truncated,
                &self.files[0].1,
                format!("{} bytes of voxels missing at the end", self.remaining),
            ));
        }
        let tmp = self.files[0].0.clone();
        let sink = self
            .sink
            .take()
            .expect("a stream being written has its sink");
        sink.finish().map_err(|e| Error::io(&tmp, e))?;
        for (tmp, target) in &self.files {
            std::fs::rename(tmp, target).map_err(|e| Error::io(target, e))?;
        }
        let files = std::mem::take(&mut self.files);
        Ok(files.into_iter().rev().map(|(_, t)| t).collect())
    }
}

impl Drop for NrrdStream {
    /// An unfinished stream removes its temporaries (the targets were never touched).
    fn drop(&mut self) {
        for (tmp, _) in &self.files {
            let _ = std::fs::remove_file(tmp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::LoadOptions;

    fn geometry() -> Geometry {
        Geometry::new([3, 2, 2], [1.0, 2.0, 0.5])
    }

    #[test]
    fn a_stream_reads_back_as_written_attached_detached_and_gzip() {
        let d = tempfile::tempdir().unwrap();
        let values: Vec<u16> = (0..12).map(|i| i * 1000 + 7).collect();
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        for (name, gzip) in [
            ("a.nrrd", false),
            ("b.nhdr", false),
            ("c.nhdr", true),
            ("d.nrrd", true),
        ] {
            let p = d.path().join(name);
            let mut s = NrrdStream::create(
                &p,
                &geometry(),
                DType::U16,
                Some("HU"),
                gzip,
                Existing::Refuse,
            )
            .unwrap();
            s.write(&bytes[..10]).unwrap();
            s.write(&bytes[10..]).unwrap();
            let files = s.finish().unwrap();
            assert_eq!(files[0], p);
            let o = LoadOptions {
                progress: false,
                ..Default::default()
            };
            let v = crate::load(&p, &o).unwrap().volume;
            assert_eq!(v.dims(), [3, 2, 2], "{name}");
            assert_eq!(v.geometry().spacing, [1.0, 2.0, 0.5], "{name}");
            assert_eq!(
                v.data(),
                &vge_volume::VoxelData::U16(values.clone()),
                "{name}"
            );
        }
        assert!(d.path().join("b.raw").is_file());
        assert!(d.path().join("c.raw.gz").is_file());
    }

    #[test]
    fn a_stream_refuses_to_overwrite_and_leaves_nothing_when_unfinished() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("x.nrrd");
        std::fs::write(&p, b"mine").unwrap();
        let e = NrrdStream::create(&p, &geometry(), DType::U8, None, false, Existing::Refuse)
            .err()
            .unwrap();
        assert_eq!(e.kind(), ErrorKind::Exists, "{e}");
        assert_eq!(std::fs::read(&p).unwrap(), b"mine");
        // Too many bytes, then too few: refused, and the file is untouched.
        let mut s =
            NrrdStream::create(&p, &geometry(), DType::U8, None, false, Existing::Replace).unwrap();
        assert!(s.write(&[0; 13]).is_err());
        s.write(&[0; 5]).unwrap();
        let e = s.finish().err().unwrap();
        assert!(e.to_string().contains("7 bytes of voxels missing"), "{e}");
        assert_eq!(std::fs::read(&p).unwrap(), b"mine");
        let left: Vec<_> = std::fs::read_dir(d.path()).unwrap().collect();
        assert_eq!(left.len(), 1, "temporaries removed: {left:?}");
        let e = NrrdStream::create(
            &d.path().join("x.raw"),
            &geometry(),
            DType::U8,
            None,
            false,
            Existing::Refuse,
        );
        assert!(e.is_err());
    }
}
