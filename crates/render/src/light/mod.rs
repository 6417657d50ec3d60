//! Shadows and ambient occlusion: the light map ([`LightMap`]), per voxel the transmittance
//! from the light to the voxel's centre (a sweep slice by slice along the light, sweep.rs) and
//! the ambient visibility around it (the opacity blurred over the occlusion radius,
//! occlusion.rs), two bytes a voxel. Built once per transfer function, light, occlusion radius,
//! crop box and clip planes ([`LightKey`]), from the extinction the frame's table gives each
//! voxel, zero where the crop and the planes removed it (what they removed casts no shadow);
//! a sample reads both with one trilinear fetch, and its shading scales by them (shade.rs).
//! The reference casts a shadow ray at each sample instead (shadow_ray.rs).

use std::time::Instant;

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
    pub data: Vec<[u8; 2]>,
    pub key: LightKey,
    /// Milliseconds to build it.
    pub ms: f64,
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
        let dims = grid.dims();
        let sigma = Extinction {
            grid,
            lut,
            shade,
            g,
            space,
            gradient: lut.has_gradient_opacity(),
        };
        let n = dims.iter().product::<usize>();
        let mut data = vec![[255u8; 2]; n];
        if let Some(l) = key.light {
            // The light's direction in index space: voxels per world unit along it.
            let di = space.dir_to_index(l);
            sweep::shadows(&|x, y, z| sigma.at(x, y, z), dims, di, &mut data);
        }
        if let Some(r) = key.ao_radius {
            let h = g.min_spacing() as f32;
            occlusion::ambient(&|x, y, z| sigma.at(x, y, z), dims, h, r, &mut data);
        }
        LightMap {
            dims,
            max_cell_f: dims.map(|d| (d.max(2) - 2) as f32),
            data,
            key,
            ms: t0.elapsed().as_secs_f64() * 1e3,
        }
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
            // max/min map NaN to 0, so the conversion is in range.
            let x = p[a].max(0.0).min(self.max_cell_f[a]);
            let i = x as i32;
            c[a] = i as usize;
            f[a] = (p[a] - i as f32).max(0.0).min(1.0);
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
    shade: &'a ShadeFrame,
    g: &'a Geometry,
    space: &'a RaySpace,
    gradient: bool,
}

impl<W: Word, L: Layout> Extinction<'_, W, L> {
    #[inline(always)]
    fn at(&self, x: usize, y: usize, z: usize) -> f32 {
        let s = self.grid.voxel_word(x, y, z);
        let bin = self.lut.domain.bin(s[0]);
        if self.lut.rgba[bin][3] <= 0.0 {
            return 0.0;
        }
        let p = [x as f64, y as f64, z as f64];
        if !self.space.keeps(p, self.g) {
            return 0.0;
        }
        let mut sigma = self.lut.sigma[bin];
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
