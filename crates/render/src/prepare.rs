//! What a transfer function prepares for a frame ([`Prepared`]): the tables for the step and for
//! unit distance, the emptiness mask and the distance maps (cells in the grid's order, blocks),
//! the refinement's potential map (potential.rs), under adaptive sampling the step codes, and
//! with shadows or ambient occlusion the light map (light/).
//! Rebuilt when the TF, the mode, the step or the accelerations change;
//! `Renderer::is_prepared_for` tells when; the renderer builds them (renderer/maps.rs).

use std::sync::Arc;

use vge_accel::DistanceMap;
use vge_transfer::{Lut, TransferFunction};

use crate::labels::{LabelNear, LabelOptics, OverlayOptics};
use crate::light::LightMap;
use crate::potential::Potential;
use crate::settings::{Accel, Mode, Settings};
use crate::walk::LeapMap;

/// The transfer-function-dependent state: tables and the distance map.
pub struct Prepared {
    /// The table for the frame's step.
    pub lut: Lut,
    /// The table at unit distance (projection modes).
    pub(crate) unit_lut: Lut,
    /// The cell distance map when leaping, in the grid's cell order (read by the walk; the map
    /// in x-fastest order it is made from is not kept).
    pub(crate) cells: Option<Vec<u8>>,
    /// The distance map of blocks of `BLOCK`³ cells.
    pub(crate) blocks: Option<DistanceMap>,
    /// Adaptive sampling: the step code per voxel (x fastest).
    pub codes: Option<Vec<u8>>,
    /// Adaptive sampling: per cell, the smallest corner code, in the grid's cell order.
    pub(crate) cell_codes: Option<Vec<u8>>,
    /// Refinement: each cell's potential (potential.rs), in the grid's cell order.
    pub(crate) potential: Option<Potential>,
    /// The labels' optics, when the renderer has labels and the mode composites.
    pub(crate) labels: Option<LabelOptics>,
    /// The overlay's table, when the renderer has an overlay and the mode composites.
    pub(crate) overlay: Option<OverlayOptics>,
    /// The cells where a visible label or the overlay may show, with either.
    pub(crate) near: Option<LabelNear>,
    /// The light map, with shadows or ambient occlusion (shared: a new step keeps it).
    pub(crate) light: Option<Arc<LightMap>>,
    /// Milliseconds to build the light map (0 without one, or when kept from another frame's).
    pub light_ms: f64,
    /// Milliseconds to encode the step map.
    pub encode_ms: f64,
    /// Milliseconds to build the emptiness mask.
    pub mask_ms: f64,
    /// Milliseconds to build the distance map.
    pub distance_ms: f64,
    pub(crate) tf: TransferFunction,
    pub(crate) mode: Mode,
    pub(crate) step: f64,
}

impl Prepared {
    /// The maps the walk leaps with under settings `s`, or `None` when it does not leap.
    pub(crate) fn leap_map(&self, s: &Settings) -> Option<LeapMap<'_>> {
        if !s.leaps() {
            return None;
        }
        match (&self.cells, &self.blocks) {
            (Some(c), Some(b)) => Some(LeapMap {
                cells: c,
                blocks: &b.d,
                block_dims: b.dims,
                codes: if s.accel == Accel::Adaptive {
                    self.cell_codes.as_deref()
                } else {
                    None
                },
            }),
            _ => None,
        }
    }
}
