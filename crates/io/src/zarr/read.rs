//! Reading an OME-Zarr pyramid: its levels' metadata ([`open`]) and one level's voxels
//! ([`read_level`]), through `zarrs`.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde_json::Value;
use vge_volume::{DType, Geometry, Volume, VoxelData};
use zarrs::array::{Array, ArrayError, ArrayShardedExt, ArraySubset};
use zarrs::filesystem::FilesystemStore;

use super::meta::{Multiscales, parse_multiscales};
use super::{Level, Pyramid};
use crate::error::{Error, ErrorKind, Location, Result};
use crate::payload::check_dims;
use crate::{Format, LoadOptions, Loaded, RegionRead, Series, clamp_region, volume_error};

/// The largest metadata file read (a multiscales list of thousands of levels is far less).
const MAX_METADATA: u64 = 16 << 20;

/// An opened pyramid: its metadata, parsed, and its arrays, opened (metadata only).
pub(crate) struct Opened {
    pub(crate) pyramid: Pyramid,
    pub(crate) meta: Multiscales,
    /// The group's metadata file (`zarr.json` or `.zattrs`).
    pub(crate) group_file: PathBuf,
    /// Per level: the array and its metadata file (`zarr.json` or `.zarray`).
    pub(crate) arrays: Vec<(Array<FilesystemStore>, PathBuf)>,
}

/// Reads the metadata of the OME-Zarr image at `path` (a folder): every level's shape,
/// spacing, origin, chunking, voxel type and codecs, checked against level 0 (a level whose
/// sides are not level 0's scaled by the ratio of their scales, within a voxel, or whose time
/// or channel axes differ, is an error). No voxel is read.
pub fn open(path: &Path) -> Result<Pyramid> {
    Ok(open_store(path)?.pyramid)
}

/// Whether the folder `dir` holds an OME-Zarr image's group metadata (a `zarr.json` with
/// `ome` attributes, or a `.zattrs` with `multiscales`), for `load`'s folder detection.
pub(crate) fn is_ome_zarr(dir: &Path) -> bool {
    let Ok((file, bytes)) = group_metadata(dir) else {
        return false;
    };
    match parse_multiscales(&bytes, &file) {
        Ok(_) => true,
        // A malformed OME-Zarr is still one: let its reader name what is wrong.
        Err(e) => e.kind() != ErrorKind::Format,
    }
}

/// The group's metadata file, `zarr.json` (Zarr v3) or `.zattrs` (Zarr v2), and its bytes.
fn group_metadata(dir: &Path) -> Result<(PathBuf, Vec<u8>)> {
    let v3 = dir.join("zarr.json");
    let file = if v3.is_file() {
        v3
    } else {
        dir.join(".zattrs")
    };
    if !file.is_file() {
        return Err(Error::file(
            ErrorKind::Format,
            dir,
            "not an OME-Zarr image: the folder has neither zarr.json nor .zattrs",
        ));
    }
    Ok((file.clone(), read_small(&file)?))
}

/// A metadata file's bytes, refusing one larger than [`MAX_METADATA`].
fn read_small(file: &Path) -> Result<Vec<u8>> {
    let f = vge_volume::open_regular(file).map_err(|e| Error::io(file, e))?;
    let mut bytes = Vec::new();
    f.take(MAX_METADATA + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| Error::io(file, e))?;
    if bytes.len() as u64 > MAX_METADATA {
        return Err(Error::file(
            ErrorKind::TooLarge,
            file,
            format!("metadata larger than {MAX_METADATA} bytes"),
        ));
    }
    Ok(bytes)
}

pub(crate) fn open_store(path: &Path) -> Result<Opened> {
    let (group_file, bytes) = group_metadata(path)?;
    let meta = parse_multiscales(&bytes, &group_file)?;
    let store =
        Arc::new(FilesystemStore::new(path).map_err(|e| {
            Error::file(ErrorKind::Io, path, format!("cannot open the store: {e}"))
        })?);
    let rank = meta.axes.len();
    let mut levels: Vec<Level> = Vec::new();
    let mut arrays = Vec::new();
    let mut shape0: Vec<u64> = Vec::new();
    for (i, ds) in meta.datasets.iter().enumerate() {
        let dir = path.join(&ds.path);
        let file = dir.join(if meta.version == "0.5" {
            "zarr.json"
        } else {
            ".zarray"
        });
        let field = format!("multiscales[0].datasets[{i}].path");
        if !file.is_file() {
            return Err(Error::file(
                ErrorKind::Header,
                &file,
                format!("missing: level {i}'s array has no metadata"),
            )
            .via(&group_file, field));
        }
        let array = Array::open(store.clone(), &format!("/{}", ds.path)).map_err(|e| {
            Error::file(ErrorKind::Header, &file, e.to_string()).via(&group_file, &field)
        })?;
        let shape = array.shape().to_vec();
        if shape.len() != rank {
            return Err(Error::file(
                ErrorKind::Header,
                &file,
                format!(
                    "the array has {} dimensions, but multiscales[0].axes has {rank} (\"{}\")",
                    shape.len(),
                    meta.axes
                ),
            ));
        }
        let level = describe(&array, &file, &ds.path, &ds.scale, &ds.translation)?;
        if i == 0 {
            shape0 = shape;
        } else {
            agree(&file, &meta, &levels[0], &shape0, &level, &shape)?;
        }
        levels.push(level);
        arrays.push((array, file));
    }
    let axis = |c: char| meta.axes.find(c);
    let size = |c: char| axis(c).map_or(1, |a| shape0[a] as usize);
    let pyramid = Pyramid {
        levels,
        times: size('t'),
        channels: size('c'),
        time_step: axis('t').map(|a| meta.datasets[0].scale[a]),
        time_unit: meta.time_unit.clone(),
        version: meta.version,
        name: meta.name.clone(),
    };
    Ok(Opened {
        pyramid,
        meta,
        group_file,
        arrays,
    })
}

/// A level's description from its array (whose rank is the axes').
fn describe(
    array: &Array<FilesystemStore>,
    file: &Path,
    path: &str,
    scale: &[f64],
    translation: &[f64],
) -> Result<Level> {
    let bad = |msg: String| Error::file(ErrorKind::Header, file, msg);
    let rank = scale.len();
    let xyz = |v: &[u64]| -> Result<[usize; 3]> {
        let mut out = [0; 3];
        for a in 0..3 {
            out[a] = usize::try_from(v[rank - 1 - a]).map_err(|_| {
                bad(format!(
                    "a side of {} does not fit this machine",
                    v[rank - 1 - a]
                ))
            })?;
        }
        Ok(out)
    };
    let dims = xyz(array.shape())?;
    if array.shape().contains(&0) {
        return Err(bad(format!(
            "the shape {:?} has a zero side",
            array.shape()
        )));
    }
    let grid: Vec<u64> = array
        .chunk_shape(&vec![0; rank])
        .map_err(|e| bad(e.to_string()))?
        .iter()
        .map(|c| c.get())
        .collect();
    let (chunk, shard) = match array.subchunk_shape() {
        Some(inner) => {
            let inner: Vec<u64> = inner.iter().map(|c| c.get()).collect();
            (xyz(&inner)?, Some(xyz(&grid)?))
        }
        None => (xyz(&grid)?, None),
    };
    let dt = array.data_type();
    let dtype = dtype_of(dt).ok_or_else(|| {
        Error::file(
            ErrorKind::Unsupported,
            file,
            format!(
                "the voxel type {dt} is not one vge holds (uint8, int8, uint16, int16, uint32, \
                 int32, float32, float64)"
            ),
        )
    })?;
    let rev = |v: &[f64]| [v[rank - 1], v[rank - 2], v[rank - 3]];
    Ok(Level {
        path: path.to_string(),
        dims,
        spacing: rev(scale),
        origin: rev(translation),
        chunk,
        shard,
        dtype,
        codecs: codecs(&serde_json::to_value(array.metadata()).unwrap_or(Value::Null)),
    })
}

/// vge's voxel type for a Zarr data type (any byte order: `zarrs` decodes to native).
fn dtype_of(dt: &zarrs::array::DataType) -> Option<DType> {
    use zarrs::array::data_type as d;
    Some(if dt.is::<d::UInt8DataType>() {
        DType::U8
    } else if dt.is::<d::Int8DataType>() {
        DType::I8
    } else if dt.is::<d::UInt16DataType>() {
        DType::U16
    } else if dt.is::<d::Int16DataType>() {
        DType::I16
    } else if dt.is::<d::UInt32DataType>() {
        DType::U32
    } else if dt.is::<d::Int32DataType>() {
        DType::I32
    } else if dt.is::<d::Float32DataType>() {
        DType::F32
    } else if dt.is::<d::Float64DataType>() {
        DType::F64
    } else {
        return None;
    })
}

/// A short summary of an array's codecs from its metadata: `blosc(zstd)`, `gzip`,
/// `sharding(zstd)`, `raw` (the `bytes` codec, which only orders bytes, is left out).
fn codecs(meta: &Value) -> String {
    fn name(c: &Value) -> Option<String> {
        let id = c.get("id").or_else(|| c.get("name"))?.as_str()?;
        let conf = c.get("configuration").unwrap_or(c);
        Some(match id {
            "bytes" | "crc32c" => return None,
            "blosc" => format!(
                "blosc({})",
                conf.get("cname").and_then(Value::as_str).unwrap_or("?")
            ),
            "sharding_indexed" => format!(
                "sharding({})",
                list(conf.get("codecs").unwrap_or(&Value::Null))
            ),
            other => other.to_string(),
        })
    }
    fn list(v: &Value) -> String {
        let names: Vec<String> = v
            .as_array()
            .map(|a| a.iter().filter_map(name).collect())
            .unwrap_or_default();
        if names.is_empty() {
            "raw".into()
        } else {
            names.join("+")
        }
    }
    if let Some(c) = meta.get("codecs") {
        return list(c);
    }
    let filters = meta.get("filters").cloned().unwrap_or(Value::Null);
    let mut all: Vec<Value> = filters.as_array().cloned().unwrap_or_default();
    if let Some(c) = meta.get("compressor").filter(|c| !c.is_null()) {
        all.push(c.clone());
    }
    list(&Value::Array(all))
}

/// Checks level `level` (shape `shape`) against level 0: the same time and channel axes, and
/// sides that are level 0's scaled by the ratio of the spacings, within one voxel.
fn agree(
    file: &Path,
    meta: &Multiscales,
    level0: &Level,
    shape0: &[u64],
    level: &Level,
    shape: &[u64],
) -> Result<()> {
    for (a, name) in meta.axes.chars().enumerate().take(meta.axes.len() - 3) {
        if shape[a] != shape0[a] {
            return Err(Error::file(
                ErrorKind::Header,
                file,
                format!(
                    "level {}: shape[{a}] (axis {name}) is {}, but level 0 has {}",
                    level.path, shape[a], shape0[a]
                ),
            ));
        }
    }
    for a in 0..3 {
        let expected = level0.dims[a] as f64 * level0.spacing[a] / level.spacing[a];
        if (level.dims[a] as f64 - expected).abs() > 1.0 + 1e-9 {
            let axis = ["x", "y", "z"][a];
            return Err(Error::file(
                ErrorKind::Header,
                file,
                format!(
                    "level {}: shape along {axis} is {}, but level 0's {} voxels at the scales \
                     of the two levels (coordinateTransformations) make {expected:.2}",
                    level.path, level.dims[a], level0.dims[a]
                ),
            ));
        }
    }
    Ok(())
}

/// Reads level `level` of the OME-Zarr image at `path`: one time point and channel
/// ([`LoadOptions::time`], [`LoadOptions::channel`]), only the chunks that
/// [`LoadOptions::region`] (in the level's voxels) needs, refusing more voxels than
/// [`LoadOptions::max_voxels`] and chunks larger than it before anything is allocated.
pub fn read_level(path: &Path, level: usize, opts: &LoadOptions) -> Result<Loaded> {
    let o = open_store(path)?;
    let n = o.pyramid.levels.len();
    let Some(lv) = o.pyramid.levels.get(level) else {
        return Err(Error::file(
            ErrorKind::Header,
            &o.group_file,
            format!(
                "level {level} was asked for, but the pyramid has {n} (levels 0..{})",
                n - 1
            ),
        ));
    };
    let (array, file) = &o.arrays[level];
    let axes = o.meta.axes;
    let mut picks = [(0usize, 't'), (0, 'c')];
    for (pick, (asked, count, what)) in picks.iter_mut().zip([
        (opts.time, o.pyramid.times, "time point"),
        (opts.channel, o.pyramid.channels, "channel"),
    ]) {
        let i = asked.unwrap_or(0);
        if i >= count {
            let has = if axes.contains(pick.1) {
                format!("the {} axis has {count} ({what}s 0..{})", pick.1, count - 1)
            } else {
                format!("the array has no {} axis (its axes are {axes})", pick.1)
            };
            return Err(Error::file(
                ErrorKind::Header,
                file,
                format!("{what} {i} was asked for, but {has}"),
            ));
        }
        pick.0 = i;
    }
    let whole = lv.geometry();
    let region = match &opts.region {
        Some(r) => clamp_region(path, r, lv.dims)?,
        None => crate::Region {
            lo: [0; 3],
            hi: lv.dims,
        },
    };
    let dims = [0, 1, 2].map(|a| region.hi[a] - region.lo[a]);
    check_dims(
        file,
        Location::File,
        dims.map(|d| d as u64),
        opts.max_voxels,
    )
    .map_err(|e| coarser_hint(e, &o.pyramid, level, opts.max_voxels))?;
    check_chunks(file, array, opts.max_voxels)?;
    let ranges: Vec<std::ops::Range<u64>> = axes
        .chars()
        .map(|c| {
            let (lo, hi) = match c {
                't' => (picks[0].0, picks[0].0 + 1),
                'c' => (picks[1].0, picks[1].0 + 1),
                _ => {
                    let a = 2 - "zyx".find(c).unwrap_or(0);
                    (region.lo[a], region.hi[a])
                }
            };
            lo as u64..hi as u64
        })
        .collect();
    let subset = ArraySubset::new_with_ranges(&ranges);
    let data =
        fetch(array, &subset, lv.dtype).map_err(|e| chunk_error(path, file, array, &subset, e))?;
    let mut notes = vec![format!(
        "OME-Zarr {} level {level} of {n} (\"{}\", {}x{}x{}), {}",
        o.pyramid.version, lv.path, lv.dims[0], lv.dims[1], lv.dims[2], lv.codecs
    )];
    if let Some(note) = missing_chunks(path, array, &subset) {
        notes.push(note);
    }
    let geometry = Geometry {
        dims,
        origin: whole.index_to_world(region.lo.map(|v| v as f64)),
        ..whole.clone()
    };
    let mut volume =
        Volume::new(geometry, data).map_err(|e| volume_error(file, Location::File, e))?;
    volume.meta.units = o.meta.units.clone();
    let series = (o.pyramid.times > 1 || o.pyramid.channels > 1).then(|| Series {
        times: o.pyramid.times,
        time: picks[0].0,
        time_step: o.pyramid.time_step,
        time_unit: o.pyramid.time_unit.clone(),
        channels: o.pyramid.channels,
        channel: picks[1].0,
    });
    Ok(Loaded {
        volume,
        format: Format::OmeZarr,
        files: vec![path.to_path_buf()],
        notes,
        region: opts.region.map(|_| RegionRead {
            whole,
            lo: region.lo,
        }),
        series,
    })
}

/// A level too large to read: says which coarser level would fit, when one does.
fn coarser_hint(e: Error, p: &Pyramid, level: usize, max_voxels: u64) -> Error {
    let fits = p.levels.iter().enumerate().skip(level + 1).find(|(_, l)| {
        l.dims
            .iter()
            .try_fold(1u64, |a, &d| a.checked_mul(d as u64))
            .is_some_and(|n| n <= max_voxels)
    });
    match fits {
        Some((k, l)) if e.kind() == ErrorKind::TooLarge => Error::new(
            e.kind(),
            e.path(),
            e.location().clone(),
            format!(
                "{}; level {k} ({}x{}x{}) fits, or read a region",
                e.message(),
                l.dims[0],
                l.dims[1],
                l.dims[2]
            ),
        ),
        _ => e,
    }
}

/// Refuses an array whose chunks (inner chunks when sharded) hold more voxels than
/// `max_voxels`, or whose shards index more inner chunks than that: a chunk is decoded whole,
/// and a shard's index is read whole, whatever the region.
fn check_chunks(file: &Path, array: &Array<FilesystemStore>, max_voxels: u64) -> Result<()> {
    let rank = array.dimensionality();
    let grid: Vec<u64> = array
        .chunk_shape(&vec![0; rank])
        .map_err(|e| Error::file(ErrorKind::Header, file, e.to_string()))?
        .iter()
        .map(|c| c.get())
        .collect();
    let inner: Vec<u64> = array
        .subchunk_shape()
        .map_or_else(|| grid.clone(), |s| s.iter().map(|c| c.get()).collect());
    let product = |v: &[u64]| v.iter().try_fold(1u64, |a, &d| a.checked_mul(d));
    let chunk = product(&inner).filter(|&n| n <= max_voxels);
    let index = grid
        .iter()
        .zip(&inner)
        .map(|(g, i)| g.div_ceil(*i))
        .try_fold(1u64, |a, d| a.checked_mul(d))
        .filter(|&n| n <= max_voxels);
    if chunk.is_none() || index.is_none() {
        return Err(Error::file(
            ErrorKind::TooLarge,
            file,
            format!(
                "chunks of {inner:?} voxels (in shards of {grid:?}) are more than the limit of \
                 {max_voxels} voxels (raise it with --max-voxels): a chunk is decoded whole"
            ),
        ));
    }
    Ok(())
}

/// The voxels of `subset` as vge's type.
pub(crate) fn fetch(
    array: &Array<FilesystemStore>,
    subset: &ArraySubset,
    dtype: DType,
) -> std::result::Result<VoxelData, ArrayError> {
    Ok(match dtype {
        DType::U8 => VoxelData::from(array.retrieve_array_subset::<Vec<u8>>(subset)?),
        DType::I8 => VoxelData::from(array.retrieve_array_subset::<Vec<i8>>(subset)?),
        DType::U16 => VoxelData::from(array.retrieve_array_subset::<Vec<u16>>(subset)?),
        DType::I16 => VoxelData::from(array.retrieve_array_subset::<Vec<i16>>(subset)?),
        DType::U32 => VoxelData::from(array.retrieve_array_subset::<Vec<u32>>(subset)?),
        DType::I32 => VoxelData::from(array.retrieve_array_subset::<Vec<i32>>(subset)?),
        DType::F32 => VoxelData::from(array.retrieve_array_subset::<Vec<f32>>(subset)?),
        DType::F64 => VoxelData::from(array.retrieve_array_subset::<Vec<f64>>(subset)?),
    })
}

/// The chunks (shards when sharded) of `subset`, by their indices and store files.
fn chunk_files(
    root: &Path,
    array: &Array<FilesystemStore>,
    subset: &ArraySubset,
) -> Vec<(Vec<u64>, PathBuf)> {
    let Ok(Some(chunks)) = array.chunks_in_array_subset(subset) else {
        return Vec::new();
    };
    chunks
        .indices()
        .into_iter()
        .map(|idx| {
            let idx: Vec<u64> = idx.to_vec();
            let key = array.chunk_key(&idx);
            (idx, root.join(key.as_str()))
        })
        .collect()
}

/// A note when chunks of `subset` have no file: Zarr reads them as the fill value.
fn missing_chunks(
    root: &Path,
    array: &Array<FilesystemStore>,
    subset: &ArraySubset,
) -> Option<String> {
    let files = chunk_files(root, array, subset);
    let missing = files.iter().filter(|(_, f)| !f.exists()).count();
    (missing > 0).then(|| {
        format!(
            "{missing} of the {} chunk files read are absent: Zarr reads them as the fill value",
            files.len()
        )
    })
}

/// An error reading `subset`, naming the chunk file that fails when one does (each chunk of
/// the subset is read alone until one fails), else the array's metadata file.
fn chunk_error(
    root: &Path,
    file: &Path,
    array: &Array<FilesystemStore>,
    subset: &ArraySubset,
    e: ArrayError,
) -> Error {
    let kind = |e: &ArrayError| match e {
        ArrayError::StorageError(zarrs::storage::StorageError::IOError(_)) => ErrorKind::Io,
        _ => ErrorKind::Truncated,
    };
    for (idx, chunk_file) in chunk_files(root, array, subset) {
        let Ok(origin) = array.chunk_origin(&idx) else {
            continue;
        };
        let Ok(shape) = array.chunk_shape(&idx) else {
            continue;
        };
        // The part of the chunk the subset needs, in the chunk's own coordinates.
        let ranges: Vec<std::ops::Range<u64>> = (0..origin.len())
            .map(|a| {
                let lo = subset.start()[a].max(origin[a]);
                let hi = (subset.start()[a] + subset.shape()[a]).min(origin[a] + shape[a].get());
                lo - origin[a]..hi.max(lo) - origin[a]
            })
            .collect();
        let part = ArraySubset::new_with_ranges(&ranges);
        if let Err(ce) = array.retrieve_chunk_subset::<zarrs::array::ArrayBytes>(&idx, &part) {
            return Error::file(
                kind(&ce),
                &chunk_file,
                format!("chunk {idx:?} is truncated or corrupt: {ce}"),
            )
            .via(file, "chunk");
        }
    }
    Error::file(kind(&e), file, format!("reading the voxels: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codec_summaries() {
        let v2 =
            serde_json::json!({"compressor": {"id": "blosc", "cname": "lz4"}, "filters": null});
        assert_eq!(codecs(&v2), "blosc(lz4)");
        let v2 = serde_json::json!({"compressor": null, "filters": [{"id": "delta"}]});
        assert_eq!(codecs(&v2), "delta");
        let v3 = serde_json::json!({"codecs": [{"name": "sharding_indexed", "configuration": {
            "codecs": [{"name": "bytes"}, {"name": "zstd"}],
            "index_codecs": [{"name": "bytes"}, {"name": "crc32c"}]}}]});
        assert_eq!(codecs(&v3), "sharding(zstd)");
        assert_eq!(
            codecs(&serde_json::json!({"codecs": [{"name": "bytes"}]})),
            "raw"
        );
    }
}
