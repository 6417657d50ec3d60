//! An overlay: a second intensity volume (PET on CT, a dose on a planning CT) with its own
//! transfer function, in the same rays as the scan. It is resampled once onto the scan's grid
//! by its own geometry (trilinear, NaN outside its box, where it adds nothing), then sampled
//! trilinearly at each of the ray's samples, classified by its table and merged with the scan's
//! optics by the rule of one ray (optics.rs). It is not shaded: an overlay reads as what it
//! measures (an uptake, a dose) glowing inside the scan, whatever the light.

use rayon::prelude::*;
use vge_transfer::{Domain, Lut, TransferFunction, Values};
use vge_volume::{Geometry, Voxel, VoxelSlice};

use super::optics::two_media;
use super::{LabelError, cell_at, per_cell};
use crate::extinction::Classified;
use crate::walk::RaySpace;

/// An intensity volume on a scan's grid.
#[derive(Clone, Debug)]
pub struct Overlay {
    /// Per stored scan voxel (x fastest over `dims`): the overlay's value, NaN outside it.
    values: Vec<f32>,
    dims: [usize; 3],
    /// The overlay's value range (its own voxels', finite ones).
    range: (f64, f64),
}

impl Overlay {
    /// The voxels `voxels` placed by `geometry` on the grid of a scan placed by `scan`. Errors
    /// when the geometry is invalid, the voxels do not fill it or it does not overlap the scan.
    pub fn new(
        geometry: &Geometry,
        voxels: VoxelSlice<'_>,
        scan: &Geometry,
    ) -> Result<Overlay, LabelError> {
        super::resample::check_fill(geometry, &voxels)?;
        super::resample::check_overlap(geometry, scan)?;
        let (range, _) = voxels.value_range();
        let dims = scan.dims.map(|n| n.max(2));
        let values = vge_volume::with_slice!(voxels, v => resample(geometry, v, scan, dims));
        Ok(Overlay {
            values,
            dims,
            range,
        })
    }

    /// The overlay's value range.
    pub fn range(&self) -> (f64, f64) {
        self.range
    }

    /// The scan grid's stored voxels the overlay covers.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }
}

/// The overlay's voxels `v` (placed by `g`) at each stored scan voxel (dims `dims`), trilinear,
/// NaN outside the overlay's box (voxel centres, widened by half a voxel).
fn resample<T: Voxel>(g: &Geometry, v: &[T], scan: &Geometry, dims: [usize; 3]) -> Vec<f32> {
    let space = RaySpace::new(g);
    let n = g.dims;
    let mut out = vec![f32::NAN; dims[0] * dims[1] * dims[2]];
    out.par_chunks_mut(dims[0] * dims[1])
        .enumerate()
        .for_each(|(z, plane)| {
            for y in 0..dims[1] {
                for x in 0..dims[0] {
                    let ijk = [x, y, z].map(|i| i as f64);
                    let ijk = [0, 1, 2].map(|a| ijk[a].min((scan.dims[a].max(1) - 1) as f64));
                    let q = space.to_index(scan.index_to_world(ijk));
                    let inside = (0..3).all(|a| q[a] >= -0.5 && q[a] <= n[a] as f64 - 0.5);
                    if inside {
                        plane[x + dims[0] * y] = trilinear(v, n, q) as f32;
                    }
                }
            }
        });
    out
}

/// The trilinear value of voxels `v` (dims `n`, x fastest) at index point `q`, clamped.
fn trilinear<T: Voxel>(v: &[T], n: [usize; 3], q: [f64; 3]) -> f64 {
    let mut c = [0usize; 3];
    let mut f = [0f64; 3];
    for a in 0..3 {
        let hi = n[a].saturating_sub(2) as f64;
        let x = q[a].clamp(0.0, (n[a] - 1) as f64);
        let i = x.floor().min(hi);
        c[a] = i as usize;
        f[a] = if n[a] == 1 { 0.0 } else { x - i };
    }
    let at = |dx: usize, dy: usize, dz: usize| {
        let i = [c[0] + dx, c[1] + dy, c[2] + dz];
        let i = [0, 1, 2].map(|a| i[a].min(n[a] - 1));
        v[i[0] + n[0] * (i[1] + n[1] * i[2])].to_f64()
    };
    let lerp = |a: f64, b: f64, t: f64| a + (b - a) * t;
    let x00 = lerp(at(0, 0, 0), at(1, 0, 0), f[0]);
    let x10 = lerp(at(0, 1, 0), at(1, 1, 0), f[0]);
    let x01 = lerp(at(0, 0, 1), at(1, 0, 1), f[0]);
    let x11 = lerp(at(0, 1, 1), at(1, 1, 1), f[0]);
    lerp(lerp(x00, x10, f[1]), lerp(x01, x11, f[1]), f[2])
}

/// The overlay's table for one frame.
#[derive(Clone, Debug)]
pub(crate) struct OverlayOptics {
    lut: Lut,
    /// The transfer function it was made from.
    pub tf: TransferFunction,
}

impl OverlayOptics {
    /// `tf` tabulated over the overlay's range for a frame of step `step`.
    pub fn new(ov: &Overlay, tf: &TransferFunction, step: f64) -> Self {
        let (lo, hi) = ov.range;
        let domain = Domain::new(lo, hi, Values::Reals, 1.0, 0.0);
        OverlayOptics {
            lut: Lut::new(tf, domain, step),
            tf: tf.clone(),
        }
    }

    /// Per cell of `ov` (x fastest), whether the table may show anything in it (its corners'
    /// values, a bin of margin either side, as the scan's emptiness test).
    pub fn visible_cells(&self, ov: &Overlay) -> Vec<bool> {
        let last = self.lut.domain.bins - 1;
        per_cell(ov.dims, |corners| {
            let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
            for i in corners {
                lo = lo.min(ov.values[i]);
                hi = hi.max(ov.values[i]);
            }
            // All corners outside the overlay (NaN): nothing shows.
            lo <= hi && {
                let (l, h) = (self.lut.domain.bin(lo), self.lut.domain.bin(hi));
                self.lut.any_visible(l.saturating_sub(1), (h + 1).min(last))
            }
        })
    }
}

/// Samples an overlay under a frame's table.
#[derive(Clone, Copy)]
pub(crate) struct OverlaySampler<'a> {
    values: &'a [f32],
    dims: [usize; 3],
    max_cell: [f32; 3],
    optics: &'a OverlayOptics,
}

impl<'a> OverlaySampler<'a> {
    /// The sampler of `ov` under `optics`.
    pub fn new(ov: &'a Overlay, optics: &'a OverlayOptics) -> Self {
        OverlaySampler {
            values: &ov.values,
            dims: ov.dims,
            max_cell: ov.dims.map(|n| (n - 2) as f32),
            optics,
        }
    }

    /// The overlay at scan index-space point `p` merged into the classified sample `c` (the
    /// rule of one ray); `c` itself where the overlay is absent (any corner outside it) or its
    /// table transparent.
    #[inline]
    pub fn merge(&self, p: [f32; 3], c: Classified) -> Classified {
        let (base, f, o) = cell_at(p, self.dims, self.max_cell);
        let at = |k: usize| self.values[base + o[k]];
        let lerp = |a: f32, b: f32, t: f32| a + (b - a) * t;
        let x00 = lerp(at(0), at(1), f[0]);
        let x10 = lerp(at(2), at(3), f[0]);
        let x01 = lerp(at(4), at(5), f[0]);
        let x11 = lerp(at(6), at(7), f[0]);
        let v = lerp(lerp(x00, x10, f[1]), lerp(x01, x11, f[1]), f[2]);
        if v.is_nan() {
            return c;
        }
        let lut = &self.optics.lut;
        let bin = lut.domain.bin(v);
        let e = lut.rgba[bin];
        if e[3] <= 0.0 {
            return c;
        }
        two_media(c, lut.sigma[bin], e[3], [e[0], e[1], e[2]])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_overlay_on_a_coarser_grid_is_interpolated_where_it_lies() {
        // A ramp 10 x over 5 voxels of spacing 2 on a scan of 9 voxels of spacing 1, shifted 1.
        let mut g = Geometry::new([5, 2, 2], [2.0, 1.0, 1.0]);
        g.origin = [1.0, 0.0, 0.0];
        let v: Vec<f32> = (0..20).map(|i| (i % 5) as f32 * 20.0).collect();
        let scan = Geometry::new([12, 2, 2], [1.0; 3]);
        let o = Overlay::new(&g, VoxelSlice::F32(&v), &scan).unwrap();
        // Scan voxel x is world x: overlay index (x - 1) / 2, value 10 (x - 1); the box reaches
        // half a voxel (1 mm) past the end voxels, where the value is the end's.
        for x in 1..10 {
            assert!(
                (o.values[x] - 10.0 * (x as f32 - 1.0)).abs() < 1e-4,
                "{x}: {}",
                o.values[x]
            );
        }
        assert_eq!((o.values[0], o.values[10]), (0.0, 80.0));
        assert!(o.values[11].is_nan());
        assert_eq!(o.range(), (0.0, 80.0));
    }
}
