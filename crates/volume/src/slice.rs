//! Borrowed voxels: [`VoxelSlice`], the same eight types as [`VoxelData`] over memory someone
//! else owns (a numpy array handed over from Python), so that its statistics and the
//! renderer's grid are made from it without a copy.

use crate::dtype::{DType, Voxel, VoxelData};
use crate::volume::Histogram;

/// Voxels in their native type, x fastest, then y, then z, borrowed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum VoxelSlice<'a> {
    /// `u8` voxels.
    U8(&'a [u8]),
    /// `i8` voxels.
    I8(&'a [i8]),
    /// `u16` voxels.
    U16(&'a [u16]),
    /// `i16` voxels.
    I16(&'a [i16]),
    /// `u32` voxels.
    U32(&'a [u32]),
    /// `i32` voxels.
    I32(&'a [i32]),
    /// `f32` voxels.
    F32(&'a [f32]),
    /// `f64` voxels.
    F64(&'a [f64]),
}

/// Runs `$body` with `$v` bound to the typed slice inside a [`VoxelSlice`].
#[macro_export]
macro_rules! with_slice {
    ($data:expr, $v:ident => $body:expr) => {
        match $data {
            $crate::VoxelSlice::U8($v) => $body,
            $crate::VoxelSlice::I8($v) => $body,
            $crate::VoxelSlice::U16($v) => $body,
            $crate::VoxelSlice::I16($v) => $body,
            $crate::VoxelSlice::U32($v) => $body,
            $crate::VoxelSlice::I32($v) => $body,
            $crate::VoxelSlice::F32($v) => $body,
            $crate::VoxelSlice::F64($v) => $body,
        }
    };
}

impl VoxelData {
    /// The voxels, borrowed.
    pub fn as_slice(&self) -> VoxelSlice<'_> {
        match self {
            VoxelData::U8(v) => VoxelSlice::U8(v),
            VoxelData::I8(v) => VoxelSlice::I8(v),
            VoxelData::U16(v) => VoxelSlice::U16(v),
            VoxelData::I16(v) => VoxelSlice::I16(v),
            VoxelData::U32(v) => VoxelSlice::U32(v),
            VoxelData::I32(v) => VoxelSlice::I32(v),
            VoxelData::F32(v) => VoxelSlice::F32(v),
            VoxelData::F64(v) => VoxelSlice::F64(v),
        }
    }
}

impl<'a> VoxelSlice<'a> {
    /// The voxel type.
    pub fn dtype(&self) -> DType {
        match self {
            VoxelSlice::U8(_) => DType::U8,
            VoxelSlice::I8(_) => DType::I8,
            VoxelSlice::U16(_) => DType::U16,
            VoxelSlice::I16(_) => DType::I16,
            VoxelSlice::U32(_) => DType::U32,
            VoxelSlice::I32(_) => DType::I32,
            VoxelSlice::F32(_) => DType::F32,
            VoxelSlice::F64(_) => DType::F64,
        }
    }

    /// Number of voxels.
    pub fn len(&self) -> usize {
        with_slice!(self, v => v.len())
    }

    /// True when there are no voxels.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The smallest and largest finite value (`(0, 0)` if there is none) and how many voxels
    /// are NaN or infinite.
    pub fn value_range(&self) -> ((f64, f64), usize) {
        fn mm<T: Voxel>(v: &[T]) -> ((f64, f64), usize) {
            let mut lo = f64::INFINITY;
            let mut hi = f64::NEG_INFINITY;
            let mut bad = 0;
            for &x in v {
                let f = x.to_f64();
                if !f.is_finite() {
                    bad += 1;
                    continue;
                }
                lo = lo.min(f);
                hi = hi.max(f);
            }
            (if lo > hi { (0.0, 0.0) } else { (lo, hi) }, bad)
        }
        with_slice!(self, v => mm(v))
    }

    /// A histogram with `bins` equal bins over `lo..=hi`; values outside count in the nearest
    /// end bin, NaN and infinite values not at all.
    pub fn histogram_over(&self, (lo, hi): (f64, f64), bins: usize) -> Histogram {
        let bins = bins.max(1);
        let mut counts = vec![0u64; bins];
        let scale = if hi > lo {
            bins as f64 / (hi - lo)
        } else {
            0.0
        };
        fn fill<T: Voxel>(v: &[T], lo: f64, scale: f64, counts: &mut [u64]) {
            let last = counts.len() - 1;
            for &x in v {
                let f = x.to_f64();
                if !f.is_finite() {
                    continue;
                }
                let b = ((f - lo) * scale).max(0.0) as usize;
                counts[b.min(last)] += 1;
            }
        }
        with_slice!(self, v => fill(v, lo, scale, &mut counts));
        Histogram {
            min: lo,
            max: hi,
            counts,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_borrowed_slice_has_the_owned_data_statistics() {
        let data = VoxelData::F32(vec![3.0, f32::NAN, -1.0, 7.5, f32::INFINITY]);
        let s = data.as_slice();
        assert_eq!((s.dtype(), s.len()), (DType::F32, 5));
        assert_eq!(s.value_range(), ((-1.0, 7.5), 2));
        let h = s.histogram_over((-1.0, 7.5), 2);
        assert_eq!(h.counts, vec![2, 1]);
    }
}
