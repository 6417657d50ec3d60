//! OME-Zarr: fixtures written by the reference writers (ome-zarr-py 0.4 with blosc, zarr-python
//! v3 sharded with zstd, gzip big-endian floats, a time series, channels; made by
//! scripts/make-zarr-fixtures.py) read equal to the NRRD of the same voxels; vge's own pyramids
//! read back voxel for voxel, level 1 the 2x2x2 mean; regions equal the cut of the whole; and
//! every kind of broken store is a named error, never a panic.

mod common;

use std::fs;
use std::path::{Path, PathBuf};

use serde_json::{Value, json};
use vge_io::zarr::{self, Compression, VolumeSlabs, WriteOptions, ZarrVersion};
use vge_io::{ErrorKind, Existing, Format, LoadOptions, Region};
use vge_volume::{DType, Geometry, Volume, VoxelData};

fn fixture(name: &str) -> PathBuf {
    common::repo_data("zarr").join(name)
}

fn opts() -> LoadOptions {
    common::opts()
}

/// A copy of fixture `name` in a temporary folder, to break.
fn copy(name: &str) -> (tempfile::TempDir, PathBuf) {
    fn walk(from: &Path, to: &Path) {
        fs::create_dir_all(to).unwrap();
        for e in fs::read_dir(from).unwrap() {
            let e = e.unwrap();
            let t = to.join(e.file_name());
            if e.path().is_dir() {
                walk(&e.path(), &t);
            } else {
                fs::copy(e.path(), t).unwrap();
            }
        }
    }
    let d = tempfile::tempdir().unwrap();
    let to = d.path().join(name);
    walk(&fixture(name), &to);
    (d, to)
}

fn close(a: [f64; 3], b: [f64; 3]) -> bool {
    (0..3).all(|i| (a[i] - b[i]).abs() <= 1e-12 * (1.0 + b[i].abs()))
}

/// `zarr` read through `load` (level 0) equals the NRRD `nrrd` in grid and voxels.
fn same_as_nrrd(zarr: &str, nrrd: &str, o: &LoadOptions) -> vge_io::Loaded {
    let got = vge_io::load(&fixture(zarr), o).unwrap();
    let want = vge_io::load(&fixture(nrrd), &opts()).unwrap().volume;
    assert_eq!(got.format, Format::OmeZarr);
    let (g, w) = (got.volume.geometry(), want.geometry());
    assert_eq!(g.dims, w.dims, "{zarr}");
    assert!(
        close(g.spacing, w.spacing),
        "{zarr}: {:?} {:?}",
        g.spacing,
        w.spacing
    );
    assert!(
        close(g.origin, w.origin),
        "{zarr}: {:?} {:?}",
        g.origin,
        w.origin
    );
    assert_eq!(got.volume.data(), want.data(), "{zarr}: the voxels");
    got
}

#[test]
fn ome_zarr_py_04_blosc() {
    let got = same_as_nrrd("v04_blosc.ome.zarr", "v04_blosc.nrrd", &opts());
    assert_eq!(got.series, None);
    assert!(got.notes[0].contains("blosc(zstd)"), "{:?}", got.notes);
    let p = zarr::open(&fixture("v04_blosc.ome.zarr")).unwrap();
    assert_eq!((p.version, p.levels.len()), ("0.4", 2));
    assert_eq!(p.name.as_deref(), Some("v04 blosc"));
    let l1 = &p.levels[1];
    assert_eq!(
        (l1.path.as_str(), l1.dims, l1.chunk),
        ("s1", [10, 8, 6], [10, 8, 6])
    );
    assert!(
        close(l1.spacing, [0.001, 0.0016, 0.004]),
        "{:?}",
        l1.spacing
    );
    assert!(
        close(l1.origin, [0.00325, -0.0046, 0.011]),
        "{:?}",
        l1.origin
    );
    assert_eq!(p.levels[0].chunk, [10, 8, 6]);
}

#[test]
fn zarr_python_05_sharded_zstd() {
    same_as_nrrd("v05_sharded.ome.zarr", "v05_sharded.nrrd", &opts());
    let p = zarr::open(&fixture("v05_sharded.ome.zarr")).unwrap();
    let l0 = &p.levels[0];
    assert_eq!(p.version, "0.5");
    assert_eq!((l0.chunk, l0.shard), ([8, 4, 4], Some([16, 8, 8])));
    assert_eq!(
        (l0.dtype, l0.codecs.as_str()),
        (DType::U16, "sharding(zstd)")
    );
}

#[test]
fn gzip_big_endian_floats_in_millimetres() {
    same_as_nrrd("v04_gzip.ome.zarr", "v04_gzip.nrrd", &opts());
    let l0 = &zarr::open(&fixture("v04_gzip.ome.zarr")).unwrap().levels[0];
    assert_eq!((l0.dtype, l0.codecs.as_str()), (DType::F32, "gzip"));
}

#[test]
fn a_time_series_reads_any_time_point() {
    let o = LoadOptions {
        time: Some(2),
        ..opts()
    };
    let got = same_as_nrrd("v05_tzyx.ome.zarr", "v05_tzyx_t2.nrrd", &o);
    let s = got.series.unwrap();
    assert_eq!((s.times, s.time, s.channels), (3, 2, 1));
    assert_eq!(s.time_step, Some(2.5));
    assert_eq!(s.time_unit.as_deref(), Some("second"));
    let e = vge_io::load(
        &fixture("v05_tzyx.ome.zarr"),
        &LoadOptions {
            time: Some(3),
            ..opts()
        },
    )
    .unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Header);
    assert!(e.path().ends_with("0/zarr.json"), "{e}");
    assert!(e.to_string().contains("the t axis has 3"), "{e}");
}

#[test]
fn channels_read_any_channel() {
    let o = LoadOptions {
        channel: Some(1),
        ..opts()
    };
    let got = same_as_nrrd("v04_czyx.ome.zarr", "v04_czyx_c1.nrrd", &o);
    let s = got.series.unwrap();
    assert_eq!((s.times, s.channels, s.channel), (1, 2, 1));
    let e = zarr::read_level(
        &fixture("v04_blosc.ome.zarr"),
        0,
        &LoadOptions {
            channel: Some(1),
            ..opts()
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("no c axis"), "{e}");
    assert!(e.path().ends_with("s0/.zarray"), "{e}");
}

#[test]
fn a_region_of_a_fixture_is_the_cut_of_the_whole() {
    let path = fixture("v05_sharded.ome.zarr");
    let whole = zarr::read_level(&path, 0, &opts()).unwrap().volume;
    let r = Region {
        lo: [3, 5, 7],
        hi: [19, 16, 99],
    };
    let got = zarr::read_level(
        &path,
        0,
        &LoadOptions {
            region: Some(r),
            ..opts()
        },
    )
    .unwrap();
    let cut = whole.region(r.lo, [19, 16, 12]).unwrap();
    assert_eq!(got.volume.data(), cut.data());
    assert_eq!(got.volume.geometry(), cut.geometry());
    assert_eq!(got.region.unwrap().lo, r.lo);
}

/// A 70x50x33 volume whose voxels vary along every axis, of `dtype`.
fn synthetic(dtype: DType) -> Volume {
    let dims = [70, 50, 33];
    let g = Geometry {
        origin: [-12.5, 3.0, 40.0],
        ..Geometry::new(dims, [0.4, 0.6, 1.5])
    };
    let f = |i: usize| {
        let (x, y, z) = (i % 70, i / 70 % 50, i / 3500);
        ((x * 37 + y * 11 + z * 101 + x * y % 13) % 3001) as f64 * 1.5 - 200.0
    };
    let n = dims.iter().product::<usize>();
    let data = match dtype {
        DType::U16 => VoxelData::U16((0..n).map(|i| (f(i) + 200.0) as u16).collect()),
        DType::F32 => VoxelData::F32((0..n).map(|i| f(i) as f32).collect()),
        DType::I16 => VoxelData::I16((0..n).map(|i| f(i) as i16).collect()),
        _ => unreachable!(),
    };
    let mut v = Volume::new(g, data).unwrap();
    v.meta.units = Some("HU".into());
    v
}

/// The 2x2x2 mean of `v` computed voxel by voxel, independently of the writer.
fn mean_of(v: &Volume) -> Vec<f64> {
    let [nx, ny, nz] = v.dims();
    let h = [nx, ny, nz].map(|d| d.div_ceil(2));
    let mut out = Vec::new();
    for z in 0..h[2] {
        for y in 0..h[1] {
            for x in 0..h[0] {
                let mut vals = Vec::new();
                for (dx, dy, dz) in (0..8).map(|i| (i & 1, i >> 1 & 1, i >> 2)) {
                    let (a, b, c) = (2 * x + dx, 2 * y + dy, 2 * z + dz);
                    if a < nx && b < ny && c < nz {
                        vals.push(v.get(a, b, c));
                    }
                }
                let m = vals.iter().sum::<f64>() / vals.len() as f64;
                out.push(if v.dtype().is_float() {
                    m
                } else {
                    (m + 0.5).floor()
                });
            }
        }
    }
    out
}

fn round_trip(dtype: DType, wo: WriteOptions) {
    let v = synthetic(dtype);
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("v.ome.zarr");
    let p = zarr::write_pyramid(&mut VolumeSlabs::new(&v), &out, &wo, Existing::Refuse).unwrap();
    let what = format!("{dtype} {wo:?}");
    assert!(p.levels.len() >= 3, "{what}");
    assert_eq!(p.levels[0].dims, [70, 50, 33]);
    assert_eq!(p.levels[1].dims, [35, 25, 17]);
    assert_eq!(p.levels[0].shard.is_some(), wo.shard.is_some());
    assert_eq!(p, zarr::open(&out).unwrap());
    let l0 = vge_io::load(&out, &opts()).unwrap();
    assert_eq!(l0.volume.data(), v.data(), "{what}: level 0");
    assert_eq!(l0.volume.geometry(), v.geometry(), "{what}");
    assert_eq!(l0.volume.meta.units.as_deref(), Some("HU"));
    let l1 = zarr::read_level(&out, 1, &opts()).unwrap().volume;
    let want = mean_of(&v);
    let got: Vec<f64> = (0..l1.voxel_count())
        .map(|i| l1.data().get_f64(i))
        .collect();
    if dtype.is_float() {
        let worst = got
            .iter()
            .zip(&want)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-3, "{what}: level 1 off by {worst}");
    } else {
        assert_eq!(got, want, "{what}: level 1");
    }
    // The coarse voxel's centre: level 0's origin plus half a fine voxel.
    let g1 = l1.geometry();
    assert!(close(g1.spacing, [0.8, 1.2, 3.0]), "{:?}", g1.spacing);
    assert!(close(g1.origin, [-12.3, 3.3, 40.75]), "{:?}", g1.origin);
    let r = Region {
        lo: [5, 17, 3],
        hi: [66, 50, 30],
    };
    let part = vge_io::load(
        &out,
        &LoadOptions {
            region: Some(r),
            ..opts()
        },
    )
    .unwrap();
    let cut = v.region(r.lo, r.hi).unwrap();
    assert_eq!(part.volume.data(), cut.data(), "{what}: the region");
    assert_eq!(part.volume.geometry(), cut.geometry());
}

#[test]
fn round_trips_both_versions() {
    round_trip(
        DType::U16,
        WriteOptions {
            progress: false,
            chunk: 16,
            ..WriteOptions::default()
        },
    );
    round_trip(
        DType::F32,
        WriteOptions {
            progress: false,
            version: ZarrVersion::V04,
            chunk: 16,
            ..WriteOptions::default()
        },
    );
    round_trip(
        DType::I16,
        WriteOptions {
            progress: false,
            chunk: 8,
            shard: Some(32),
            compression: Compression::Gzip(1),
            ..WriteOptions::default()
        },
    );
}

#[test]
fn never_replaces_without_being_told_and_leaves_nothing_behind() {
    let v = synthetic(DType::U16);
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("v.ome.zarr");
    fs::create_dir(&out).unwrap();
    fs::write(out.join("precious"), b"x").unwrap();
    let wo = WriteOptions {
        progress: false,
        chunk: 32,
        ..WriteOptions::default()
    };
    let e =
        zarr::write_pyramid(&mut VolumeSlabs::new(&v), &out, &wo, Existing::Refuse).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Exists);
    assert!(out.join("precious").exists());
    zarr::write_pyramid(&mut VolumeSlabs::new(&v), &out, &wo, Existing::Replace).unwrap();
    assert!(!out.join("precious").exists());
    let left: Vec<_> = fs::read_dir(d.path()).unwrap().collect();
    assert_eq!(left.len(), 1, "no temporary folders left");
    // An option vge refuses leaves nothing either.
    let bad = WriteOptions {
        version: ZarrVersion::V04,
        shard: Some(64),
        ..wo
    };
    let other = d.path().join("w.ome.zarr");
    let e =
        zarr::write_pyramid(&mut VolumeSlabs::new(&v), &other, &bad, Existing::Refuse).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Unsupported);
    assert_eq!(fs::read_dir(d.path()).unwrap().count(), 1);
}

#[test]
fn a_pyramid_is_built_from_a_level_read_back() {
    // LevelSlabs: level 1 of a pyramid as the source of another.
    let v = synthetic(DType::U16);
    let d = tempfile::tempdir().unwrap();
    let a = d.path().join("a.ome.zarr");
    let wo = WriteOptions {
        progress: false,
        chunk: 16,
        ..WriteOptions::default()
    };
    zarr::write_pyramid(&mut VolumeSlabs::new(&v), &a, &wo, Existing::Refuse).unwrap();
    let b = d.path().join("b.ome.zarr");
    let mut src = zarr::LevelSlabs::open(&a, 1).unwrap();
    let p = zarr::write_pyramid(&mut src, &b, &wo, Existing::Refuse).unwrap();
    assert_eq!(p.levels[0].dims, [35, 25, 17]);
    let want = zarr::read_level(&a, 2, &opts()).unwrap().volume;
    let got = zarr::read_level(&b, 1, &opts()).unwrap().volume;
    assert_eq!(got.data(), want.data());
}

fn edit_json(file: &Path, f: impl FnOnce(&mut Value)) {
    let mut v: Value = serde_json::from_slice(&fs::read(file).unwrap()).unwrap();
    f(&mut v);
    fs::write(file, serde_json::to_vec(&v).unwrap()).unwrap();
}

fn open_err(path: &Path) -> vge_io::Error {
    zarr::open(path).unwrap_err()
}

#[test]
fn broken_group_metadata_is_named() {
    let (_d, p) = copy("v05_sharded.ome.zarr");
    let group = p.join("zarr.json");
    fs::write(&group, b"{\"zarr_format\": 3, \"attributes\": ").unwrap();
    let e = open_err(&p);
    assert_eq!((e.kind(), e.path()), (ErrorKind::Header, group.as_path()));
    assert!(matches!(e.location(), vge_io::Location::Line(1)), "{e}");
    fs::write(
        &group,
        br#"{"zarr_format": 3, "node_type": "group", "attributes": {}}"#,
    )
    .unwrap();
    assert_eq!(open_err(&p).kind(), ErrorKind::Format);
    // Not an OME-Zarr image: load looks no further than the folder's files.
    assert!(vge_io::load(&p, &opts()).is_err());
    fs::remove_file(&group).unwrap();
    assert!(
        open_err(&p)
            .to_string()
            .contains("neither zarr.json nor .zattrs")
    );

    let (_d, p) = copy("v04_blosc.ome.zarr");
    let attrs = p.join(".zattrs");
    edit_json(&attrs, |v| {
        v["multiscales"][0]["datasets"][1]
            .as_object_mut()
            .unwrap()
            .remove("coordinateTransformations");
    });
    let e = open_err(&p);
    assert!(
        e.to_string()
            .contains("datasets[1].coordinateTransformations is missing"),
        "{e}"
    );
    edit_json(&attrs, |v| {
        v["multiscales"][0]["datasets"][1]["path"] = json!("nowhere")
    });
    edit_json(&attrs, |v| {
        v["multiscales"][0]["datasets"][1]["coordinateTransformations"] =
            json!([{"type": "scale", "scale": [4.0, 1.6, 1.0]}])
    });
    let e = open_err(&p);
    assert!(e.path().ends_with("nowhere/.zarray"), "{e}");
    assert_eq!(e.referrer().map(|r| r.0), Some(attrs.as_path()));
}

#[test]
fn axes_that_disagree_with_the_array_are_named() {
    let (_d, p) = copy("v05_tzyx.ome.zarr");
    edit_json(&p.join("zarr.json"), |v| {
        let m = &mut v["attributes"]["ome"]["multiscales"][0];
        m["axes"].as_array_mut().unwrap().remove(0);
        for d in m["datasets"].as_array_mut().unwrap() {
            for t in d["coordinateTransformations"].as_array_mut().unwrap() {
                let k = t["type"].as_str().unwrap().to_string();
                t[&k].as_array_mut().unwrap().remove(0);
            }
        }
    });
    let e = open_err(&p);
    assert!(e.path().ends_with("0/zarr.json"), "{e}");
    assert!(
        e.to_string()
            .contains("4 dimensions, but multiscales[0].axes has 3"),
        "{e}"
    );

    let (_d, p) = copy("v04_blosc.ome.zarr");
    edit_json(&p.join(".zattrs"), |v| {
        v["multiscales"][0]["axes"] = json!([{"name": "x"}, {"name": "y"}, {"name": "z"}])
    });
    let e = open_err(&p);
    assert_eq!(e.kind(), ErrorKind::Unsupported);
    assert!(e.to_string().contains("\"xyz\""), "{e}");
}

#[test]
fn levels_whose_shapes_disagree_are_named() {
    let (_d, p) = copy("v04_blosc.ome.zarr");
    edit_json(&p.join(".zattrs"), |v| {
        v["multiscales"][0]["datasets"][1]["coordinateTransformations"][0]["scale"] =
            json!([8.0, 1.6, 1.0])
    });
    let e = open_err(&p);
    assert!(e.path().ends_with("s1/.zarray"), "{e}");
    assert!(
        e.to_string().contains("level s1: shape along z is 6"),
        "{e}"
    );

    let (_d, p) = copy("v05_tzyx.ome.zarr");
    edit_json(&p.join("1/zarr.json"), |v| v["shape"][0] = json!(2));
    let e = open_err(&p);
    assert!(
        e.to_string()
            .contains("shape[0] (axis t) is 2, but level 0 has 3"),
        "{e}"
    );
}

#[test]
fn a_missing_chunk_reads_as_the_fill_value() {
    let (_d, p) = copy("v04_gzip.ome.zarr");
    fs::remove_file(p.join("0/0/0/0")).unwrap();
    let got = vge_io::load(&p, &opts()).unwrap();
    let want = vge_io::load(&fixture("v04_gzip.nrrd"), &opts())
        .unwrap()
        .volume;
    // Chunk (0, 0, 0) holds z 0..5, y 0..7, x 0..9: zeros now; the rest is as it was.
    let v = &got.volume;
    assert_eq!(v.get(0, 0, 0), 0.0);
    assert_eq!(v.get(8, 6, 4), 0.0);
    assert_eq!(v.get(9, 0, 0), want.get(9, 0, 0));
    assert_eq!(v.get(19, 15, 11), want.get(19, 15, 11));
    assert!(
        got.notes
            .iter()
            .any(|n| n.contains("1 of the 27 chunk files read are absent")),
        "{:?}",
        got.notes
    );
}

#[test]
fn a_truncated_or_corrupt_chunk_is_named() {
    let (_d, p) = copy("v04_blosc.ome.zarr");
    let chunk = p.join("s0/1/0/1");
    let bytes = fs::read(&chunk).unwrap();
    fs::write(&chunk, &bytes[..bytes.len() / 2]).unwrap();
    let e = vge_io::load(&p, &opts()).unwrap_err();
    assert_eq!(
        (e.kind(), e.path()),
        (ErrorKind::Truncated, chunk.as_path()),
        "{e}"
    );
    assert!(e.to_string().contains("chunk [1, 0, 1]"), "{e}");
    // A region that needs no broken chunk reads.
    let r = Region {
        lo: [0, 0, 0],
        hi: [10, 16, 6],
    };
    vge_io::load(
        &p,
        &LoadOptions {
            region: Some(r),
            ..opts()
        },
    )
    .unwrap();

    let (_d, p) = copy("v05_sharded.ome.zarr");
    let shard = p.join("0/c/0/1/0");
    let mut bytes = fs::read(&shard).unwrap();
    for b in &mut bytes[..16] {
        *b ^= 0x5a;
    }
    fs::write(&shard, &bytes).unwrap();
    let e = vge_io::load(&p, &opts()).unwrap_err();
    assert_eq!(
        (e.kind(), e.path()),
        (ErrorKind::Truncated, shard.as_path()),
        "{e}"
    );
    fs::write(&shard, &bytes[..10]).unwrap();
    let e = vge_io::load(&p, &opts()).unwrap_err();
    assert_eq!(e.path(), shard.as_path(), "{e}");
}

/// A Zarr v3 OME-Zarr group of one zyx level whose array metadata is `array`.
fn v3_group(array: Value) -> (tempfile::TempDir, PathBuf) {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("g.ome.zarr");
    fs::create_dir_all(p.join("0")).unwrap();
    let group = json!({"zarr_format": 3, "node_type": "group", "attributes": {"ome": {
        "version": "0.5", "multiscales": [{
            "axes": [{"name": "z", "type": "space"}, {"name": "y", "type": "space"}, {"name": "x", "type": "space"}],
            "datasets": [{"path": "0", "coordinateTransformations": [{"type": "scale", "scale": [1, 1, 1]}]}]}]}}});
    fs::write(p.join("zarr.json"), group.to_string()).unwrap();
    fs::write(p.join("0/zarr.json"), array.to_string()).unwrap();
    (d, p)
}

fn v3_array(shape: [u64; 3], chunk: [u64; 3], dtype: &str) -> Value {
    json!({"zarr_format": 3, "node_type": "array", "shape": shape, "data_type": dtype,
        "chunk_grid": {"name": "regular", "configuration": {"chunk_shape": chunk}},
        "chunk_key_encoding": {"name": "default", "configuration": {"separator": "/"}},
        "fill_value": 0, "codecs": [{"name": "bytes", "configuration": {"endian": "little"}}]})
}

#[test]
fn chunk_bombs_are_refused_before_allocating() {
    // A huge array: the volume is refused.
    let (_d, p) = v3_group(v3_array([1 << 20; 3], [64; 3], "uint16"));
    let e = vge_io::load(&p, &opts()).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::TooLarge, "{e}");
    assert!(e.path().ends_with("0/zarr.json"));
    // A tiny region of it still reads (chunks of 64^3, all missing: the fill value).
    let r = Region {
        lo: [5, 5, 5],
        hi: [9, 9, 9],
    };
    let got = vge_io::load(
        &p,
        &LoadOptions {
            region: Some(r),
            ..opts()
        },
    )
    .unwrap();
    assert_eq!(got.volume.dims(), [4, 4, 4]);
    assert_eq!(got.volume.range(), (0.0, 0.0));
    // A small array of one enormous chunk: the chunk is refused, whatever the region.
    let (_d, p) = v3_group(v3_array([4, 4, 4], [1 << 20, 1 << 20, 1 << 20], "uint8"));
    let e = vge_io::load(&p, &opts()).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::TooLarge, "{e}");
    assert!(e.to_string().contains("a chunk is decoded whole"), "{e}");
    // A shard indexing too many inner chunks.
    let mut a = v3_array([64, 64, 64], [1 << 20, 1 << 20, 1 << 20], "uint8");
    a["codecs"] = json!([{"name": "sharding_indexed", "configuration": {
        "chunk_shape": [1, 1, 1],
        "codecs": [{"name": "bytes", "configuration": {"endian": "little"}}],
        "index_codecs": [{"name": "bytes", "configuration": {"endian": "little"}}, {"name": "crc32c"}],
        "index_location": "end"}}]);
    let (_d, p) = v3_group(a);
    let e = vge_io::load(&p, &opts()).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::TooLarge, "{e}");
}

#[test]
fn a_voxel_type_vge_lacks_is_named() {
    let (_d, p) = v3_group(v3_array([4, 4, 4], [4, 4, 4], "int64"));
    let e = zarr::open(&p).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Unsupported, "{e}");
    assert!(e.to_string().contains("int64"), "{e}");
    let (_d, p) = v3_group(v3_array([4, 4, 4], [4, 4, 4], "complex64"));
    assert!(
        zarr::open(&p)
            .unwrap_err()
            .to_string()
            .contains("complex64")
    );
}

#[test]
fn an_empty_axis_is_named() {
    let (_d, p) = copy("v05_tzyx.ome.zarr");
    for level in ["0", "1"] {
        edit_json(&p.join(level).join("zarr.json"), |v| {
            v["shape"][0] = json!(0)
        });
    }
    let e = zarr::read_level(&p, 0, &opts()).unwrap_err();
    assert!(e.to_string().contains("has a zero side"), "{e}");
}

#[test]
fn a_level_out_of_range_is_named() {
    let e = zarr::read_level(&fixture("v04_blosc.ome.zarr"), 2, &opts()).unwrap_err();
    assert!(
        e.to_string()
            .contains("level 2 was asked for, but the pyramid has 2"),
        "{e}"
    );
    assert!(e.path().ends_with(".zattrs"));
}

#[test]
fn the_fuzz_seeds_parse() {
    // fuzz/corpus/zarr_meta: the seeds (the fixtures' and vge's own group metadata, and a
    // hand-written one with every axis kind and a multiscale-level transform) parse; the
    // fuzzer's own inputs beside them (hash-named) parse or are errors.
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/corpus/zarr_meta");
    let mut n = 0;
    for e in fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        let seed = name.ends_with("zattrs") || name.ends_with("zarr_json");
        match zarr::parse_multiscales(&fs::read(&p).unwrap(), &p) {
            Ok(m) => assert!(m.datasets.iter().all(|d| d.scale.len() == m.axes.len())),
            Err(e) => assert!(!seed, "{name}: {e}"),
        }
        n += usize::from(seed);
    }
    assert!(n >= 5);
    let p = dir.join("whole_transform_zattrs");
    let m = zarr::parse_multiscales(&fs::read(&p).unwrap(), &p).unwrap();
    assert_eq!(m.axes, "tczyx");
    assert_eq!(m.datasets[0].scale, vec![5.0, 1.0, 2e-6, 800.0, 0.5]);
}

/// A source that records the slabs asked of it.
struct Recording<'a> {
    inner: VolumeSlabs<'a>,
    asked: Vec<(usize, usize)>,
}

impl zarr::Slabs for Recording<'_> {
    fn geometry(&self) -> &Geometry {
        self.inner.geometry()
    }
    fn dtype(&self) -> DType {
        self.inner.dtype()
    }
    fn units(&self) -> Option<&str> {
        self.inner.units()
    }
    fn read_slab(&mut self, z0: usize, z1: usize) -> vge_io::Result<VoxelData> {
        self.asked.push((z0, z1));
        self.inner.read_slab(z0, z1)
    }
}

#[test]
fn the_source_is_read_once_a_slab_at_a_time() {
    let v = synthetic(DType::U16);
    let d = tempfile::tempdir().unwrap();
    for (shard, depth) in [(None, 8), (Some(16), 16)] {
        let mut src = Recording {
            inner: VolumeSlabs::new(&v),
            asked: Vec::new(),
        };
        let wo = WriteOptions {
            progress: false,
            chunk: 8,
            shard,
            ..WriteOptions::default()
        };
        let out = d.path().join(format!("{depth}.ome.zarr"));
        zarr::write_pyramid(&mut src, &out, &wo, Existing::Refuse).unwrap();
        let want: Vec<(usize, usize)> = (0..33)
            .step_by(depth)
            .map(|z| (z, (z + depth).min(33)))
            .collect();
        assert_eq!(
            src.asked, want,
            "each z slice once, in order, {depth} at a time"
        );
    }
}

#[test]
fn a_level_too_large_points_at_one_that_fits() {
    let o = LoadOptions {
        max_voxels: 1000,
        ..opts()
    };
    let e = zarr::read_level(&fixture("v04_blosc.ome.zarr"), 0, &o).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::TooLarge);
    assert!(e.to_string().contains("level 1 (10x8x6) fits"), "{e}");
    zarr::read_level(&fixture("v04_blosc.ome.zarr"), 1, &o).unwrap();
}
