//! Four f32 lanes: value and gradient interpolated together. SSE2 is part of x86-64's baseline, so
//! the fast path needs no runtime detection and the binary stays portable; other targets use
//! plain arrays (which their compilers vectorise as they can).

#[cfg(target_arch = "x86_64")]
mod imp {
    use std::arch::x86_64::*;

    /// Four f32 lanes.
    #[derive(Clone, Copy, Debug)]
    pub struct F4(__m128);

    impl F4 {
        /// From an array.
        #[inline(always)]
        pub fn new(a: [f32; 4]) -> F4 {
            // SAFETY: SSE2 is always available on x86-64; the load is unaligned.
            F4(unsafe { _mm_loadu_ps(a.as_ptr()) })
        }
        /// All lanes `x`.
        #[inline(always)]
        pub fn splat(x: f32) -> F4 {
            // SAFETY: SSE2 baseline.
            F4(unsafe { _mm_set1_ps(x) })
        }
        /// `self + (b - self) * t`.
        #[inline(always)]
        pub fn lerp(self, b: F4, t: F4) -> F4 {
            // SAFETY: SSE2 baseline.
            F4(unsafe { _mm_add_ps(self.0, _mm_mul_ps(_mm_sub_ps(b.0, self.0), t.0)) })
        }
        /// To an array.
        #[inline(always)]
        pub fn to_array(self) -> [f32; 4] {
            let mut a = [0f32; 4];
            // SAFETY: SSE2 baseline; the store is unaligned.
            unsafe { _mm_storeu_ps(a.as_mut_ptr(), self.0) };
            a
        }
        /// Four i32 as f32.
        #[inline(always)]
        pub fn from_i32(v: [i32; 4]) -> F4 {
            // SAFETY: SSE2 baseline; the unaligned load reads exactly the 16 bytes of `v`.
            F4(unsafe { _mm_cvtepi32_ps(_mm_loadu_si128(v.as_ptr() as *const __m128i)) })
        }
        /// Eight signed bytes as two vectors of four.
        #[inline(always)]
        pub fn from_i8x8(b: &[i8; 8]) -> (F4, F4) {
            // SAFETY: SSE2 baseline; `_mm_loadl_epi64` reads exactly the 8 bytes of `b`.
            unsafe {
                let x = _mm_loadl_epi64(b.as_ptr() as *const __m128i);
                let w = _mm_srai_epi16(_mm_unpacklo_epi8(x, x), 8);
                let lo = _mm_srai_epi32(_mm_unpacklo_epi16(w, w), 16);
                let hi = _mm_srai_epi32(_mm_unpackhi_epi16(w, w), 16);
                (F4(_mm_cvtepi32_ps(lo)), F4(_mm_cvtepi32_ps(hi)))
            }
        }
    }
}

#[cfg(not(target_arch = "x86_64"))]
mod imp {
    /// Four f32 lanes.
    #[derive(Clone, Copy, Debug)]
    pub struct F4([f32; 4]);

    impl F4 {
        /// From an array.
        #[inline(always)]
        pub fn new(a: [f32; 4]) -> F4 {
            F4(a)
        }
        /// All lanes `x`.
        #[inline(always)]
        pub fn splat(x: f32) -> F4 {
            F4([x; 4])
        }
        /// `self + (b - self) * t`.
        #[inline(always)]
        pub fn lerp(self, b: F4, t: F4) -> F4 {
            F4([0, 1, 2, 3].map(|i| self.0[i] + (b.0[i] - self.0[i]) * t.0[i]))
        }
        /// To an array.
        #[inline(always)]
        pub fn to_array(self) -> [f32; 4] {
            self.0
        }
        /// Four i32 as f32.
        #[inline(always)]
        pub fn from_i32(v: [i32; 4]) -> F4 {
            F4(v.map(|i| i as f32))
        }
        /// Eight signed bytes as two vectors of four.
        #[inline(always)]
        pub fn from_i8x8(b: &[i8; 8]) -> (F4, F4) {
            (
                F4([0, 1, 2, 3].map(|i| b[i] as f32)),
                F4([4, 5, 6, 7].map(|i| b[i] as f32)),
            )
        }
    }
}

pub use imp::F4;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conversions_sign_extend() {
        let (a, b) = F4::from_i8x8(&[-128, -1, 0, 127, 5, -5, 64, -64]);
        assert_eq!(a.to_array(), [-128.0, -1.0, 0.0, 127.0]);
        assert_eq!(b.to_array(), [5.0, -5.0, 64.0, -64.0]);
        let c = F4::from_i32([-8064, -1, 0, 8064]);
        assert_eq!(c.to_array(), [-8064.0, -1.0, 0.0, 8064.0]);
        let l = F4::new([0.0, 1.0, 2.0, 3.0]).lerp(F4::splat(4.0), F4::splat(0.5));
        assert_eq!(l.to_array(), [2.0, 2.5, 3.0, 3.5]);
    }
}
