//! Writes the OME-Zarr pyramids that scripts/check-zarr-readers.py opens with the reference
//! readers (zarr-python, ome-zarr-py): a 70x50x33 volume as 0.5 sharded u16, 0.5 plain i16 with
//! gzip, and 0.4 f32, beside a raw NRRD of each source's voxels.
//!
//!     cargo run -p vge-io --example zarr_pyramids -- OUT_DIR

use std::path::PathBuf;

use vge_io::zarr::{self, Compression, VolumeSlabs, WriteOptions, ZarrVersion};
use vge_io::{Existing, NrrdStream};
use vge_volume::{DType, Geometry, Volume, VoxelData};

fn volume(dtype: DType) -> Volume {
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
        DType::I16 => VoxelData::I16((0..n).map(|i| f(i) as i16).collect()),
        _ => VoxelData::F32((0..n).map(|i| f(i) as f32 * 0.37).collect()),
    };
    Volume::new(g, data).expect("a valid volume")
}

fn main() -> Result<(), vge_io::Error> {
    let out = PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "zarr-check".into()),
    );
    std::fs::create_dir_all(&out).map_err(|e| vge_io::Error::io(&out, e))?;
    let cases = [
        (
            "v05_sharded",
            DType::U16,
            ZarrVersion::V05,
            Some(32),
            Compression::Zstd(3),
        ),
        (
            "v05_gzip",
            DType::I16,
            ZarrVersion::V05,
            None,
            Compression::Gzip(6),
        ),
        (
            "v04",
            DType::F32,
            ZarrVersion::V04,
            None,
            Compression::Zstd(3),
        ),
    ];
    for (name, dtype, version, shard, compression) in cases {
        let v = volume(dtype);
        let opts = WriteOptions {
            version,
            chunk: 16,
            shard,
            compression,
            progress: false,
            ..WriteOptions::default()
        };
        let path = out.join(format!("{name}.ome.zarr"));
        let p = zarr::write_pyramid(&mut VolumeSlabs::new(&v), &path, &opts, Existing::Replace)?;
        let mut s = NrrdStream::create(
            &out.join(format!("{name}.nrrd")),
            v.geometry(),
            v.dtype(),
            None,
            false,
            Existing::Replace,
        )?;
        s.write(&v.data().to_le_bytes())?;
        s.finish()?;
        println!("{}: {} levels", path.display(), p.levels.len());
    }
    Ok(())
}
