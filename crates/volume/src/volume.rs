//! The volume: a geometry, native voxels and what is known about their units.

use crate::{DType, Error, Geometry, VoxelData};

/// A linear map from stored values to physical values (`value = stored * slope + intercept`),
/// e.g. DICOM's RescaleSlope/RescaleIntercept to Hounsfield units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rescale {
    /// Multiplier.
    pub slope: f64,
    /// Offset added after the multiplication.
    pub intercept: f64,
}

impl Rescale {
    /// The identity map.
    pub const IDENTITY: Rescale = Rescale {
        slope: 1.0,
        intercept: 0.0,
    };

    /// True for slope 1 and intercept 0.
    pub fn is_identity(&self) -> bool {
        self.slope == 1.0 && self.intercept == 0.0
    }

    /// The range stored values `lo..=hi` take, smallest first (infinite if they overflow).
    pub fn range_of(&self, (lo, hi): (f64, f64)) -> (f64, f64) {
        let (a, b) = (
            lo * self.slope + self.intercept,
            hi * self.slope + self.intercept,
        );
        (a.min(b), a.max(b))
    }
}

/// What is known about the meaning of the values.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Metadata {
    /// Physical units of the values, e.g. `"HU"` for CT in Hounsfield units.
    pub units: Option<String>,
    /// The rescale that was applied to the stored values to give the voxels, if any.
    pub rescale: Option<Rescale>,
    /// Modality or kind of data when the file says (`"CT"`, `"MR"`, ...).
    pub modality: Option<String>,
    /// Things a user should know about how the volume was read (irregular slice spacing, ...).
    pub warnings: Vec<String>,
}

/// A histogram of voxel values over equal-width bins spanning the value range.
#[derive(Clone, Debug, PartialEq)]
pub struct Histogram {
    /// Lower edge of the first bin.
    pub min: f64,
    /// Upper edge of the last bin.
    pub max: f64,
    /// Voxel count per bin.
    pub counts: Vec<u64>,
}

impl Histogram {
    /// Width of one bin.
    pub fn bin_width(&self) -> f64 {
        (self.max - self.min) / self.counts.len() as f64
    }
}

/// A 3D scalar volume: geometry plus native voxels.
#[derive(Clone, Debug, PartialEq)]
pub struct Volume {
    geometry: Geometry,
    data: VoxelData,
    range: (f64, f64),
    non_finite: usize,
    /// Units, applied rescale and warnings.
    pub meta: Metadata,
}

impl Volume {
    /// Builds a volume, checking the geometry and that the voxel count matches the dims.
    pub fn new(geometry: Geometry, data: VoxelData) -> Result<Volume, Error> {
        geometry.validate()?;
        let expected = geometry.voxel_count().unwrap_or(usize::MAX);
        if data.len() != expected {
            return Err(Error::Geometry(format!(
                "{} voxels for dimensions {:?} ({} expected)",
                data.len(),
                geometry.dims,
                expected
            )));
        }
        let (range, non_finite) = value_range(&data);
        let mut meta = Metadata::default();
        if non_finite > 0 {
            meta.warnings.push(non_finite_note(non_finite));
        }
        Ok(Volume {
            geometry,
            data,
            range,
            non_finite,
            meta,
        })
    }

    /// The placement in world space.
    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }

    /// Replaces origin and direction (dims and spacing stay).
    pub fn set_orientation(
        &mut self,
        origin: [f64; 3],
        direction: [[f64; 3]; 3],
    ) -> Result<(), Error> {
        let mut g = self.geometry.clone();
        g.origin = origin;
        g.direction = direction;
        g.validate()?;
        self.geometry = g;
        Ok(())
    }

    /// Number of voxels along x, y, z.
    pub fn dims(&self) -> [usize; 3] {
        self.geometry.dims
    }

    /// Voxel spacing along x, y, z.
    pub fn spacing(&self) -> [f64; 3] {
        self.geometry.spacing
    }

    /// The smallest voxel spacing.
    pub fn min_spacing(&self) -> f64 {
        self.geometry.min_spacing()
    }

    /// The native voxels.
    pub fn data(&self) -> &VoxelData {
        &self.data
    }

    /// Takes the voxels out.
    pub fn into_data(self) -> VoxelData {
        self.data
    }

    /// The voxel type.
    pub fn dtype(&self) -> DType {
        self.data.dtype()
    }

    /// Number of voxels.
    pub fn voxel_count(&self) -> usize {
        self.data.len()
    }

    /// Bytes the voxels occupy in memory.
    pub fn size_in_bytes(&self) -> usize {
        self.data.len() * self.dtype().size()
    }

    /// Smallest and largest finite value (NaNs and infinities left out; `(0, 0)` if there is
    /// no finite value).
    pub fn range(&self) -> (f64, f64) {
        self.range
    }

    /// How many voxels are NaN or infinite (only float volumes have any). The range and the
    /// histogram leave them out; the renderer reads them as the nearest end of the range (NaN
    /// as the low end, which most transfer functions make empty).
    pub fn non_finite(&self) -> usize {
        self.non_finite
    }

    /// Linear index of voxel `(x, y, z)`.
    pub fn index(&self, x: usize, y: usize, z: usize) -> usize {
        let [nx, ny, _] = self.geometry.dims;
        x + nx * (y + ny * z)
    }

    /// The voxel at `(x, y, z)` as `f64`.
    pub fn get(&self, x: usize, y: usize, z: usize) -> f64 {
        self.data.get_f64(self.index(x, y, z))
    }

    /// The voxels of the box `lo..hi` (exclusive, per axis) as a volume of their own, placed
    /// where they lie in this one (the origin moved to voxel `lo`); its value range is its own.
    /// `None` when the box is empty or reaches past the volume.
    pub fn region(&self, lo: [usize; 3], hi: [usize; 3]) -> Option<Volume> {
        let dims = self.dims();
        if (0..3).any(|a| lo[a] >= hi[a] || hi[a] > dims[a]) {
            return None;
        }
        let n = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
        fn cut<T: Copy>(v: &[T], dims: [usize; 3], lo: [usize; 3], n: [usize; 3]) -> Vec<T> {
            let mut out = Vec::with_capacity(n[0] * n[1] * n[2]);
            for z in lo[2]..lo[2] + n[2] {
                for y in lo[1]..lo[1] + n[1] {
                    let at = lo[0] + dims[0] * (y + dims[1] * z);
                    out.extend_from_slice(&v[at..at + n[0]]);
                }
            }
            out
        }
        let data = match &self.data {
            VoxelData::U8(v) => VoxelData::U8(cut(v, dims, lo, n)),
            VoxelData::I8(v) => VoxelData::I8(cut(v, dims, lo, n)),
            VoxelData::U16(v) => VoxelData::U16(cut(v, dims, lo, n)),
            VoxelData::I16(v) => VoxelData::I16(cut(v, dims, lo, n)),
            VoxelData::U32(v) => VoxelData::U32(cut(v, dims, lo, n)),
            VoxelData::I32(v) => VoxelData::I32(cut(v, dims, lo, n)),
            VoxelData::F32(v) => VoxelData::F32(cut(v, dims, lo, n)),
            VoxelData::F64(v) => VoxelData::F64(cut(v, dims, lo, n)),
        };
        let mut g = self.geometry.clone();
        g.origin = g.index_to_world(lo.map(|x| x as f64));
        g.dims = n;
        let mut v = Volume::new(g, data).ok()?;
        v.meta = self.meta.clone();
        Some(v)
    }

    /// A histogram with `bins` equal bins over the value range.
    pub fn histogram(&self, bins: usize) -> Histogram {
        self.histogram_over(self.range, bins)
    }

    /// A histogram with `bins` equal bins over `lo..=hi` (a larger volume's range, for a part
    /// of it: the parts' histograms then add up to the whole's); values outside count in the
    /// nearest end bin.
    pub fn histogram_over(&self, range: (f64, f64), bins: usize) -> Histogram {
        self.data.as_slice().histogram_over(range, bins)
    }

    /// Applies `value = stored * slope + intercept` and records it, choosing the voxel type so
    /// that nothing is lost: integer slope and intercept keep an integer type (the smallest one
    /// that holds the new range, e.g. `u16` CT to `i16` HU); otherwise `f32` for data of up to
    /// 16 bits and `f32` input, `f64` for wider integers and `f64` input.
    pub fn rescaled(mut self, r: Rescale) -> Result<Volume, Error> {
        if !(r.slope.is_finite() && r.intercept.is_finite()) || r.slope == 0.0 {
            return Err(Error::Rescale(format!(
                "slope {} and intercept {} must be finite and the slope non-zero",
                r.slope, r.intercept
            )));
        }
        if r.is_identity() {
            return Ok(self);
        }
        let src = self.dtype();
        let (lo, hi) = self.range;
        let (nlo, nhi) = r.range_of(self.range);
        if !(nlo.is_finite() && nhi.is_finite()) {
            return Err(Error::Rescale(format!(
                "slope {:?} and intercept {:?} take the values {lo}..{hi} past the largest number ({nlo:?}..{nhi:?})",
                r.slope, r.intercept
            )));
        }
        let integral = r.slope.fract() == 0.0 && r.intercept.fract() == 0.0;
        let target = if integral && !src.is_float() {
            DType::ALL[..6]
                .iter()
                .copied()
                .find(|t| {
                    let (tl, th) = t.exact_range();
                    nlo >= tl && nhi <= th
                })
                .unwrap_or(DType::F64)
        } else if matches!(
            src,
            DType::U8 | DType::I8 | DType::U16 | DType::I16 | DType::F32
        ) && nlo.abs().max(nhi.abs()) <= f32::MAX as f64
        {
            DType::F32
        } else {
            DType::F64
        };
        self.data = self.data.map_to(target, |v| v * r.slope + r.intercept);
        // Finite values stay finite (checked above), so the count of non-finite ones is the same.
        self.range = value_range(&self.data).0;
        self.meta.rescale = Some(r);
        Ok(self)
    }

    /// Converts to `dtype`. With `rescale_to_full_range`, the value range is mapped linearly onto
    /// the target's full integer range (`u8`: 0..255, `u16`: 0..65535); floats keep values.
    /// Without it, values that the target cannot hold exactly are an error, never a silent loss.
    pub fn converted(&self, dtype: DType, rescale_to_full_range: bool) -> Result<Volume, Error> {
        let (lo, hi) = self.range;
        let mut meta = self.meta.clone();
        let data = if rescale_to_full_range && !dtype.is_float() {
            let (tl, th) = dtype.exact_range();
            let th = th.min(u32::MAX as f64);
            let scale = if hi > lo { (th - tl) / (hi - lo) } else { 0.0 };
            meta.units = None;
            meta.warnings.push(format!(
                "values {lo}..{hi} were mapped linearly onto {tl}..{th} ({dtype})"
            ));
            self.data.map_to(dtype, |v| tl + (v - lo) * scale)
        } else {
            let (tl, th) = dtype.exact_range();
            if lo < tl || hi > th {
                return Err(Error::Rescale(format!(
                    "values {lo}..{hi} do not fit in {dtype} ({tl}..{th}); map them onto its range with a rescale (vge convert --rescale auto)"
                )));
            }
            let src_float = self.dtype().is_float();
            if src_float && !dtype.is_float() && has_fraction(&self.data) {
                return Err(Error::Rescale(format!(
                    "{} values with fractions cannot be stored as {dtype} without loss; map them onto its range with a rescale (vge convert --rescale auto)",
                    self.dtype()
                )));
            }
            if self.dtype() == DType::F64 && dtype == DType::F32 && !fits_f32(&self.data) {
                return Err(Error::Rescale(
                    "f64 values would lose precision as f32".into(),
                ));
            }
            self.data.map_to(dtype, |v| v)
        };
        let mut v = Volume::new(self.geometry.clone(), data)?;
        v.meta = meta;
        Ok(v)
    }
}

fn has_fraction(d: &VoxelData) -> bool {
    match d {
        VoxelData::F32(v) => v.iter().any(|x| x.fract() != 0.0),
        VoxelData::F64(v) => v.iter().any(|x| x.fract() != 0.0),
        _ => false,
    }
}

fn fits_f32(d: &VoxelData) -> bool {
    match d {
        VoxelData::F64(v) => v.iter().all(|&x| (x as f32) as f64 == x || x.is_nan()),
        _ => true,
    }
}

/// The smallest and largest finite value (`(0, 0)` if there is none), and how many values are
/// not finite.
fn value_range(data: &VoxelData) -> ((f64, f64), usize) {
    data.as_slice().value_range()
}

/// The note a volume with NaN or infinite voxels carries.
fn non_finite_note(n: usize) -> String {
    format!(
        "{n} voxel{} NaN or infinite: the range and histogram leave them out, and rendering reads them as the nearest end of the range (NaN as the low end)",
        if n == 1 { " is" } else { "s are" }
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vol(data: VoxelData, n: usize) -> Volume {
        Volume::new(Geometry::new([n, 1, 1], [1.0; 3]), data).unwrap()
    }

    #[test]
    fn range_and_histogram() {
        let v = vol(VoxelData::U8(vec![0, 10, 10, 255]), 4);
        assert_eq!(v.range(), (0.0, 255.0));
        let h = v.histogram(2);
        assert_eq!(h.counts, vec![3, 1]);
        let f = vol(VoxelData::F32(vec![f32::NAN, 1.0, -2.0]), 3);
        assert_eq!(f.range(), (-2.0, 1.0));
        assert_eq!(f.histogram(4).counts.iter().sum::<u64>(), 2);
        // Infinities are left out like NaN, and counted.
        let data = vec![f32::INFINITY, 1.0, f32::NEG_INFINITY, f32::NAN, 3.0];
        let f = vol(VoxelData::F32(data), 5);
        assert_eq!((f.range(), f.non_finite()), ((1.0, 3.0), 3));
        assert_eq!(f.histogram(4).counts.iter().sum::<u64>(), 2);
        assert!(f.meta.warnings[0].starts_with("3 voxels are NaN or infinite"));
        let all = vol(VoxelData::F64(vec![f64::NAN; 2]), 2);
        assert_eq!((all.range(), all.non_finite()), ((0.0, 0.0), 2));
        assert!(vol(VoxelData::U8(vec![1]), 1).meta.warnings.is_empty());
    }

    #[test]
    fn count_must_match_dims() {
        assert!(
            Volume::new(
                Geometry::new([3, 1, 1], [1.0; 3]),
                VoxelData::U8(vec![1, 2])
            )
            .is_err()
        );
    }

    #[test]
    fn ct_rescale_to_hu_is_i16() {
        let v = vol(VoxelData::U16(vec![0, 1024, 3272]), 3);
        let hu = v
            .rescaled(Rescale {
                slope: 1.0,
                intercept: -1024.0,
            })
            .unwrap();
        assert_eq!(hu.data(), &VoxelData::I16(vec![-1024, 0, 2248]));
        assert_eq!(hu.range(), (-1024.0, 2248.0));
    }

    #[test]
    fn fractional_rescale_is_float() {
        let v = vol(VoxelData::I16(vec![-2, 4]), 2);
        let r = v
            .rescaled(Rescale {
                slope: 0.5,
                intercept: 0.25,
            })
            .unwrap();
        assert_eq!(r.data(), &VoxelData::F32(vec![-0.75, 2.25]));
    }

    #[test]
    fn rescales_that_overflow_are_refused_or_widened() {
        let v = vol(VoxelData::U16(vec![0, 2]), 2);
        let huge = Rescale {
            slope: 1e308,
            intercept: 0.0,
        };
        let e = v.clone().rescaled(huge).unwrap_err().to_string();
        assert!(
            e.contains("slope 1e308") && e.contains("past the largest"),
            "{e}"
        );
        // Past f32's range but finite: f64, not infinities.
        let big = Rescale {
            slope: 1e300,
            intercept: 0.5,
        };
        let r = v.rescaled(big).unwrap();
        assert_eq!(
            (r.dtype(), r.non_finite(), r.range()),
            (DType::F64, 0, (0.5, 2e300))
        );
    }

    #[test]
    fn conversion_never_silently_loses() {
        let v = vol(VoxelData::I16(vec![-5, 300]), 2);
        assert!(v.converted(DType::U8, false).is_err());
        let u = v.converted(DType::U8, true).unwrap();
        assert_eq!(u.data(), &VoxelData::U8(vec![0, 255]));
        let f = v.converted(DType::F32, false).unwrap();
        assert_eq!(f.data(), &VoxelData::F32(vec![-5.0, 300.0]));
        let frac = vol(VoxelData::F32(vec![0.5, 1.0]), 2);
        assert!(frac.converted(DType::U16, false).is_err());
    }
}
