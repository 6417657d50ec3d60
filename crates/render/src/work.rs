//! What the walks of a frame produce and cost: a tile's pixels and counts ([`Tile`]), the packet
//! walk's work ([`PacketWork`]), a frame's [`Stats`]. Below the walks that fill them in (the
//! scalar tile loop, the packet walk) and the renderer that sums them.

use crate::trace::Trace;
use crate::walk::Counts;

/// A rendered tile: its pixels row by row, what its walks cost, and (when recording) their trace.
#[derive(Default)]
pub(crate) struct Tile {
    /// Pixels (`[r, g, b, 0]`), or a brick's parts (`part::Part`).
    pub px: Vec<[f32; 4]>,
    pub counts: Counts,
    pub hit: u64,
    /// What the packet walk did.
    pub packets: PacketWork,
    pub trace: Trace,
}

/// What the packet walk did in a frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PacketWork {
    /// Rays walked as packets (the rest took the scalar walk).
    pub rays: u64,
    /// Packet sample steps: each samples every live lane of its packet once (a lattice point,
    /// or a refining lane's midpoint), so the packets' samples over `steps` is the mean number
    /// of live lanes per step.
    pub steps: u64,
    /// Packet locate steps: each finds the cell of every lane still looking for its next
    /// sample, and leaps or steps over it when it is empty.
    pub locates: u64,
}

/// What a frame cost.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stats {
    /// Wall-clock milliseconds of the ray casting.
    pub ms: f64,
    /// Rays cast (one per pixel).
    pub rays: u64,
    /// Rays that entered the volume.
    pub rays_hit: u64,
    /// Work counts summed over rays.
    pub counts: Counts,
    /// Voxels in the volume.
    pub voxels: u64,
    /// What the SIMD packet walk did (rays not walked as packets took the scalar walk).
    pub packets: PacketWork,
}

impl Stats {
    /// Samples per voxel of the volume (the paper's "% of voxels" / 100).
    pub fn samples_per_voxel(&self) -> f64 {
        self.counts.samples as f64 / self.voxels.max(1) as f64
    }
    /// Visits (samples and leaps) per voxel.
    pub fn visits_per_voxel(&self) -> f64 {
        self.counts.visits as f64 / self.voxels.max(1) as f64
    }
}

/// What a frame's rays give: pixels over the background, or parts (a brick's, or a projection's
/// values before its automatic window is known) to be merged and finished.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Output {
    /// Pixels.
    Pixels,
    /// Parts ([`crate::Part`]).
    Parts,
}
