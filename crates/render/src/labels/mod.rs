//! Segmentations rendered with their scan, in the same ray: a label volume (integer label
//! values, its own geometry) resampled onto the scan's grid as per-label occupancy
//! ([`LabelMap`], `resample.rs`), each label's look ([`LabelStyle`]), and what a frame makes of
//! them (`optics.rs`: the per-label optics for the frame's step, the label sample at a point,
//! the cells a visible label may show in).
//!
//! Labels are categories: a trilinear blend of label values is meaningless and a nearest
//! lookup is blocky. So each scan voxel holds the label whose smoothed occupancy is highest
//! there and that occupancy (a byte): the label volume's indicator of that label, smoothed by a
//! 3x3x3 binomial kernel and interpolated trilinearly at the scan voxel's position in the label
//! volume's index space (its own spacing, origin and direction). A sample then blends the
//! occupancy of each label among its cell's corners trilinearly (a corner holding another label
//! adds nothing to this one), is inside the labels where the visible labels' occupancies add up
//! to at least one half, takes the label of the largest, and is shaded by the gradient of the
//! visible occupancy: smooth surfaces with smooth normals, placed to a fraction of a voxel
//! (measured against analytic spheres in the tests).

mod optics;
mod overlay;
mod resample;

pub(crate) use optics::{Extras, LabelNear, LabelOptics, LabelSampler};
pub use overlay::Overlay;
pub(crate) use overlay::{OverlayOptics, OverlaySampler};

use std::collections::BTreeMap;

use vge_volume::{Geometry, VoxelSlice};

/// Where scan index-space point `p` falls on a grid of `dims` stored voxels (x fastest) with
/// `max_cell` (cells - 1) per axis: its cell's first voxel index, the fraction inside the cell
/// (clamped to the grid as the sample grid's `locate` clamps, NaN to the bounds), and the
/// offsets of the cell's 8 corners (x fastest) from that voxel. Shared by the label map's and
/// the overlay's samplers, which lie on the scan's grid.
#[allow(clippy::manual_clamp)]
#[inline]
pub(crate) fn cell_at(
    p: [f32; 3],
    dims: [usize; 3],
    max_cell: [f32; 3],
) -> (usize, [f32; 3], [usize; 8]) {
    let mut c = [0usize; 3];
    let mut f = [0f32; 3];
    for a in 0..3 {
        // max/min map NaN to the bounds, as the grid's locate does.
        let x = p[a].max(0.0).min(max_cell[a]);
        c[a] = x as usize;
        f[a] = (p[a] - c[a] as f32).max(0.0).min(1.0);
    }
    let [nx, ny, _] = dims;
    let (sy, sz) = (nx, nx * ny);
    let base = c[0] + nx * (c[1] + ny * c[2]);
    (
        base,
        f,
        [0, 1, sy, sy + 1, sz, sz + 1, sz + sy, sz + sy + 1],
    )
}

/// Per cell of a grid of `dims` stored voxels (cells x fastest), `f` of the voxel indices of
/// its 8 corners (x fastest), cells in parallel by z.
pub(crate) fn per_cell(dims: [usize; 3], f: impl Fn([usize; 8]) -> bool + Sync) -> Vec<bool> {
    use rayon::prelude::*;
    let cells = dims.map(|n| n - 1);
    let (sy, sz) = (dims[0], dims[0] * dims[1]);
    let corners = [0, 1, sy, sy + 1, sz, sz + 1, sz + sy, sz + sy + 1];
    let mut out = vec![false; cells[0] * cells[1] * cells[2]];
    out.par_chunks_mut(cells[0] * cells[1])
        .enumerate()
        .for_each(|(z, plane)| {
            for y in 0..cells[1] {
                for x in 0..cells[0] {
                    let base = x + dims[0] * (y + dims[1] * z);
                    plane[x + cells[0] * y] = f(corners.map(|o| base + o));
                }
            }
        });
    out
}

/// The largest label value (labels are read as 24-bit values: ITK-SNAP's and Slicer's range).
pub const MAX_LABEL_VALUE: u32 = (1 << 24) - 1;

/// The most distinct labels (other than 0, the background) a label volume may hold: each scan
/// voxel names its label in a byte.
pub const MAX_LABELS: usize = 255;

/// A label volume that cannot be rendered.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LabelError {
    /// A voxel's value is not a label (not a whole number, negative or too large).
    #[error("voxel ({x}, {y}, {z}) has the value {value}, not a label (a whole number 0 .. {max})", max = MAX_LABEL_VALUE)]
    NotALabel {
        /// The voxel.
        x: usize,
        /// The voxel.
        y: usize,
        /// The voxel.
        z: usize,
        /// Its value.
        value: f64,
    },
    /// More distinct labels than [`MAX_LABELS`].
    #[error("{count} distinct labels; at most {max} can be rendered together", max = MAX_LABELS)]
    TooMany {
        /// Distinct nonzero labels found.
        count: usize,
    },
    /// The label volume's box does not meet the scan's.
    #[error(
        "the label volume does not overlap the scan: in world space it spans {label_lo:?} .. {label_hi:?}, the scan {scan_lo:?} .. {scan_hi:?}"
    )]
    NoOverlap {
        /// The label volume's world bounding box.
        label_lo: [f64; 3],
        /// The label volume's world bounding box.
        label_hi: [f64; 3],
        /// The scan's world bounding box.
        scan_lo: [f64; 3],
        /// The scan's world bounding box.
        scan_hi: [f64; 3],
    },
    /// The voxels do not fill the geometry, or the geometry is invalid.
    #[error("label volume: {0}")]
    Geometry(String),
}

/// A label volume on a scan's grid (see the module doc): per scan voxel its label (an index
/// into [`LabelMap::values`], 0 for none) and that label's occupancy.
#[derive(Clone, Debug)]
pub struct LabelMap {
    /// Per stored scan voxel (x fastest over `dims`): label index << 8 | occupancy (0..255).
    pub(crate) words: Vec<u16>,
    /// The scan grid's stored voxels along x, y, z.
    pub(crate) dims: [usize; 3],
    /// The label value of each index (index 0, the background, is value 0).
    values: Vec<u32>,
    /// Voxels of each label in the label volume (index 0: the unlabelled ones).
    counts: Vec<u64>,
}

impl LabelMap {
    /// The labels of `voxels` (placed by `labels`) on the grid of a scan placed by `scan`:
    /// whole, non-negative values up to [`MAX_LABEL_VALUE`], at most [`MAX_LABELS`] of them.
    /// The label volume may have any grid, spacing, origin and direction; it must overlap the
    /// scan.
    pub fn new(
        labels: &Geometry,
        voxels: VoxelSlice<'_>,
        scan: &Geometry,
    ) -> Result<LabelMap, LabelError> {
        resample::check_fill(labels, &voxels)?;
        let (dense, values, counts) = resample::dense(labels.dims, voxels)?;
        resample::check_overlap(labels, scan)?;
        let dims = scan.dims.map(|n| n.max(2));
        let words = resample::onto(labels, &dense, values.len(), scan, dims);
        Ok(LabelMap {
            words,
            dims,
            values,
            counts,
        })
    }

    /// The label values present (index order, the background 0 first).
    pub fn values(&self) -> &[u32] {
        &self.values
    }

    /// Each label value and how many voxels of the label volume hold it, the background (0)
    /// first.
    pub fn counts(&self) -> impl Iterator<Item = (u32, u64)> + '_ {
        self.values.iter().copied().zip(self.counts.iter().copied())
    }

    /// The scan grid's stored voxels the map covers.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// The visible occupancy at scan index-space point `p` under `style` (for the tests'
    /// measurements of the surfaces): in 0..1, the surface at 1/2.
    pub fn occupancy(&self, style: &LabelStyle, p: [f32; 3]) -> f32 {
        let optics = LabelOptics::new(self, style, 1.0, 1.0, 1.0);
        LabelSampler::new(self, &optics).occupancy(p).0
    }
}

/// Each label value of a label volume's voxels and how many voxels hold it, in value order
/// (the background 0 first, when present): what `vge info` lists. Checked as [`LabelMap::new`]
/// checks them.
pub fn label_counts(
    dims: [usize; 3],
    voxels: VoxelSlice<'_>,
) -> Result<Vec<(u32, u64)>, LabelError> {
    let (_, values, counts) = resample::dense(dims, voxels)?;
    Ok(values
        .into_iter()
        .zip(counts)
        .filter(|&(v, n)| v != 0 || n > 0)
        .collect())
}

/// How one label looks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LabelLook {
    /// Colour, components 0..1.
    pub rgb: [f32; 3],
    /// Opacity over the transfer function's unit distance, 0..1 (1: an opaque surface).
    pub opacity: f32,
    /// False hides the label (it is then not there: what lies behind or around it shows).
    pub visible: bool,
}

/// Every label's look: the ones given by value, a distinct palette colour for the others; and
/// one factor on every label's opacity.
#[derive(Clone, Debug, PartialEq)]
pub struct LabelStyle {
    /// Looks by label value.
    pub looks: BTreeMap<u32, LabelLook>,
    /// Multiplies every label's opacity (0..1).
    pub opacity: f32,
    /// When given, only these label values show, whatever their looks say (`--show-labels`).
    pub shown: Option<Vec<u32>>,
    /// Label values hidden (`--hide-labels`, applied after `shown`).
    pub hidden: Vec<u32>,
}

impl Default for LabelStyle {
    fn default() -> Self {
        LabelStyle {
            looks: BTreeMap::new(),
            opacity: 1.0,
            shown: None,
            hidden: Vec::new(),
        }
    }
}

impl LabelStyle {
    /// The look of label `value`: its own, or the palette's opaque colour; visibility after
    /// `shown` and `hidden`; the opacity factor applied.
    pub fn look(&self, value: u32) -> LabelLook {
        let mut l = self.looks.get(&value).copied().unwrap_or(LabelLook {
            rgb: palette(value),
            opacity: 1.0,
            visible: true,
        });
        if let Some(only) = &self.shown {
            l.visible = only.contains(&value);
        }
        if self.hidden.contains(&value) {
            l.visible = false;
        }
        l.opacity = (l.opacity * self.opacity).clamp(0.0, 1.0);
        l.visible &= l.opacity > 0.0 && value != 0;
        l
    }
}

/// A distinct colour for label `value`: hues a golden angle apart, fairly saturated and light.
pub fn palette(value: u32) -> [f32; 3] {
    let h = (value as f64 * 0.618_033_988_749_895).fract() * 6.0;
    let (s, v) = (0.65, 0.95);
    let i = h.floor();
    let f = h - i;
    let (p, q, t) = (v * (1.0 - s), v * (1.0 - s * f), v * (1.0 - s * (1.0 - f)));
    let rgb = match i as u32 {
        0 => [v, t, p],
        1 => [q, v, p],
        2 => [p, v, t],
        3 => [p, q, v],
        4 => [t, p, v],
        _ => [v, p, q],
    };
    rgb.map(|c| c as f32)
}
