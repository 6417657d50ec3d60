//! Volumes read a slab of z slices at a time ([`Slabs`]): an in-memory volume, a level of a
//! Zarr array; and the 2x2x2 mean that makes a pyramid's next level from a slab.

use std::path::{Path, PathBuf};

use vge_volume::{DType, Geometry, Volume, Voxel, VoxelData};
use zarrs::array::{Array, ArraySubset};
use zarrs::filesystem::FilesystemStore;

use super::Slabs;
use super::read::{fetch, open_store};
use crate::error::{Error, ErrorKind, Result};

/// Applies `$body` to the `Vec` inside every variant of a [`VoxelData`], binding it as `$v`.
macro_rules! each {
    ($data:expr, $v:ident => $body:expr) => {
        match $data {
            VoxelData::U8($v) => VoxelData::from($body),
            VoxelData::I8($v) => VoxelData::from($body),
            VoxelData::U16($v) => VoxelData::from($body),
            VoxelData::I16($v) => VoxelData::from($body),
            VoxelData::U32($v) => VoxelData::from($body),
            VoxelData::I32($v) => VoxelData::from($body),
            VoxelData::F32($v) => VoxelData::from($body),
            VoxelData::F64($v) => VoxelData::from($body),
        }
    };
}

/// An in-memory volume as [`Slabs`].
pub struct VolumeSlabs<'a> {
    volume: &'a Volume,
}

impl<'a> VolumeSlabs<'a> {
    /// The slabs of `volume`.
    pub fn new(volume: &'a Volume) -> VolumeSlabs<'a> {
        VolumeSlabs { volume }
    }
}

impl Slabs for VolumeSlabs<'_> {
    fn geometry(&self) -> &Geometry {
        self.volume.geometry()
    }

    fn dtype(&self) -> DType {
        self.volume.dtype()
    }

    fn units(&self) -> Option<&str> {
        self.volume.meta.units.as_deref()
    }

    fn read_slab(&mut self, z0: usize, z1: usize) -> Result<VoxelData> {
        let [nx, ny, nz] = self.volume.dims();
        let (z0, z1) = (z0.min(nz), z1.min(nz));
        let range = z0 * nx * ny..z1.max(z0) * nx * ny;
        Ok(each!(self.volume.data(), v => v[range.clone()].to_vec()))
    }
}

/// A volume file read a slab at a time through [`crate::LoadOptions::region`], so a volume
/// larger than memory streams into [`super::write_pyramid`]: for a format whose reader reads
/// regions ([`crate::Format::reads_regions`]) only the slab's voxels are held. The options'
/// time point and channel are kept; the slabs' type is the first slab's (every slab is checked
/// against it).
pub struct FileSlabs {
    path: PathBuf,
    opts: crate::LoadOptions,
    geometry: Geometry,
    dtype: DType,
    units: Option<String>,
}

impl FileSlabs {
    /// The file at `path` read with `opts` (its region is replaced slab by slab); its geometry
    /// and type from a one-voxel read.
    pub fn open(path: &Path, opts: &crate::LoadOptions) -> Result<FileSlabs> {
        let head = crate::probe(path, opts)?;
        Ok(FileSlabs {
            path: path.to_path_buf(),
            opts: opts.clone(),
            geometry: head.geometry,
            dtype: head.dtype,
            units: head.units,
        })
    }
}

impl Slabs for FileSlabs {
    fn geometry(&self) -> &Geometry {
        &self.geometry
    }

    fn dtype(&self) -> DType {
        self.dtype
    }

    fn units(&self) -> Option<&str> {
        self.units.as_deref()
    }

    fn read_slab(&mut self, z0: usize, z1: usize) -> Result<VoxelData> {
        let [nx, ny, nz] = self.geometry.dims;
        let (z0, z1) = (z0.min(nz), z1.min(nz));
        if z0 >= z1 {
            return Ok(VoxelData::from_bytes(
                self.dtype,
                &[],
                vge_volume::Endian::Little,
            ));
        }
        let o = crate::LoadOptions {
            region: Some(crate::Region {
                lo: [0, 0, z0],
                hi: [nx, ny, z1],
            }),
            progress: false,
            ..self.opts.clone()
        };
        let v = crate::load(&self.path, &o)?.volume;
        if v.dtype() != self.dtype || v.dims() != [nx, ny, z1 - z0] {
            return Err(Error::file(
                ErrorKind::Header,
                &self.path,
                format!(
                    "slices {z0}..{z1} read as {:?} {} voxels, not {nx}x{ny}x{} {}",
                    v.dims(),
                    v.dtype(),
                    z1 - z0,
                    self.dtype
                ),
            ));
        }
        Ok(v.into_data())
    }
}

/// One level of a Zarr array (the first time point and channel) as [`Slabs`]: what
/// [`super::write_pyramid`] reads back to make the next level.
pub struct LevelSlabs {
    array: Array<FilesystemStore>,
    /// The array's metadata file, for errors.
    file: PathBuf,
    geometry: Geometry,
    dtype: DType,
    units: Option<String>,
    /// Per axis: `Some(i)` for a time or channel axis fixed at `i`, `None` for a spatial one.
    fixed: Vec<Option<u64>>,
}

impl LevelSlabs {
    /// Level `level` of the OME-Zarr image at `path`.
    pub fn open(path: &Path, level: usize) -> Result<LevelSlabs> {
        let mut o = open_store(path)?;
        let n = o.arrays.len();
        if level >= n {
            return Err(Error::file(
                ErrorKind::Header,
                &o.group_file,
                format!("level {level} was asked for, but the pyramid has {n}"),
            ));
        }
        let lv = &o.pyramid.levels[level];
        let (array, file) = o.arrays.swap_remove(level);
        Ok(LevelSlabs {
            array,
            file,
            geometry: lv.geometry(),
            dtype: lv.dtype,
            units: o.meta.units.clone(),
            fixed: o
                .meta
                .axes
                .chars()
                .map(|c| matches!(c, 't' | 'c').then_some(0))
                .collect(),
        })
    }
}

impl Slabs for LevelSlabs {
    fn geometry(&self) -> &Geometry {
        &self.geometry
    }

    fn dtype(&self) -> DType {
        self.dtype
    }

    fn units(&self) -> Option<&str> {
        self.units.as_deref()
    }

    fn read_slab(&mut self, z0: usize, z1: usize) -> Result<VoxelData> {
        let [nx, ny, nz] = self.geometry.dims;
        let (z0, z1) = (z0.min(nz) as u64, z1.min(nz) as u64);
        let spatial = [z0..z1.max(z0), 0..ny as u64, 0..nx as u64];
        let rank = self.fixed.len();
        let ranges: Vec<std::ops::Range<u64>> = (0..rank)
            .map(|a| match self.fixed[a] {
                Some(i) => i..i + 1,
                None => spatial[a + 3 - rank].clone(),
            })
            .collect();
        fetch(
            &self.array,
            &ArraySubset::new_with_ranges(&ranges),
            self.dtype,
        )
        .map_err(|e| {
            Error::file(
                ErrorKind::Truncated,
                &self.file,
                format!("reading z slices {z0}..{z1}: {e}"),
            )
        })
    }
}

/// The 2x2x2 mean of a slab of `dims` voxels (x, y, z; x fastest): each side halved, rounded
/// up, the last voxel of an odd side the mean of what exists. Integers round half up.
pub(crate) fn halve(data: &VoxelData, dims: [usize; 3]) -> VoxelData {
    each!(data, v => halve_of(v, dims))
}

fn halve_of<T: Voxel>(src: &[T], [nx, ny, nz]: [usize; 3]) -> Vec<T> {
    let [hx, hy, hz] = [nx, ny, nz].map(|d| d.div_ceil(2));
    let int = !T::DTYPE.is_float();
    let mut out = Vec::with_capacity(hx * hy * hz);
    for z in 0..hz {
        let zs = 2 * z..(2 * z + 2).min(nz);
        for y in 0..hy {
            let ys = 2 * y..(2 * y + 2).min(ny);
            for x in 0..hx {
                let xs = 2 * x..(2 * x + 2).min(nx);
                let mut sum = 0.0;
                let mut n = 0u32;
                for zz in zs.clone() {
                    for yy in ys.clone() {
                        for xx in xs.clone() {
                            sum += src[(zz * ny + yy) * nx + xx].to_f64();
                            n += 1;
                        }
                    }
                }
                let mean = sum / f64::from(n);
                out.push(T::from_f64(if int { (mean + 0.5).floor() } else { mean }));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mean_of_what_exists_rounding_half_up() {
        // 3x1x1: (1+2)/2 = 1.5 -> 2, then the last voxel alone.
        let v = halve(&VoxelData::U8(vec![1, 2, 7]), [3, 1, 1]);
        assert_eq!(v, VoxelData::U8(vec![2, 7]));
        // Half up, not away from zero: (-3 + -2)/2 = -2.5 -> -2.
        let v = halve(&VoxelData::I16(vec![-3, -2]), [2, 1, 1]);
        assert_eq!(v, VoxelData::I16(vec![-2]));
        // 2x2x2 of floats: the exact mean.
        let v = halve(
            &VoxelData::F32((0..8).map(|i| i as f32).collect()),
            [2, 2, 2],
        );
        assert_eq!(v, VoxelData::F32(vec![3.5]));
        // 3x3x3: 8 outputs; the far corner is the one voxel that exists there.
        let src: Vec<u16> = (0..27).collect();
        let VoxelData::U16(v) = halve(&VoxelData::U16(src), [3, 3, 3]) else {
            unreachable!()
        };
        assert_eq!(v.len(), 8);
        assert_eq!(v[7], 26);
        // The first: voxels 0,1,3,4,9,10,12,13 -> mean 6.5 -> 7.
        assert_eq!(v[0], 7);
    }

    #[test]
    fn volume_slabs_cut_z_slices() {
        let g = Geometry::new([2, 2, 3], [1.0; 3]);
        let v = Volume::new(g, VoxelData::U8((0..12).collect())).unwrap();
        let mut s = VolumeSlabs::new(&v);
        assert_eq!(s.read_slab(1, 3).unwrap(), VoxelData::U8((4..12).collect()));
        assert_eq!(s.read_slab(2, 9).unwrap(), VoxelData::U8((8..12).collect()));
    }
}
