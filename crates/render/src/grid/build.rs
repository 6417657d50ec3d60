//! Building a grid from voxels: each voxel's value and central-difference gradient, packed into
//! its word.

use super::{Layout, PACKED_GRADIENT_MAX, SampleGrid, Word};
use rayon::prelude::*;
use vge_volume::{DType, Voxel};

/// Per voxel, the sample value and central-difference gradient (one-sided at the border), in
/// sample units, x fastest. Values are read clamped to the volume's finite `range` (NaN as its
/// low end), so NaN and infinities never reach a sample.
fn gradients<T: Voxel>(
    v: &[T],
    dims: [usize; 3],
    shift: f32,
    range: (f64, f64),
    [x, y, z]: [usize; 3],
) -> (f32, [f32; 3]) {
    let [nx, ny, nz] = dims;
    let at = |x: usize, y: usize, z: usize| {
        let f = v[x + nx * (y + ny * z)].to_f64();
        (if f.is_nan() {
            range.0
        } else {
            f.clamp(range.0, range.1)
        }) as f32
    };
    let d = |lo: f32, hi: f32, span: usize| {
        if span == 0 {
            0.0
        } else {
            (hi - lo) / span as f32
        }
    };
    let (x0, x1) = (x.saturating_sub(1), (x + 1).min(nx - 1));
    let (y0, y1) = (y.saturating_sub(1), (y + 1).min(ny - 1));
    let (z0, z1) = (z.saturating_sub(1), (z + 1).min(nz - 1));
    let g = [
        d(at(x0, y, z), at(x1, y, z), x1 - x0),
        d(at(x, y0, z), at(x, y1, z), y1 - y0),
        d(at(x, y, z0), at(x, y, z1), z1 - z0),
    ];
    (at(x, y, z) - shift, g)
}

pub(super) fn build<W: Word, L: Layout, T: Voxel>(
    v: &[T],
    dims: [usize; 3],
    shift: f32,
    range: (f64, f64),
) -> SampleGrid<W, L> {
    // A one-voxel-thin axis is stored twice so every cell has its 8 corners.
    let stored = dims.map(|n| n.max(2));
    let layout = L::new(stored);
    let unit = if W::FORMAT.scaled() {
        gradient_unit(range)
    } else {
        1.0
    };
    let mut words = vec![W::default(); layout.word_count()];
    words
        .par_chunks_mut(4096)
        .enumerate()
        .for_each(|(chunk, out)| {
            for (j, w) in out.iter_mut().enumerate() {
                let [x, y, z] = layout.voxel_of(chunk * 4096 + j);
                let [x, y, z] = [x.min(dims[0] - 1), y.min(dims[1] - 1), z.min(dims[2] - 1)];
                let (s, g) = gradients(v, dims, shift, range, [x, y, z]);
                *w = W::pack(
                    s,
                    if W::FORMAT.scaled() {
                        g.map(|c| c / unit)
                    } else {
                        g
                    },
                );
            }
        });
    let max_cell = stored.map(|n| n - 2);
    SampleGrid {
        words,
        layout,
        dims: stored,
        max_cell,
        max_cell_f: max_cell.map(|m| m as f32),
        unit,
    }
}

/// The gradient unit of scaled words over values in `range`: a central (or one-sided)
/// difference is at most the range's span, which is the largest component a [`Packed16`] holds.
/// The same for every brick of a volume (each is built with the whole's range).
fn gradient_unit(range: (f64, f64)) -> f32 {
    let u = ((range.1 - range.0) / PACKED_GRADIENT_MAX as f64) as f32;
    if u.is_finite() && u > 0.0 { u } else { 1.0 }
}

/// The value offset of a storage type: sample = physical - shift.
pub(super) fn shift_of(dtype: DType) -> f32 {
    match dtype {
        DType::U8 => 128.0,
        DType::U16 => 32768.0,
        _ => 0.0,
    }
}
