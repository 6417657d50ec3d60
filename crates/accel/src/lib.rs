//! vge-accel: the acceleration structures of the paper.
//!
//! [`CellRanges`] holds, per cell, the table bins of its 8 corners (data only, computed once);
//! with a transfer function's [`vge_transfer::Lut`] it gives the exact per-cell emptiness mask, from
//! which [`DistanceMap`] builds the chessboard distance map used for space leaping
//! (Zuiderveld et al. 1992).
//!
//! ```
//! use vge_accel::{Algorithm, DistanceMap};
//!
//! // One visible cell in the middle of a 5x1x1 row.
//! let mask = [false, false, true, false, false];
//! let map = DistanceMap::build(&mask, [5, 1, 1], Algorithm::Separable);
//! assert_eq!(map.d, vec![2, 1, 0, 1, 2]);
//! ```
#![deny(missing_docs)]
#![forbid(unsafe_code)]

pub mod cache;
mod cells;
mod distance;
mod stepmap;

pub use cells::{
    CellRanges, cell_dims, cell_map_from_slices, iso_test, seed_from_slices, visible_test,
};
pub use distance::{Algorithm, DistanceMap, MAX_DISTANCE};
pub use stepmap::{
    Field, HEURISTIC_START, MAX_CODE, Order, cell_codes, encode_exhaustive, encode_heuristic,
    encode_voxel, encode_voxel_literal, in_empty_space, max_error, omega, omega14,
};
