//! The vector instructions the packet walk is written in, as one trait with two instruction
//! sets behind it: AVX-512F (16 lanes, masks in mask registers) and AVX2 (8 lanes, masks as
//! all-ones lanes). Every operation is the IEEE operation the scalar walk does, lane by lane:
//! where AVX2 lacks an instruction (unsigned compares) it is built from exact
//! steps, so both give the scalar walk's bits.
//!
//! A value of an `Isa` type is proof that the CPU has its features: it is made only by
//! [`Isa::detect`]. The methods are `#[inline(always)]` and are only called from functions
//! compiled with those features (`kernel.rs`'s entry points), where the intrinsics inline.
//!
//! The file is long (about 900 lines): two tables of one-line methods, one per instruction set,
//! each with its SAFETY note; split, the two halves of a pair would only be further apart.

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;

/// An instruction set for packets of `LANES` rays.
pub(crate) trait Isa: Copy {
    /// Rays per packet.
    const LANES: usize;
    /// `LANES` f32.
    type F: Copy;
    /// `LANES` i32 (or u32, by the operation).
    type I: Copy;
    /// A lane mask.
    type M: Copy;
    /// `LANES / 2` f64: two of them hold the lanes of one `F` in f64.
    type D: Copy;

    /// The instruction set, when this CPU has it.
    fn detect() -> Option<Self>;

    /// The mask of lanes `0..n` whose bit is set in `bits`.
    fn mask(self, bits: u32) -> Self::M;
    fn bits(self, m: Self::M) -> u32;
    fn and(self, a: Self::M, b: Self::M) -> Self::M;
    fn or(self, a: Self::M, b: Self::M) -> Self::M;
    /// `a & !b`.
    fn andnot(self, a: Self::M, b: Self::M) -> Self::M;

    fn splat(self, x: f32) -> Self::F;
    fn add(self, a: Self::F, b: Self::F) -> Self::F;
    fn sub(self, a: Self::F, b: Self::F) -> Self::F;
    fn mul(self, a: Self::F, b: Self::F) -> Self::F;
    fn div(self, a: Self::F, b: Self::F) -> Self::F;
    /// `_mm*_min_ps`: `b` when either is NaN (as `f32::min` after `max(0.0)` in walk.rs's
    /// clamps, which these mirror).
    fn min(self, a: Self::F, b: Self::F) -> Self::F;
    fn max(self, a: Self::F, b: Self::F) -> Self::F;
    fn sqrt(self, a: Self::F) -> Self::F;
    fn abs(self, a: Self::F) -> Self::F;
    /// Ordered, quiet comparisons.
    fn lt(self, a: Self::F, b: Self::F) -> Self::M;
    fn le(self, a: Self::F, b: Self::F) -> Self::M;
    fn gt(self, a: Self::F, b: Self::F) -> Self::M;
    fn ge(self, a: Self::F, b: Self::F) -> Self::M;
    fn eq(self, a: Self::F, b: Self::F) -> Self::M;
    /// `a + b` on the lanes of `m`, `a` elsewhere.
    fn add_on(self, m: Self::M, a: Self::F, b: Self::F) -> Self::F;
    /// `b` on the lanes of `m`, `a` elsewhere.
    fn blend(self, m: Self::M, a: Self::F, b: Self::F) -> Self::F;
    /// i32 to f32.
    fn to_f(self, a: Self::I) -> Self::F;
    /// The lanes' bits as f32.
    fn bits_f(self, a: Self::I) -> Self::F;
    /// f32 to i32, truncating (the lanes are in i32's range).
    fn trunc_i(self, a: Self::F) -> Self::I;

    fn splat_i(self, x: i32) -> Self::I;
    fn add_i(self, a: Self::I, b: Self::I) -> Self::I;
    fn sub_i(self, a: Self::I, b: Self::I) -> Self::I;
    fn mul_i(self, a: Self::I, b: Self::I) -> Self::I;
    fn and_i(self, a: Self::I, b: Self::I) -> Self::I;
    fn shl<const N: u32>(self, a: Self::I) -> Self::I;
    /// Logical shift right.
    fn shr<const N: u32>(self, a: Self::I) -> Self::I;
    /// Arithmetic shift right.
    fn sar<const N: u32>(self, a: Self::I) -> Self::I;
    /// Logical shift right by each lane of `n` (below 32).
    fn shr_by(self, a: Self::I, n: Self::I) -> Self::I;
    /// Arithmetic right shift of each lane by its own count (0..=31).
    fn sar_by(self, a: Self::I, n: Self::I) -> Self::I;
    /// Signed `a >= b`.
    fn ge_i(self, a: Self::I, b: Self::I) -> Self::M;
    /// Signed `a > b`.
    fn gt_i(self, a: Self::I, b: Self::I) -> Self::M;
    /// Unsigned comparisons and maximum.
    fn le_u(self, a: Self::I, b: Self::I) -> Self::M;
    fn lt_u(self, a: Self::I, b: Self::I) -> Self::M;
    fn max_u(self, a: Self::I, b: Self::I) -> Self::I;
    fn add_on_i(self, m: Self::M, a: Self::I, b: Self::I) -> Self::I;
    fn blend_i(self, m: Self::M, a: Self::I, b: Self::I) -> Self::I;

    /// Zero f64 lanes.
    fn zero_d(self) -> Self::D;
    /// `acc + v as f64` on the lanes of `m` (lanes `0..LANES/2` in `acc[0]`, the rest in
    /// `acc[1]`), `acc` elsewhere.
    fn add_wide(self, m: Self::M, acc: [Self::D; 2], v: Self::F) -> [Self::D; 2];
    /// The f64 lanes into the first `LANES` values of an array.
    fn store_d(self, d: [Self::D; 2]) -> [f64; 16];

    /// The first `LANES` values of `a`.
    fn load(self, a: &[f32; 16]) -> Self::F;
    fn load_i(self, a: &[u32; 16]) -> Self::I;
    /// The lanes into the first `LANES` values of an array.
    fn store(self, v: Self::F) -> [f32; 16];
    fn store_i(self, v: Self::I) -> [u32; 16];

    /// The dwords `base[idx]` on the lanes of `m`, 0 elsewhere.
    ///
    /// # Safety
    /// `base + 4 * idx` must be a readable dword on every lane of `m`.
    unsafe fn gather_i(self, base: *const u8, idx: Self::I, m: Self::M) -> Self::I;
    /// The f32 `base[idx]` on the lanes of `m`, 0 elsewhere.
    ///
    /// # Safety
    /// As [`Isa::gather_i`].
    unsafe fn gather_f(self, base: *const f32, idx: Self::I, m: Self::M) -> Self::F;
    /// The dwords at byte offsets `base + idx` on the lanes of `m`, 0 elsewhere.
    ///
    /// # Safety
    /// `base + idx` must start 4 readable bytes on every lane of `m`.
    unsafe fn gather_b(self, base: *const u8, idx: Self::I, m: Self::M) -> Self::I;
    /// The qwords at `base + SCALE * idx` on the lanes of `m` (0 elsewhere), as their low and
    /// high dwords.
    ///
    /// # Safety
    /// `base + SCALE * idx` must start 8 readable bytes on every lane of `m`.
    unsafe fn gather_q<const SCALE: i32>(
        self,
        base: *const u8,
        idx: Self::I,
        m: Self::M,
    ) -> (Self::I, Self::I);
}

/// AVX-512F: 16 lanes.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
pub(crate) struct Avx512(());

/// AVX2: 8 lanes.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
pub(crate) struct Avx2(());

// An `Avx512` or `Avx2` value exists only when `detect` found the CPU's features, so the
// intrinsics below may run; the pointer-taking ones (loads, stores, gathers) also rest on what
// they read, said at each.

#[cfg(target_arch = "x86_64")]
impl Isa for Avx512 {
    const LANES: usize = 16;
    type F = __m512;
    type I = __m512i;
    type M = __mmask16;
    type D = __m512d;

    fn detect() -> Option<Self> {
        static HAS: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
        HAS.get_or_init(|| is_x86_feature_detected!("avx512f"))
            .then_some(Avx512(()))
    }

    #[inline(always)]
    fn mask(self, bits: u32) -> __mmask16 {
        bits as __mmask16
    }
    #[inline(always)]
    fn bits(self, m: __mmask16) -> u32 {
        m as u32
    }
    #[inline(always)]
    fn and(self, a: __mmask16, b: __mmask16) -> __mmask16 {
        a & b
    }
    #[inline(always)]
    fn or(self, a: __mmask16, b: __mmask16) -> __mmask16 {
        a | b
    }
    #[inline(always)]
    fn andnot(self, a: __mmask16, b: __mmask16) -> __mmask16 {
        a & !b
    }
    #[inline(always)]
    fn splat(self, x: f32) -> __m512 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_set1_ps(x) }
    }
    #[inline(always)]
    fn add(self, a: __m512, b: __m512) -> __m512 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_add_ps(a, b) }
    }
    #[inline(always)]
    fn sub(self, a: __m512, b: __m512) -> __m512 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_sub_ps(a, b) }
    }
    #[inline(always)]
    fn mul(self, a: __m512, b: __m512) -> __m512 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_mul_ps(a, b) }
    }
    #[inline(always)]
    fn div(self, a: __m512, b: __m512) -> __m512 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_div_ps(a, b) }
    }
    #[inline(always)]
    fn min(self, a: __m512, b: __m512) -> __m512 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_min_ps(a, b) }
    }
    #[inline(always)]
    fn max(self, a: __m512, b: __m512) -> __m512 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_max_ps(a, b) }
    }
    #[inline(always)]
    fn sqrt(self, a: __m512) -> __m512 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_sqrt_ps(a) }
    }
    #[inline(always)]
    fn abs(self, a: __m512) -> __m512 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_abs_ps(a) }
    }
    #[inline(always)]
    fn lt(self, a: __m512, b: __m512) -> __mmask16 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_cmp_ps_mask::<_CMP_LT_OQ>(a, b) }
    }
    #[inline(always)]
    fn le(self, a: __m512, b: __m512) -> __mmask16 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_cmp_ps_mask::<_CMP_LE_OQ>(a, b) }
    }
    #[inline(always)]
    fn gt(self, a: __m512, b: __m512) -> __mmask16 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_cmp_ps_mask::<_CMP_GT_OQ>(a, b) }
    }
    #[inline(always)]
    fn ge(self, a: __m512, b: __m512) -> __mmask16 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_cmp_ps_mask::<_CMP_GE_OQ>(a, b) }
    }
    #[inline(always)]
    fn eq(self, a: __m512, b: __m512) -> __mmask16 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_cmp_ps_mask::<_CMP_EQ_OQ>(a, b) }
    }
    #[inline(always)]
    fn add_on(self, m: __mmask16, a: __m512, b: __m512) -> __m512 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_mask_add_ps(a, m, a, b) }
    }
    #[inline(always)]
    fn blend(self, m: __mmask16, a: __m512, b: __m512) -> __m512 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_mask_blend_ps(m, a, b) }
    }
    #[inline(always)]
    fn to_f(self, a: __m512i) -> __m512 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_cvtepi32_ps(a) }
    }
    #[inline(always)]
    fn bits_f(self, a: __m512i) -> __m512 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_castsi512_ps(a) }
    }
    #[inline(always)]
    fn trunc_i(self, a: __m512) -> __m512i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_cvttps_epi32(a) }
    }
    #[inline(always)]
    fn splat_i(self, x: i32) -> __m512i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_set1_epi32(x) }
    }
    #[inline(always)]
    fn sub_i(self, a: __m512i, b: __m512i) -> __m512i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_sub_epi32(a, b) }
    }
    #[inline(always)]
    fn add_i(self, a: __m512i, b: __m512i) -> __m512i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_add_epi32(a, b) }
    }
    #[inline(always)]
    fn mul_i(self, a: __m512i, b: __m512i) -> __m512i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_mullo_epi32(a, b) }
    }
    #[inline(always)]
    fn and_i(self, a: __m512i, b: __m512i) -> __m512i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_and_si512(a, b) }
    }
    #[inline(always)]
    fn shl<const N: u32>(self, a: __m512i) -> __m512i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_slli_epi32::<N>(a) }
    }
    #[inline(always)]
    fn shr<const N: u32>(self, a: __m512i) -> __m512i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_srli_epi32::<N>(a) }
    }
    #[inline(always)]
    fn sar<const N: u32>(self, a: __m512i) -> __m512i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_srai_epi32::<N>(a) }
    }
    #[inline(always)]
    fn sar_by(self, a: __m512i, n: __m512i) -> __m512i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_srav_epi32(a, n) }
    }
    #[inline(always)]
    fn shr_by(self, a: __m512i, n: __m512i) -> __m512i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_srlv_epi32(a, n) }
    }
    #[inline(always)]
    fn gt_i(self, a: __m512i, b: __m512i) -> __mmask16 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_cmpgt_epi32_mask(a, b) }
    }
    #[inline(always)]
    fn ge_i(self, a: __m512i, b: __m512i) -> __mmask16 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_cmpge_epi32_mask(a, b) }
    }
    #[inline(always)]
    fn le_u(self, a: __m512i, b: __m512i) -> __mmask16 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_cmple_epu32_mask(a, b) }
    }
    #[inline(always)]
    fn lt_u(self, a: __m512i, b: __m512i) -> __mmask16 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_cmplt_epu32_mask(a, b) }
    }
    #[inline(always)]
    fn max_u(self, a: __m512i, b: __m512i) -> __m512i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_max_epu32(a, b) }
    }
    #[inline(always)]
    fn add_on_i(self, m: __mmask16, a: __m512i, b: __m512i) -> __m512i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_mask_add_epi32(a, m, a, b) }
    }
    #[inline(always)]
    fn blend_i(self, m: __mmask16, a: __m512i, b: __m512i) -> __m512i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_mask_blend_epi32(m, a, b) }
    }
    #[inline(always)]
    fn zero_d(self) -> __m512d {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm512_setzero_pd() }
    }
    #[inline(always)]
    fn add_wide(self, m: __mmask16, acc: [__m512d; 2], v: __m512) -> [__m512d; 2] {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe {
            let lo = _mm512_cvtps_pd(_mm512_castps512_ps256(v));
            let hi = _mm512_cvtps_pd(_mm256_castpd_ps(_mm512_extractf64x4_pd::<1>(
                _mm512_castps_pd(v),
            )));
            [
                _mm512_mask_add_pd(acc[0], m as __mmask8, acc[0], lo),
                _mm512_mask_add_pd(acc[1], (m >> 8) as __mmask8, acc[1], hi),
            ]
        }
    }
    #[inline(always)]
    fn store_d(self, d: [__m512d; 2]) -> [f64; 16] {
        let mut a = [0f64; 16];
        // SAFETY: the CPU has the features (`detect`); the array holds 16 f64, the two stores
        // write 8 each, unaligned.
        unsafe {
            _mm512_storeu_pd(a.as_mut_ptr(), d[0]);
            _mm512_storeu_pd(a.as_mut_ptr().add(8), d[1]);
        }
        a
    }
    #[inline(always)]
    fn load(self, a: &[f32; 16]) -> __m512 {
        // SAFETY: the CPU has the features (`detect`); the array holds 16 values, the load
        // reads the first LANES, unaligned.
        unsafe { _mm512_loadu_ps(a.as_ptr()) }
    }
    #[inline(always)]
    fn load_i(self, a: &[u32; 16]) -> __m512i {
        // SAFETY: the CPU has the features (`detect`); the array holds 16 values, the load
        // reads the first LANES, unaligned.
        unsafe { _mm512_loadu_si512(a.as_ptr().cast()) }
    }
    #[inline(always)]
    fn store(self, v: __m512) -> [f32; 16] {
        let mut a = [0f32; 16];
        // SAFETY: the CPU has the features (`detect`); the array holds 16 values, the store
        // writes the first LANES, unaligned.
        unsafe { _mm512_storeu_ps(a.as_mut_ptr(), v) };
        a
    }
    #[inline(always)]
    fn store_i(self, v: __m512i) -> [u32; 16] {
        let mut a = [0u32; 16];
        // SAFETY: the CPU has the features (`detect`); the array holds 16 values, the store
        // writes the first LANES, unaligned.
        unsafe { _mm512_storeu_si512(a.as_mut_ptr().cast(), v) };
        a
    }
    #[inline(always)]
    unsafe fn gather_i(self, base: *const u8, idx: __m512i, m: __mmask16) -> __m512i {
        // SAFETY: the CPU has the features (`detect`); the caller guarantees every masked
        // lane's address is readable (this method's contract); masked-off lanes are not read.
        unsafe { _mm512_mask_i32gather_epi32::<4>(_mm512_setzero_si512(), m, idx, base.cast()) }
    }
    #[inline(always)]
    unsafe fn gather_b(self, base: *const u8, idx: __m512i, m: __mmask16) -> __m512i {
        // SAFETY: the CPU has the features (`detect`); the caller guarantees every masked
        // lane's dword is readable (this method's contract); masked-off lanes are not read.
        unsafe { _mm512_mask_i32gather_epi32::<1>(_mm512_setzero_si512(), m, idx, base.cast()) }
    }
    #[inline(always)]
    unsafe fn gather_f(self, base: *const f32, idx: __m512i, m: __mmask16) -> __m512 {
        // SAFETY: the CPU has the features (`detect`); the caller guarantees every masked
        // lane's address is readable (this method's contract); masked-off lanes are not read.
        unsafe { _mm512_mask_i32gather_ps::<4>(_mm512_setzero_ps(), m, idx, base.cast()) }
    }
    #[inline(always)]
    unsafe fn gather_q<const SCALE: i32>(
        self,
        base: *const u8,
        idx: __m512i,
        m: __mmask16,
    ) -> (__m512i, __m512i) {
        // SAFETY: the CPU has the features (`detect`); the caller guarantees every masked
        // lane's qword is readable (this method's contract); masked-off lanes are not read.
        unsafe {
            let z = _mm512_setzero_si512();
            let lo = _mm512_mask_i32gather_epi64::<SCALE>(
                z,
                m as __mmask8,
                _mm512_castsi512_si256(idx),
                base.cast(),
            );
            let hi = _mm512_mask_i32gather_epi64::<SCALE>(
                z,
                (m >> 8) as __mmask8,
                _mm512_extracti64x4_epi64::<1>(idx),
                base.cast(),
            );
            let even = _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
            let odd = _mm512_setr_epi32(1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 21, 23, 25, 27, 29, 31);
            (
                _mm512_permutex2var_epi32(lo, even, hi),
                _mm512_permutex2var_epi32(lo, odd, hi),
            )
        }
    }
}

/// `vblendvps`: `b` where `m`'s lane has its sign bit set, `a` elsewhere, as an instruction the
/// compiler cannot see through. A visible blend whose result is stored where `a` was loaded from
/// (a packet's lane state in memory) is folded by LLVM 21 and later into a masked store
/// (`vmaskmovps`), which AMD's cores before Zen 4 run in microcode: ~10 cycles against ~1 for
/// the load, blend and store (62 of them in `packets_avx2` cost a third of an AVX2 frame).
///
/// # Safety
/// The CPU must have AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
unsafe fn blendv(m: __m256, a: __m256, b: __m256) -> __m256 {
    let r: __m256;
    // SAFETY: the CPU has AVX (this function's contract); the instruction reads the three
    // registers and writes the fourth, touching neither memory nor flags.
    unsafe {
        std::arch::asm!(
            "vblendvps {r}, {a}, {b}, {m}",
            r = lateout(ymm_reg) r,
            a = in(ymm_reg) a,
            b = in(ymm_reg) b,
            m = in(ymm_reg) m,
            options(pure, nomem, nostack, preserves_flags),
        );
    }
    r
}

/// `vblendvpd`, as [`blendv`] for f64 lanes.
///
/// # Safety
/// The CPU must have AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
unsafe fn blendv_pd(m: __m256d, a: __m256d, b: __m256d) -> __m256d {
    let r: __m256d;
    // SAFETY: as `blendv`.
    unsafe {
        std::arch::asm!(
            "vblendvpd {r}, {a}, {b}, {m}",
            r = lateout(ymm_reg) r,
            a = in(ymm_reg) a,
            b = in(ymm_reg) b,
            m = in(ymm_reg) m,
            options(pure, nomem, nostack, preserves_flags),
        );
    }
    r
}

#[cfg(target_arch = "x86_64")]
impl Avx2 {
    /// All-ones lanes as a float mask, for blends.
    #[inline(always)]
    fn fm(m: __m256i) -> __m256 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_castsi256_ps(m) }
    }
    #[inline(always)]
    fn im(m: __m256) -> __m256i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_castps_si256(m) }
    }
}

#[cfg(target_arch = "x86_64")]
impl Isa for Avx2 {
    const LANES: usize = 8;
    type F = __m256;
    type I = __m256i;
    type M = __m256i;
    type D = __m256d;

    fn detect() -> Option<Self> {
        static HAS: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
        HAS.get_or_init(|| is_x86_feature_detected!("avx2"))
            .then_some(Avx2(()))
    }

    #[inline(always)]
    fn mask(self, bits: u32) -> __m256i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe {
            let b = _mm256_set1_epi32(bits as i32);
            let sel = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
            _mm256_cmpeq_epi32(_mm256_and_si256(b, sel), sel)
        }
    }
    #[inline(always)]
    fn bits(self, m: __m256i) -> u32 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_movemask_ps(Self::fm(m)) as u32 }
    }
    #[inline(always)]
    fn and(self, a: __m256i, b: __m256i) -> __m256i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_and_si256(a, b) }
    }
    #[inline(always)]
    fn or(self, a: __m256i, b: __m256i) -> __m256i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_or_si256(a, b) }
    }
    #[inline(always)]
    fn andnot(self, a: __m256i, b: __m256i) -> __m256i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_andnot_si256(b, a) }
    }
    #[inline(always)]
    fn splat(self, x: f32) -> __m256 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_set1_ps(x) }
    }
    #[inline(always)]
    fn add(self, a: __m256, b: __m256) -> __m256 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_add_ps(a, b) }
    }
    #[inline(always)]
    fn sub(self, a: __m256, b: __m256) -> __m256 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_sub_ps(a, b) }
    }
    #[inline(always)]
    fn mul(self, a: __m256, b: __m256) -> __m256 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_mul_ps(a, b) }
    }
    #[inline(always)]
    fn div(self, a: __m256, b: __m256) -> __m256 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_div_ps(a, b) }
    }
    #[inline(always)]
    fn min(self, a: __m256, b: __m256) -> __m256 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_min_ps(a, b) }
    }
    #[inline(always)]
    fn max(self, a: __m256, b: __m256) -> __m256 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_max_ps(a, b) }
    }
    #[inline(always)]
    fn sqrt(self, a: __m256) -> __m256 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_sqrt_ps(a) }
    }
    #[inline(always)]
    fn abs(self, a: __m256) -> __m256 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_and_ps(a, _mm256_castsi256_ps(_mm256_set1_epi32(0x7FFF_FFFF))) }
    }
    #[inline(always)]
    fn lt(self, a: __m256, b: __m256) -> __m256i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { Self::im(_mm256_cmp_ps::<_CMP_LT_OQ>(a, b)) }
    }
    #[inline(always)]
    fn le(self, a: __m256, b: __m256) -> __m256i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { Self::im(_mm256_cmp_ps::<_CMP_LE_OQ>(a, b)) }
    }
    #[inline(always)]
    fn gt(self, a: __m256, b: __m256) -> __m256i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { Self::im(_mm256_cmp_ps::<_CMP_GT_OQ>(a, b)) }
    }
    #[inline(always)]
    fn ge(self, a: __m256, b: __m256) -> __m256i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { Self::im(_mm256_cmp_ps::<_CMP_GE_OQ>(a, b)) }
    }
    #[inline(always)]
    fn eq(self, a: __m256, b: __m256) -> __m256i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { Self::im(_mm256_cmp_ps::<_CMP_EQ_OQ>(a, b)) }
    }
    #[inline(always)]
    fn add_on(self, m: __m256i, a: __m256, b: __m256) -> __m256 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { blendv(Self::fm(m), a, _mm256_add_ps(a, b)) }
    }
    #[inline(always)]
    fn blend(self, m: __m256i, a: __m256, b: __m256) -> __m256 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { blendv(Self::fm(m), a, b) }
    }
    #[inline(always)]
    fn to_f(self, a: __m256i) -> __m256 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_cvtepi32_ps(a) }
    }
    #[inline(always)]
    fn bits_f(self, a: __m256i) -> __m256 {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_castsi256_ps(a) }
    }
    #[inline(always)]
    fn trunc_i(self, a: __m256) -> __m256i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_cvttps_epi32(a) }
    }
    #[inline(always)]
    fn splat_i(self, x: i32) -> __m256i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_set1_epi32(x) }
    }
    #[inline(always)]
    fn sub_i(self, a: __m256i, b: __m256i) -> __m256i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_sub_epi32(a, b) }
    }
    #[inline(always)]
    fn add_i(self, a: __m256i, b: __m256i) -> __m256i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_add_epi32(a, b) }
    }
    #[inline(always)]
    fn mul_i(self, a: __m256i, b: __m256i) -> __m256i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_mullo_epi32(a, b) }
    }
    #[inline(always)]
    fn and_i(self, a: __m256i, b: __m256i) -> __m256i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_and_si256(a, b) }
    }
    #[inline(always)]
    fn shl<const N: u32>(self, a: __m256i) -> __m256i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_sllv_epi32(a, _mm256_set1_epi32(N as i32)) }
    }
    #[inline(always)]
    fn shr<const N: u32>(self, a: __m256i) -> __m256i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_srlv_epi32(a, _mm256_set1_epi32(N as i32)) }
    }
    #[inline(always)]
    fn sar<const N: u32>(self, a: __m256i) -> __m256i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_srav_epi32(a, _mm256_set1_epi32(N as i32)) }
    }
    #[inline(always)]
    fn sar_by(self, a: __m256i, n: __m256i) -> __m256i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_srav_epi32(a, n) }
    }
    #[inline(always)]
    fn shr_by(self, a: __m256i, n: __m256i) -> __m256i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_srlv_epi32(a, n) }
    }
    #[inline(always)]
    fn gt_i(self, a: __m256i, b: __m256i) -> __m256i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_cmpgt_epi32(a, b) }
    }
    #[inline(always)]
    fn ge_i(self, a: __m256i, b: __m256i) -> __m256i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_or_si256(_mm256_cmpgt_epi32(a, b), _mm256_cmpeq_epi32(a, b)) }
    }
    #[inline(always)]
    fn le_u(self, a: __m256i, b: __m256i) -> __m256i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_cmpeq_epi32(_mm256_max_epu32(a, b), b) }
    }
    #[inline(always)]
    fn lt_u(self, a: __m256i, b: __m256i) -> __m256i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe {
            let ge = _mm256_cmpeq_epi32(_mm256_max_epu32(a, b), a);
            _mm256_xor_si256(ge, _mm256_set1_epi32(-1))
        }
    }
    #[inline(always)]
    fn max_u(self, a: __m256i, b: __m256i) -> __m256i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_max_epu32(a, b) }
    }
    #[inline(always)]
    fn add_on_i(self, m: __m256i, a: __m256i, b: __m256i) -> __m256i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_add_epi32(a, _mm256_and_si256(b, m)) }
    }
    #[inline(always)]
    fn blend_i(self, m: __m256i, a: __m256i, b: __m256i) -> __m256i {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them. The mask's lanes are all ones or all zeros, so a blend by their sign
        // bits is the byte blend.
        unsafe { Self::im(blendv(Self::fm(m), Self::fm(a), Self::fm(b))) }
    }
    #[inline(always)]
    fn zero_d(self) -> __m256d {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe { _mm256_setzero_pd() }
    }
    #[inline(always)]
    fn add_wide(self, m: __m256i, acc: [__m256d; 2], v: __m256) -> [__m256d; 2] {
        // SAFETY: the CPU has the features: a value of this type exists only when `detect`
        // found them.
        unsafe {
            let lo = _mm256_cvtps_pd(_mm256_castps256_ps128(v));
            let hi = _mm256_cvtps_pd(_mm256_extractf128_ps::<1>(v));
            let m0 = _mm256_castsi256_pd(_mm256_cvtepi32_epi64(_mm256_castsi256_si128(m)));
            let m1 = _mm256_castsi256_pd(_mm256_cvtepi32_epi64(_mm256_extracti128_si256::<1>(m)));
            [
                blendv_pd(m0, acc[0], _mm256_add_pd(acc[0], lo)),
                blendv_pd(m1, acc[1], _mm256_add_pd(acc[1], hi)),
            ]
        }
    }
    #[inline(always)]
    fn store_d(self, d: [__m256d; 2]) -> [f64; 16] {
        let mut a = [0f64; 16];
        // SAFETY: the CPU has the features (`detect`); the array holds 16 f64, the two stores
        // write 4 each, unaligned.
        unsafe {
            _mm256_storeu_pd(a.as_mut_ptr(), d[0]);
            _mm256_storeu_pd(a.as_mut_ptr().add(4), d[1]);
        }
        a
    }
    #[inline(always)]
    fn load(self, a: &[f32; 16]) -> __m256 {
        // SAFETY: the CPU has the features (`detect`); the array holds 16 values, the load
        // reads the first LANES, unaligned.
        unsafe { _mm256_loadu_ps(a.as_ptr()) }
    }
    #[inline(always)]
    fn load_i(self, a: &[u32; 16]) -> __m256i {
        // SAFETY: the CPU has the features (`detect`); the array holds 16 values, the load
        // reads the first LANES, unaligned.
        unsafe { _mm256_loadu_si256(a.as_ptr().cast()) }
    }
    #[inline(always)]
    fn store(self, v: __m256) -> [f32; 16] {
        let mut a = [0f32; 16];
        // SAFETY: the CPU has the features (`detect`); the array holds 16 values, the store
        // writes the first LANES, unaligned.
        unsafe { _mm256_storeu_ps(a.as_mut_ptr(), v) };
        a
    }
    #[inline(always)]
    fn store_i(self, v: __m256i) -> [u32; 16] {
        let mut a = [0u32; 16];
        // SAFETY: the CPU has the features (`detect`); the array holds 16 values, the store
        // writes the first LANES, unaligned.
        unsafe { _mm256_storeu_si256(a.as_mut_ptr().cast(), v) };
        a
    }
    #[inline(always)]
    unsafe fn gather_i(self, base: *const u8, idx: __m256i, m: __m256i) -> __m256i {
        // SAFETY: the CPU has the features (`detect`); the caller guarantees every masked
        // lane's address is readable (this method's contract); masked-off lanes are not read.
        unsafe { _mm256_mask_i32gather_epi32::<4>(_mm256_setzero_si256(), base.cast(), idx, m) }
    }
    #[inline(always)]
    unsafe fn gather_b(self, base: *const u8, idx: __m256i, m: __m256i) -> __m256i {
        // SAFETY: the CPU has the features (`detect`); the caller guarantees every masked
        // lane's dword is readable (this method's contract); masked-off lanes are not read.
        unsafe { _mm256_mask_i32gather_epi32::<1>(_mm256_setzero_si256(), base.cast(), idx, m) }
    }
    #[inline(always)]
    unsafe fn gather_f(self, base: *const f32, idx: __m256i, m: __m256i) -> __m256 {
        // SAFETY: the CPU has the features (`detect`); the caller guarantees every masked
        // lane's address is readable (this method's contract); masked-off lanes are not read.
        unsafe { _mm256_mask_i32gather_ps::<4>(_mm256_setzero_ps(), base, idx, Self::fm(m)) }
    }
    #[inline(always)]
    unsafe fn gather_q<const SCALE: i32>(
        self,
        base: *const u8,
        idx: __m256i,
        m: __m256i,
    ) -> (__m256i, __m256i) {
        // SAFETY: the CPU has the features (`detect`); the caller guarantees every masked
        // lane's qword is readable (this method's contract); masked-off lanes are not read.
        unsafe {
            let z = _mm256_setzero_si256();
            let (i0, i1) = (
                _mm256_castsi256_si128(idx),
                _mm256_extracti128_si256::<1>(idx),
            );
            let (m0, m1) = (_mm256_castsi256_si128(m), _mm256_extracti128_si256::<1>(m));
            // Lanes 0-3 and 4-7 as qwords, their masks widened to 64-bit lanes.
            let a =
                _mm256_mask_i32gather_epi64::<SCALE>(z, base.cast(), i0, _mm256_cvtepi32_epi64(m0));
            let b =
                _mm256_mask_i32gather_epi64::<SCALE>(z, base.cast(), i1, _mm256_cvtepi32_epi64(m1));
            // Per 128-bit half: [a0l a1l b0l b1l], [a2l a3l b2l b3l]; then in lane order.
            let (fa, fb) = (_mm256_castsi256_ps(a), _mm256_castsi256_ps(b));
            let lo = _mm256_castps_si256(_mm256_shuffle_ps::<0b10_00_10_00>(fa, fb));
            let hi = _mm256_castps_si256(_mm256_shuffle_ps::<0b11_01_11_01>(fa, fb));
            (
                _mm256_permute4x64_epi64::<0b11_01_10_00>(lo),
                _mm256_permute4x64_epi64::<0b11_01_10_00>(hi),
            )
        }
    }
}
