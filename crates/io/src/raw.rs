//! Headerless raw data: one file, or a folder of numbered slice files, described by `--raw-*`.

use std::path::{Path, PathBuf};

use vge_volume::{Geometry, Volume, VoxelData};

use crate::error::{Error, ErrorKind, Location, Result};
use crate::payload::{Placement, check_dims, read_bytes};
use crate::{Format, LoadOptions, Loaded, RawParams, progress, volume_error};

fn geometry(p: &RawParams) -> Geometry {
    Geometry::new(p.dims.map(|d| d as usize), p.spacing.unwrap_or([1.0; 3]))
}

fn check_spacing(path: &Path, p: &RawParams) -> Result<()> {
    if let Some(s) = p.spacing
        && s.iter().any(|v| !(v.is_finite() && *v > 0.0))
    {
        return Err(Error::file(
            ErrorKind::Header,
            path,
            format!("--raw-spacing {s:?} must be positive and finite"),
        ));
    }
    Ok(())
}

/// The volume with the parameters' rescale applied and units set.
fn finish(path: &Path, volume: Volume, p: &RawParams) -> Result<Volume> {
    let mut v = match p.rescale {
        Some(r) => volume
            .rescaled(r)
            .map_err(|e| volume_error(path, Location::File, e))?,
        None => volume,
    };
    if p.units.is_some() {
        v.meta.units = p.units.clone();
    }
    Ok(v)
}

/// Raw data after `--raw-offset`.
fn layout(offset: u64) -> Placement {
    Placement {
        field: "--raw-offset",
        ..Placement::raw(offset)
    }
}

/// Where the voxels of a file end: `--raw-offset` plus their `bytes`, or an error naming the
/// option if that is past any file (beyond `u64::MAX`).
fn data_end(path: &Path, offset: u64, bytes: usize) -> Result<u64> {
    u64::try_from(bytes)
        .ok()
        .and_then(|b| offset.checked_add(b))
        .ok_or_else(|| {
            Error::file(
                ErrorKind::Header,
                path,
                format!(
                    "--raw-offset {offset} plus the {bytes} bytes of voxels is past the largest possible file"
                ),
            )
        })
}

/// Reads one raw file: `offset` bytes skipped, then the voxels; extra trailing bytes are noted.
pub(crate) fn read_file(path: &Path, p: &RawParams, opts: &LoadOptions) -> Result<Loaded> {
    check_spacing(path, p)?;
    let n = check_dims(path, Location::File, p.dims, opts.max_voxels)?;
    // check_dims bounds n by usize::MAX / 8: no voxel type makes this overflow.
    let bytes = n * p.dtype.size();
    let end = data_end(path, p.offset, bytes)?;
    let data = read_bytes(path, &layout(p.offset), bytes)?;
    let len = std::fs::metadata(path)
        .map_err(|e| Error::io(path, e))?
        .len();
    let mut notes = Vec::new();
    let extra = len.saturating_sub(end);
    if extra > 0 {
        notes.push(format!(
            "{extra} bytes after the voxels were ignored (the file has {len}, the parameters describe {end})"
        ));
    }
    let volume = Volume::new(
        geometry(p),
        VoxelData::from_bytes(p.dtype, &data, vge_volume::Endian::big_if(p.big_endian)),
    )
    .map_err(|e| volume_error(path, Location::File, e))?;
    let volume = finish(path, volume, p)?;
    Ok(Loaded {
        volume,
        format: Format::Raw,
        files: vec![path.to_path_buf()],
        notes,
        region: None,
        series: None,
    })
}

/// Reads numbered slice files (already in numeric order), one z-slice each.
pub(crate) fn read_slices(
    dir: &Path,
    slices: &[PathBuf],
    p: &RawParams,
    opts: &LoadOptions,
) -> Result<Loaded> {
    check_spacing(dir, p)?;
    if u64::try_from(slices.len()).ok() != Some(p.dims[2]) {
        let span = match (slices.first(), slices.last()) {
            (Some(a), Some(b)) => format!(" ({} .. {})", a.display(), b.display()),
            _ => String::new(),
        };
        return Err(Error::file(
            ErrorKind::Header,
            dir,
            format!(
                "--raw-dims gives {} slices but the folder holds {} numbered files{span}",
                p.dims[2],
                slices.len(),
            ),
        ));
    }
    let n = check_dims(dir, Location::File, p.dims, opts.max_voxels)?;
    // check_dims bounds the product of all three dims by usize::MAX / 8.
    let per_slice = n / slices.len() * p.dtype.size();
    data_end(dir, p.offset, per_slice)?;
    let mut data = Vec::with_capacity(n * p.dtype.size());
    let pb = progress::bar(
        slices.len() as u64,
        "slices",
        opts.progress && slices.len() > 200,
    );
    for s in slices {
        data.extend_from_slice(&read_bytes(s, &layout(p.offset), per_slice)?);
        pb.inc(1);
    }
    pb.finish_and_clear();
    let volume = Volume::new(
        geometry(p),
        VoxelData::from_bytes(p.dtype, &data, vge_volume::Endian::big_if(p.big_endian)),
    )
    .map_err(|e| volume_error(dir, Location::File, e))?;
    let volume = finish(dir, volume, p)?;
    Ok(Loaded {
        volume,
        format: Format::RawSlices,
        files: slices.to_vec(),
        notes: vec![format!(
            "{} slice files read in numeric order",
            slices.len()
        )],
        region: None,
        series: None,
    })
}
