//! How one voxel's value and gradient are stored: a word per voxel in one of three formats.

use crate::simd::F4;
use vge_volume::DType;

/// Rounds half away from zero without a libm call (x86-64's baseline has no round instruction).
#[inline]
fn round(x: f32) -> f32 {
    (x + 0.5f32.copysign(x)).trunc()
}

/// How a word stores its lanes (the packet walk's gathers and unpacking follow it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// Four i8: value and gradient ([`Word`] for `[i8; 4]`).
    I8,
    /// A 16-bit value and a 24-bit gradient with a shared exponent ([`Packed16`]).
    Packed16,
    /// Four f32.
    F32,
}

impl Format {
    /// True when the gradient lanes are in units of a per-grid gradient unit (multiplied in
    /// after the trilinear interpolation).
    pub const fn scaled(self) -> bool {
        matches!(self, Format::Packed16)
    }

    /// The format a volume of `dtype` is stored in: 8-bit types as four i8, 16-bit ones packed,
    /// everything else as f32 ([`super::AnyGrid::from_voxels`] follows it).
    pub const fn of(dtype: DType) -> Format {
        match dtype {
            DType::U8 | DType::I8 => Format::I8,
            DType::U16 | DType::I16 => Format::Packed16,
            _ => Format::F32,
        }
    }

    /// Bytes of one word in this format.
    pub const fn word_bytes(self) -> usize {
        match self {
            Format::I8 => std::mem::size_of::<[i8; 4]>(),
            Format::Packed16 => std::mem::size_of::<Packed16>(),
            Format::F32 => std::mem::size_of::<[f32; 4]>(),
        }
    }
}

/// One voxel's value and gradient in the grid's storage type.
pub trait Word: Copy + Default + Send + Sync + 'static {
    /// Lane 0: the value (in sample units); lanes 1-3: the gradient per voxel step, in units of
    /// the grid's gradient unit when [`Format::scaled`] (else in sample units).
    fn unpack(self) -> F4;
    /// The two words `pair[0]` and `pair[1]` (x neighbours, adjacent in memory) at once.
    #[inline(always)]
    fn unpack_pair(pair: &[Self; 2]) -> (F4, F4) {
        (pair[0].unpack(), pair[1].unpack())
    }
    /// Packs a sample value and gradient (in the units [`Word::unpack`] gives), saturating.
    fn pack(v: f32, g: [f32; 3]) -> Self;
    /// The lanes' layout, for the packet walk.
    const FORMAT: Format;
}

impl Word for [i8; 4] {
    const FORMAT: Format = Format::I8;
    #[inline(always)]
    fn unpack(self) -> F4 {
        F4::new([
            self[0] as f32,
            self[1] as f32,
            self[2] as f32,
            self[3] as f32,
        ])
    }
    #[inline(always)]
    fn unpack_pair(pair: &[Self; 2]) -> (F4, F4) {
        // SAFETY: [[i8; 4]; 2] and [i8; 8] have the same size, alignment and layout.
        F4::from_i8x8(unsafe { &*(pair as *const [Self; 2] as *const [i8; 8]) })
    }
    fn pack(v: f32, g: [f32; 3]) -> Self {
        let q = |x: f32| round(x).clamp(-127.0, 127.0) as i8;
        [v as i8, q(g[0]), q(g[1]), q(g[2])]
    }
}

/// A 16-bit voxel in 5 bytes: the value as i16 (little-endian, bytes 0-1), then a 24-bit
/// gradient (bytes 2-4, little-endian): three 7-bit signed mantissas (bits 0-6, 7-13, 14-20) and
/// a shared 3-bit exponent `e` (bits 21-23), the component being `mantissa * 2^e` gradient
/// units. The largest component keeps 6-7 significant bits at every magnitude (a direction
/// within about half a degree), where four i16 lanes took 8 bytes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(transparent)]
pub struct Packed16(pub(crate) [u8; 5]);

/// Gradient units a [`Packed16`] component can reach: 63 * 2^7.
pub(crate) const PACKED_GRADIENT_MAX: f32 = 63.0 * 128.0;

impl Packed16 {
    /// The 24 gradient bits.
    #[inline(always)]
    fn gradient_bits(self) -> u32 {
        let b = self.0;
        b[2] as u32 | (b[3] as u32) << 8 | (b[4] as u32) << 16
    }
}

/// The three components of 24 gradient bits, `mantissa * 2^e` (at most 63 * 128 in
/// magnitude, so exact as f32): each 7-bit mantissa moved to the top 7 bits (the fields below
/// it cleared), then shifted down arithmetically by 25 - e.
#[inline(always)]
pub(crate) fn decode_gradient_i(bits: u32) -> [i32; 3] {
    const TOP: u32 = 0xFE00_0000;
    let n = 25 - (bits >> 21);
    [
        (bits << 25) as i32 >> n,
        ((bits << 18) & TOP) as i32 >> n,
        ((bits << 11) & TOP) as i32 >> n,
    ]
}

/// [`decode_gradient_i`] as f32.
#[cfg(test)]
fn decode_gradient(bits: u32) -> [f32; 3] {
    decode_gradient_i(bits).map(|c| c as f32)
}

/// The 24 gradient bits of `g` (gradient units): the smallest exponent whose mantissas fit;
/// then, at exponents above 0, of the mantissas rounded down or up per component the ones
/// nearest `g` in direction (what the shading sees: cthead's CT scenes 0.03-0.04 points of
/// E_rel closer to the full-precision reference than rounding each to nearest); at exponent 0,
/// each to nearest, so weak gradients are not lengthened.
pub(crate) fn encode_gradient(g: [f32; 3]) -> u32 {
    let g = g.map(|c| if c.is_nan() { 0.0 } else { c });
    let m = g.iter().fold(0f32, |a, v| a.max(v.abs()));
    let mut e = 0u32;
    while e < 7 && round(m / (1u32 << e) as f32) > 63.0 {
        e += 1;
    }
    let p = (1u32 << e) as f32;
    let t = g.map(|c| (c / p).clamp(-63.0, 63.0));
    let mut best = t.map(round);
    if e > 0 {
        // The largest component is at least 31.5 here, so no candidate is the zero vector.
        let mut best_cos = f32::NEG_INFINITY;
        for k in 0..8 {
            let q: [f32; 3] = [0, 1, 2].map(|a| {
                let c = if k >> a & 1 == 0 {
                    t[a].floor()
                } else {
                    t[a].ceil()
                };
                c.clamp(-63.0, 63.0)
            });
            let len = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt();
            let cos = (q[0] * t[0] + q[1] * t[1] + q[2] * t[2]) / len;
            if cos > best_cos {
                best_cos = cos;
                best = q;
            }
        }
    }
    let q = |x: f32| (x as i32 as u32) & 0x7f;
    q(best[0]) | q(best[1]) << 7 | q(best[2]) << 14 | e << 21
}

impl Word for Packed16 {
    const FORMAT: Format = Format::Packed16;
    #[inline(always)]
    fn unpack(self) -> F4 {
        let v = i16::from_le_bytes([self.0[0], self.0[1]]) as i32;
        let [gx, gy, gz] = decode_gradient_i(self.gradient_bits());
        F4::from_i32([v, gx, gy, gz])
    }
    #[inline(always)]
    fn unpack_pair(pair: &[Self; 2]) -> (F4, F4) {
        // The 10 bytes as a u64 and a u16: value 0 in bits 0-15, gradient 0 in 16-39, value 1
        // in 40-55, gradient 1 in 56-63 and the u16.
        let b = pair.map(|w| w.0);
        let lo = u64::from_le_bytes([
            b[0][0], b[0][1], b[0][2], b[0][3], b[0][4], b[1][0], b[1][1], b[1][2],
        ]);
        let hi = u16::from_le_bytes([b[1][3], b[1][4]]) as u32;
        let g0 = decode_gradient_i((lo >> 16) as u32 & 0xFF_FFFF);
        let g1 = decode_gradient_i((lo >> 56) as u32 | hi << 8);
        (
            F4::from_i32([lo as i16 as i32, g0[0], g0[1], g0[2]]),
            F4::from_i32([(lo >> 40) as i16 as i32, g1[0], g1[1], g1[2]]),
        )
    }
    fn pack(v: f32, g: [f32; 3]) -> Self {
        let [v0, v1] = (v.clamp(-32768.0, 32767.0) as i16).to_le_bytes();
        let [g0, g1, g2, _] = encode_gradient(g).to_le_bytes();
        Packed16([v0, v1, g0, g1, g2])
    }
}

impl Word for [f32; 4] {
    const FORMAT: Format = Format::F32;
    #[inline(always)]
    fn unpack(self) -> F4 {
        F4::new(self)
    }
    fn pack(v: f32, g: [f32; 3]) -> Self {
        [v, g[0], g[1], g[2]]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn packed_gradients_round_trip_within_their_precision() {
        // Every exponent, signs, a component 0, saturation and NaN.
        let cases = [
            [0.0, 0.0, 0.0],
            [0.4, -0.2, 0.0],
            [63.0, -63.0, 1.0],
            [64.0, 3.0, -2.0],
            [500.0, -250.3, 17.7],
            [-1000.0, 999.0, 0.5],
            [8064.0, -8064.0, 4000.0],
            [1e9, 2.0, -3.0],
            [f32::NAN, 5.0, -5.0],
        ];
        for g in cases {
            let bits = encode_gradient(g);
            assert_eq!(bits >> 24, 0, "24 bits");
            let d = decode_gradient(bits);
            let e = bits >> 21;
            for a in 0..3 {
                let want = if g[a].is_nan() {
                    0.0
                } else {
                    g[a].clamp(-8064.0, 8064.0)
                };
                // Rounding down or up: within one mantissa step of 2^e.
                assert!((d[a] - want).abs() <= (1u32 << e) as f32, "{g:?} -> {d:?}");
            }
            // The word round trip keeps the value and the decoded gradient.
            let w = Packed16::pack(-1234.0, g);
            let u = w.unpack().to_array();
            assert_eq!(u, [-1234.0, d[0], d[1], d[2]]);
        }
        // Exponent 0 is plain rounding; the largest component keeps 6-7 bits above it.
        assert_eq!(
            decode_gradient(encode_gradient([3.4, -3.6, 0.0])),
            [3.0, -4.0, 0.0]
        );
        let d = decode_gradient(encode_gradient([1000.0, 10.0, -10.0]));
        assert!((d[0] - 1000.0).abs() <= 8.0 && d[0] % 16.0 == 0.0, "{d:?}");
    }
}
