//! The renderer's copy of the volume: per voxel one word holding the value and its central-
//! difference gradient, so a trilinear sample of both is one 2x2x2 fetch (the paper's cube), laid
//! out in bricks of 16³ cells with a one-voxel apron so that every cube lies inside one brick.

use crate::simd::F4;
use rayon::prelude::*;
use vge_transfer::Domain;
use vge_volume::{DType, Voxel, VoxelSlice};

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

/// Where a cell's 2x2x2 cube sits in memory.
pub trait Layout: Send + Sync + 'static {
    /// Builds the layout for a grid of `dims` voxels.
    fn new(dims: [usize; 3]) -> Self;
    /// Number of words stored.
    fn word_count(&self) -> usize;
    /// The word index of voxel `(x, y, z)` when it is the lowest corner of a cube, and the
    /// 8 corner offsets from it.
    fn base(&self, c: [u32; 3]) -> usize;
    /// Offsets of the 8 corners (x fastest) from `base`.
    fn corners(&self) -> &[usize; 8];
    /// Every stored word's voxel, in storage order (for filling).
    fn voxel_of(&self, index: usize) -> [usize; 3];
    /// The word base of cell `c` (as [`Layout::base`]) and the cell's index in the layout's cell
    /// order (for per-cell maps such as the distance map, stored in the same bricks).
    ///
    /// The walk reads per-cell maps unchecked on this contract: for every cell `c` of the grid
    /// (`c[a] < cells[a]`), the index is below [`Layout::cell_count`]. The trait is the crate's
    /// own (not exported), implemented only by [`Linear`] and [`Bricked`], and a test checks the
    /// contract for both.
    fn base_and_cell(&self, c: [u32; 3]) -> (usize, usize);
    /// Number of cells in the layout's cell order (padding included).
    fn cell_count(&self) -> usize;
    /// The cell of index `i` in the layout's cell order, `None` for padding.
    fn cell_of(&self, i: usize) -> Option<[usize; 3]>;
    /// Bricks along x, y, z when the layout is [`Bricked`] (the packet walk's index arithmetic).
    fn bricks(&self) -> Option<[usize; 3]> {
        None
    }
    /// A per-cell map (x fastest over `cells`) in the layout's cell order, padding set to `fill`;
    /// the map's own buffer may be reused.
    fn order_cells(&self, map: Vec<u8>, cells: [usize; 3], fill: u8) -> Vec<u8> {
        let [cx, cy, _] = cells;
        let mut out = vec![fill; self.cell_count()];
        out.par_chunks_mut(4096).enumerate().for_each(|(chunk, o)| {
            for (j, v) in o.iter_mut().enumerate() {
                if let Some(c) = self.cell_of(chunk * 4096 + j) {
                    *v = map[c[0] + cx * (c[1] + cy * c[2])];
                }
            }
        });
        out
    }
}

/// x fastest, then y, then z: the file's order.
#[derive(Clone, Debug)]
pub struct Linear {
    dims: [usize; 3],
    corners: [usize; 8],
}

impl Layout for Linear {
    fn new(dims: [usize; 3]) -> Self {
        let (sy, sz) = (dims[0], dims[0] * dims[1]);
        Linear {
            dims,
            corners: [0, 1, sy, sy + 1, sz, sz + 1, sz + sy, sz + sy + 1],
        }
    }
    fn word_count(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }
    #[inline(always)]
    fn base(&self, c: [u32; 3]) -> usize {
        c[0] as usize + self.dims[0] * (c[1] as usize + self.dims[1] * c[2] as usize)
    }
    #[inline(always)]
    fn corners(&self) -> &[usize; 8] {
        &self.corners
    }
    fn voxel_of(&self, i: usize) -> [usize; 3] {
        let [nx, ny, _] = self.dims;
        [i % nx, (i / nx) % ny, i / (nx * ny)]
    }
    #[inline(always)]
    fn base_and_cell(&self, c: [u32; 3]) -> (usize, usize) {
        let (cx, cy) = (self.dims[0] - 1, self.dims[1] - 1);
        let cell = c[0] as usize + cx * (c[1] as usize + cy * c[2] as usize);
        (self.base(c), cell)
    }
    fn cell_count(&self) -> usize {
        self.dims.iter().map(|n| n - 1).product()
    }
    fn cell_of(&self, i: usize) -> Option<[usize; 3]> {
        let (cx, cy) = (self.dims[0] - 1, self.dims[1] - 1);
        Some([i % cx, (i / cx) % cy, i / (cx * cy)])
    }
    fn order_cells(&self, map: Vec<u8>, _cells: [usize; 3], _fill: u8) -> Vec<u8> {
        // The linear cell order is the map's own.
        map
    }
}

/// Cells per brick edge.
pub const BRICK: usize = 16;
/// `log2(BRICK)`: a cell coordinate's brick is `c >> BRICK_SHIFT`.
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
pub(crate) const BRICK_SHIFT: u32 = BRICK.trailing_zeros();
pub(crate) const APRON: usize = BRICK + 1;
pub(crate) const BRICK_WORDS: usize = APRON * APRON * APRON;
pub(crate) const BRICK_CELLS: usize = BRICK * BRICK * BRICK;

/// Bricks of 16³ cells, each storing its 17³ voxels (the shared faces are duplicated), bricks in
/// x-fastest order. A cube never straddles two bricks.
#[derive(Clone, Debug)]
pub struct Bricked {
    dims: [usize; 3],
    bricks: [usize; 3],
    corners: [usize; 8],
}

impl Layout for Bricked {
    fn bricks(&self) -> Option<[usize; 3]> {
        Some(self.bricks)
    }
    fn new(dims: [usize; 3]) -> Self {
        let cells = dims.map(|n| n.saturating_sub(1).max(1));
        let (sy, sz) = (APRON, APRON * APRON);
        Bricked {
            dims,
            bricks: cells.map(|c| c.div_ceil(BRICK)),
            corners: [0, 1, sy, sy + 1, sz, sz + 1, sz + sy, sz + sy + 1],
        }
    }
    fn word_count(&self) -> usize {
        self.bricks[0] * self.bricks[1] * self.bricks[2] * BRICK_WORDS
    }
    #[inline(always)]
    fn base(&self, c: [u32; 3]) -> usize {
        let c = c.map(|x| x as usize);
        let b =
            (c[0] / BRICK) + self.bricks[0] * ((c[1] / BRICK) + self.bricks[1] * (c[2] / BRICK));
        let l = (c[0] % BRICK) + APRON * ((c[1] % BRICK) + APRON * (c[2] % BRICK));
        b * BRICK_WORDS + l
    }
    #[inline(always)]
    fn corners(&self) -> &[usize; 8] {
        &self.corners
    }
    fn voxel_of(&self, i: usize) -> [usize; 3] {
        let (b, l) = (i / BRICK_WORDS, i % BRICK_WORDS);
        let [bx, by, _] = self.bricks;
        let bc = [b % bx, (b / bx) % by, b / (bx * by)];
        let lc = [l % APRON, (l / APRON) % APRON, l / (APRON * APRON)];
        [0, 1, 2].map(|a| (bc[a] * BRICK + lc[a]).min(self.dims[a] - 1))
    }
    #[inline(always)]
    fn base_and_cell(&self, c: [u32; 3]) -> (usize, usize) {
        let c = c.map(|x| x as usize);
        let b =
            (c[0] / BRICK) + self.bricks[0] * ((c[1] / BRICK) + self.bricks[1] * (c[2] / BRICK));
        let (lx, ly, lz) = (c[0] % BRICK, c[1] % BRICK, c[2] % BRICK);
        let word = b * BRICK_WORDS + lx + APRON * (ly + APRON * lz);
        let cell = b * BRICK_CELLS + lx + BRICK * (ly + BRICK * lz);
        (word, cell)
    }
    fn cell_count(&self) -> usize {
        self.bricks[0] * self.bricks[1] * self.bricks[2] * BRICK_CELLS
    }
    fn cell_of(&self, i: usize) -> Option<[usize; 3]> {
        let (b, l) = (i / BRICK_CELLS, i % BRICK_CELLS);
        let [bx, by, _] = self.bricks;
        let bc = [b % bx, (b / bx) % by, b / (bx * by)];
        let lc = [l % BRICK, (l / BRICK) % BRICK, l / (BRICK * BRICK)];
        let c = [0, 1, 2].map(|a| bc[a] * BRICK + lc[a]);
        (0..3).all(|a| c[a] < self.dims[a] - 1).then_some(c)
    }
    fn order_cells(&self, mut map: Vec<u8>, cells: [usize; 3], fill: u8) -> Vec<u8> {
        // In the map's own buffer, a slab of bricks at a time from the last: slab s's cells are
        // the map's cell slices 16s..16s+16 (copied aside first), and its bricks go at
        // s * (bricks of a slab) * BRICK_CELLS, never before where those slices were, so no
        // slab still to be moved is overwritten. A slab of scratch, never a second map.
        let [cx, cy, cz] = cells;
        let [bx, by, bz] = self.bricks;
        let (slab_in, slab_out) = (cx * cy * BRICK, bx * by * BRICK_CELLS);
        let n = cx * cy * cz;
        // Exactly the padding more: a plain resize would double the buffer.
        let total = self.cell_count().max(n);
        map.reserve_exact(total - map.len());
        map.resize(total, fill);
        let mut scratch = vec![0u8; slab_in.min(n)];
        for s in (0..bz).rev() {
            let (r0, r1) = (s * slab_in, ((s + 1) * slab_in).min(n));
            scratch[..r1 - r0].copy_from_slice(&map[r0..r1]);
            let src = &scratch[..r1 - r0];
            let slices = (r1 - r0) / (cx * cy);
            map[s * slab_out..(s + 1) * slab_out]
                .par_chunks_mut(BRICK_CELLS)
                .enumerate()
                .for_each(|(b, o)| {
                    let (x0, y0) = ((b % bx) * BRICK, (b / bx) * BRICK);
                    o.fill(fill);
                    if x0 >= cx || y0 >= cy {
                        return;
                    }
                    let w = BRICK.min(cx - x0);
                    for lz in 0..slices {
                        for ly in 0..BRICK.min(cy - y0) {
                            let from = x0 + cx * (y0 + ly + cy * lz);
                            let to = BRICK * (ly + BRICK * lz);
                            o[to..to + w].copy_from_slice(&src[from..from + w]);
                        }
                    }
                });
        }
        map.truncate(self.cell_count());
        map
    }
}

/// Value and gradient words of a volume in layout `L`.
pub struct SampleGrid<W: Word, L: Layout> {
    words: Vec<W>,
    layout: L,
    dims: [usize; 3],
    /// Upper bound for a cell index along each axis (cells - 1).
    max_cell: [usize; 3],
    max_cell_f: [f32; 3],
    /// What one gradient unit of a [`Format::scaled`] word is in sample units (1 otherwise).
    unit: f32,
}

/// A volume's words, for the three storage types.
pub enum AnyGrid<L: Layout> {
    /// 8-bit data (u8 shifted to signed, i8).
    I8(SampleGrid<[i8; 4], L>),
    /// 16-bit data (u16 shifted to signed, i16), in [`Packed16`] words.
    I16(SampleGrid<Packed16, L>),
    /// Everything else, as f32.
    F32(SampleGrid<[f32; 4], L>),
}

impl<W: Word, L: Layout> SampleGrid<W, L> {
    /// Voxels along x, y, z.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// The words, in the layout's order.
    pub(crate) fn words(&self) -> &[W] {
        &self.words
    }

    /// The largest cell index along each axis, as f32 (the clamp of [`Self::locate`]).
    pub(crate) fn max_cell_f(&self) -> [f32; 3] {
        self.max_cell_f
    }

    /// Cells along x, y, z.
    pub fn cells(&self) -> [usize; 3] {
        self.max_cell.map(|m| m + 1)
    }

    /// The layout.
    pub fn layout(&self) -> &L {
        &self.layout
    }

    /// A per-cell map (x-fastest over [`Self::cells`]) reordered into the layout's cell order,
    /// so a ray reads it from the same brick as its cube. Padding cells get `fill`.
    pub fn cell_order(&self, map: Vec<u8>, fill: u8) -> Vec<u8> {
        let cells = self.cells();
        assert_eq!(
            map.len(),
            cells.iter().product::<usize>(),
            "one entry per cell"
        );
        self.layout.order_cells(map, cells, fill)
    }

    /// The cell holding index-space point `p` (clamped to the grid) and the position inside it.
    // max/min rather than clamp: they map NaN to the bound instead of propagating it.
    #[allow(clippy::manual_clamp)]
    #[inline(always)]
    pub fn locate(&self, p: [f32; 3]) -> ([u32; 3], [f32; 3]) {
        let mut c = [0u32; 3];
        let mut f = [0f32; 3];
        for a in 0..3 {
            // max/min also turn NaN into 0, so the conversion below is always in range.
            let x = p[a].max(0.0).min(self.max_cell_f[a]);
            // SAFETY: x is finite and in 0..=max_cell, which fits i32.
            let i = unsafe { x.to_int_unchecked::<i32>() };
            c[a] = i as u32;
            f[a] = (p[a] - i as f32).max(0.0).min(1.0);
        }
        (c, f)
    }

    /// Trilinear value (lane 0) and gradient (lanes 1-3, per voxel step) at index-space point `p`
    /// (voxel centres at integers), clamped to the grid.
    #[inline(always)]
    pub fn sample(&self, p: [f32; 3]) -> [f32; 4] {
        let (c, f) = self.locate(p);
        self.sample_cell(c, f)
    }

    /// The trilinear sample at fraction `f` inside cell `c` (as returned by [`Self::locate`]).
    #[inline(always)]
    pub fn sample_cell(&self, c: [u32; 3], f: [f32; 3]) -> [f32; 4] {
        self.sample_base(self.layout.base(c), f)
    }

    /// The trilinear sample at fraction `f` of the cube whose lowest corner word is `base`.
    #[inline(always)]
    pub fn sample_base(&self, base: usize, f: [f32; 3]) -> [f32; 4] {
        let o = self.layout.corners();
        let w = &self.words;
        assert!(
            base.checked_add(o[7]).is_some_and(|last| last < w.len()),
            "cube at word {base} outside the grid"
        );
        // The cube: corners 2i and 2i+1 are x neighbours, adjacent in both layouts.
        // SAFETY: both layouts' offsets increase with o[2i+1] = o[2i] + 1, so the pairs read
        // words base + o[2i] ..= base + o[2i] + 1, the largest base + o[7] < len (checked above,
        // without overflow).
        let pair =
            |k: usize| W::unpack_pair(unsafe { &*(w.as_ptr().add(base + o[k]) as *const [W; 2]) });
        let (fx, fy, fz) = (F4::splat(f[0]), F4::splat(f[1]), F4::splat(f[2]));
        let (c0, c1) = pair(0);
        let (c2, c3) = pair(2);
        let (c4, c5) = pair(4);
        let (c6, c7) = pair(6);
        let x00 = c0.lerp(c1, fx);
        let x10 = c2.lerp(c3, fx);
        let x01 = c4.lerp(c5, fx);
        let x11 = c6.lerp(c7, fx);
        let mut s = x00.lerp(x10, fy).lerp(x01.lerp(x11, fy), fz).to_array();
        if W::FORMAT.scaled() {
            for g in &mut s[1..] {
                *g *= self.unit;
            }
        }
        s
    }

    /// What one gradient unit of the words is in sample units (1 unless [`Format::scaled`]).
    pub(crate) fn gradient_unit(&self) -> f32 {
        self.unit
    }

    /// The value (lane 0 of the word) of voxel `(x, y, z)`.
    pub fn voxel(&self, x: usize, y: usize, z: usize) -> f32 {
        let c = [
            x.min(self.max_cell[0]),
            y.min(self.max_cell[1]),
            z.min(self.max_cell[2]),
        ];
        let base = self.layout.base(c.map(|v| v as u32));
        let o = self.layout.corners();
        let k = (x - c[0]) + 2 * (y - c[1]) + 4 * (z - c[2]);
        self.words[base + o[k]].unpack().to_array()[0]
    }
}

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

fn build<W: Word, L: Layout, T: Voxel>(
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
fn shift_of(dtype: DType) -> f32 {
    match dtype {
        DType::U8 => 128.0,
        DType::U16 => 32768.0,
        _ => 0.0,
    }
}

impl<L: Layout> AnyGrid<L> {
    /// The grid of `volume` (the tests' shorthand of [`AnyGrid::from_voxels`]).
    #[cfg(test)]
    pub fn new(volume: &vge_volume::Volume, range: (f64, f64)) -> (AnyGrid<L>, Domain) {
        Self::from_voxels(volume.dims(), volume.data().as_slice(), range)
    }

    /// Builds the grid of borrowed voxels of dims `dims` (x fastest; `voxels.len()` must be
    /// their product) and the table domain of sample values over `range` (the voxels' own, or a
    /// whole volume's for a brick of it).
    pub fn from_voxels(
        dims: [usize; 3],
        voxels: VoxelSlice<'_>,
        range: (f64, f64),
    ) -> (AnyGrid<L>, Domain) {
        let dtype = voxels.dtype();
        let shift = shift_of(dtype);
        let (lo, hi) = range;
        let integer = !dtype.is_float();
        let domain = Domain::new(
            lo - shift as f64,
            hi - shift as f64,
            integer,
            1.0,
            shift as f64,
        );
        let grid = match voxels {
            VoxelSlice::U8(v) => AnyGrid::I8(build(v, dims, shift, range)),
            VoxelSlice::I8(v) => AnyGrid::I8(build(v, dims, shift, range)),
            VoxelSlice::U16(v) => AnyGrid::I16(build(v, dims, shift, range)),
            VoxelSlice::I16(v) => AnyGrid::I16(build(v, dims, shift, range)),
            d => vge_volume::with_slice!(d, v => AnyGrid::F32(build(v, dims, shift, range))),
        };
        (grid, domain)
    }

    /// The stored voxels along x, y, z.
    pub fn dims(&self) -> [usize; 3] {
        match self {
            AnyGrid::I8(g) => g.dims(),
            AnyGrid::I16(g) => g.dims(),
            AnyGrid::F32(g) => g.dims(),
        }
    }

    /// The table bins of the voxels of slice `z` (x fastest) into `out`: the cell ranges are
    /// built from them a few slices at a time.
    pub fn slice_bins(&self, domain: &Domain, z: usize, out: &mut [u16]) {
        fn bins<W: Word, L: Layout>(g: &SampleGrid<W, L>, d: &Domain, z: usize, out: &mut [u16]) {
            let [nx, ny, _] = g.dims;
            for y in 0..ny {
                for x in 0..nx {
                    out[x + nx * y] = d.bin(g.voxel(x, y, z)) as u16;
                }
            }
        }
        match self {
            AnyGrid::I8(g) => bins(g, domain, z, out),
            AnyGrid::I16(g) => bins(g, domain, z, out),
            AnyGrid::F32(g) => bins(g, domain, z, out),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vge_volume::{Geometry, Volume, VoxelData};

    fn ramp(dims: [usize; 3]) -> Volume {
        let n = dims[0] * dims[1] * dims[2];
        let data: Vec<u8> = (0..n)
            .map(|i| {
                let (x, y, z) = (
                    i % dims[0],
                    (i / dims[0]) % dims[1],
                    i / (dims[0] * dims[1]),
                );
                (x + 2 * y + 3 * z) as u8
            })
            .collect();
        Volume::new(Geometry::new(dims, [1.0; 3]), VoxelData::U8(data)).unwrap()
    }

    #[test]
    fn trilinear_reproduces_linear_fields_in_both_layouts() {
        let v = ramp([19, 11, 10]);
        let (AnyGrid::I8(lin), _) = AnyGrid::<Linear>::new(&v, v.range()) else {
            panic!()
        };
        let (AnyGrid::I8(bri), _) = AnyGrid::<Bricked>::new(&v, v.range()) else {
            panic!()
        };
        for p in [
            [0.0, 0.0, 0.0],
            [3.25, 7.5, 2.75],
            [17.9, 9.99, 8.5],
            [8.0, 8.0, 8.0],
            [18.0, 10.0, 9.0],
        ] {
            let want = p[0] + 2.0 * p[1] + 3.0 * p[2] - 128.0;
            for a in [lin.sample(p), bri.sample(p)] {
                assert!((a[0] - want).abs() < 1e-4, "{p:?}: {a:?}");
                // Interior gradient of x + 2y + 3z.
                if p[0] > 1.0 && p[0] < 17.0 && p[1] > 1.0 && p[1] < 9.0 && p[2] > 1.0 && p[2] < 8.0
                {
                    assert_eq!(&a[1..], &[1.0, 2.0, 3.0]);
                }
            }
        }
    }

    #[test]
    fn fast_cell_reordering_matches_the_definition() {
        // One slab of bricks, several (the reordering in place, from the last), a thin grid.
        for dims in [[21, 12, 10], [37, 20, 50], [18, 2, 35], [2, 2, 2]] {
            let b = Bricked::new(dims);
            let cells = dims.map(|n| n - 1);
            let n = cells.iter().product::<usize>();
            let map: Vec<u8> = (0..n).map(|i| (i % 251) as u8).collect();
            let fast = b.order_cells(map.clone(), cells, 7);
            assert_eq!(fast.len(), b.cell_count());
            for (i, &v) in fast.iter().enumerate() {
                match b.cell_of(i) {
                    Some(c) => assert_eq!(
                        v,
                        map[c[0] + cells[0] * (c[1] + cells[1] * c[2])],
                        "{dims:?} cell {c:?}"
                    ),
                    None => assert_eq!(v, 7, "{dims:?} padding {i}"),
                }
            }
        }
    }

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

    #[test]
    fn sixteen_bit_grids_sample_their_gradient_in_sample_units() {
        // A u16 ramp 40x + 7y - 300z over a 4000-wide range: the unit is 4000 / 8064, the
        // decoded gradient within the largest component's 7 bits of the true one.
        let dims = [20, 18, 17];
        let n = dims.iter().product::<usize>();
        let data: Vec<u16> = (0..n)
            .map(|i| {
                let (x, y, z) = (i % 20, (i / 20) % 18, i / 360);
                (6000 + 40 * x + 7 * y - 300 * z) as u16
            })
            .collect();
        let v = Volume::new(Geometry::new(dims, [1.0; 3]), VoxelData::U16(data)).unwrap();
        let (AnyGrid::I16(g), _) = AnyGrid::<Bricked>::new(&v, v.range()) else {
            panic!()
        };
        let s = g.sample([9.5, 8.25, 7.75]);
        let want = 6000.0 + 40.0 * 9.5 + 7.0 * 8.25 - 300.0 * 7.75 - 32768.0;
        assert!((s[0] - want).abs() < 1e-2, "{s:?}");
        for (got, want) in s[1..].iter().zip([40.0, 7.0, -300.0]) {
            assert!((got - want).abs() <= 300.0 / 32.0, "{s:?}");
        }
    }

    #[test]
    fn bins_follow_the_domain() {
        let v = ramp([4, 4, 4]);
        let (g, d) = AnyGrid::<Bricked>::new(&v, v.range());
        let mut b = [0u16; 16];
        g.slice_bins(&d, 0, &mut b);
        assert_eq!(b[0], 0);
        g.slice_bins(&d, 3, &mut b);
        assert_eq!(b[15] as usize, d.bin(3.0 + 6.0 + 9.0 - 128.0));
        assert_eq!(d.physical(b[15] as usize), 18.0);
    }
}
