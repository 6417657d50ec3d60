//! The packet walk: 16 rays of a bundle per AVX-512 instruction. Each lane is one ray doing
//! exactly what the scalar walk (`walk.rs`) and the rectangle-rule visitor (`composite.rs`,
//! `classify.rs`) do, operation for operation in the same IEEE order (no FMA, no
//! reassociation), so a packet's pixels and counts equal the scalar ones bit for bit; a mask
//! holds the live lanes. Per step: clamp and locate the cell, read the block and cell distance
//! maps (leap, or skip an empty cell), gather the 2x2x2 cube's value+gradient words, trilinear
//! weights, the table (gathered), Blinn-Phong with the specular table, front-to-back
//! compositing and termination.
//!
//! What it covers: composite mode with the rectangle rule, no gradient opacity, the bricked
//! layout, 8- and 16-bit words, with or without leaping and termination, every camera, crop,
//! clip plane and jitter (those only shape each ray's lattice, built by the scalar code).
//! Everything else takes the scalar walk, which stays the reference and the simulator's source.

use crate::grid::{APRON, BRICK, BRICK_CELLS, BRICK_WORDS, Layout, Word};
use crate::prepare::Prepared;
use crate::settings::Settings;
use crate::shade::{SPEC_BINS, ShadeFrame};
use crate::tile::{BUNDLE, Tile};
use crate::walk::{IndexRay, LEAP_MARGIN, Medium};

/// Rays per packet.
pub(crate) const LANES: usize = 16;

/// Rays per bundle: the packets of a bundle are in flight together.
const BUNDLE_RAYS: usize = BUNDLE * BUNDLE;

/// True when this CPU runs the AVX-512 packet walk (checked once).
pub(crate) fn has_avx512() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        static AVX512: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
        *AVX512.get_or_init(|| is_x86_feature_detected!("avx512f"))
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// What the packet walk did in a frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PacketWork {
    /// Rays walked as packets (the rest took the scalar walk).
    pub rays: u64,
    /// Packet sample steps: each samples every live lane of its packet once, so the packets'
    /// samples over `steps` is the mean number of live lanes per step.
    pub steps: u64,
    /// Packet locate steps: each finds the cell of every lane still looking for its next
    /// sample, and leaps or steps over it when it is empty.
    pub locates: u64,
}

impl std::ops::AddAssign for PacketWork {
    fn add_assign(&mut self, o: PacketWork) {
        self.rays += o.rays;
        self.steps += o.steps;
        self.locates += o.locates;
    }
}

/// Everything a packet reads, checked once per frame: the grid's words and bricks, the leap
/// maps widened for gathers, the table and the shading frame.
pub(crate) struct PacketFrame<'a> {
    /// The words as bytes (their lanes are 1 or 2 bytes).
    words: &'a [u8],
    /// 1 (i8 lanes) or 2 (i16 lanes).
    lane_bytes: usize,
    bricks: [usize; 3],
    max_cell: [f32; 3],
    /// The cell distance map (bricked cell order), borrowed: its length, a whole number of bricks
    /// of 512 cells, is a multiple of 4, so it is read as aligned dwords.
    cells: Option<&'a [u8]>,
    /// The block distance map, one u32 per block (= brick): its length need not be a multiple
    /// of 4, so it is widened (one entry per 512 cells, a small copy per frame).
    blocks: Option<Vec<u32>>,
    rgba: &'a [[f32; 4]],
    lo: f32,
    scale: f32,
    top: f32,
    shade: &'a ShadeFrame,
    shading: bool,
    ert: f32,
    background: [f32; 3],
}

impl<'a> PacketFrame<'a> {
    /// The frame's packet state, or `None` when these settings, this grid or this CPU take the
    /// scalar walk.
    pub fn new<W: Word, L: Layout>(
        medium: &Medium<'a, W, L>,
        prep: &'a Prepared,
        shade: &'a ShadeFrame,
        s: &Settings,
    ) -> Option<PacketFrame<'a>> {
        let (grid, leap) = (medium.grid(), medium.leap());
        let bricks = grid.layout().bricks()?;
        let usable = has_avx512()
            && s.packets_allowed()
            && (W::LANE_BYTES == 1 || W::LANE_BYTES == 2)
            && !prep.lut.has_gradient_opacity()
            && leap.is_none_or(|m| m.codes.is_none());
        if !usable {
            return None;
        }
        let words = grid.words();
        let bytes = std::mem::size_of_val(words);
        // Gathers take i32 offsets: the whole grid must be addressable by them.
        if bytes >= i32::MAX as usize || bricks.iter().product::<usize>() >= (1 << 22) {
            return None;
        }
        // SAFETY: W is an array of 4 i8 or i16 (LANE_BYTES 1 or 2): plain integers without
        // padding, so its memory is `bytes` initialised bytes, borrowed for as long as `grid`.
        let words = unsafe { std::slice::from_raw_parts(words.as_ptr().cast::<u8>(), bytes) };
        let (cells, blocks) = match leap {
            // Always true for the bricked layout (BRICK_CELLS = 512 cells per brick).
            Some(m) if m.cells.len() % 4 == 0 => (
                Some(m.cells),
                Some(m.blocks.iter().map(|&b| b as u32).collect()),
            ),
            Some(_) => return None,
            None => (None, None),
        };
        let d = prep.lut.domain;
        Some(PacketFrame {
            words,
            lane_bytes: W::LANE_BYTES,
            bricks,
            max_cell: grid.max_cell_f(),
            cells,
            blocks,
            rgba: &prep.lut.rgba,
            lo: d.lo,
            scale: d.scale,
            top: (d.bins - 1) as f32,
            shade,
            shading: s.shading.is_some(),
            ert: s.termination(),
            background: s.background,
        })
    }

    /// The bundle's rays, as packets of 16 in flight together (up to a bundle's worth at a
    /// time), into `tile` (pixels in ray order, counts).
    pub fn bundle(&self, rays: &[(IndexRay, [f64; 3])], tile: &mut Tile) {
        tile.packets.rays += rays.len() as u64;
        for group in rays.chunks(BUNDLE_RAYS) {
            let mut px = [[0f32; 3]; BUNDLE_RAYS];
            let mut counts = [[0u32; 4]; BUNDLE_RAYS];
            #[cfg(target_arch = "x86_64")]
            // SAFETY: a PacketFrame exists only when the CPU has AVX-512F (`new` checked it).
            unsafe {
                avx512::packets(self, group, &mut px, &mut counts, &mut tile.packets);
            }
            tile.px.extend_from_slice(&px[..group.len()]);
            for c in &counts[..group.len()] {
                tile.counts.visits += c[0] as u64;
                tile.counts.samples += c[1] as u64;
                tile.counts.leaps += c[2] as u64;
                tile.counts.terminated += c[3] as u64;
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use std::arch::x86_64::*;

    use super::*;

    /// Lanes as arrays, for setting up and reading out.
    #[target_feature(enable = "avx512f")]
    fn load(a: &[f32; LANES]) -> __m512 {
        // SAFETY: the array holds exactly 16 f32; the load is unaligned.
        unsafe { _mm512_loadu_ps(a.as_ptr()) }
    }

    #[target_feature(enable = "avx512f")]
    fn load_u(a: &[u32; LANES]) -> __m512i {
        // SAFETY: the array holds exactly 16 u32; the load is unaligned.
        unsafe { _mm512_loadu_si512(a.as_ptr().cast()) }
    }

    #[target_feature(enable = "avx512f")]
    fn store(v: __m512) -> [f32; LANES] {
        let mut a = [0f32; LANES];
        // SAFETY: the array holds exactly 16 f32; the store is unaligned.
        unsafe { _mm512_storeu_ps(a.as_mut_ptr(), v) };
        a
    }

    #[target_feature(enable = "avx512f")]
    fn store_u(v: __m512i) -> [u32; LANES] {
        let mut a = [0u32; LANES];
        // SAFETY: the array holds exactly 16 u32; the store is unaligned.
        unsafe { _mm512_storeu_si512(a.as_mut_ptr().cast(), v) };
        a
    }

    /// `a + (b - a) * t`, as `F4::lerp`.
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn lerp(a: __m512, b: __m512, t: __m512) -> __m512 {
        _mm512_add_ps(a, _mm512_mul_ps(_mm512_sub_ps(b, a), t))
    }

    /// A packet's rays, one per lane.
    struct Lanes {
        o: [__m512; 3],
        d: [__m512; 3],
        step: __m512,
        offset: __m512,
        leap_scale: __m512,
        l: [__m512; 3],
        h: [__m512; 3],
        k_first: __m512i,
        k_last: __m512i,
        live: __mmask16,
    }

    /// The rays as lanes: origin, direction, step, offset, leap scale and the shading vectors l
    /// and h (from `ShadeFrame::ray`, the scalar code), first and last lattice points, and the
    /// rays that enter the volume.
    #[target_feature(enable = "avx512f")]
    fn lanes(f: &PacketFrame<'_>, rays: &[(IndexRay, [f64; 3])]) -> Lanes {
        let n = rays.len().min(LANES);
        let mut a = [[0f32; LANES]; 15];
        let mut kf = [0u32; LANES];
        let mut kl = [0u32; LANES];
        let mut live_bits = 0u16;
        for (i, (r, d)) in rays.iter().take(n).enumerate() {
            let sr = f.shade.ray(*d);
            let (l, h) = (sr.l, sr.h);
            let v = [
                r.origin[0],
                r.origin[1],
                r.origin[2],
                r.dir[0],
                r.dir[1],
                r.dir[2],
                r.step,
                r.offset,
                r.leap_scale,
                l[0],
                l[1],
                l[2],
                h[0],
                h[1],
                h[2],
            ];
            for (j, x) in v.into_iter().enumerate() {
                a[j][i] = x;
            }
            kf[i] = r.k_first;
            kl[i] = r.k_last;
            if !r.is_empty() {
                live_bits |= 1 << i;
            }
        }
        let v = a.map(|x| load(&x));
        Lanes {
            o: [v[0], v[1], v[2]],
            d: [v[3], v[4], v[5]],
            step: v[6],
            offset: v[7],
            leap_scale: v[8],
            l: [v[9], v[10], v[11]],
            h: [v[12], v[13], v[14]],
            k_first: load_u(&kf),
            k_last: load_u(&kl),
            live: live_bits,
        }
    }

    /// A packet in flight: its rays' lanes, where each is, and what each has composited.
    struct Packet {
        r: Lanes,
        k: __m512i,
        live: __mmask16,
        /// Lanes whose next sample is located: its cube's first word and fractions are held.
        ready: __mmask16,
        word: __m512i,
        fr: [__m512; 3],
        rgb: [__m512; 3],
        acc: __m512,
        /// Visits, samples, leaps and terminations per lane.
        counts: [__m512i; 4],
        steps: u32,
        locates: u32,
    }

    impl Packet {
        #[target_feature(enable = "avx512f")]
        fn new(f: &PacketFrame<'_>, rays: &[(IndexRay, [f64; 3])]) -> Packet {
            let r = lanes(f, rays);
            Packet {
                k: r.k_first,
                live: r.live,
                r,
                ready: 0,
                word: _mm512_setzero_si512(),
                fr: [_mm512_setzero_ps(); 3],
                rgb: [_mm512_setzero_ps(); 3],
                acc: _mm512_setzero_ps(),
                counts: [_mm512_setzero_si512(); 4],
                steps: 0,
                locates: 0,
            }
        }

        /// One round: the lanes still looking for their next sample locate it (leap, step
        /// over an empty cell, or stop at a cell to sample; rays past their end die), then
        /// the lanes that have one sample, shade and composite it (and may terminate).
        #[inline]
        #[target_feature(enable = "avx512f")]
        fn round(&mut self, f: &PacketFrame<'_>, maxc: &[__m512; 3]) {
            let ones_i = _mm512_set1_epi32(1);
            let r = &self.r;
            let looking = self.live & !self.ready;
            if looking != 0 {
                let inside = _mm512_mask_cmple_epu32_mask(looking, self.k, r.k_last);
                self.live &= !(looking & !inside);
                if inside != 0 {
                    self.locates += 1;
                    let (w, f3, b, l3) = locate(f, &r.o, &r.d, r.offset, r.step, self.k, maxc);
                    let c = &mut self.counts;
                    c[0] = _mm512_mask_add_epi32(c[0], inside, c[0], ones_i);
                    let mut here = inside;
                    if f.cells.is_some() {
                        (self.k, c[2], here) =
                            leap_or_skip(f, b, l3, self.k, inside, r.leap_scale, c[2]);
                    }
                    self.word = _mm512_mask_mov_epi32(self.word, here, w);
                    for (x, y) in self.fr.iter_mut().zip(f3) {
                        *x = _mm512_mask_mov_ps(*x, here, y);
                    }
                    self.ready |= here;
                }
            }
            if self.ready != 0 {
                self.sample(f);
            }
        }

        /// The ready lanes' samples: cube, table, shading, compositing, termination.
        #[inline]
        #[target_feature(enable = "avx512f")]
        fn sample(&mut self, f: &PacketFrame<'_>) {
            let (one, ones_i) = (_mm512_set1_ps(1.0), _mm512_set1_epi32(1));
            let sample = self.ready;
            self.ready = 0;
            self.steps += 1;
            let c = &mut self.counts;
            c[1] = _mm512_mask_add_epi32(c[1], sample, c[1], ones_i);
            let s = sample_cube(f, self.word, self.fr, sample);
            let (alpha, mut rgb, visible) = classify(f, s[0], sample);
            if f.shading && visible != 0 {
                rgb = shade(f, [s[1], s[2], s[3]], rgb, visible, self.r.l, self.r.h);
            }
            // composite_segment.
            let acc = self.acc;
            let wgt = _mm512_mul_ps(_mm512_sub_ps(one, acc), alpha);
            for (c, x) in self.rgb.iter_mut().zip(rgb) {
                *c = _mm512_mask_add_ps(*c, visible, *c, _mm512_mul_ps(wgt, x));
            }
            let acc = _mm512_mask_add_ps(acc, visible, acc, wgt);
            let stop = visible & !_mm512_cmp_ps_mask::<_CMP_LT_OQ>(acc, _mm512_set1_ps(f.ert));
            self.acc = acc;
            if stop != 0 {
                let rest = _mm512_sub_ps(one, acc);
                for (c, x) in self.rgb.iter_mut().zip(rgb) {
                    *c = _mm512_mask_add_ps(*c, stop, *c, _mm512_mul_ps(rest, x));
                }
                self.acc = _mm512_mask_mov_ps(acc, stop, one);
                c[3] = _mm512_mask_add_epi32(c[3], stop, c[3], ones_i);
                self.live &= !stop;
            }
            self.k = _mm512_mask_add_epi32(self.k, sample & !stop, self.k, ones_i);
        }

        /// The pixels over the background (`over_background`) and the counts, lane by lane.
        #[target_feature(enable = "avx512f")]
        fn finish(
            &self,
            f: &PacketFrame<'_>,
            n: usize,
            px: &mut [[f32; 3]],
            counts: &mut [[u32; 4]],
            work: &mut PacketWork,
        ) {
            let rest = _mm512_sub_ps(_mm512_set1_ps(1.0), self.acc);
            let out = [0, 1, 2].map(|i| {
                let bg = _mm512_set1_ps(f.background[i]);
                store(_mm512_add_ps(self.rgb[i], _mm512_mul_ps(rest, bg)))
            });
            let cs = self.counts.map(|v| store_u(v));
            for i in 0..n {
                px[i] = [out[0][i], out[1][i], out[2][i]];
                counts[i] = [cs[0][i], cs[1][i], cs[2][i], cs[3][i]];
            }
            work.steps += self.steps as u64;
            work.locates += self.locates as u64;
        }
    }

    /// A bundle's rays (at most `BUNDLE_RAYS`), its packets of 16 walked together to their ends: a
    /// packet's rounds are chains of dependent gathers, and the other packets' rounds fill the
    /// time they wait.
    ///
    /// # Safety
    /// The CPU must support AVX-512F.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn packets(
        f: &PacketFrame<'_>,
        rays: &[(IndexRay, [f64; 3])],
        px: &mut [[f32; 3]],
        counts: &mut [[u32; 4]],
        work: &mut PacketWork,
    ) {
        let maxc = f.max_cell.map(|x| _mm512_set1_ps(x));
        let mut ps = [const { None }; BUNDLE_RAYS / LANES];
        for (p, c) in ps.iter_mut().zip(rays.chunks(LANES)) {
            *p = Some(Packet::new(f, c));
        }
        let ps = &mut ps[..rays.len().div_ceil(LANES)];
        loop {
            let mut any = false;
            for p in ps.iter_mut().flatten() {
                if p.live != 0 {
                    p.round(f, &maxc);
                    any = true;
                }
            }
            if !any {
                break;
            }
        }
        for (i, p) in ps.iter().flatten().enumerate() {
            let n = (rays.len() - i * LANES).min(LANES);
            let at = i * LANES;
            p.finish(f, n, &mut px[at..at + n], &mut counts[at..at + n], work);
        }
    }

    /// Each lane's lattice point `k` (`IndexRay::point`), its cell and fraction
    /// (`SampleGrid::locate`), and `Bricked::base_and_cell`: the cube's first word, the brick
    /// and the cell within the brick.
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn locate(
        f: &PacketFrame<'_>,
        o: &[__m512; 3],
        d: &[__m512; 3],
        offset: __m512,
        step: __m512,
        k: __m512i,
        maxc: &[__m512; 3],
    ) -> (__m512i, [__m512; 3], __m512i, [__m512i; 3]) {
        let (zero, one) = (_mm512_setzero_ps(), _mm512_set1_ps(1.0));
        let t = _mm512_add_ps(offset, _mm512_mul_ps(_mm512_cvtepi32_ps(k), step));
        let mut c = [_mm512_setzero_si512(); 3];
        let mut fr = [zero; 3];
        for ax in 0..3 {
            let p = _mm512_add_ps(o[ax], _mm512_mul_ps(t, d[ax]));
            let x = _mm512_min_ps(_mm512_max_ps(p, zero), maxc[ax]);
            c[ax] = _mm512_cvttps_epi32(x);
            let d = _mm512_sub_ps(p, _mm512_cvtepi32_ps(c[ax]));
            fr[ax] = _mm512_min_ps(_mm512_max_ps(d, zero), one);
        }
        let seven = _mm512_set1_epi32(BRICK as i32 - 1);
        let b3 = c.map(|x| _mm512_srli_epi32::<3>(x));
        let l3 = c.map(|x| _mm512_and_si512(x, seven));
        let bx = _mm512_set1_epi32(f.bricks[0] as i32);
        let by = _mm512_set1_epi32(f.bricks[1] as i32);
        let b = _mm512_add_epi32(
            b3[0],
            _mm512_mullo_epi32(bx, _mm512_add_epi32(b3[1], _mm512_mullo_epi32(by, b3[2]))),
        );
        let apron = _mm512_set1_epi32(APRON as i32);
        let word = _mm512_add_epi32(
            _mm512_mullo_epi32(b, _mm512_set1_epi32(BRICK_WORDS as i32)),
            _mm512_add_epi32(
                l3[0],
                _mm512_mullo_epi32(
                    apron,
                    _mm512_add_epi32(l3[1], _mm512_mullo_epi32(apron, l3[2])),
                ),
            ),
        );
        (word, fr, b, l3)
    }

    /// The trilinear value and gradient (`SampleGrid::sample_base`) of each sampling lane's
    /// cube at fraction `fr`.
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn sample_cube(
        f: &PacketFrame<'_>,
        word: __m512i,
        fr: [__m512; 3],
        sample: __mmask16,
    ) -> [__m512; 4] {
        // The cube's corner offsets (Bricked: x, y, z neighbours at 1, APRON, APRON²).
        let (sy, sz) = (APRON as i32, (APRON * APRON) as i32);
        let corners = [0, 1, sy, sy + 1, sz, sz + 1, sz + sy, sz + sy + 1];
        let word_count = (f.words.len() / (4 * f.lane_bytes)) as i32;
        let last = _mm512_add_epi32(word, _mm512_set1_epi32(corners[7]));
        assert!(
            _mm512_mask_cmpge_epi32_mask(sample, last, _mm512_set1_epi32(word_count)) == 0,
            "cube outside the grid"
        );
        let cube = fetch_cube(f, word, &corners, sample);
        // Trilinear, lane by lane as SampleGrid::sample_base.
        let mut out = [_mm512_setzero_ps(); 4];
        for (o, q) in out.iter_mut().zip(&cube) {
            let x00 = lerp(q[0], q[1], fr[0]);
            let x10 = lerp(q[2], q[3], fr[0]);
            let x01 = lerp(q[4], q[5], fr[0]);
            let x11 = lerp(q[6], q[7], fr[0]);
            *o = lerp(lerp(x00, x10, fr[1]), lerp(x01, x11, fr[1]), fr[2]);
        }
        out
    }

    /// The table's colour and unit-step opacity at value `v` (`Domain::bin`, the lookup), and
    /// the lanes whose sample is visible.
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn classify(
        f: &PacketFrame<'_>,
        v: __m512,
        sample: __mmask16,
    ) -> (__m512, [__m512; 3], __mmask16) {
        let zero = _mm512_setzero_ps();
        let (lo, scale, top) = (
            _mm512_set1_ps(f.lo),
            _mm512_set1_ps(f.scale),
            _mm512_set1_ps(f.top),
        );
        // Classification (Domain::bin, then the table).
        let x = _mm512_add_ps(
            _mm512_mul_ps(_mm512_sub_ps(v, lo), scale),
            _mm512_set1_ps(0.5),
        );
        let bin = _mm512_cvttps_epu32(_mm512_min_ps(_mm512_max_ps(x, zero), top));
        let quad = _mm512_slli_epi32::<2>(bin);
        let rgba_ptr = f.rgba.as_ptr().cast::<f32>();
        // SAFETY: bin <= top = bins - 1 < rgba.len(), so quad + 3 < 4 * rgba.len().
        let e = [0, 1, 2, 3].map(|j| unsafe {
            _mm512_mask_i32gather_ps::<4>(
                zero,
                sample,
                _mm512_add_epi32(quad, _mm512_set1_epi32(j)),
                rgba_ptr.cast(),
            )
        });
        let visible = sample & _mm512_cmp_ps_mask::<_CMP_GT_OQ>(e[3], zero);
        (e[3], [e[0], e[1], e[2]], visible)
    }

    /// The walk's leap (walk.rs, `Walker::step`): the block distance, near visible blocks the
    /// cell's; leap to the lattice point past the proven-empty radius, or step over an empty
    /// cell without reading its cube. Returns the lattice points, the leap counts and the lanes
    /// that sample here.
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn leap_or_skip(
        f: &PacketFrame<'_>,
        b: __m512i,
        l3: [__m512i; 3],
        mut k: __m512i,
        live: __mmask16,
        leap_scale: __m512,
        mut leaps: __m512i,
    ) -> (__m512i, __m512i, __mmask16) {
        let (Some(cells), Some(blocks)) = (f.cells, &f.blocks) else {
            return (k, leaps, live);
        };
        let (zero, one, ones_i) = (
            _mm512_setzero_ps(),
            _mm512_set1_ps(1.0),
            _mm512_set1_epi32(1),
        );
        let brick = _mm512_set1_epi32(BRICK as i32);
        let brick_cells = _mm512_set1_epi32(BRICK_CELLS as i32);
        // SAFETY: every lane's cell is within the grid's cells (locate clamps), so its
        // brick index b is below bricks.product() = blocks.len() (PacketFrame::new
        // copied the block map of a Medium that checked it).
        let nb = unsafe {
            _mm512_mask_i32gather_epi32::<4>(
                _mm512_setzero_si512(),
                live,
                b,
                blocks.as_ptr().cast(),
            )
        };
        let far = _mm512_cmpge_epu32_mask(nb, _mm512_set1_epi32(2));
        let cell = _mm512_add_epi32(
            _mm512_mullo_epi32(b, brick_cells),
            _mm512_add_epi32(
                l3[0],
                _mm512_mullo_epi32(
                    brick,
                    _mm512_add_epi32(l3[1], _mm512_mullo_epi32(brick, l3[2])),
                ),
            ),
        );
        // The cell's byte, read as the aligned dword holding it: the map's length is a multiple
        // of 4, so the dword is inside it.
        let near = live & !far;
        let dword = _mm512_srli_epi32::<2>(cell);
        // SAFETY: cell < cell_count (Layout's contract) = the map's length (checked by Medium),
        // a multiple of 4 (PacketFrame::new), so dword * 4 + 3 is inside `cells`.
        let raw = unsafe {
            _mm512_mask_i32gather_epi32::<4>(
                _mm512_setzero_si512(),
                near,
                dword,
                cells.as_ptr().cast(),
            )
        };
        let shift = _mm512_slli_epi32::<3>(_mm512_and_si512(cell, _mm512_set1_epi32(3)));
        let cd = _mm512_and_si512(_mm512_srlv_epi32(raw, shift), _mm512_set1_epi32(0xFF));
        let reach_block = _mm512_mul_ps(
            _mm512_set1_ps(BRICK as f32),
            _mm512_cvtepu32_ps(_mm512_sub_epi32(nb, ones_i)),
        );
        let reach_cell = _mm512_sub_ps(_mm512_cvtepu32_ps(cd), one);
        let reach = _mm512_mask_blend_ps(far, reach_cell, reach_block);
        // Leap: m = ceil((reach - margin) * leap_scale).max(1) lattice steps.
        let leapable = live & _mm512_cmp_ps_mask::<_CMP_GE_OQ>(reach, one);
        let x = _mm512_mul_ps(
            _mm512_sub_ps(reach, _mm512_set1_ps(LEAP_MARGIN)),
            leap_scale,
        );
        let x = _mm512_min_ps(_mm512_max_ps(x, zero), _mm512_set1_ps(4.0e9));
        let tr = _mm512_cvttps_epu32(x);
        let up = _mm512_cmp_ps_mask::<_CMP_LT_OQ>(_mm512_cvtepu32_ps(tr), x);
        let m = _mm512_max_epu32(_mm512_mask_add_epi32(tr, up, tr, ones_i), ones_i);
        // k.saturating_add(m)
        let sum = _mm512_add_epi32(k, m);
        let wrapped = _mm512_cmplt_epu32_mask(sum, k);
        let to = _mm512_mask_mov_epi32(sum, wrapped, _mm512_set1_epi32(-1));
        let leap = leapable & _mm512_cmpgt_epu32_mask(to, k);
        leaps = _mm512_mask_add_epi32(leaps, leap, leaps, ones_i);
        k = _mm512_mask_mov_epi32(k, leap, to);
        let rest = live & !leap;
        // An empty cell next to a visible one: no cube read, one step.
        let skip = rest & _mm512_cmp_ps_mask::<_CMP_EQ_OQ>(reach, zero);
        leaps = _mm512_mask_add_epi32(leaps, skip, leaps, ones_i);
        k = _mm512_mask_add_epi32(k, skip, k, ones_i);
        (k, leaps, rest & !skip)
    }

    /// `ShadeFrame::light` on gradient `gv`, applied to `rgb` as `Classifier::surface` does.
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn shade(
        f: &PacketFrame<'_>,
        gv: [__m512; 3],
        rgb: [__m512; 3],
        visible: __mmask16,
        l: [__m512; 3],
        h: [__m512; 3],
    ) -> [__m512; 3] {
        let sh = f.shade;
        let (zero, one) = (_mm512_setzero_ps(), _mm512_set1_ps(1.0));
        let g = sh.gram.map(|x| _mm512_set1_ps(x));
        let flat = _mm512_set1_ps(sh.flat);
        let inv_flat = _mm512_set1_ps(1.0 / sh.flat);
        let ambient = _mm512_set1_ps(sh.p.ambient);
        let diffuse = _mm512_set1_ps(sh.p.diffuse);
        let specular = _mm512_set1_ps(sh.p.specular);
        let flat_diffuse = _mm512_set1_ps(sh.p.ambient + sh.p.diffuse);
        let spec_top = _mm512_set1_ps((SPEC_BINS - 1) as f32);
        // ShadeFrame::magnitude.
        let mut m2 = _mm512_add_ps(
            _mm512_add_ps(
                _mm512_mul_ps(_mm512_mul_ps(g[0], gv[0]), gv[0]),
                _mm512_mul_ps(_mm512_mul_ps(g[1], gv[1]), gv[1]),
            ),
            _mm512_mul_ps(_mm512_mul_ps(g[2], gv[2]), gv[2]),
        );
        if !sh.diagonal {
            let off = _mm512_add_ps(
                _mm512_add_ps(
                    _mm512_mul_ps(_mm512_mul_ps(g[3], gv[0]), gv[1]),
                    _mm512_mul_ps(_mm512_mul_ps(g[4], gv[0]), gv[2]),
                ),
                _mm512_mul_ps(_mm512_mul_ps(g[5], gv[1]), gv[2]),
            );
            m2 = _mm512_add_ps(m2, _mm512_mul_ps(_mm512_set1_ps(2.0), off));
        }
        let mag = _mm512_sqrt_ps(_mm512_max_ps(m2, zero));
        // ShadeFrame::light.
        let is_flat = _mm512_cmp_ps_mask::<_CMP_LE_OQ>(mag, flat);
        let lit = visible & !is_flat;
        let inv = _mm512_div_ps(one, mag);
        let w = _mm512_min_ps(_mm512_mul_ps(_mm512_sub_ps(mag, flat), inv_flat), one);
        let dot = |v: [__m512; 3]| {
            _mm512_add_ps(
                _mm512_add_ps(_mm512_mul_ps(gv[0], v[0]), _mm512_mul_ps(gv[1], v[1])),
                _mm512_mul_ps(gv[2], v[2]),
            )
        };
        let abs = |v: __m512| _mm512_abs_ps(v);
        let ndl = _mm512_mul_ps(abs(dot(l)), inv);
        let ndh = _mm512_min_ps(_mm512_mul_ps(abs(dot(h)), inv), one);
        let si = _mm512_cvttps_epi32(_mm512_mul_ps(ndh, spec_top));
        // SAFETY: on lit lanes ndh is in 0..=1 (abs, min), so si is in 0..SPEC_BINS,
        // the specular table's length.
        let sp = unsafe { _mm512_mask_i32gather_ps::<4>(zero, lit, si, sh.spec.as_ptr().cast()) };
        let lit_diffuse = _mm512_add_ps(
            ambient,
            _mm512_mul_ps(
                diffuse,
                _mm512_add_ps(_mm512_mul_ps(w, ndl), _mm512_sub_ps(one, w)),
            ),
        );
        let lit_spec = _mm512_mul_ps(_mm512_mul_ps(w, specular), sp);
        let dif = _mm512_mask_blend_ps(lit, flat_diffuse, lit_diffuse);
        let spc = _mm512_mask_blend_ps(lit, zero, lit_spec);
        rgb.map(|c| _mm512_min_ps(_mm512_add_ps(_mm512_mul_ps(c, dif), spc), one))
    }

    /// The 8 corners' value and gradient lanes (value, g0, g1, g2), each as 16 f32. The words
    /// are read as qwords, 8 lanes per gather: an 8-bit word's x neighbour is the next dword,
    /// so one qword holds both x corners; a 16-bit word is one qword. Half the loads of dword
    /// gathers; two permutes sort the halves back into lanes.
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn fetch_cube(
        f: &PacketFrame<'_>,
        word: __m512i,
        corners: &[i32; 8],
        mask: __mmask16,
    ) -> [[__m512; 8]; 4] {
        let mut out = [[_mm512_setzero_ps(); 8]; 4];
        let base = f.words.as_ptr();
        let (m_lo, m_hi) = (mask as __mmask8, (mask >> 8) as __mmask8);
        let even = _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
        let odd = _mm512_setr_epi32(1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 21, 23, 25, 27, 29, 31);
        // The qwords at `idx` (in units of SCALE bytes) of lanes 0-7 and 8-15, split into
        // their low and high dwords, 16 lanes each.
        macro_rules! qwords {
            ($idx:expr, $scale:literal) => {{
                let idx = $idx;
                let z = _mm512_setzero_si512();
                // SAFETY: the caller asserted word + corners[7] < word_count on the masked
                // lanes; the qword read here ends at or before the end of the word
                // `word + corners[j] + 1` (8-bit words) or `word + corners[j]` (16-bit), so
                // inside `words`.
                let (lo, hi) = unsafe {
                    (
                        _mm512_mask_i32gather_epi64::<$scale>(
                            z,
                            m_lo,
                            _mm512_castsi512_si256(idx),
                            base.cast(),
                        ),
                        _mm512_mask_i32gather_epi64::<$scale>(
                            z,
                            m_hi,
                            _mm512_extracti64x4_epi64::<1>(idx),
                            base.cast(),
                        ),
                    )
                };
                (
                    _mm512_permutex2var_epi32(lo, even, hi),
                    _mm512_permutex2var_epi32(lo, odd, hi),
                )
            }};
        }
        // Sign-extend each byte or half of a dword (the same values as i8/i16 -> i32 -> f32).
        let b0 =
            |w: __m512i| _mm512_cvtepi32_ps(_mm512_srai_epi32::<24>(_mm512_slli_epi32::<24>(w)));
        let b1 =
            |w: __m512i| _mm512_cvtepi32_ps(_mm512_srai_epi32::<24>(_mm512_slli_epi32::<16>(w)));
        let b2 =
            |w: __m512i| _mm512_cvtepi32_ps(_mm512_srai_epi32::<24>(_mm512_slli_epi32::<8>(w)));
        let b3 = |w: __m512i| _mm512_cvtepi32_ps(_mm512_srai_epi32::<24>(w));
        let h0 =
            |w: __m512i| _mm512_cvtepi32_ps(_mm512_srai_epi32::<16>(_mm512_slli_epi32::<16>(w)));
        let h1 = |w: __m512i| _mm512_cvtepi32_ps(_mm512_srai_epi32::<16>(w));
        if f.lane_bytes == 1 {
            for j in 0..4 {
                let (a, b) = qwords!(_mm512_add_epi32(word, _mm512_set1_epi32(corners[2 * j])), 4);
                for (ch, ex) in [b0, b1, b2, b3].iter().enumerate() {
                    out[ch][2 * j] = ex(a);
                    out[ch][2 * j + 1] = ex(b);
                }
            }
        } else {
            for (j, &o) in corners.iter().enumerate() {
                let (lo, hi) = qwords!(_mm512_add_epi32(word, _mm512_set1_epi32(o)), 8);
                out[0][j] = h0(lo);
                out[1][j] = h1(lo);
                out[2][j] = h0(hi);
                out[3][j] = h1(hi);
            }
        }
        out
    }
}
