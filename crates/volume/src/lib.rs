//! vge-volume: the voxel grid every other part of vge works on.
//!
//! A [`Volume`] is a [`Geometry`] (dims, spacing, origin, direction: an affine to world space) and
//! [`VoxelData`] kept in its native [`DType`] (u8, i8, u16, i16, u32, i32, f32, f64), so that nothing
//! is lost on the way in. Rescale slope and intercept ([`Rescale`]) are applied once, choosing a type
//! that holds the result exactly, so CT volumes are in Hounsfield units when the file says so.
//!
//! ```
//! use vge_volume::{Geometry, Rescale, Volume, VoxelData};
//!
//! let stored = VoxelData::U16(vec![0, 1024, 3272, 24]);
//! let ct = Volume::new(Geometry::new([2, 2, 1], [1.0, 1.0, 2.0]), stored).unwrap();
//! let hu = ct.rescaled(Rescale { slope: 1.0, intercept: -1024.0 }).unwrap();
//! assert_eq!(hu.dtype(), vge_volume::DType::I16);
//! assert_eq!(hu.range(), (-1024.0, 2248.0));
//! assert_eq!(hu.get(1, 0, 0), 0.0);
//! ```
#![deny(missing_docs)]
#![forbid(unsafe_code)]

mod dtype;
mod file;
mod geometry;
mod slice;
mod volume;

pub use dtype::{DType, Endian, UnknownDType, Voxel, VoxelData};
pub use file::{MAX_TEXT_BYTES, open_regular, read_regular, read_text};
pub use geometry::{Geometry, IDENTITY};
pub use slice::VoxelSlice;
pub use volume::{Histogram, Metadata, Rescale, Volume};

/// What can go wrong when building or transforming a volume.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// Dimensions, spacing, origin or direction are invalid, or disagree with the voxel count.
    #[error("invalid geometry: {0}")]
    Geometry(String),
    /// A rescale or type conversion would be invalid or lossy.
    #[error("{0}")]
    Rescale(String),
}
