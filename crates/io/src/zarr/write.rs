//! Writing an OME-Zarr pyramid slab by slab ([`write_pyramid`]), atomically: everything goes
//! into a folder beside the target, renamed into place at the end.

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde_json::{Value, json};
use vge_volume::{DType, Geometry, IDENTITY, VoxelData};
use zarrs::array::{Array, ArrayBuilder, ArrayError, ArrayMetadata, ArraySubset, FillValue};
use zarrs::filesystem::FilesystemStore;

use super::read::{fetch, open};
use super::slabs::halve;
use super::{Compression, Pyramid, Slabs, WriteOptions, ZarrVersion};
use crate::error::{Error, ErrorKind, Result};
use crate::write::Existing;

/// Writes `source` as an OME-Zarr pyramid at `out` (a folder): level 0 read from `source`
/// slab by slab (a chunk's or a shard's z slices at a time), each next level the 2x2x2 mean of
/// the one before, read back from the store a slab at a time, so that memory holds a few slabs
/// whatever the volume's size. The metadata gives every level its `scale` (the spacing times
/// 2^k) and `translation` (the centre of its first voxel), in millimetres, axes z, y, x.
///
/// Everything is written into a folder beside `out` and renamed into place at the end: an
/// error leaves nothing behind, and an existing `out` is replaced only then, and only with
/// [`Existing::Replace`]. Returns the pyramid written, as [`super::open`] reads it.
pub fn write_pyramid(
    source: &mut dyn Slabs,
    out: &Path,
    opts: &WriteOptions,
    existing: Existing,
) -> Result<Pyramid> {
    check_options(out, opts, source.geometry())?;
    if existing == Existing::Refuse && (out.exists() || out.is_symlink()) {
        return Err(Error::file(
            ErrorKind::Exists,
            out,
            "exists already; vge does not overwrite files without --force",
        ));
    }
    let tmp = temp_dir(out)?;
    if let Err(e) = build(source, &tmp, opts) {
        let _ = fs::remove_dir_all(&tmp);
        return Err(e);
    }
    put_in_place(&tmp, out)?;
    open(out)
}

fn check_options(out: &Path, opts: &WriteOptions, g: &Geometry) -> Result<()> {
    let refuse = |msg: String| Err(Error::file(ErrorKind::Unsupported, out, msg));
    if opts.chunk == 0 {
        return refuse("a chunk side of 0 voxels".into());
    }
    if opts.levels == Some(0) {
        return refuse("a pyramid of 0 levels".into());
    }
    if let Some(s) = opts.shard {
        if opts.version != ZarrVersion::V05 {
            return refuse("sharding needs OME-Zarr 0.5 (Zarr v3)".into());
        }
        if s == 0 || s % opts.chunk != 0 {
            return refuse(format!(
                "a shard side of {s} voxels is not a multiple of the chunk side {}",
                opts.chunk
            ));
        }
    }
    let level = match opts.compression {
        Compression::Zstd(l) => !(1..=22).contains(&l),
        Compression::Gzip(l) => l > 9,
    };
    if level {
        return refuse(format!("{:?}: no such compression level", opts.compression));
    }
    let axis_aligned =
        (0..3).all(|r| (0..3).all(|c| (g.direction[r][c] - IDENTITY[r][c]).abs() < 1e-9));
    if !axis_aligned {
        return refuse(
            "the volume is not axis-aligned (its direction is not the identity), and OME-Zarr \
             has no direction cosines: resample it first"
                .into(),
        );
    }
    g.validate()
        .map_err(|e| Error::file(ErrorKind::Header, out, e.to_string()))
}

/// A new, empty folder beside `out` for the pyramid being written.
fn temp_dir(out: &Path) -> Result<PathBuf> {
    let dir = match out.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = out.file_name().unwrap_or_default().to_string_lossy();
    for i in 0..1000u32 {
        let p = dir.join(format!(".{name}.{}.{i}.tmp", std::process::id()));
        match fs::create_dir(&p) {
            Ok(()) => return Ok(p),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(Error::io(&p, e)),
        }
    }
    Err(Error::file(
        ErrorKind::Io,
        out,
        "could not create a temporary folder beside it",
    ))
}

/// Renames the finished `tmp` to `out`; an `out` already there is moved aside first and
/// removed once the new one is in place (and put back if that fails).
fn put_in_place(tmp: &Path, out: &Path) -> Result<()> {
    let old = (out.exists() || out.is_symlink()).then(|| tmp.with_extension("old"));
    if let Some(old) = &old {
        fs::rename(out, old).map_err(|e| {
            let _ = fs::remove_dir_all(tmp);
            Error::io(out, e)
        })?;
    }
    if let Err(e) = fs::rename(tmp, out) {
        if let Some(old) = &old {
            let _ = fs::rename(old, out);
        }
        let _ = fs::remove_dir_all(tmp);
        return Err(Error::io(out, e));
    }
    if let Some(old) = old {
        let gone = if old.is_dir() && !old.is_symlink() {
            fs::remove_dir_all(&old)
        } else {
            fs::remove_file(&old)
        };
        gone.map_err(|e| Error::io(&old, e))?;
    }
    Ok(())
}

/// The sides of every level: halved (rounding up) from `dims` while the smallest side exceeds
/// `chunk`, then on to 3 levels unless every side is 1 voxel; or `asked` levels, as many of
/// them as there are before every side is 1 voxel.
pub(crate) fn level_dims(dims: [usize; 3], chunk: usize, asked: Option<usize>) -> Vec<[usize; 3]> {
    let mut all = vec![dims];
    let last = |all: &Vec<[usize; 3]>| all[all.len() - 1];
    let halved = |d: [usize; 3]| d.map(|s| s.div_ceil(2));
    let ones = |d: [usize; 3]| d.iter().all(|&s| s == 1);
    match asked {
        Some(n) => {
            while all.len() < n && !ones(last(&all)) {
                all.push(halved(last(&all)));
            }
        }
        None => {
            while last(&all).iter().min().is_some_and(|&m| m > chunk) {
                all.push(halved(last(&all)));
            }
            while all.len() < 3 && !ones(last(&all)) {
                all.push(halved(last(&all)));
            }
        }
    }
    all
}

/// One level's layout: sides, chunk and shard (x, y, z).
struct Layout {
    dims: [usize; 3],
    chunk: [usize; 3],
    shard: Option<[usize; 3]>,
}

impl Layout {
    fn new(dims: [usize; 3], opts: &WriteOptions) -> Layout {
        let chunk = dims.map(|d| d.min(opts.chunk));
        let shard = opts.shard.map(|s| {
            let mut out = [0; 3];
            for a in 0..3 {
                out[a] = s.min(dims[a].next_multiple_of(chunk[a]));
            }
            out
        });
        Layout { dims, chunk, shard }
    }

    /// The z slices written at a time: a shard's (never part of one) or a chunk's.
    fn depth(&self) -> usize {
        self.shard.unwrap_or(self.chunk)[2]
    }
}

fn build(source: &mut dyn Slabs, dir: &Path, opts: &WriteOptions) -> Result<()> {
    let g = source.geometry().clone();
    let dtype = source.dtype();
    let units = source.units().map(str::to_string);
    let store = Arc::new(
        FilesystemStore::new(dir)
            .map_err(|e| Error::file(ErrorKind::Io, dir, format!("cannot open the store: {e}")))?,
    );
    let layouts: Vec<Layout> = level_dims(g.dims, opts.chunk, opts.levels)
        .into_iter()
        .map(|d| Layout::new(d, opts))
        .collect();
    let slabs: u64 = layouts
        .iter()
        .map(|l| l.dims[2].div_ceil(l.depth()) as u64)
        .sum();
    let pb = crate::progress::bar(slabs, "ome-zarr", opts.progress);
    let mut prev: Option<(Array<FilesystemStore>, [usize; 3])> = None;
    for (k, l) in layouts.iter().enumerate() {
        let array = create_array(&store, dir, k, l, dtype, opts)?;
        let [nx, ny, nz] = l.dims;
        let at = |e: ArrayError| Error::file(ErrorKind::Io, dir.join(k.to_string()), e.to_string());
        for z0 in (0..nz).step_by(l.depth()) {
            let z1 = (z0 + l.depth()).min(nz);
            let data = match &prev {
                None => {
                    let data = source.read_slab(z0, z1)?;
                    if data.dtype() != dtype || data.len() != nx * ny * (z1 - z0) {
                        return Err(Error::file(
                            ErrorKind::Header,
                            dir,
                            format!(
                                "the source gave {} {} voxels for z slices {z0}..{z1} of {nx}x{ny}, \
                                 not {} {dtype}",
                                data.len(),
                                data.dtype(),
                                nx * ny * (z1 - z0)
                            ),
                        ));
                    }
                    data
                }
                Some((p, [px, py, pz])) => {
                    let (s0, s1) = (2 * z0 as u64, (2 * z1).min(*pz) as u64);
                    let subset =
                        ArraySubset::new_with_ranges(&[s0..s1, 0..*py as u64, 0..*px as u64]);
                    let src = fetch(p, &subset, dtype).map_err(at)?;
                    halve(&src, [*px, *py, (s1 - s0) as usize])
                }
            };
            let subset =
                ArraySubset::new_with_ranges(&[z0 as u64..z1 as u64, 0..ny as u64, 0..nx as u64]);
            store_subset(&array, &subset, data).map_err(at)?;
            pb.inc(1);
        }
        prev = Some((array, l.dims));
    }
    pb.finish_and_clear();
    write_group(dir, &g, layouts.len(), units.as_deref(), opts.version)
}

fn create_array(
    store: &Arc<FilesystemStore>,
    dir: &Path,
    k: usize,
    l: &Layout,
    dtype: DType,
    opts: &WriteOptions,
) -> Result<Array<FilesystemStore>> {
    let zyx = |v: [usize; 3]| vec![v[2] as u64, v[1] as u64, v[0] as u64];
    let path = format!("/{k}");
    let err = |e: String| Error::file(ErrorKind::Io, dir.join(k.to_string()), e);
    let array = match opts.version {
        ZarrVersion::V05 => {
            use zarrs::array::codec::{GzipCodec, ZstdCodec};
            use zarrs::array::data_type as d;
            let data_type = match dtype {
                DType::U8 => d::uint8(),
                DType::I8 => d::int8(),
                DType::U16 => d::uint16(),
                DType::I16 => d::int16(),
                DType::U32 => d::uint32(),
                DType::I32 => d::int32(),
                DType::F32 => d::float32(),
                DType::F64 => d::float64(),
            };
            let codec: Arc<dyn zarrs::array::BytesToBytesCodecTraits> = match opts.compression {
                Compression::Zstd(level) => Arc::new(ZstdCodec::new(level, false)),
                Compression::Gzip(level) => {
                    Arc::new(GzipCodec::new(level).map_err(|e| err(e.to_string()))?)
                }
            };
            let grid = zyx(l.shard.unwrap_or(l.chunk));
            let mut b = ArrayBuilder::new(
                zyx(l.dims),
                grid,
                data_type,
                FillValue::from(vec![0u8; dtype.size()]),
            );
            b.bytes_to_bytes_codecs(vec![codec])
                .dimension_names(Some(["z", "y", "x"]));
            if l.shard.is_some() {
                b.subchunk_shape(zyx(l.chunk));
            }
            b.build(store.clone(), &path)
                .map_err(|e| err(e.to_string()))?
        }
        ZarrVersion::V04 => {
            let compressor = match opts.compression {
                Compression::Zstd(level) => json!({"id": "zstd", "level": level}),
                Compression::Gzip(level) => json!({"id": "gzip", "level": level}),
            };
            let meta = json!({
                "zarr_format": 2,
                "shape": zyx(l.dims),
                "chunks": zyx(l.chunk),
                "dtype": v2_dtype(dtype),
                "compressor": compressor,
                "fill_value": if dtype.is_float() { json!(0.0) } else { json!(0) },
                "order": "C",
                "filters": null,
                "dimension_separator": "/",
            });
            let meta = serde_json::from_value(meta).map_err(|e| err(e.to_string()))?;
            Array::new_with_metadata(store.clone(), &path, ArrayMetadata::V2(meta))
                .map_err(|e| err(e.to_string()))?
        }
    };
    array.store_metadata().map_err(|e| err(e.to_string()))?;
    Ok(array)
}

/// The numpy type string of a Zarr v2 `dtype` (little-endian).
fn v2_dtype(dtype: DType) -> &'static str {
    match dtype {
        DType::U8 => "|u1",
        DType::I8 => "|i1",
        DType::U16 => "<u2",
        DType::I16 => "<i2",
        DType::U32 => "<u4",
        DType::I32 => "<i4",
        DType::F32 => "<f4",
        DType::F64 => "<f8",
    }
}

fn store_subset(
    array: &Array<FilesystemStore>,
    subset: &ArraySubset,
    data: VoxelData,
) -> std::result::Result<(), ArrayError> {
    match data {
        VoxelData::U8(v) => array.store_array_subset(subset, v),
        VoxelData::I8(v) => array.store_array_subset(subset, v),
        VoxelData::U16(v) => array.store_array_subset(subset, v),
        VoxelData::I16(v) => array.store_array_subset(subset, v),
        VoxelData::U32(v) => array.store_array_subset(subset, v),
        VoxelData::I32(v) => array.store_array_subset(subset, v),
        VoxelData::F32(v) => array.store_array_subset(subset, v),
        VoxelData::F64(v) => array.store_array_subset(subset, v),
    }
}

/// The `multiscales` list: axes z, y, x in millimetres; level k's scale the spacing times
/// 2^k and its translation the centre of its first voxel, which covers 2^k voxels of level 0.
pub(crate) fn multiscales(g: &Geometry, levels: usize, version: ZarrVersion) -> Value {
    let axes: Vec<Value> = ["z", "y", "x"]
        .iter()
        .map(|n| json!({"name": n, "type": "space", "unit": "millimeter"}))
        .collect();
    let datasets: Vec<Value> = (0..levels)
        .map(|k| {
            let f = f64::from(1u32 << k.min(31));
            let zyx = |a: [f64; 3]| vec![a[2], a[1], a[0]];
            let scale = zyx(g.spacing.map(|s| s * f));
            let translation = zyx([0, 1, 2].map(|a| g.origin[a] + (f - 1.0) / 2.0 * g.spacing[a]));
            json!({"path": k.to_string(), "coordinateTransformations": [
                {"type": "scale", "scale": scale},
                {"type": "translation", "translation": translation},
            ]})
        })
        .collect();
    let mut m = json!({
        "axes": axes,
        "datasets": datasets,
        "type": "mean",
        "metadata": {"method": "vge: 2x2x2 mean (an odd side's last voxel averages what exists)"},
    });
    if version == ZarrVersion::V04 {
        m["version"] = json!("0.4");
    }
    json!([m])
}

fn write_group(
    dir: &Path,
    g: &Geometry,
    levels: usize,
    units: Option<&str>,
    version: ZarrVersion,
) -> Result<()> {
    let ms = multiscales(g, levels, version);
    let mut attrs = serde_json::Map::new();
    match version {
        ZarrVersion::V05 => {
            attrs.insert("ome".into(), json!({"version": "0.5", "multiscales": ms}));
        }
        ZarrVersion::V04 => {
            attrs.insert("multiscales".into(), ms);
        }
    }
    if let Some(u) = units {
        attrs.insert("vge".into(), json!({"units": u}));
    }
    let files: Vec<(&str, Value)> = match version {
        ZarrVersion::V05 => vec![(
            "zarr.json",
            json!({"zarr_format": 3, "node_type": "group", "attributes": attrs}),
        )],
        ZarrVersion::V04 => vec![
            (".zgroup", json!({"zarr_format": 2})),
            (".zattrs", Value::Object(attrs)),
        ],
    };
    for (name, v) in files {
        let p = dir.join(name);
        let text = serde_json::to_vec_pretty(&v).expect("JSON values serialise");
        fs::write(&p, text).map_err(|e| Error::io(&p, e))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn level_counts() {
        // The smallest side is within a chunk at once: on to 3 levels.
        assert_eq!(
            level_dims([70, 50, 33], 64, None),
            vec![[70, 50, 33], [35, 25, 17], [18, 13, 9]]
        );
        // Halve while the smallest side exceeds the chunk.
        assert_eq!(level_dims([512, 512, 300], 64, None).len(), 4);
        // A tiny volume stops at 1 voxel sides.
        assert_eq!(level_dims([2, 1, 1], 64, None), vec![[2, 1, 1], [1, 1, 1]]);
        assert_eq!(level_dims([1, 1, 1], 64, None), vec![[1, 1, 1]]);
        assert_eq!(level_dims([9, 9, 9], 4, Some(2)).len(), 2);
        assert_eq!(level_dims([4, 4, 4], 4, Some(9)).len(), 3);
    }

    #[test]
    fn coarse_voxels_are_centred() {
        let g = Geometry {
            origin: [10.0, 20.0, 30.0],
            ..Geometry::new([8, 8, 8], [0.5, 1.0, 2.0])
        };
        let m = multiscales(&g, 2, ZarrVersion::V05);
        let t = &m[0]["datasets"][1]["coordinateTransformations"];
        assert_eq!(t[0]["scale"], json!([4.0, 2.0, 1.0]));
        assert_eq!(t[1]["translation"], json!([31.0, 20.5, 10.25]));
    }
}
