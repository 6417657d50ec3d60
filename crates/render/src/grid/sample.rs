//! Trilinear samples of a grid's value and gradient: the cell of a point, and the 2x2x2 cube's
//! blend.

use super::{Layout, SampleGrid, Word};
use crate::simd::F4;

impl<W: Word, L: Layout> SampleGrid<W, L> {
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

    /// The value and gradient (per voxel step, in sample units) of voxel `(x, y, z)`.
    #[inline(always)]
    pub fn voxel_word(&self, x: usize, y: usize, z: usize) -> [f32; 4] {
        let c = [
            x.min(self.max_cell[0]),
            y.min(self.max_cell[1]),
            z.min(self.max_cell[2]),
        ];
        let base = self.layout.base(c.map(|v| v as u32));
        let o = self.layout.corners();
        let k = (x - c[0]) + 2 * (y - c[1]) + 4 * (z - c[2]);
        let mut s = self.words[base + o[k]].unpack().to_array();
        if W::FORMAT.scaled() {
            for g in &mut s[1..] {
                *g *= self.unit;
            }
        }
        s
    }

    /// The value (lane 0 of the word) of voxel `(x, y, z)`.
    pub fn voxel(&self, x: usize, y: usize, z: usize) -> f32 {
        self.voxel_word(x, y, z)[0]
    }
}
