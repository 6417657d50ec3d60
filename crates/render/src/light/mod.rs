//! Shadows and ambient occlusion: the light map ([`LightMap`]), per voxel the transmittance
//! from the light to the voxel's centre (a sweep slice by slice along the light, sweep.rs) and
//! the ambient visibility around it (the opacity blurred over the occlusion radius,
//! occlusion.rs), two bytes a voxel. Built once per transfer function, light, occlusion radius,
//! crop box and clip planes ([`LightKey`]), from the extinction the frame's table gives each
//! voxel, zero where the crop and the planes removed it (what they removed casts no shadow);
//! a sample reads both with one trilinear fetch, and its shading scales by them (shade.rs).
//! The reference casts a shadow ray at each sample instead (shadow_ray.rs).

use std::time::Instant;

use rayon::prelude::*;

use vge_transfer::Lut;
use vge_volume::Geometry;

use crate::grid::{Layout, SampleGrid, Word};
use crate::settings::{Mode, Settings};
use crate::shade::ShadeFrame;
use crate::walk::{ClipPlane, RaySpace};

mod occlusion;
mod shadow_ray;
mod sweep;

pub(crate) use shadow_ray::ShadowRays;

/// A volume's voxels in the order of a sweep along axis `a`: slices along `a`, in each rows
/// along `b`, across them `c` (the other two axes in increasing order).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Order {
    pub a: usize,
    pub b: usize,
    pub c: usize,
    /// Voxels along a, b, c.
    pub n: [usize; 3],
    /// The volume's voxels along x, y, z.
    pub dims: [usize; 3],
}

impl Order {
    /// The order of a sweep along axis `a` of a volume of `dims` voxels.
    pub fn new(a: usize, dims: [usize; 3]) -> Order {
        let (b, c) = match a {
            0 => (1, 2),
            1 => (0, 2),
            _ => (0, 1),
        };
        Order {
            a,
            b,
            c,
            n: [dims[a], dims[b], dims[c]],
            dims,
        }
    }

    /// Where voxel `p` (x, y, z) is in this order.
    #[inline(always)]
    pub fn index(&self, p: [usize; 3]) -> usize {
        p[self.b] + self.n[1] * (p[self.c] + self.n[2] * p[self.a])
    }

    /// The voxel (x, y, z) at slice `k`, row position `u`, row `v`.
    #[inline(always)]
    pub fn voxel(&self, k: usize, u: usize, v: usize) -> [usize; 3] {
        let mut p = [0; 3];
        (p[self.a], p[self.b], p[self.c]) = (k, u, v);
        p
    }
}

/// What a light map is made for: the shadows' light (unit, world space, towards the light),
/// the occlusion radius (voxels), and the crop box and planes that cut the volume.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct LightKey {
    pub light: Option<[f64; 3]>,
    pub ao_radius: Option<f32>,
    pub crop: Option<([f64; 3], [f64; 3])>,
    pub planes: Vec<ClipPlane>,
}

impl LightKey {
    /// The light map settings `s` need for a volume of geometry `g`, `None` when they need none
    /// (no shadows or occlusion, unshaded, or a mode that does not composite). The reference
    /// casts its own shadow rays: its map holds the occlusion only.
    pub fn of(s: &Settings, g: &Geometry) -> Option<LightKey> {
        let sh = s.shading?.resolved(g);
        if s.mode != Mode::Composite {
            return None;
        }
        let light = (sh.shadows && !s.reference).then(|| sh.light.map(crate::camera::normalize));
        let key = LightKey {
            light: light.flatten(),
            ao_radius: sh.ao.then_some(sh.ao_radius),
            crop: s.crop,
            planes: s.planes.clone(),
        };
        (key.light.is_some() || key.ao_radius.is_some()).then_some(key)
    }
}

/// The light map: per voxel (x fastest) the light's transmittance and the ambient visibility,
/// 0..=255 each.
pub(crate) struct LightMap {
    dims: [usize; 3],
    max_cell_f: [f32; 3],
    /// A grid point `p` is the map's point `(p - offset) * scale` (1 and 0 at the grid's
    /// resolution; 1/2 and 1/2 on a map of half the resolution, [`shrink_of`]).
    scale: f32,
    offset: f32,
    pub data: Vec<[u8; 2]>,
    pub key: LightKey,
    /// Milliseconds to build it.
    pub ms: f64,
}

/// Above this many voxels the light map has half the grid's resolution along each axis (an
/// eighth of the voxels to sweep and blur: the build of a 256^3 volume within its budget; the
/// light is smooth at that scale, and the sweep's bilinear steps blur it more anyway).
pub(crate) const FULL_RESOLUTION_VOXELS: usize = 1 << 22;

/// How many grid voxels along each axis one light-map voxel spans, for a grid of `dims`.
pub(crate) fn shrink_of(dims: [usize; 3]) -> usize {
    if dims.iter().product::<usize>() > FULL_RESOLUTION_VOXELS {
        2
    } else {
        1
    }
}

/// `x` in 0..=1 as a byte, rounded.
#[inline(always)]
pub(crate) fn byte(x: f32) -> u8 {
    (x.clamp(0.0, 1.0) * 255.0 + 0.5) as u8
}

impl LightMap {
    /// The map for `key` of grid `grid` (geometry `g`) under table `lut`: each voxel's
    /// extinction is the table's at its value, times gradient opacity's factor, zero outside
    /// the kept space.
    pub fn build<W: Word, L: Layout>(
        grid: &SampleGrid<W, L>,
        g: &Geometry,
        lut: &Lut,
        shade: &ShadeFrame,
        space: &RaySpace,
        key: LightKey,
    ) -> LightMap {
        let t0 = Instant::now();
        let full = grid.dims();
        let shrink = shrink_of(full);
        let dims = full.map(|n| n.div_ceil(shrink).max(2));
        let sigma = Extinction::new(grid, lut, shade, g, space);
        let n = dims.iter().product::<usize>();
        // The light's direction in the map's index space (its voxels per world unit along
        // it), and the order the sweep takes the voxels in.
        let di = key
            .light
            .map(|l| space.dir_to_index(l).map(|v| v / shrink as f64));
        let order = Order::new(di.map_or(2, sweep::axis), dims);
        // Each map voxel's extinction once, in that order (4 bytes a map voxel while the map
        // is built): the grid's voxel, or on a coarser map the trilinear sample at the centre
        // of the voxels it covers.
        let mut ext = vec![0f32; n];
        let [_, nb, nc] = order.n;
        ext.par_chunks_mut(nb).enumerate().for_each(|(row, out)| {
            let (k, v) = (row / nc, row % nc);
            for (u, o) in out.iter_mut().enumerate() {
                let p = order.voxel(k, u, v);
                *o = if shrink == 1 {
                    sigma.at(p)
                } else {
                    sigma.at_point(p.map(|i| (i * shrink) as f32 + 0.5 * (shrink - 1) as f32))
                };
            }
        });
        let mut data = vec![[255u8; 2]; n];
        if let Some(di) = di {
            let t = sweep::shadows(&ext, order, di);
            // Back to x fastest, row by row.
            data.par_chunks_mut(dims[0])
                .enumerate()
                .for_each(|(r, row)| {
                    let (y, z) = (r % dims[1], r / dims[1]);
                    for (x, o) in row.iter_mut().enumerate() {
                        o[0] = t[order.index([x, y, z])];
                    }
                });
        }
        if let Some(r) = key.ao_radius {
            let h = (g.min_spacing() * shrink as f64) as f32;
            occlusion::ambient(&ext, order, h, r / shrink as f32, &mut data);
        }
        LightMap {
            dims,
            max_cell_f: dims.map(|d| (d - 2) as f32),
            scale: 1.0 / shrink as f32,
            offset: 0.5 * (shrink - 1) as f32,
            data,
            key,
            ms: t0.elapsed().as_secs_f64() * 1e3,
        }
    }

    /// The map's voxel coordinate of the grid's index-space coordinate `p`:
    /// `(p - offset) * scale` (exact on a map of the grid's resolution).
    pub fn scale_offset(&self) -> (f32, f32) {
        (self.scale, self.offset)
    }

    /// Voxels along x, y, z.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// The largest cell index per axis, as the sample grid's (`SampleGrid::locate` clamps to it).
    pub fn max_cell_f(&self) -> [f32; 3] {
        self.max_cell_f
    }

    /// The (transmittance, ambient visibility) at index-space point `p`, trilinear, clamped to
    /// the grid as the sample grid clamps (the packet walk's fetch is the same operations).
    #[allow(clippy::manual_clamp)]
    #[inline(always)]
    pub fn at(&self, p: [f32; 3]) -> [f32; 2] {
        let mut c = [0usize; 3];
        let mut f = [0f32; 3];
        for a in 0..3 {
            let q = (p[a] - self.offset) * self.scale;
            // max/min map NaN to 0, so the conversion is in range.
            let x = q.max(0.0).min(self.max_cell_f[a]);
            let i = x as i32;
            c[a] = i as usize;
            f[a] = (q - i as f32).max(0.0).min(1.0);
        }
        let (nx, nxy) = (self.dims[0], self.dims[0] * self.dims[1]);
        let base = c[0] + nx * (c[1] + self.dims[1] * c[2]);
        let d = &self.data;
        let v = |i: usize| {
            let e = d[i];
            [e[0] as f32, e[1] as f32]
        };
        let lerp =
            |a: [f32; 2], b: [f32; 2], t: f32| [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t];
        let x00 = lerp(v(base), v(base + 1), f[0]);
        let x10 = lerp(v(base + nx), v(base + nx + 1), f[0]);
        let x01 = lerp(v(base + nxy), v(base + nxy + 1), f[0]);
        let x11 = lerp(v(base + nxy + nx), v(base + nxy + nx + 1), f[0]);
        let s = lerp(lerp(x00, x10, f[1]), lerp(x01, x11, f[1]), f[2]);
        [s[0] * (1.0 / 255.0), s[1] * (1.0 / 255.0)]
    }
}

/// Each voxel's extinction per world unit under a table, zero outside the kept space.
struct Extinction<'a, W: Word, L: Layout> {
    grid: &'a SampleGrid<W, L>,
    lut: &'a Lut,
    /// Per bin, the extinction where the table's opacity is positive, else 0.
    sigma: Vec<f32>,
    shade: &'a ShadeFrame,
    g: &'a Geometry,
    space: &'a RaySpace,
    /// The kept space is less than the grid (a crop box or clip planes).
    cut: bool,
    gradient: bool,
}

impl<'a, W: Word, L: Layout> Extinction<'a, W, L> {
    fn new(
        grid: &'a SampleGrid<W, L>,
        lut: &'a Lut,
        shade: &'a ShadeFrame,
        g: &'a Geometry,
        space: &'a RaySpace,
    ) -> Self {
        let hi = grid.dims().map(|n| (n.max(2) - 1) as f64);
        let whole = space.lo == [0.0; 3] && space.hi == hi;
        Extinction {
            grid,
            lut,
            sigma: lut
                .sigma
                .iter()
                .zip(&lut.rgba)
                .map(|(&s, e)| if e[3] > 0.0 { s } else { 0.0 })
                .collect(),
            shade,
            g,
            space,
            cut: !whole || !space.planes.is_empty(),
            gradient: lut.has_gradient_opacity(),
        }
    }

    /// The extinction of the trilinear sample at index-space point `p`.
    fn at_point(&self, p: [f32; 3]) -> f32 {
        self.of(self.grid.sample(p), p.map(|v| v as f64))
    }

    /// The extinction of voxel `(x, y, z)`.
    #[inline(always)]
    fn at(&self, [x, y, z]: [usize; 3]) -> f32 {
        self.of(
            self.grid.voxel_word(x, y, z),
            [x as f64, y as f64, z as f64],
        )
    }

    /// The extinction of sample `s` (value, gradient) at index-space point `p`.
    #[inline(always)]
    fn of(&self, s: [f32; 4], p: [f64; 3]) -> f32 {
        let mut sigma = self.sigma[self.lut.domain.bin(s[0])];
        if sigma == 0.0 {
            return 0.0;
        }
        if self.cut && !self.space.keeps(p, self.g) {
            return 0.0;
        }
        if self.gradient {
            sigma *= self
                .lut
                .gradient_factor(self.shade.magnitude([s[1], s[2], s[3]]));
        }
        sigma
    }
}

/// `1 - exp(-x)` as the light maps take it (x >= 0).
#[inline(always)]
pub(crate) fn opacity_of(x: f32) -> f32 {
    1.0 - crate::extinction::exp_neg(x)
}
