//! OME-Zarr: multiscale images in Zarr stores, read and written through the `zarrs` crate.
//!
//! Reads OME-Zarr 0.4 (Zarr v2: a group's `.zattrs` with `multiscales`, arrays' `.zarray`) and
//! 0.5 (Zarr v3: `zarr.json` with `attributes.ome.multiscales`, sharded or not). [`open`] reads
//! the metadata of every level ([`Pyramid`]); [`read_level`] reads one level's voxels, only the
//! chunks that a [`crate::Region`] needs; [`write_pyramid`] writes a pyramid slab by slab, each
//! level the 2x2x2 mean of the one before, read back from the store, so that memory holds a few
//! slabs whatever the volume's size.
//!
//! The arrays' axes end in `z, y, x` (x fastest, as vge's volumes), with an optional `t` and/or
//! `c` before them; spatial units are converted to millimetres.

mod meta;
mod read;
mod slabs;
mod write;

use vge_volume::{DType, Geometry, VoxelData};

use crate::error::Result;

pub use meta::{Dataset, Multiscales, parse_multiscales};
pub(crate) use read::is_ome_zarr;
pub use read::{open, read_level};
pub use slabs::{FileSlabs, LevelSlabs, VolumeSlabs};
pub use write::write_pyramid;

/// An OME-Zarr multiscale image: its levels, finest first, and its time and channel axes.
#[derive(Clone, Debug, PartialEq)]
pub struct Pyramid {
    /// The levels, finest first.
    pub levels: Vec<Level>,
    /// Time points (1 without a time axis).
    pub times: usize,
    /// Channels (1 without a channel axis).
    pub channels: usize,
    /// The time between points (the time axis's scale at level 0), when there is a time axis.
    pub time_step: Option<f64>,
    /// The time axis's unit, when it says.
    pub time_unit: Option<String>,
    /// The OME-Zarr version: `"0.4"` (Zarr v2) or `"0.5"` (Zarr v3).
    pub version: &'static str,
    /// The image's name, when it has one.
    pub name: Option<String>,
}

/// One level of a [`Pyramid`].
#[derive(Clone, Debug, PartialEq)]
pub struct Level {
    /// The array's path inside the group.
    pub path: String,
    /// Voxels along x, y, z.
    pub dims: [usize; 3],
    /// Voxel size along x, y, z, in millimetres.
    pub spacing: [f64; 3],
    /// The centre of voxel (0, 0, 0), in millimetres.
    pub origin: [f64; 3],
    /// The chunk's voxels along x, y, z (the inner chunk of a sharded array).
    pub chunk: [usize; 3],
    /// A sharded array's shard, along x, y, z.
    pub shard: Option<[usize; 3]>,
    /// Voxel type.
    pub dtype: DType,
    /// The codecs, in short (`blosc(zstd)`, `gzip`, `sharding(zstd)`, `raw`).
    pub codecs: String,
}

impl Level {
    /// The level's grid (axis-aligned: OME-Zarr has no direction cosines).
    pub fn geometry(&self) -> Geometry {
        Geometry {
            origin: self.origin,
            ..Geometry::new(self.dims, self.spacing)
        }
    }
}

/// The Zarr and OME-Zarr versions [`write_pyramid`] writes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ZarrVersion {
    /// OME-Zarr 0.4 on Zarr v2 (`.zgroup`, `.zattrs`, `.zarray`).
    V04,
    /// OME-Zarr 0.5 on Zarr v3 (`zarr.json`), the default.
    #[default]
    V05,
}

/// The compression of the chunks [`write_pyramid`] writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Compression {
    /// Zstandard at this level (1..=22; 3 is the default).
    Zstd(i32),
    /// gzip at this level (0..=9).
    Gzip(u32),
}

impl Default for Compression {
    fn default() -> Self {
        Compression::Zstd(3)
    }
}

/// Options for [`write_pyramid`].
#[derive(Clone, Debug, PartialEq)]
pub struct WriteOptions {
    /// The version written.
    pub version: ZarrVersion,
    /// Voxels per chunk side (cut to the level's sides); 64 by default.
    pub chunk: usize,
    /// Levels to write. `None`: halve until the smallest side is at most `chunk`, and at least
    /// 3 levels unless every side reaches 1 voxel first.
    pub levels: Option<usize>,
    /// With [`ZarrVersion::V05`], voxels per shard side (a multiple of `chunk`); `None`: no
    /// sharding.
    pub shard: Option<usize>,
    /// The chunks' compression.
    pub compression: Compression,
    /// Show a progress bar on a terminal.
    pub progress: bool,
}

impl Default for WriteOptions {
    fn default() -> Self {
        WriteOptions {
            version: ZarrVersion::V05,
            chunk: 64,
            levels: None,
            shard: None,
            compression: Compression::default(),
            progress: true,
        }
    }
}

/// A volume that can be read a slab of z slices at a time: what [`write_pyramid`] writes.
pub trait Slabs {
    /// The grid of the whole volume.
    fn geometry(&self) -> &Geometry;
    /// The voxel type every slab has.
    fn dtype(&self) -> DType;
    /// The values' units (`HU`, ...), when known.
    fn units(&self) -> Option<&str>;
    /// The voxels of z slices `z0..z1` (x fastest, then y, then z).
    fn read_slab(&mut self, z0: usize, z1: usize) -> Result<VoxelData>;
}
