//! The renderer: one ray per pixel in 8x8 tiles (the paper's ray bundles) over threads, each ray
//! walked by [`crate::walk`] and consumed by the blend mode's visitor.

use std::time::Instant;

use rayon::prelude::*;
use vge_accel::{Algorithm, CellRanges, DistanceMap};
use vge_transfer::{Domain, Lut, TransferFunction};
use vge_volume::{Geometry, Volume};

use crate::camera::{Camera, RayGen};
use crate::grid::{AnyGrid, Bricked, Layout, Linear, SampleGrid, Word};
use crate::image::Image;
use crate::settings::{Accel, Encoder, Integrator, MemoryLayout, Mode, Settings};
use crate::shade::{ShadeFrame, ShadeRay, light_f64};
use crate::walk::{BLOCK, Counts, IndexRay, LeapMap, RaySpace, Visitor, Walker, check_map};

/// The edge of the ray bundles (tiles) that walk together: 8x8, the VGE's.
const BUNDLE: usize = 8;

/// What a frame cost.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stats {
    /// Wall-clock milliseconds of the ray casting.
    pub ms: f64,
    /// Rays cast (one per pixel).
    pub rays: u64,
    /// Rays that entered the volume.
    pub rays_hit: u64,
    /// Work counts summed over rays.
    pub counts: Counts,
    /// Voxels in the volume.
    pub voxels: u64,
}

impl Stats {
    /// Samples per voxel of the volume (the paper's "% of voxels" / 100).
    pub fn samples_per_voxel(&self) -> f64 {
        self.counts.samples as f64 / self.voxels.max(1) as f64
    }
    /// Visits (samples and leaps) per voxel.
    pub fn visits_per_voxel(&self) -> f64 {
        self.counts.visits as f64 / self.voxels.max(1) as f64
    }
}

/// The transfer-function-dependent state: tables and the distance map.
pub struct Prepared {
    /// The table for the frame's step.
    pub lut: Lut,
    /// The table at unit distance (projection modes).
    unit_lut: Lut,
    /// The distance map, when leaping.
    pub dist: Option<DistanceMap>,
    /// The same in the grid's cell order (read by the walk).
    cells: Option<Vec<u8>>,
    /// The distance map of blocks of `BLOCK`³ cells.
    blocks: Option<DistanceMap>,
    /// Adaptive sampling: the step code per voxel (x fastest).
    pub codes: Option<Vec<u8>>,
    /// Adaptive sampling: per cell, the smallest corner code, in the grid's cell order.
    cell_codes: Option<Vec<u8>>,
    /// Milliseconds to encode the step map.
    pub encode_ms: f64,
    /// Milliseconds to build the emptiness mask.
    pub mask_ms: f64,
    /// Milliseconds to build the distance map.
    pub distance_ms: f64,
    tf: TransferFunction,
    mode: Mode,
    step: f64,
}

enum Grids {
    Bricked(AnyGrid<Bricked>),
    Linear(AnyGrid<Linear>),
}

/// A volume ready to render.
pub struct Renderer {
    grid: Grids,
    domain: Domain,
    geometry: Geometry,
    range: (f64, f64),
    ranges: CellRanges,
    voxels: u64,
}

/// A rendered frame.
pub struct Frame {
    /// The image.
    pub image: Image,
    /// Its cost.
    pub stats: Stats,
}

impl Renderer {
    /// Builds the sample grid (values and gradients) and the per-cell value ranges.
    pub fn new(volume: &Volume) -> Renderer {
        Self::with_layout(volume, MemoryLayout::default())
    }

    /// Like [`Renderer::new`] with a chosen memory layout.
    pub fn with_layout(volume: &Volume, layout: MemoryLayout) -> Renderer {
        let (grid, domain, bins) = match layout {
            MemoryLayout::Bricked => {
                let (g, d) = AnyGrid::<Bricked>::new(volume);
                let b = g.voxel_bins(&d);
                (Grids::Bricked(g), d, b)
            }
            MemoryLayout::Linear => {
                let (g, d) = AnyGrid::<Linear>::new(volume);
                let b = g.voxel_bins(&d);
                (Grids::Linear(g), d, b)
            }
        };
        let ranges = CellRanges::from_voxel_bins(&bins, volume.dims());
        Renderer {
            grid,
            domain,
            geometry: volume.geometry().clone(),
            range: volume.range(),
            ranges,
            voxels: volume.voxel_count() as u64,
        }
    }

    /// Voxels along x, y, z of the sample grid, the step map's dims (thin axes are stored twice).
    pub fn voxel_dims(&self) -> [usize; 3] {
        self.grid_dims()
    }

    fn grid_dims(&self) -> [usize; 3] {
        match &self.grid {
            Grids::Bricked(AnyGrid::I8(g)) => g.dims(),
            Grids::Bricked(AnyGrid::I16(g)) => g.dims(),
            Grids::Bricked(AnyGrid::F32(g)) => g.dims(),
            Grids::Linear(AnyGrid::I8(g)) => g.dims(),
            Grids::Linear(AnyGrid::I16(g)) => g.dims(),
            Grids::Linear(AnyGrid::F32(g)) => g.dims(),
        }
    }

    /// The sample values of every voxel of the grid, x fastest (the encoder's input).
    fn values(&self) -> Vec<f32> {
        fn vals<W: Word, L: Layout>(g: &SampleGrid<W, L>) -> Vec<f32> {
            let [nx, ny, nz] = g.dims();
            let mut out = vec![0f32; nx * ny * nz];
            out.par_chunks_mut(nx * ny).enumerate().for_each(|(z, sl)| {
                for y in 0..ny {
                    for x in 0..nx {
                        sl[x + nx * y] = g.voxel(x, y, z);
                    }
                }
            });
            out
        }
        match &self.grid {
            Grids::Bricked(AnyGrid::I8(g)) => vals(g),
            Grids::Bricked(AnyGrid::I16(g)) => vals(g),
            Grids::Bricked(AnyGrid::F32(g)) => vals(g),
            Grids::Linear(AnyGrid::I8(g)) => vals(g),
            Grids::Linear(AnyGrid::I16(g)) => vals(g),
            Grids::Linear(AnyGrid::F32(g)) => vals(g),
        }
    }

    /// The step codes of every voxel for `tf` under settings `s` (encoder, ε, step), and the
    /// milliseconds the encoding took (the distance map it needs is built first and not timed).
    pub fn encode_for(&self, tf: &TransferFunction, s: &Settings) -> (Vec<u8>, f64) {
        let lut = Lut::new(tf, self.domain, s.step);
        let mask = self.ranges.visible_mask(&lut);
        let dist = DistanceMap::build(&mask, self.ranges.dims, Algorithm::Separable);
        let t = Instant::now();
        let codes = self.encode(&lut, &dist.d, s.epsilon, s.encoder, s.step);
        (codes, t.elapsed().as_secs_f64() * 1e3)
    }

    /// Per voxel (x fastest over [`Renderer::voxel_dims`]): true where every touching cell is
    /// leapable under `tf`, so the renderer never reads the voxel's step code.
    pub fn empty_space_voxels(&self, tf: &TransferFunction, s: &Settings) -> Vec<bool> {
        let lut = Lut::new(tf, self.domain, s.step);
        let mask = self.ranges.visible_mask(&lut);
        let dist = DistanceMap::build(&mask, self.ranges.dims, Algorithm::Separable);
        let [nx, ny, nz] = self.grid_dims();
        (0..nx * ny * nz)
            .into_par_iter()
            .map(|i| {
                vge_accel::in_empty_space(
                    &dist.d,
                    self.ranges.dims,
                    [i % nx, (i / nx) % ny, i / (nx * ny)],
                )
            })
            .collect()
    }

    /// The exhaustive encoder on the listed voxels only (linear indices into
    /// [`Renderer::voxel_dims`]): Ω_2 (98 directions) from half the volume size, prefix sums or the
    /// paper-literal recomputation; for timing and for checking the heuristic on volumes too big
    /// to encode exhaustively. Returns the codes and the milliseconds.
    pub fn encode_exhaustive_sample(
        &self,
        tf: &TransferFunction,
        s: &Settings,
        voxels: &[usize],
        literal: bool,
    ) -> (Vec<u8>, f64) {
        let lut = Lut::new(tf, self.domain, s.step);
        let values = self.values();
        let (tau, emission) = stepmap_tables(&lut, s.step);
        let field = self.field(&values, &tau, &emission, &lut, s.step);
        let d_start = (self.grid_dims().iter().min().copied().unwrap_or(2) / 2).max(1);
        let t = Instant::now();
        let codes = vge_accel::encode_exhaustive(
            &field,
            &vge_accel::omega(2),
            d_start,
            s.epsilon,
            literal,
            Some(voxels),
        );
        (codes, t.elapsed().as_secs_f64() * 1e3)
    }

    fn field<'a>(
        &self,
        values: &'a [f32],
        tau: &'a [f32],
        emission: &'a [f32],
        lut: &Lut,
        step: f64,
    ) -> vge_accel::Field<'a> {
        let g = &self.geometry;
        // A unit world direction u moves diag(1/s)·Dᵀ·u·Δ in index space per base step.
        let mut to_index = [[0f32; 3]; 3];
        for (r, row) in to_index.iter_mut().enumerate() {
            for (c, cell) in row.iter_mut().enumerate() {
                *cell = (g.direction[c][r] / g.spacing[r] * step) as f32;
            }
        }
        vge_accel::Field {
            values,
            dims: self.grid_dims(),
            to_index,
            tau,
            emission,
            lo: lut.domain.lo,
            scale: lut.domain.scale,
        }
    }

    /// The step code of every voxel (x fastest) for `lut` at base step `step` (world units), with
    /// the distance map `cell_dist` (x-fastest cells) of the same transfer function.
    pub fn encode(
        &self,
        lut: &Lut,
        cell_dist: &[u8],
        eps: f32,
        encoder: Encoder,
        step: f64,
    ) -> Vec<u8> {
        let values = self.values();
        let (tau, emission) = stepmap_tables(lut, step);
        let field = self.field(&values, &tau, &emission, lut, step);
        match encoder {
            Encoder::Heuristic => vge_accel::encode_heuristic(
                &field,
                cell_dist,
                self.ranges.dims,
                eps,
                vge_accel::Order::Slices,
            ),
            Encoder::HeuristicSequential => vge_accel::encode_heuristic(
                &field,
                cell_dist,
                self.ranges.dims,
                eps,
                vge_accel::Order::Sequential,
            ),
            Encoder::Exhaustive => {
                let d_start = self.grid_dims().iter().min().copied().unwrap_or(2) / 2;
                vge_accel::encode_exhaustive(
                    &field,
                    &vge_accel::omega(2),
                    d_start.max(1),
                    eps,
                    false,
                    None,
                )
            }
        }
    }

    fn cell_order(&self, map: &[u8]) -> Vec<u8> {
        match &self.grid {
            Grids::Bricked(AnyGrid::I8(g)) => g.cell_order(map, 0),
            Grids::Bricked(AnyGrid::I16(g)) => g.cell_order(map, 0),
            Grids::Bricked(AnyGrid::F32(g)) => g.cell_order(map, 0),
            Grids::Linear(AnyGrid::I8(g)) => g.cell_order(map, 0),
            Grids::Linear(AnyGrid::I16(g)) => g.cell_order(map, 0),
            Grids::Linear(AnyGrid::F32(g)) => g.cell_order(map, 0),
        }
    }

    /// The table domain (sample value to bin).
    pub fn domain(&self) -> &Domain {
        &self.domain
    }

    /// The volume's geometry.
    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }

    /// Tabulates `tf` for the settings' step and builds the distance map when leaping (and the
    /// step map for adaptive sampling).
    pub fn prepare(&self, tf: &TransferFunction, s: &Settings) -> Prepared {
        self.prepare_with(tf, s, None)
    }

    /// Like [`Renderer::prepare`], with the step codes given (e.g. from a cache) instead of
    /// encoded; they must have one code per voxel of [`Renderer::voxel_dims`].
    pub fn prepare_with(
        &self,
        tf: &TransferFunction,
        s: &Settings,
        codes: Option<Vec<u8>>,
    ) -> Prepared {
        let lut = Lut::new(tf, self.domain, s.step);
        let unit_lut = Lut::new(tf, self.domain, tf.unit_distance);
        let leap = s.leaps();
        let t0 = Instant::now();
        let mask = match s.mode {
            _ if !leap => None,
            Mode::Composite => Some(self.ranges.visible_mask(&lut)),
            Mode::Iso(v) => Some(
                self.ranges
                    .iso_mask(self.domain.bin((v - self.domain.offset) as f32)),
            ),
            // Projections look at every value; emptiness under the TF does not bound them.
            Mode::Mip | Mode::Minip | Mode::Average => None,
        };
        let mask_ms = t0.elapsed().as_secs_f64() * 1e3;
        let t1 = Instant::now();
        let blocks = mask
            .as_ref()
            .map(|m| DistanceMap::coarse(m, self.ranges.dims, BLOCK, Algorithm::Separable));
        let dist = mask.map(|m| DistanceMap::build(&m, self.ranges.dims, Algorithm::Separable));
        let cells = dist.as_ref().map(|d| self.cell_order(&d.d));
        let distance_ms = t1.elapsed().as_secs_f64() * 1e3;
        let t2 = Instant::now();
        let given = codes.filter(|c| c.len() == self.grid_dims().iter().product::<usize>());
        let (codes, cell_codes) = match (&dist, s.adaptive()) {
            (Some(d), true) => {
                let codes =
                    given.unwrap_or_else(|| self.encode(&lut, &d.d, s.epsilon, s.encoder, s.step));
                let cc = vge_accel::cell_codes(&codes, self.grid_dims(), self.ranges.dims);
                (Some(codes), Some(self.cell_order(&cc)))
            }
            _ => (None, None),
        };
        let encode_ms = t2.elapsed().as_secs_f64() * 1e3;
        Prepared {
            lut,
            unit_lut,
            dist,
            cells,
            blocks,
            codes,
            cell_codes,
            encode_ms,
            mask_ms,
            distance_ms,
            tf: tf.clone(),
            mode: s.mode,
            step: s.step,
        }
    }

    /// True if `p` was prepared for this transfer function and these settings.
    pub fn is_prepared_for(&self, p: &Prepared, tf: &TransferFunction, s: &Settings) -> bool {
        let leap = s.leaps();
        p.tf == *tf
            && p.mode == s.mode
            && p.step == s.step
            && (p.dist.is_some() == leap || !matches!(s.mode, Mode::Composite | Mode::Iso(_)))
    }

    /// Renders one frame.
    pub fn render(
        &self,
        prep: &Prepared,
        camera: &Camera,
        width: usize,
        height: usize,
        s: &Settings,
    ) -> Frame {
        self.frame::<false>(prep, camera, width, height, s, &mut Trace::default())
    }

    /// A frame, timed, with its statistics; `REC` records the walk into `trace`.
    fn frame<const REC: bool>(
        &self,
        prep: &Prepared,
        camera: &Camera,
        width: usize,
        height: usize,
        s: &Settings,
        trace: &mut Trace,
    ) -> Frame {
        let t0 = Instant::now();
        let (image, counts, hit) = self.dispatch::<REC>(prep, camera, width, height, s, trace);
        let stats = Stats {
            ms: t0.elapsed().as_secs_f64() * 1e3,
            rays: (width * height) as u64,
            rays_hit: hit,
            counts,
            voxels: self.voxels,
        };
        Frame { image, stats }
    }

    /// Renders one frame and records every ray's walk (for the VGE simulator): the same image and
    /// counts as [`Renderer::render`].
    pub fn trace(
        &self,
        prep: &Prepared,
        camera: &Camera,
        width: usize,
        height: usize,
        s: &Settings,
    ) -> FrameTrace {
        let mut trace = Trace::default();
        let frame = self.frame::<true>(prep, camera, width, height, s, &mut trace);
        FrameTrace {
            frame,
            trace,
            bundle: BUNDLE,
            ert: s.termination(),
            background: s.background,
            dims: self.voxel_dims(),
        }
    }

    fn dispatch<const REC: bool>(
        &self,
        prep: &Prepared,
        camera: &Camera,
        width: usize,
        height: usize,
        s: &Settings,
        trace: &mut Trace,
    ) -> (Image, Counts, u64) {
        let (w, h) = (width, height);
        match &self.grid {
            Grids::Bricked(AnyGrid::I8(g)) => {
                self.render_grid::<_, _, REC>(g, prep, camera, w, h, s, trace)
            }
            Grids::Bricked(AnyGrid::I16(g)) => {
                self.render_grid::<_, _, REC>(g, prep, camera, w, h, s, trace)
            }
            Grids::Bricked(AnyGrid::F32(g)) => {
                self.render_grid::<_, _, REC>(g, prep, camera, w, h, s, trace)
            }
            Grids::Linear(AnyGrid::I8(g)) => {
                self.render_grid::<_, _, REC>(g, prep, camera, w, h, s, trace)
            }
            Grids::Linear(AnyGrid::I16(g)) => {
                self.render_grid::<_, _, REC>(g, prep, camera, w, h, s, trace)
            }
            Grids::Linear(AnyGrid::F32(g)) => {
                self.render_grid::<_, _, REC>(g, prep, camera, w, h, s, trace)
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn render_grid<W: Word, L: Layout, const REC: bool>(
        &self,
        grid: &SampleGrid<W, L>,
        prep: &Prepared,
        camera: &Camera,
        width: usize,
        height: usize,
        s: &Settings,
        trace: &mut Trace,
    ) -> (Image, Counts, u64) {
        let rays = camera.rays(width, height);
        let mut space = RaySpace::new(&self.geometry);
        if let Some((lo, hi)) = s.crop {
            for a in 0..3 {
                space.lo[a] = space.lo[a].max(lo[a].min(hi[a]));
                space.hi[a] = space.hi[a].min(hi[a].max(lo[a]));
            }
        }
        space.planes = s.planes.clone();
        let shade = ShadeFrame::new(s.shading.unwrap_or_default(), &self.geometry, self.range);
        let ctx = Ctx {
            grid,
            prep,
            rays,
            space,
            shade,
            s,
            domain: self.domain,
        };
        const T: usize = BUNDLE;
        let (tx, ty) = (width.div_ceil(T), height.div_ceil(T));
        let tiles: Vec<Tile> = (0..tx * ty)
            .into_par_iter()
            .map(|i| ctx.tile::<REC>((i % tx) * T, (i / tx) * T, width, height))
            .collect();
        let mut image = Image::new(width, height, s.background);
        let mut counts = Counts::default();
        let mut hit = 0;
        for (i, tile) in tiles.into_iter().enumerate() {
            let (x0, y0) = ((i % tx) * T, (i / tx) * T);
            let w = T.min(width - x0);
            for (j, p) in tile.px.into_iter().enumerate() {
                image.rgb[(y0 + j / w) * width + x0 + j % w] = p;
            }
            counts += tile.counts;
            hit += tile.hit;
            // Traces stay in bundle order: tile by tile, the tile's rays row by row.
            if REC {
                trace.append(tile.trace);
            }
        }
        (image, counts, hit)
    }
}

/// A rendered tile.
struct Tile {
    px: Vec<[f32; 3]>,
    counts: Counts,
    hit: u64,
    trace: Trace,
}

/// One visit of a ray: the cell whose cube (or distance value) it read, whether the cube was
/// sampled (rather than a leap), what the visit composited, and the ray parameter t (world units)
/// there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Visit {
    /// The cell.
    pub cell: [u16; 3],
    /// A sample (cube read, classified, composited) rather than a leap.
    pub sample: bool,
    /// Segments this visit composited: `Trace::segments[seg..seg + segments]`. Under adaptive
    /// sampling a sample closes the previous segment and may composite its own, and a leap or the
    /// ray's end closes the open one.
    pub segments: u8,
    /// Distance along the ray (its depth key in the VGE's ray queue).
    pub t: f32,
    /// The first of this visit's segments.
    pub seg: u32,
    /// The same ray's next visit ([`NO_VISIT`] after the last).
    pub next: u32,
}

/// No visit.
pub const NO_VISIT: u32 = u32::MAX;

/// One ray of a trace.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayRecord {
    /// Its first visit ([`NO_VISIT`] if the ray misses the volume).
    pub first: u32,
    /// Its last visit.
    pub last: u32,
    /// Its visits.
    pub visits: u32,
    /// True if the ray ended by early termination at its last visit.
    pub terminated: bool,
}

impl Default for RayRecord {
    fn default() -> Self {
        RayRecord {
            first: NO_VISIT,
            last: NO_VISIT,
            visits: 0,
            terminated: false,
        }
    }
}

/// The walks of a set of rays. The visits of a bundle are stored in the order the renderer made
/// them (the bundle's rays advance together, front to back), each linked to its ray's next one;
/// so a consumer that follows the bundle's rays by depth reads them nearly in sequence.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trace {
    /// Per ray.
    pub rays: Vec<RayRecord>,
    /// Every visit.
    pub visits: Vec<Visit>,
    /// Every segment composited, as (opacity, r, g, b): compositing a ray's segments in order
    /// with [`composite_segment`] and the frame's termination threshold gives its pixel.
    pub segments: Vec<[f32; 4]>,
}

impl Trace {
    /// The visits of ray `i`, in order.
    pub fn ray_visits(&self, i: usize) -> impl Iterator<Item = &Visit> + '_ {
        let mut k = self.rays[i].first;
        std::iter::from_fn(move || {
            let v = self.visits.get(k as usize)?;
            k = v.next;
            Some(v)
        })
    }

    /// Appends `o`'s rays after this trace's.
    fn append(&mut self, o: Trace) {
        let (dv, ds) = (self.visits.len() as u32, self.segments.len() as u32);
        let shift = |k: u32| if k == NO_VISIT { NO_VISIT } else { k + dv };
        self.rays.extend(o.rays.into_iter().map(|r| RayRecord {
            first: shift(r.first),
            last: shift(r.last),
            ..r
        }));
        self.visits.extend(o.visits.into_iter().map(|v| Visit {
            seg: v.seg + ds,
            next: shift(v.next),
            ..v
        }));
        self.segments.extend(o.segments);
    }

    /// Records a visit of ray `i`.
    fn push(&mut self, i: usize, v: Visit) {
        let k = self.visits.len() as u32;
        let r = &mut self.rays[i];
        if r.last == NO_VISIT {
            r.first = k;
        } else {
            self.visits[r.last as usize].next = k;
        }
        r.last = k;
        r.visits += 1;
        self.visits.push(v);
    }
}

/// A frame's rays, as the VGE would process them: bundle (8x8 tile) by bundle in row-major tile
/// order, the rays of a bundle row by row; with the image and statistics of the same frame.
pub struct FrameTrace {
    /// The frame.
    pub frame: Frame,
    /// The rays' walks.
    pub trace: Trace,
    /// Rays per bundle edge (8).
    pub bundle: usize,
    /// The opacity at which rays terminated (infinite without early termination).
    pub ert: f32,
    /// The background the pixels were composited over.
    pub background: [f32; 3],
    /// Voxels along x, y, z of the sampled grid (cells + 1).
    pub dims: [usize; 3],
}

/// Everything a tile needs.
struct Ctx<'a, W: Word, L: Layout> {
    grid: &'a SampleGrid<W, L>,
    prep: &'a Prepared,
    rays: RayGen,
    space: RaySpace,
    shade: ShadeFrame,
    s: &'a Settings,
    domain: Domain,
}

/// A deterministic per-pixel value in 0..1 (splitmix64).
fn jitter(seed: u64, x: usize, y: usize) -> f64 {
    let mut z = seed ^ ((x as u64) << 32 | y as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

/// True when this CPU has AVX2 and FMA (checked once): the tile loop is then compiled a second
/// time for them. No FMA contraction happens (Rust never fuses on its own), so both versions
/// compute the same IEEE operations and give identical images.
fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        static AVX2: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
        *AVX2.get_or_init(|| is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma"))
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

impl<W: Word, L: Layout> Ctx<'_, W, L> {
    fn tile<const REC: bool>(&self, x0: usize, y0: usize, width: usize, height: usize) -> Tile {
        #[cfg(target_arch = "x86_64")]
        if has_avx2() {
            // SAFETY: the CPU supports the features the function is compiled for (checked above).
            return unsafe { self.tile_avx2::<REC>(x0, y0, width, height) };
        }
        self.tile_impl::<REC>(x0, y0, width, height)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
    unsafe fn tile_avx2<const REC: bool>(
        &self,
        x0: usize,
        y0: usize,
        width: usize,
        height: usize,
    ) -> Tile {
        self.tile_impl::<REC>(x0, y0, width, height)
    }

    #[inline(always)]
    fn tile_impl<const REC: bool>(
        &self,
        x0: usize,
        y0: usize,
        width: usize,
        height: usize,
    ) -> Tile {
        let (x1, y1) = ((x0 + 8).min(width), (y0 + 8).min(height));
        let step = self.s.sample_step();
        let mut rays = Vec::with_capacity((x1 - x0) * (y1 - y0));
        let mut hit = 0;
        for y in y0..y1 {
            for x in x0..x1 {
                let (o, d) = self.rays.ray(x, y);
                let offset = self
                    .s
                    .jitter
                    .map_or(0.0, |seed| jitter(seed, x, y) * self.s.step);
                let ray = self.space.ray(o, d, step, offset);
                hit += !ray.is_empty() as u64;
                rays.push((ray, d));
            }
        }
        let mut out = Vec::with_capacity(rays.len());
        let mut counts = Counts::default();
        let mut trace = Trace::default();
        if REC {
            trace.rays = vec![RayRecord::default(); rays.len()];
        }
        self.pixels::<REC>(&rays, &mut out, &mut counts, &mut trace);
        Tile {
            px: out,
            counts,
            hit,
            trace,
        }
    }

    /// Walks the rays of a bundle together, front to back: in each round every ray advances to
    /// a few lattice steps beyond the slowest one, so the bundle works through the volume slab by
    /// slab and the slab's bricks stay in the first-level cache (the software form of the VGE's
    /// depth-sorted ray queue).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn bundle<V: Visitor, const REC: bool>(
        &self,
        rays: &[(IndexRay, [f64; 3])],
        dist: Option<LeapMap>,
        make: impl Fn(&IndexRay, [f64; 3]) -> V,
        finish: impl Fn(&V, [f64; 3]) -> [f32; 3],
        out: &mut Vec<[f32; 3]>,
        counts: &mut Counts,
        trace: &mut Trace,
    ) {
        /// Lattice steps a ray may run ahead of the slowest one in its bundle.
        const BAND: u32 = 4;
        check_map(self.grid, dist);
        let mut lanes: Vec<(Walker, V)> = rays
            .iter()
            .map(|(r, d)| (Walker::new(r), make(r, *d)))
            .collect();
        loop {
            let slowest = lanes
                .iter()
                .filter(|(w, _)| !w.done)
                .map(|(w, _)| w.k)
                .min();
            let Some(slowest) = slowest else { break };
            let front = slowest.saturating_add(BAND);
            for (i, ((w, v), (r, _))) in lanes.iter_mut().zip(rays).enumerate() {
                while !w.done && w.k < front {
                    if REC {
                        // Record the visit: which cube (or distance value) was read, why, and
                        // what it composited.
                        let k = w.k;
                        let (c, _) = self.grid.locate(r.point(k));
                        let before = w.counts;
                        let seg = trace.segments.len();
                        w.step(self.grid, dist, r, v);
                        if !w.done && w.k > r.k_last {
                            // The end of the ray: what it composites belongs to this visit.
                            w.step(self.grid, dist, r, v);
                        }
                        v.drain_segments(&mut trace.segments);
                        if w.counts.visits > before.visits {
                            trace.push(
                                i,
                                Visit {
                                    cell: c.map(|x| x as u16),
                                    sample: w.counts.samples > before.samples,
                                    segments: (trace.segments.len() - seg) as u8,
                                    t: r.t(k),
                                    seg: seg as u32,
                                    next: NO_VISIT,
                                },
                            );
                            trace.rays[i].terminated |= w.counts.terminated > before.terminated;
                        }
                    } else {
                        w.step(self.grid, dist, r, v);
                    }
                }
            }
        }
        for ((w, v), (_, d)) in lanes.iter().zip(rays) {
            *counts += w.counts;
            out.push(finish(v, *d));
        }
    }

    #[inline(always)]
    fn pixels<const REC: bool>(
        &self,
        rays: &[(IndexRay, [f64; 3])],
        out: &mut Vec<[f32; 3]>,
        counts: &mut Counts,
        trace: &mut Trace,
    ) {
        let bg = self.s.background;
        let leap = if !self.s.leaps() {
            None
        } else {
            match (&self.prep.cells, &self.prep.blocks) {
                (Some(c), Some(b)) => Some(LeapMap {
                    cells: c,
                    blocks: &b.d,
                    block_dims: b.dims,
                    codes: if self.s.accel == Accel::Adaptive {
                        self.prep.cell_codes.as_deref()
                    } else {
                        None
                    },
                }),
                _ => None,
            }
        };
        let ert = self.s.termination();
        let shading = self.s.shading.is_some();
        let gradient_opacity = self.prep.lut.has_gradient_opacity();
        match self.s.mode {
            Mode::Composite if self.s.reference => self.bundle::<_, REC>(
                rays,
                None,
                |r, d| Reference {
                    tf: &self.prep.tf,
                    shade: &self.shade,
                    ray: self.shade.ray(d),
                    shading,
                    offset: self.domain.offset,
                    step: r.step as f64,
                    c: [0.0; 3],
                    a: 0.0,
                },
                |v, _| [0, 1, 2].map(|i| (v.c[i] + (1.0 - v.a) * bg[i] as f64) as f32),
                out,
                counts,
                trace,
            ),
            Mode::Composite
                if self.s.accel == Accel::Adaptive
                    && self.s.integrator == Integrator::Rectangle =>
            {
                self.bundle::<_, REC>(
                    rays,
                    leap,
                    |r, d| Adaptive {
                        lut: &self.prep.lut,
                        shade: &self.shade,
                        ray: self.shade.ray(d),
                        shading,
                        gradient_opacity,
                        step: r.step,
                        prev: None,
                        acc: Accum::<REC>::new(ert),
                        done: false,
                    },
                    |v, _| v.acc.pixel(bg),
                    out,
                    counts,
                    trace,
                )
            }
            Mode::Composite if self.s.integrator == Integrator::PreIntegrated => self
                .bundle::<_, REC>(
                    rays,
                    leap,
                    |r, d| PreIntegrated {
                        lut: &self.prep.lut,
                        shade: &self.shade,
                        ray: self.shade.ray(d),
                        shading,
                        gradient_opacity,
                        step: r.step,
                        prev: None,
                        acc: Accum::<REC>::new(ert),
                    },
                    |v, _| v.acc.pixel(bg),
                    out,
                    counts,
                    trace,
                ),
            Mode::Composite => self.bundle::<_, REC>(
                rays,
                leap,
                |r, d| Composite {
                    lut: &self.prep.lut,
                    shade: &self.shade,
                    ray: self.shade.ray(d),
                    shading,
                    gradient_opacity,
                    step: r.step,
                    acc: Accum::<REC>::new(ert),
                },
                |v, _| v.acc.pixel(bg),
                out,
                counts,
                trace,
            ),
            Mode::Mip | Mode::Minip | Mode::Average => self.bundle::<_, REC>(
                rays,
                None,
                |_, _| Projection {
                    max: f32::NEG_INFINITY,
                    min: f32::INFINITY,
                    sum: 0.0,
                    n: 0,
                },
                |v, _| {
                    if v.n == 0 {
                        return bg;
                    }
                    let value = match self.s.mode {
                        Mode::Mip => v.max,
                        Mode::Minip => v.min,
                        _ => (v.sum / v.n as f64) as f32,
                    };
                    let e = self.prep.unit_lut.lookup(value);
                    [0, 1, 2].map(|i| e[i] * e[3] + (1.0 - e[3]) * bg[i])
                },
                out,
                counts,
                trace,
            ),
            Mode::Iso(iso) => self.bundle::<_, REC>(
                rays,
                leap,
                |r, _| Iso {
                    grid: self.grid,
                    origin: r.origin,
                    dir: r.dir,
                    iso: (iso - self.domain.offset) as f32,
                    prev: None,
                    hit: None,
                },
                |v, d| {
                    let Some(s) = v.hit else { return bg };
                    let e = self.prep.unit_lut.lookup(s[0]);
                    let g = [s[1], s[2], s[3]];
                    let (diff, spec) = if shading {
                        self.shade
                            .light(&self.shade.ray(d), g, self.shade.magnitude(g))
                    } else {
                        (1.0, 0.0)
                    };
                    [0, 1, 2].map(|i| (e[i] * diff + spec).min(1.0))
                },
                out,
                counts,
                trace,
            ),
        }
    }
}

/// Front-to-back accumulation with early termination, shared by every compositing visitor so
/// that they do the same arithmetic (adaptive sampling at ε = 0 is leap+ERT bit for bit). With
/// `LOG` it also keeps the segments it composited since the last [`Accum::drain`], for the
/// simulator's trace (the renderer's own frames compile without it).
#[derive(Clone, Copy, Debug)]
struct Accum<const LOG: bool> {
    c: [f32; 3],
    a: f32,
    ert: f32,
    n: u8,
    log: [[f32; 4]; 3],
}

impl<const LOG: bool> Accum<LOG> {
    fn new(ert: f32) -> Self {
        Accum {
            c: [0.0; 3],
            a: 0.0,
            ert,
            n: 0,
            log: [[0.0; 4]; 3],
        }
    }

    /// Composites a segment of opacity `alpha` and colour `rgb`; false once the ray should stop.
    #[inline(always)]
    fn add(&mut self, alpha: f32, rgb: [f32; 3]) -> bool {
        if LOG {
            // A walk step composites at most three segments (adaptive: the open segment, the
            // sample's own unit step, the end of the ray).
            self.log[self.n as usize] = [alpha, rgb[0], rgb[1], rgb[2]];
            self.n += 1;
        }
        composite_segment(&mut self.c, &mut self.a, self.ert, alpha, rgb)
    }

    /// Moves the logged segments to `out`.
    fn drain(&mut self, out: &mut Vec<[f32; 4]>) {
        out.extend_from_slice(&self.log[..self.n as usize]);
        self.n = 0;
    }

    /// The pixel over background `bg`.
    fn pixel(&self, bg: [f32; 3]) -> [f32; 3] {
        over_background(self.c, self.a, bg)
    }
}

/// Front-to-back compositing of one segment (opacity `alpha`, colour `rgb`) into colour `c` and
/// opacity `a`: false once `a` reached `ert` and the ray should stop. Public so that the VGE
/// simulator composites with exactly the renderer's arithmetic.
#[inline(always)]
pub fn composite_segment(
    c: &mut [f32; 3],
    a: &mut f32,
    ert: f32,
    alpha: f32,
    rgb: [f32; 3],
) -> bool {
    let w = (1.0 - *a) * alpha;
    for (c, x) in c.iter_mut().zip(rgb) {
        *c += w * x;
    }
    *a += w;
    if *a < ert {
        return true;
    }
    // Terminate: what lies behind is most likely more of the material just sampled, so the
    // remaining transmittance takes its colour rather than being dropped (measured: it never
    // raises the error and cuts the termination error severalfold, see docs/benchmarks.md).
    let rest = 1.0 - *a;
    for (c, x) in c.iter_mut().zip(rgb) {
        *c += rest * x;
    }
    *a = 1.0;
    false
}

/// A composited colour `c` of opacity `a` over background `bg`.
#[inline(always)]
pub fn over_background(c: [f32; 3], a: f32, bg: [f32; 3]) -> [f32; 3] {
    [0, 1, 2].map(|i| c[i] + (1.0 - a) * bg[i])
}

/// Front-to-back compositing in f32 with the step's table.
struct Composite<'a, const LOG: bool> {
    lut: &'a Lut,
    shade: &'a ShadeFrame,
    ray: ShadeRay,
    shading: bool,
    gradient_opacity: bool,
    step: f32,
    acc: Accum<LOG>,
}

impl<const LOG: bool> Visitor for Composite<'_, LOG> {
    fn drain_segments(&mut self, out: &mut Vec<[f32; 4]>) {
        self.acc.drain(out);
    }

    #[inline(always)]
    fn sample(&mut self, _k: u32, _t: f32, s: [f32; 4]) -> bool {
        let bin = self.lut.domain.bin(s[0]);
        let e = self.lut.rgba[bin];
        let mut alpha = e[3];
        if alpha <= 0.0 {
            return true;
        }
        let mut rgb = [e[0], e[1], e[2]];
        if self.shading || self.gradient_opacity {
            let g = [s[1], s[2], s[3]];
            let mag = self.shade.magnitude(g);
            if self.gradient_opacity {
                // Gradient opacity scales the extinction: alpha = 1 - exp(-sigma f step).
                let f = self.lut.gradient_factor(mag);
                alpha = 1.0 - exp_neg(self.lut.sigma[bin] * f * self.step);
            }
            if self.shading {
                let (d, sp) = self.shade.light(&self.ray, g, mag);
                rgb = rgb.map(|c| (c * d + sp).min(1.0));
            }
        }
        self.acc.add(alpha, rgb)
    }
}

/// The encoder's classification: per bin, the optical depth of one base step (σ·Δ) and its
/// emitted luminance (σ·Δ·Y of the TF colour).
pub fn stepmap_tables(lut: &Lut, step: f64) -> (Vec<f32>, Vec<f32>) {
    let tau: Vec<f32> = lut.sigma.iter().map(|s| s * step as f32).collect();
    let emission = tau
        .iter()
        .zip(&lut.rgba)
        .map(|(t, e)| t * (0.2126 * e[0] + 0.7152 * e[1] + 0.0722 * e[2]))
        .collect();
    (tau, emission)
}

/// The paper's adaptive compositing: where the step code is 1 a sample stands for one unit step
/// (the rectangle rule, exactly as [`Composite`]); where it is ℓ > 1 the segment to the next
/// sample is integrated by the trapezoid rule on extinction, `τ = ℓΔ(σ0 + σ1)/2`, with the
/// extinction-weighted mean of the two shaded colours. Each sample is composited when the next
/// one (or a leap, or the end of the ray) says how long its segment is.
struct Adaptive<'a, const LOG: bool> {
    lut: &'a Lut,
    shade: &'a ShadeFrame,
    ray: ShadeRay,
    shading: bool,
    gradient_opacity: bool,
    step: f32,
    /// The sample whose segment is still open: lattice point, σ (per world unit), unit-step
    /// opacity, shaded colour.
    prev: Option<(u32, f32, f32, [f32; 3])>,
    acc: Accum<LOG>,
    done: bool,
}

impl<const LOG: bool> Adaptive<'_, LOG> {
    /// Composites one segment; false once the ray is opaque enough to stop.
    #[inline(always)]
    fn composite(&mut self, alpha: f32, rgb: [f32; 3]) -> bool {
        let go = self.acc.add(alpha, rgb);
        self.done |= !go;
        go
    }

    /// Closes the open segment at lattice point `k` whose sample has extinction `sigma1` and
    /// colour `rgb1`.
    #[inline(always)]
    fn close(&mut self, k: u32, sigma1: f32, rgb1: [f32; 3]) -> bool {
        let Some((k0, s0, a0, rgb0)) = self.prev.take() else {
            return true;
        };
        let len = k - k0;
        if len <= 1 {
            return a0 <= 0.0 || self.composite(a0, rgb0);
        }
        let sum = s0 + sigma1;
        if sum <= 0.0 {
            return true;
        }
        let tau = len as f32 * self.step * 0.5 * sum;
        let (w0, w1) = (s0 / sum, sigma1 / sum);
        let rgb = [0, 1, 2].map(|i| w0 * rgb0[i] + w1 * rgb1[i]);
        self.composite(1.0 - exp_neg(tau), rgb)
    }
}

impl<const LOG: bool> Visitor for Adaptive<'_, LOG> {
    fn drain_segments(&mut self, out: &mut Vec<[f32; 4]>) {
        self.acc.drain(out);
    }

    fn sample(&mut self, k: u32, t: f32, s: [f32; 4]) -> bool {
        self.sample_step(k, t, s, 1)
    }

    #[inline(always)]
    fn sample_step(&mut self, k: u32, _t: f32, s: [f32; 4], next: u32) -> bool {
        let bin = self.lut.domain.bin(s[0]);
        let e = self.lut.rgba[bin];
        let mut alpha = e[3];
        let mut sigma = self.lut.sigma[bin];
        let mut rgb = [e[0], e[1], e[2]];
        if alpha > 0.0 && (self.shading || self.gradient_opacity) {
            let g = [s[1], s[2], s[3]];
            let mag = self.shade.magnitude(g);
            if self.gradient_opacity {
                let f = self.lut.gradient_factor(mag);
                sigma *= f;
                alpha = 1.0 - exp_neg(self.lut.sigma[bin] * f * self.step);
            }
            if self.shading {
                let (d, sp) = self.shade.light(&self.ray, g, mag);
                rgb = rgb.map(|c| (c * d + sp).min(1.0));
            }
        }
        if alpha <= 0.0 {
            sigma = 0.0;
        }
        if !self.close(k, sigma, rgb) {
            return false;
        }
        if next == 1 {
            // A unit step: the rectangle rule at once, exactly as leap+ERT composites.
            return alpha <= 0.0 || self.composite(alpha, rgb);
        }
        self.prev = Some((k, sigma, alpha, rgb));
        true
    }

    #[inline(always)]
    fn leap(&mut self, from: u32, _to: u32) -> bool {
        // The leap starts in an empty cell: the open segment ends there with zero extinction
        // (and may make the ray opaque: then it stops here).
        let go = self.close(from, 0.0, [0.0; 3]);
        self.prev = None;
        go
    }

    #[inline(always)]
    fn end(&mut self) {
        // The last sample stands for one step, as in the rectangle rule.
        if let Some((_, _, a0, rgb0)) = self.prev.take()
            && a0 > 0.0
            && !self.done
        {
            self.composite(a0, rgb0);
        }
    }
}

/// `exp(-x)` for `x >= 0` to about 1e-7 relative, without a libm call: 2^(-x log2 e) split into
/// an integer power (built in the exponent bits) and a Taylor polynomial on the rest.
#[allow(clippy::manual_clamp)]
#[inline(always)]
pub(crate) fn exp_neg(x: f32) -> f32 {
    let z = x.max(0.0).min(87.0) * std::f32::consts::LOG2_E; // exp(-x) = 2^-z, z in 0..=125.6
    // SAFETY: z + 0.5 is finite and in 0..127.
    let c = unsafe { (z + 0.5).to_int_unchecked::<i32>() }; // round(z)
    let f = c as f32 - z; // 2^-z = 2^-c * 2^f, f in [-0.5, 0.5]
    let l = std::f32::consts::LN_2 * f;
    let p = 1.0
        + l * (1.0
            + l * (0.5
                + l * (1.0 / 6.0
                    + l * (1.0 / 24.0 + l * (1.0 / 120.0 + l * (1.0 / 720.0 + l / 5040.0))))));
    f32::from_bits(((127 - c) as u32) << 23) * p
}

/// Pre-integrated compositing: each segment between consecutive samples is integrated through
/// the transfer function's integral functions (T = ∫σ, K = ∫σc), assuming the value is linear
/// along the segment; the colour is the extinction-weighted mean colour, shaded at the back
/// sample.
struct PreIntegrated<'a, const LOG: bool> {
    lut: &'a Lut,
    shade: &'a ShadeFrame,
    ray: ShadeRay,
    shading: bool,
    gradient_opacity: bool,
    step: f32,
    prev: Option<(u32, f32, [f32; 4])>,
    acc: Accum<LOG>,
}

impl<const LOG: bool> Visitor for PreIntegrated<'_, LOG> {
    fn drain_segments(&mut self, out: &mut Vec<[f32; 4]>) {
        self.acc.drain(out);
    }

    const SEGMENTS: bool = true;

    #[inline(always)]
    fn sample(&mut self, k: u32, _t: f32, s: [f32; 4]) -> bool {
        let v = s[0];
        let cur = self.lut.integral_at(v);
        let Some((pk, pv, pi)) = self.prev.replace((k, v, cur)) else {
            return true;
        };
        // Segments are one lattice step, or longer under adaptive sampling.
        let len = (k - pk) as f32 * self.step;
        let dv = v - pv;
        let dt = cur[3] - pi[3];
        let d = &self.lut.domain;
        let (mut tau, mut rgb);
        if (dv * d.scale).abs() > 1.0 {
            // τ = Δ (T(b) - T(f)) / (b - f); colour = ΔK / ΔT.
            tau = len * (dt / dv);
            if tau <= 1e-7 {
                return true;
            }
            let inv = 1.0 / dt;
            rgb = [
                (cur[0] - pi[0]) * inv,
                (cur[1] - pi[1]) * inv,
                (cur[2] - pi[2]) * inv,
            ];
        } else {
            // Within a bin the value is constant to the table's resolution.
            let bin = d.bin(0.5 * (v + pv));
            tau = len * self.lut.sigma[bin];
            if tau <= 1e-7 {
                return true;
            }
            let e = self.lut.rgba[bin];
            rgb = [e[0], e[1], e[2]];
        }
        if self.shading || self.gradient_opacity {
            let g = [s[1], s[2], s[3]];
            let mag = self.shade.magnitude(g);
            if self.gradient_opacity {
                tau *= self.lut.gradient_factor(mag);
            }
            if self.shading {
                let (df, sp) = self.shade.light(&self.ray, g, mag);
                rgb = rgb.map(|c| (c * df + sp).min(1.0));
            }
        }
        self.acc.add(1.0 - exp_neg(tau), rgb)
    }

    #[inline(always)]
    fn leap(&mut self, _from: u32, _to: u32) -> bool {
        self.prev = None;
        true
    }
}

/// The ground truth: f64 accumulation, exact transfer function, exact opacity correction.
struct Reference<'a> {
    tf: &'a TransferFunction,
    shade: &'a ShadeFrame,
    ray: ShadeRay,
    shading: bool,
    offset: f64,
    step: f64,
    c: [f64; 3],
    a: f64,
}

impl Visitor for Reference<'_> {
    fn sample(&mut self, _k: u32, _t: f32, s: [f32; 4]) -> bool {
        let v = s[0] as f64 + self.offset;
        let a_unit = self.tf.opacity_at(v);
        if a_unit <= 0.0 {
            return true;
        }
        let g = [s[1] as f64, s[2] as f64, s[3] as f64];
        let (diff, spec, mag) = light_f64(self.shade, &self.ray, g);
        let sigma = -(1.0 - a_unit.min(1.0 - 1e-6)).ln() / self.tf.unit_distance;
        let alpha = 1.0 - (-sigma * self.tf.gradient_factor(mag) * self.step).exp();
        let col = self.tf.color_at(v);
        let rgb = if self.shading {
            col.map(|c| (c * diff + spec).min(1.0))
        } else {
            col
        };
        let w = (1.0 - self.a) * alpha;
        for (c, x) in self.c.iter_mut().zip(rgb) {
            *c += w * x;
        }
        self.a += w;
        true
    }
}

/// Maximum, minimum and mean of the values along a ray.
struct Projection {
    max: f32,
    min: f32,
    sum: f64,
    n: u64,
}

impl Visitor for Projection {
    #[inline(always)]
    fn sample(&mut self, _k: u32, _t: f32, s: [f32; 4]) -> bool {
        let v = s[0];
        self.max = self.max.max(v);
        self.min = self.min.min(v);
        self.sum += v as f64;
        self.n += 1;
        true
    }
}

/// The first crossing of the iso value, refined linearly between the two samples around it.
struct Iso<'a, W: Word, L: Layout> {
    grid: &'a SampleGrid<W, L>,
    origin: [f32; 3],
    dir: [f32; 3],
    iso: f32,
    prev: Option<(f32, f32)>,
    hit: Option<[f32; 4]>,
}

impl<W: Word, L: Layout> Visitor for Iso<'_, W, L> {
    // A crossing is detected between consecutive samples, so a leap must land one point early
    // to keep the sample before the first one it reaches.
    const SEGMENTS: bool = true;

    fn sample(&mut self, _k: u32, t: f32, s: [f32; 4]) -> bool {
        let v = s[0];
        if let Some((pt, pv)) = self.prev
            && (pv - self.iso) * (v - self.iso) <= 0.0
            && pv != v
        {
            let f = ((self.iso - pv) / (v - pv)).clamp(0.0, 1.0);
            let th = pt + f * (t - pt);
            let p = [0, 1, 2].map(|a| self.origin[a] + th * self.dir[a]);
            self.hit = Some(self.grid.sample(p));
            return false;
        }
        if v == self.iso {
            self.hit = Some(s);
            return false;
        }
        self.prev = Some((t, v));
        true
    }
    fn leap(&mut self, _from: u32, _to: u32) -> bool {
        // The leapt cells do not contain the iso value, so no crossing lies inside a leap.
        self.prev = None;
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_exp_is_accurate() {
        let mut x = 0.0f32;
        while x < 80.0 {
            let (a, b) = (exp_neg(x), (-x).exp());
            // The rounding of x·log2(e) grows with x; far below what compositing can see.
            assert!(((a - b) / b).abs() < 1e-7 * (1.0 + x), "x {x}: {a} vs {b}");
            x += 0.0137;
        }
        assert_eq!(exp_neg(0.0), 1.0);
        assert!(exp_neg(1000.0) < 1e-37);
        assert_eq!(exp_neg(f32::NAN), 1.0);
    }
}

#[cfg(test)]
mod trapezoid_tests {
    use super::*;
    use crate::shade::Shading;
    use vge_volume::Geometry;

    /// A table whose extinction is exactly linear in the value at integer values: opacity
    /// 1 - exp(-c·v) at every integer.
    fn linear_sigma_lut(c: f64) -> Lut {
        let pts: Vec<[f64; 2]> = (0..=255)
            .map(|v| [v as f64, 1.0 - (-c * v as f64).exp()])
            .collect();
        let tf = TransferFunction {
            opacity: pts,
            color: vec![[0.0, 1.0, 1.0, 1.0]],
            unit_distance: 1.0,
            gradient_opacity: None,
        };
        Lut::new(&tf, Domain::new(0.0, 255.0, true, 1.0, 0.0), 1.0)
    }

    fn visitor<'a>(lut: &'a Lut, shade: &'a ShadeFrame) -> Adaptive<'a, false> {
        Adaptive {
            lut,
            shade,
            ray: shade.ray([0.0, 0.0, 1.0]),
            shading: false,
            gradient_opacity: false,
            step: 1.0,
            prev: None,
            acc: Accum::new(f32::INFINITY),
            done: false,
        }
    }

    #[test]
    fn the_trapezoid_is_exact_for_linearly_varying_extinction() {
        let c = 0.004;
        let lut = linear_sigma_lut(c);
        let shade = ShadeFrame::new(
            Shading::default(),
            &Geometry::new([2, 2, 2], [1.0; 3]),
            (0.0, 255.0),
        );
        // Values 40 → 72 over 8 lattice steps: σ rises linearly from 0.16 to 0.288 per unit.
        let mut v = visitor(&lut, &shade);
        // The walker says the next sample is 8 steps on, then that another segment follows.
        assert!(v.sample_step(0, 0.0, [40.0, 0.0, 0.0, 0.0], 8));
        assert!(v.sample_step(8, 8.0, [72.0, 0.0, 0.0, 0.0], 2));
        let exact = 8.0 * c * (40.0 + 72.0) / 2.0; // ∫ of the linear σ over the segment
        let want = 1.0 - (-exact).exp();
        assert!(
            (v.acc.a as f64 - want).abs() < 1e-6,
            "{} vs {want}",
            v.acc.a
        );
        // The unit-step rectangle rule over the same 8 steps is off by half a step's slope.
        let rect: f64 = (0..8).map(|k| c * (40.0 + 4.0 * k as f64)).sum();
        assert!((rect - exact).abs() > 0.03 * exact);
    }

    #[test]
    fn unit_steps_are_the_rectangle_rule() {
        let lut = linear_sigma_lut(0.004);
        let shade = ShadeFrame::new(
            Shading::default(),
            &Geometry::new([2, 2, 2], [1.0; 3]),
            (0.0, 255.0),
        );
        let mut v = visitor(&lut, &shade);
        let mut want_a = 0.0f32;
        for k in 0..5u32 {
            let val = 40.0 + 4.0 * k as f32;
            v.sample(k, k as f32, [val, 0.0, 0.0, 0.0]);
            if k > 0 {
                let alpha = lut.lookup(val - 4.0)[3];
                want_a += (1.0 - want_a) * alpha;
            }
        }
        v.end();
        want_a += (1.0 - want_a) * lut.lookup(56.0)[3];
        assert_eq!(v.acc.a, want_a);
    }
}
