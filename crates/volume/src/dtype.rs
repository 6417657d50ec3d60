//! Voxel types and their native storage.

use std::fmt;
use std::str::FromStr;

/// The type of one voxel, as stored in the file and kept in memory.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum DType {
    /// Unsigned 8-bit integer.
    U8,
    /// Signed 8-bit integer.
    I8,
    /// Unsigned 16-bit integer.
    U16,
    /// Signed 16-bit integer.
    I16,
    /// Unsigned 32-bit integer.
    U32,
    /// Signed 32-bit integer.
    I32,
    /// 32-bit IEEE float.
    F32,
    /// 64-bit IEEE float.
    F64,
}

impl DType {
    /// Every voxel type, smallest integer types first.
    pub const ALL: [DType; 8] = [
        DType::U8,
        DType::I8,
        DType::U16,
        DType::I16,
        DType::U32,
        DType::I32,
        DType::F32,
        DType::F64,
    ];

    /// Bytes per voxel.
    pub fn size(self) -> usize {
        match self {
            DType::U8 | DType::I8 => 1,
            DType::U16 | DType::I16 => 2,
            DType::U32 | DType::I32 | DType::F32 => 4,
            DType::F64 => 8,
        }
    }

    /// The short name used on the command line and in JSON (`u8`, `i16`, `f32`, ...).
    pub fn name(self) -> &'static str {
        match self {
            DType::U8 => "u8",
            DType::I8 => "i8",
            DType::U16 => "u16",
            DType::I16 => "i16",
            DType::U32 => "u32",
            DType::I32 => "i32",
            DType::F32 => "f32",
            DType::F64 => "f64",
        }
    }

    /// True for the two floating-point types.
    pub fn is_float(self) -> bool {
        matches!(self, DType::F32 | DType::F64)
    }

    /// The closed range of values the type can hold exactly as integers
    /// (for floats: the range of integers they represent without gaps).
    pub fn exact_range(self) -> (f64, f64) {
        match self {
            DType::U8 => (0.0, u8::MAX as f64),
            DType::I8 => (i8::MIN as f64, i8::MAX as f64),
            DType::U16 => (0.0, u16::MAX as f64),
            DType::I16 => (i16::MIN as f64, i16::MAX as f64),
            DType::U32 => (0.0, u32::MAX as f64),
            DType::I32 => (i32::MIN as f64, i32::MAX as f64),
            DType::F32 => (-16_777_216.0, 16_777_216.0),
            DType::F64 => (-9_007_199_254_740_992.0, 9_007_199_254_740_992.0),
        }
    }
}

impl fmt::Display for DType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The error of parsing a [`DType`] name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown voxel type '{0}' (expected one of u8, i8, u16, i16, u32, i32, f32, f64)")]
pub struct UnknownDType(pub String);

impl FromStr for DType {
    type Err = UnknownDType;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        DType::ALL
            .into_iter()
            .find(|t| t.name() == s)
            .ok_or_else(|| UnknownDType(s.to_string()))
    }
}

/// A voxel type that can be stored natively in a [`VoxelData`].
pub trait Voxel: Copy + Send + Sync + PartialOrd + 'static {
    /// The matching [`DType`].
    const DTYPE: DType;
    /// The value as `f64` (exact for every type but `f64` itself, which is the identity).
    fn to_f64(self) -> f64;
    /// Converts from `f64`, saturating at the type's limits and rounding to nearest for integers.
    fn from_f64(v: f64) -> Self;
    /// Decodes one little-endian voxel from exactly `size()` bytes.
    fn from_le(b: &[u8]) -> Self;
    /// Decodes one big-endian voxel from exactly `size()` bytes.
    fn from_be(b: &[u8]) -> Self;
    /// Appends the little-endian bytes of the voxel.
    fn write_le(self, out: &mut Vec<u8>);
}

macro_rules! impl_voxel {
    ($t:ty, $d:expr, int) => {
        impl Voxel for $t {
            const DTYPE: DType = $d;
            #[inline]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline]
            fn from_f64(v: f64) -> Self {
                // `as` saturates and maps NaN to 0 since Rust 1.45.
                v.round() as $t
            }
            #[inline]
            fn from_le(b: &[u8]) -> Self {
                <$t>::from_le_bytes(b.try_into().expect("voxel byte width"))
            }
            #[inline]
            fn from_be(b: &[u8]) -> Self {
                <$t>::from_be_bytes(b.try_into().expect("voxel byte width"))
            }
            #[inline]
            fn write_le(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
        }
    };
    ($t:ty, $d:expr, float) => {
        impl Voxel for $t {
            const DTYPE: DType = $d;
            #[inline]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline]
            fn from_f64(v: f64) -> Self {
                v as $t
            }
            #[inline]
            fn from_le(b: &[u8]) -> Self {
                <$t>::from_le_bytes(b.try_into().expect("voxel byte width"))
            }
            #[inline]
            fn from_be(b: &[u8]) -> Self {
                <$t>::from_be_bytes(b.try_into().expect("voxel byte width"))
            }
            #[inline]
            fn write_le(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
        }
    };
}

impl_voxel!(u8, DType::U8, int);
impl_voxel!(i8, DType::I8, int);
impl_voxel!(u16, DType::U16, int);
impl_voxel!(i16, DType::I16, int);
impl_voxel!(u32, DType::U32, int);
impl_voxel!(i32, DType::I32, int);
impl_voxel!(f32, DType::F32, float);
impl_voxel!(f64, DType::F64, float);

/// Voxels in their native type, x fastest, then y, then z.
#[derive(Clone, Debug, PartialEq)]
pub enum VoxelData {
    /// `u8` voxels.
    U8(Vec<u8>),
    /// `i8` voxels.
    I8(Vec<i8>),
    /// `u16` voxels.
    U16(Vec<u16>),
    /// `i16` voxels.
    I16(Vec<i16>),
    /// `u32` voxels.
    U32(Vec<u32>),
    /// `i32` voxels.
    I32(Vec<i32>),
    /// `f32` voxels.
    F32(Vec<f32>),
    /// `f64` voxels.
    F64(Vec<f64>),
}

/// Runs `$body` with `$v` bound to the typed `Vec` inside a [`VoxelData`].
#[macro_export]
macro_rules! with_voxels {
    ($data:expr, $v:ident => $body:expr) => {
        match $data {
            $crate::VoxelData::U8($v) => $body,
            $crate::VoxelData::I8($v) => $body,
            $crate::VoxelData::U16($v) => $body,
            $crate::VoxelData::I16($v) => $body,
            $crate::VoxelData::U32($v) => $body,
            $crate::VoxelData::I32($v) => $body,
            $crate::VoxelData::F32($v) => $body,
            $crate::VoxelData::F64($v) => $body,
        }
    };
}

/// The byte order of multi-byte voxels in a file.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Endian {
    /// Least significant byte first (x86, most files).
    #[default]
    Little,
    /// Most significant byte first.
    Big,
}

impl Endian {
    /// `Big` when `big`: for headers that say so with a flag.
    pub fn big_if(big: bool) -> Endian {
        if big { Endian::Big } else { Endian::Little }
    }
}

impl VoxelData {
    /// The voxel type.
    pub fn dtype(&self) -> DType {
        match self {
            VoxelData::U8(_) => DType::U8,
            VoxelData::I8(_) => DType::I8,
            VoxelData::U16(_) => DType::U16,
            VoxelData::I16(_) => DType::I16,
            VoxelData::U32(_) => DType::U32,
            VoxelData::I32(_) => DType::I32,
            VoxelData::F32(_) => DType::F32,
            VoxelData::F64(_) => DType::F64,
        }
    }

    /// Number of voxels.
    pub fn len(&self) -> usize {
        with_voxels!(self, v => v.len())
    }

    /// True when there are no voxels.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The voxel at linear index `i` as `f64`.
    pub fn get_f64(&self, i: usize) -> f64 {
        with_voxels!(self, v => v[i].to_f64())
    }

    /// Decodes packed bytes of type `dtype` in the given byte order.
    /// `bytes.len()` must be a multiple of the type size; the remainder is ignored.
    pub fn from_bytes(dtype: DType, bytes: &[u8], endian: Endian) -> VoxelData {
        let big_endian = endian == Endian::Big;
        fn decode<T: Voxel>(bytes: &[u8], big: bool) -> Vec<T> {
            let n = T::DTYPE.size();
            let chunks = bytes.chunks_exact(n);
            if big {
                chunks.map(T::from_be).collect()
            } else {
                chunks.map(T::from_le).collect()
            }
        }
        match dtype {
            DType::U8 => VoxelData::U8(bytes.to_vec()),
            DType::I8 => VoxelData::I8(bytes.iter().map(|&b| b as i8).collect()),
            DType::U16 => VoxelData::U16(decode(bytes, big_endian)),
            DType::I16 => VoxelData::I16(decode(bytes, big_endian)),
            DType::U32 => VoxelData::U32(decode(bytes, big_endian)),
            DType::I32 => VoxelData::I32(decode(bytes, big_endian)),
            DType::F32 => VoxelData::F32(decode(bytes, big_endian)),
            DType::F64 => VoxelData::F64(decode(bytes, big_endian)),
        }
    }

    /// The voxels as little-endian bytes.
    pub fn to_le_bytes(&self) -> Vec<u8> {
        if let VoxelData::U8(v) = self {
            return v.clone();
        }
        let mut out = Vec::with_capacity(self.len() * self.dtype().size());
        with_voxels!(self, v => for x in v { x.write_le(&mut out) });
        out
    }

    /// Converts every voxel through `f` into a new vector of type `dtype`.
    pub fn map_to(&self, dtype: DType, f: impl Fn(f64) -> f64 + Sync) -> VoxelData {
        fn conv<S: Voxel, T: Voxel>(src: &[S], f: &(impl Fn(f64) -> f64 + Sync)) -> Vec<T> {
            src.iter().map(|&s| T::from_f64(f(s.to_f64()))).collect()
        }
        macro_rules! to {
            ($t:ty) => {
                with_voxels!(self, v => conv::<_, $t>(v, &f))
            };
        }
        match dtype {
            DType::U8 => VoxelData::U8(to!(u8)),
            DType::I8 => VoxelData::I8(to!(i8)),
            DType::U16 => VoxelData::U16(to!(u16)),
            DType::I16 => VoxelData::I16(to!(i16)),
            DType::U32 => VoxelData::U32(to!(u32)),
            DType::I32 => VoxelData::I32(to!(i32)),
            DType::F32 => VoxelData::F32(to!(f32)),
            DType::F64 => VoxelData::F64(to!(f64)),
        }
    }
}

macro_rules! impl_from_vec {
    ($t:ty, $variant:ident) => {
        impl From<Vec<$t>> for VoxelData {
            fn from(v: Vec<$t>) -> Self {
                VoxelData::$variant(v)
            }
        }
    };
}
impl_from_vec!(u8, U8);
impl_from_vec!(i8, I8);
impl_from_vec!(u16, U16);
impl_from_vec!(i16, I16);
impl_from_vec!(u32, U32);
impl_from_vec!(i32, I32);
impl_from_vec!(f32, F32);
impl_from_vec!(f64, F64);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for t in DType::ALL {
            assert_eq!(t.name().parse::<DType>().unwrap(), t);
        }
        assert!("u64".parse::<DType>().is_err());
    }

    #[test]
    fn bytes_round_trip_both_endians() {
        let v = VoxelData::I16(vec![-1024, 0, 2248, i16::MIN, i16::MAX]);
        let le = v.to_le_bytes();
        assert_eq!(VoxelData::from_bytes(DType::I16, &le, Endian::Little), v);
        let be: Vec<u8> = le.chunks(2).flat_map(|c| [c[1], c[0]]).collect();
        assert_eq!(VoxelData::from_bytes(DType::I16, &be, Endian::Big), v);
    }

    #[test]
    fn integer_conversion_rounds_and_saturates() {
        assert_eq!(u8::from_f64(300.0), 255);
        assert_eq!(u8::from_f64(-3.0), 0);
        assert_eq!(i16::from_f64(2.5), 3);
        assert_eq!(i16::from_f64(f64::NAN), 0);
    }
}
