//! The renderer: a volume's sample grid ([`Renderer`]), and the frame:
//! one ray per pixel in 8x8 tiles (the paper's ray bundles) over threads, gathered in order so
//! any thread count gives the same bytes. Tiles are scheduled in `tile.rs`; a transfer
//! function's maps are built in `maps.rs` (what they are: `prepare.rs`); a brick's frame of
//! parts in `brick_frame.rs`; the step-map glue in `encode.rs`.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

use rayon::prelude::*;
use vge_transfer::Domain;
use vge_volume::{Geometry, Volume, VoxelSlice};

use crate::brick::Brick;
use crate::camera::Camera;
use crate::grid::{AnyGrid, Bricked, Layout, Linear, SampleGrid, Word};
use crate::image::Image;
use crate::labels::{
    Extras, LabelError, LabelMap, LabelSampler, LabelStyle, Overlay, OverlaySampler,
};
use crate::light::ShadowRays;
use crate::packet::PacketFrame;
use crate::part::Part;
use crate::prepare::Prepared;
use crate::rays::BUNDLE;
use crate::settings::{MemoryLayout, Settings, VisitorKind, Window};
use crate::shade::ShadeFrame;
use crate::tile::Ctx;
use crate::trace::Trace;
use crate::walk::{Counts, Medium, RaySpace, Seams};
use crate::work::{Output, PacketWork, Stats, Tile};
use vge_transfer::TransferFunction;

mod brick_frame;
mod depth;
mod encode;
mod maps;

pub use encode::stepmap_tables;

/// The sample grid in one of its layouts and storage types.
pub(crate) enum Grids {
    Bricked(AnyGrid<Bricked>),
    Linear(AnyGrid<Linear>),
}

/// Runs `$body` with `$g` bound to the concrete `SampleGrid` of `$grids` (six monomorphized arms:
/// two layouts by three storage types), so hot code never dispatches per sample.
macro_rules! with_grid {
    ($grids:expr, $g:ident => $body:expr) => {
        match $grids {
            $crate::renderer::Grids::Bricked($crate::grid::AnyGrid::I8($g)) => $body,
            $crate::renderer::Grids::Bricked($crate::grid::AnyGrid::I16($g)) => $body,
            $crate::renderer::Grids::Bricked($crate::grid::AnyGrid::F32($g)) => $body,
            $crate::renderer::Grids::Linear($crate::grid::AnyGrid::I8($g)) => $body,
            $crate::renderer::Grids::Linear($crate::grid::AnyGrid::I16($g)) => $body,
            $crate::renderer::Grids::Linear($crate::grid::AnyGrid::F32($g)) => $body,
        }
    };
}
pub(crate) use with_grid;

/// About how many bytes a [`Renderer`] of a volume of `dims` voxels of type `dtype` holds, with
/// the maps a frame prepares: the sample grid's words (value and gradient, in the word of the
/// type's format: 4, 5 or 16 bytes) in bricks with their one-voxel apron, and per cell four bytes: the distance
/// map (made in the seed's buffer) and its copy in the grid's cell order, which exist together
/// while a frame is prepared, and the step codes per voxel and per cell (adaptive steps); the
/// seed is made from the grid two voxel slices at a time, and no per-cell value ranges are
/// kept. An upper bound; the volume itself is not counted. For the check against a memory
/// budget before a renderer is built; saturates rather than overflows.
pub fn memory_estimate(dims: [usize; 3], dtype: vge_volume::DType) -> u64 {
    let stored = dims.map(|n| n.max(2) as u64);
    let cells = stored.map(|n| n - 1);
    let bricks = cells.map(|c| c.div_ceil(crate::grid::BRICK as u64));
    let word = crate::grid::Format::of(dtype).word_bytes() as u64;
    let prod = |v: [u64; 3]| v[0].saturating_mul(v[1]).saturating_mul(v[2]);
    let words = prod(bricks).saturating_mul(crate::grid::BRICK_WORDS as u64);
    words
        .saturating_mul(word)
        .saturating_add(prod(cells).saturating_mul(4))
}

/// A volume ready to render.
pub struct Renderer {
    pub(crate) grid: Grids,
    pub(crate) domain: Domain,
    pub(crate) geometry: Geometry,
    pub(crate) range: (f64, f64),
    voxels: u64,
    /// When the grid is a brick of a larger volume: where it lies (`geometry` is the whole's).
    brick: Option<Brick>,
    /// A segmentation on the grid, rendered with the scan in the same rays.
    pub(crate) labels: Option<LabelMap>,
    /// How its labels look.
    pub(crate) label_style: LabelStyle,
    /// A second intensity volume on the grid and its transfer function.
    pub(crate) overlay: Option<(Overlay, TransferFunction)>,
}

/// A brick's frame: each pixel's part (row by row), to be composited with the other bricks'
/// in visibility order ([`crate::merge`]) and made a picture by [`Renderer::finish`].
pub struct PartFrame {
    /// One part per pixel.
    pub parts: Vec<Part>,
    /// The brick's cost.
    pub stats: Stats,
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

/// A rendered frame.
pub struct Frame {
    /// The image.
    pub image: Image,
    /// Its cost.
    pub stats: Stats,
    /// The grey window a projection was shown through, `[lo, hi]` in the volume's units (the
    /// one given, or the automatic one: [`crate::Window`]); `None` for other modes and through
    /// the transfer function's table.
    pub window: Option<[f64; 2]>,
}

impl Renderer {
    /// Builds the sample grid (values and gradients).
    pub fn new(volume: &Volume) -> Renderer {
        Self::with_layout(volume, MemoryLayout::default())
    }

    /// Like [`Renderer::new`] with a chosen memory layout.
    pub fn with_layout(volume: &Volume, layout: MemoryLayout) -> Renderer {
        Self::build(
            volume.geometry(),
            volume.data().as_slice(),
            volume.range(),
            layout,
            None,
        )
    }

    /// The renderer of one brick of a larger volume: `volume` holds the brick's voxels (its
    /// ghost layers included, from [`Brick::start`]), `brick` says where they lie. Its frames
    /// ([`Renderer::render_parts`]) are the whole volume's rays clipped to the brick's box.
    /// Panics if the voxels do not cover the brick's box and ghost layers the box needs.
    pub fn for_brick(volume: &Volume, brick: Brick, layout: MemoryLayout) -> Renderer {
        let dims = volume.dims();
        for (a, (&[lo, hi], &n)) in brick.owned.iter().zip(&dims).enumerate() {
            assert!(
                brick.start[a] <= lo && hi < brick.start[a] + n.max(2),
                "the brick's voxels do not hold its box along axis {a}"
            );
        }
        Self::build(
            volume.geometry(),
            volume.data().as_slice(),
            brick.range,
            layout,
            Some(brick),
        )
    }

    /// A renderer of borrowed voxels (x fastest) placed by `geometry`: the grid is made from
    /// them directly, so a caller that owns the memory (a numpy array) hands it over without a
    /// copy. Errors when the geometry is invalid or the voxel count is not its dims' product.
    pub fn from_voxels(
        geometry: &Geometry,
        voxels: VoxelSlice<'_>,
        layout: MemoryLayout,
    ) -> Result<Renderer, vge_volume::Error> {
        geometry.validate()?;
        let expected = geometry.voxel_count().unwrap_or(usize::MAX);
        if voxels.len() != expected {
            return Err(vge_volume::Error::Geometry(format!(
                "{} voxels for dimensions {:?} ({expected} expected)",
                voxels.len(),
                geometry.dims,
            )));
        }
        let (range, _) = voxels.value_range();
        Ok(Self::build(geometry, voxels, range, layout, None))
    }

    fn build(
        geometry: &Geometry,
        voxels: VoxelSlice<'_>,
        range: (f64, f64),
        layout: MemoryLayout,
        brick: Option<Brick>,
    ) -> Renderer {
        let dims = geometry.dims;
        let (grid, domain) = match layout {
            MemoryLayout::Bricked => {
                let (g, d) = AnyGrid::<Bricked>::from_voxels(dims, voxels, range);
                (Grids::Bricked(g), d)
            }
            MemoryLayout::Linear => {
                let (g, d) = AnyGrid::<Linear>::from_voxels(dims, voxels, range);
                (Grids::Linear(g), d)
            }
        };
        Renderer {
            grid,
            domain,
            geometry: brick
                .as_ref()
                .map_or_else(|| geometry.clone(), |b| b.whole.clone()),
            range,
            voxels: voxels.len() as u64,
            brick,
            labels: None,
            label_style: LabelStyle::default(),
            overlay: None,
        }
    }

    /// Renders `labels` (a label volume on this renderer's grid, [`LabelMap::new`] with its
    /// geometry) with the scan from now on, in composite mode; `None` removes them. Prepared
    /// maps are stale after it ([`Renderer::is_prepared_for`]). Errors when the map was made for
    /// another grid or the renderer is a brick's (labels are a whole volume's).
    pub fn set_labels(&mut self, labels: Option<LabelMap>) -> Result<(), LabelError> {
        if let Some(m) = &labels {
            if self.brick.is_some() {
                return Err(LabelError::Geometry(
                    "labels are rendered with a whole volume, not a brick of one".into(),
                ));
            }
            if m.dims() != self.voxel_dims() {
                return Err(LabelError::Geometry(format!(
                    "the label map was made for a grid of {:?} voxels, the scan's has {:?}",
                    m.dims(),
                    self.voxel_dims()
                )));
            }
        }
        self.labels = labels;
        Ok(())
    }

    /// The labels rendered with the scan.
    pub fn labels(&self) -> Option<&LabelMap> {
        self.labels.as_ref()
    }

    /// Sets how the labels look (prepared maps are stale after a change).
    pub fn set_label_style(&mut self, style: LabelStyle) {
        self.label_style = style;
    }

    /// How the labels look.
    pub fn label_style(&self) -> &LabelStyle {
        &self.label_style
    }

    /// Renders `overlay` (a second intensity volume on this renderer's grid, [`Overlay::new`]
    /// with its geometry) through `tf` with the scan from now on, in composite mode; `None`
    /// removes it. Errors when it was made for another grid or the renderer is a brick's.
    pub fn set_overlay(
        &mut self,
        overlay: Option<(Overlay, TransferFunction)>,
    ) -> Result<(), LabelError> {
        if let Some((o, _)) = &overlay {
            if self.brick.is_some() {
                return Err(LabelError::Geometry(
                    "an overlay is rendered with a whole volume, not a brick of one".into(),
                ));
            }
            if o.dims() != self.voxel_dims() {
                return Err(LabelError::Geometry(format!(
                    "the overlay was made for a grid of {:?} voxels, the scan's has {:?}",
                    o.dims(),
                    self.voxel_dims()
                )));
            }
        }
        self.overlay = overlay;
        Ok(())
    }

    /// The overlay and its transfer function.
    pub fn overlay(&self) -> Option<&(Overlay, TransferFunction)> {
        self.overlay.as_ref()
    }

    /// What a frame prepared as `prep` meets besides the scan: its visible labels, its overlay.
    pub(crate) fn extras<'a>(&'a self, prep: &'a Prepared) -> Option<Extras<'a>> {
        let labels = match (&self.labels, prep.labels.as_ref()) {
            (Some(m), Some(o)) if !o.none_visible() => Some(LabelSampler::new(m, o)),
            _ => None,
        };
        let overlay = match (&self.overlay, prep.overlay.as_ref()) {
            (Some((ov, _)), Some(o)) => Some(OverlaySampler::new(ov, o)),
            _ => None,
        };
        (labels.is_some() || overlay.is_some()).then_some(Extras { labels, overlay })
    }

    /// True when this renderer holds one brick of a larger volume ([`Renderer::for_brick`]).
    pub fn is_brick(&self) -> bool {
        self.brick.is_some()
    }

    /// Voxels along x, y, z of the sample grid, the step map's dims (thin axes are stored twice).
    pub fn voxel_dims(&self) -> [usize; 3] {
        with_grid!(&self.grid, g => g.dims())
    }

    /// Cells along x, y, z (the distance maps' dims).
    pub(crate) fn cell_dims(&self) -> [usize; 3] {
        vge_accel::cell_dims(self.voxel_dims())
    }

    /// A distance map's seed: 0 for the cells where `test(lowest, highest)` of their corners'
    /// table bins, 255 elsewhere, made from the grid itself (the renderer keeps no per-cell
    /// ranges): integer words brick by brick (seed.rs), float words two voxel slices at a time.
    pub(crate) fn seed(&self, test: impl Fn(usize, usize) -> bool + Sync) -> Vec<u8> {
        self.cell_map(|l, h| if test(l, h) { 0 } else { u8::MAX })
    }

    /// `f(lowest bin, highest bin)` of every cell's 8 corners, cells x fastest.
    pub(crate) fn cell_map<T: Copy + Default + Send + Sync>(
        &self,
        f: impl Fn(usize, usize) -> T + Sync,
    ) -> Vec<T> {
        fn of<L: Layout, T: Copy + Default + Send + Sync>(
            g: &AnyGrid<L>,
            d: &Domain,
            f: impl Fn(usize, usize) -> T + Sync,
        ) -> Vec<T> {
            vge_accel::cell_map_from_slices(g.dims(), |z, out| g.slice_bins(d, z, out), f)
        }
        match &self.grid {
            // Integer words: from the bricks and a table of every value's bin (seed.rs).
            Grids::Bricked(AnyGrid::I8(g)) => crate::seed::cell_map(g, &self.domain, f),
            Grids::Bricked(AnyGrid::I16(g)) => crate::seed::cell_map(g, &self.domain, f),
            Grids::Bricked(g) => of(g, &self.domain, f),
            Grids::Linear(g) => of(g, &self.domain, f),
        }
    }

    /// Two per-cell maps of `f(lowest bin, highest bin)` in one pass: the first cells x
    /// fastest (a distance map's seed), the second in the grid's cell order (as the walk reads
    /// it; padding cells 0).
    pub(crate) fn cell_map_pair(
        &self,
        f: impl Fn(usize, usize) -> (u8, u8) + Sync,
    ) -> (Vec<u8>, Vec<u8>) {
        match &self.grid {
            // Integer words: the second map written in the bricks' order at once (seed.rs).
            Grids::Bricked(AnyGrid::I8(g)) => crate::seed::cell_map_pair(g, &self.domain, f),
            Grids::Bricked(AnyGrid::I16(g)) => crate::seed::cell_map_pair(g, &self.domain, f),
            _ => {
                use rayon::prelude::*;
                let (a, b): (Vec<u8>, Vec<u8>) = self.cell_map(f).into_par_iter().unzip();
                (a, self.cell_order(b))
            }
        }
    }

    /// A per-cell map (x fastest) in the grid's cell order.
    pub(crate) fn cell_order(&self, map: Vec<u8>) -> Vec<u8> {
        with_grid!(&self.grid, g => g.cell_order(map, 0))
    }

    /// The table domain (sample value to bin).
    pub fn domain(&self) -> &Domain {
        &self.domain
    }

    /// The volume's geometry.
    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }

    /// Renders one frame. Panics if `prep` was prepared by a renderer of another volume.
    pub fn render(
        &self,
        prep: &Prepared,
        camera: &Camera,
        width: usize,
        height: usize,
        s: &Settings,
    ) -> Frame {
        self.frame::<false>(
            prep,
            camera,
            width,
            height,
            s,
            Run::new(&mut Trace::default(), None),
        )
        .expect("a frame without a stop flag always finishes")
    }

    /// [`Renderer::render`] watched from another thread: it gives up, returning `None`, soon
    /// after `watch.stop` is set (read before each bundle of rays), so that a caller (Python's
    /// Ctrl-C) ends a long frame early, and counts the bundles done in `watch.bundles_done`
    /// (of [`Watch::bundles`]) for a progress bar. A frame that finishes is the same as
    /// [`Renderer::render`]'s.
    pub fn render_until(
        &self,
        prep: &Prepared,
        camera: &Camera,
        (width, height): (usize, usize),
        s: &Settings,
        watch: &Watch,
    ) -> Option<Frame> {
        self.frame::<false>(
            prep,
            camera,
            width,
            height,
            s,
            Run::new(&mut Trace::default(), Some(watch)),
        )
    }

    /// A brick's frame (see [`Renderer::for_brick`]): each pixel's part, before the
    /// background. A renderer of a whole volume gives the parts of the whole frame.
    pub fn render_parts(
        &self,
        prep: &Prepared,
        camera: &Camera,
        width: usize,
        height: usize,
        s: &Settings,
    ) -> PartFrame {
        self.render_parts_behind(prep, camera, width, height, s, None)
    }

    /// [`Renderer::render_parts`] of a brick behind others: `front` holds, per pixel (row by
    /// row), the transmittance the bricks in front of this one leave (1 where nothing is in
    /// front). In compositing mode each ray then terminates and refines as the whole volume's
    /// ray would at that point: at the termination opacity of the whole ray, and with the
    /// transmittance left of the whole ray (a ray whose front already reached the termination
    /// opacity is not walked). So the bricks' parts composite to the single walk's picture,
    /// within float rounding. Other modes ignore `front`.
    ///
    /// # Panics
    /// When `front` is not one value per pixel.
    pub fn render_parts_behind(
        &self,
        prep: &Prepared,
        camera: &Camera,
        width: usize,
        height: usize,
        s: &Settings,
        front: Option<&[f32]>,
    ) -> PartFrame {
        if let Some(f) = front {
            assert_eq!(f.len(), width * height, "one transmittance per pixel");
        }
        let t0 = Instant::now();
        let mut trace = Trace::default();
        let mut run = Run::new(&mut trace, None);
        run.front = front;
        let (parts, counts, hit, packets) = self
            .dispatch::<false>(prep, camera, (width, height, Output::Parts), s, run)
            .expect("parts without a stop flag always finish");
        PartFrame {
            parts,
            stats: self.stats(t0, width * height, counts, hit, packets),
        }
    }

    fn stats(&self, t0: Instant, rays: usize, counts: Counts, hit: u64, p: PacketWork) -> Stats {
        Stats {
            ms: t0.elapsed().as_secs_f64() * 1e3,
            rays: rays as u64,
            rays_hit: hit,
            packets: p,
            counts,
            voxels: self.voxels,
        }
    }

    /// A frame, timed, with its statistics; `REC` records the walk into `trace`.
    fn frame<const REC: bool>(
        &self,
        prep: &Prepared,
        camera: &Camera,
        width: usize,
        height: usize,
        s: &Settings,
        run: Run<'_>,
    ) -> Option<Frame> {
        let t0 = Instant::now();
        // The automatic window comes from the projected values: the frame is made of parts,
        // then finished through the window they give.
        let auto = s.mode.is_projection() && s.window == Window::Auto;
        let out = if auto { Output::Parts } else { Output::Pixels };
        let (px, counts, hit, packets) =
            self.dispatch::<REC>(prep, camera, (width, height, out), s, run)?;
        let (image, window) = if auto {
            self.finish(prep, s, &px, width, height)
        } else {
            let mut image = Image::new(width, height, s.background);
            for (o, p) in image.rgb.iter_mut().zip(px) {
                *o = [p[0], p[1], p[2]];
            }
            let window = s.window.range().filter(|_| s.mode.is_projection());
            (image, window)
        };
        let stats = self.stats(t0, width * height, counts, hit, packets);
        Some(Frame {
            image,
            stats,
            window,
        })
    }

    /// Renders one frame and records every ray's walk (for the VGE simulator): the same image and
    /// counts as [`Renderer::render`]. Refinement ([`crate::Integrator::Refined`]) is outside the
    /// paper's pipeline: its walks are recorded, its composited segments are not.
    pub fn trace(
        &self,
        prep: &Prepared,
        camera: &Camera,
        width: usize,
        height: usize,
        s: &Settings,
    ) -> FrameTrace {
        let mut trace = Trace::default();
        let frame = self
            .frame::<true>(prep, camera, width, height, s, Run::new(&mut trace, None))
            .expect("a frame without a stop flag always finishes");
        FrameTrace {
            frame,
            trace,
            bundle: BUNDLE,
            ert: s.termination(),
            background: s.background,
            dims: self.voxel_dims(),
        }
    }

    /// The frame's pixels (or with `parts`, its parts) of `width` x `height`, row by row.
    fn dispatch<const REC: bool>(
        &self,
        prep: &Prepared,
        camera: &Camera,
        size: (usize, usize, Output),
        s: &Settings,
        run: Run<'_>,
    ) -> Option<(Vec<[f32; 4]>, Counts, u64, PacketWork)> {
        with_grid!(&self.grid, g => self.render_grid::<_, _, REC>(g, prep, camera, size, s, run))
    }

    /// The ray space of a frame: the whole volume's index space, the crop box kept, the clip
    /// planes; for a brick, its own box with the seams to the others.
    pub(crate) fn ray_space(&self, s: &Settings) -> RaySpace {
        let mut space = RaySpace::new(&self.geometry);
        if let Some((lo, hi)) = s.crop {
            for a in 0..3 {
                space.lo[a] = space.lo[a].max(lo[a].min(hi[a]));
                space.hi[a] = space.hi[a].min(hi[a].max(lo[a]));
            }
        }
        space.planes = s.planes.clone();
        if let Some(b) = &self.brick {
            let (lo, hi) = (space.lo, space.hi);
            let kept = b.kept();
            for a in 0..3 {
                space.lo[a] = lo[a].max(kept[a][0]);
                space.hi[a] = hi[a].min(kept[a][1]);
            }
            space.seams = Some(Seams {
                lo,
                hi,
                shift: b.start.map(|x| x as f64),
                // The visitors that integrate between samples close their last interval.
                tail: matches!(s.visitor(), VisitorKind::Iso(_) | VisitorKind::Refined),
            });
        }
        space
    }

    fn render_grid<W: Word, L: Layout, const REC: bool>(
        &self,
        grid: &SampleGrid<W, L>,
        prep: &Prepared,
        camera: &Camera,
        (width, height, out): (usize, usize, Output),
        s: &Settings,
        run: Run<'_>,
    ) -> Option<(Vec<[f32; 4]>, Counts, u64, PacketWork)> {
        let rays = camera.rays(width, height);
        let space = self.ray_space(s);
        let shading = s.shading.unwrap_or_default().resolved(&self.geometry);
        let shade = ShadeFrame::new(shading, &self.geometry, self.range);
        // The reference's shadow rays (the fast walk reads the light map instead).
        let sample = |p: [f32; 3]| grid.sample(p);
        let shadow_space = space.clone();
        let shadow_rays = match shading.light {
            Some(l)
                if s.reference && shading.shadows && s.shading.is_some() && !self.is_brick() =>
            {
                let l = crate::camera::normalize(l);
                Some(ShadowRays {
                    sample: &sample,
                    tf: &prep.tf,
                    shade: &shade,
                    offset: self.domain.offset,
                    step: s.sample_step(),
                    light: l,
                    di: shadow_space.dir_to_index(l),
                    space: &shadow_space,
                    g: &self.geometry,
                    shrink: crate::light::shrink_of(self.voxel_dims()),
                })
            }
            _ => None,
        };
        let plain = Medium::new(grid, None).expect("a grid without maps always fits");
        let leaping = Medium::new(grid, prep.leap_map(s))
            .unwrap_or_else(|e| panic!("the prepared maps are for another grid: {e}"));
        let extras = self.extras(prep);
        let packets =
            PacketFrame::new(&leaping, prep, &shade, s).and_then(|p| p.with_extras(extras, prep));
        let ctx = Ctx {
            extras,
            shadows: shadow_rays.as_ref(),
            leaping,
            plain,
            prep,
            rays,
            space,
            shade: &shade,
            packets,
            parts: out == Output::Parts,
            s,
            domain: self.domain,
            front: run.front.map(|f| (f, width)),
        };
        // A brick's rays meet it only inside its footprint: the other tiles hold empty parts.
        let footprint = self
            .brick
            .as_ref()
            .filter(|_| out == Output::Parts)
            .map(|b| {
                let margin = crate::brick::ghost_layers(&self.geometry, s.sample_step());
                crate::brick::footprint(&self.geometry, camera, (width, height), b.owned, margin)
            });
        let tiles = tiles_of((width, height), run.watch, |x0, y0| match footprint {
            // No pixels: the frame's own are already empty parts.
            Some(f) if !REC && !f.is_some_and(|r| meets(r, x0, y0)) => Tile::default(),
            _ => ctx.tile::<REC>(x0, y0, width, height),
        })?;
        let blank = match footprint {
            Some(_) => crate::part::empty_part(s.mode),
            None => [0.0f32; 4],
        };
        let mut image = vec![blank; width * height];
        let mut counts = Counts::default();
        let mut hit = 0;
        let mut packets = PacketWork::default();
        for (i, tile) in tiles.into_iter().enumerate() {
            for (j, p) in tile.px.into_iter().enumerate() {
                image[pixel_index(i, j, width)] = p;
            }
            counts += tile.counts;
            hit += tile.hit;
            packets += tile.packets;
            // Traces stay in bundle order: tile by tile, the tile's rays row by row.
            if REC {
                run.trace.append(tile.trace);
            }
        }
        Some((image, counts, hit, packets))
    }
}

/// The tiles of a `width` x `height` frame, `BUNDLE` pixels a side, row by row, each made by
/// `make(x0, y0)` of its top-left pixel, in parallel; `None` once `watch` says stop (read
/// before each tile), and each tile made counted in its `bundles_done`.
fn tiles_of(
    (width, height): (usize, usize),
    watch: Option<&Watch>,
    make: impl Fn(usize, usize) -> Tile + Sync,
) -> Option<Vec<Tile>> {
    let (tx, ty) = (width.div_ceil(BUNDLE), height.div_ceil(BUNDLE));
    let stopped = || watch.is_some_and(|w| w.stop.load(Ordering::Relaxed));
    (0..tx * ty)
        .into_par_iter()
        .map(|i| {
            (!stopped()).then(|| {
                let tile = make((i % tx) * BUNDLE, (i / tx) * BUNDLE);
                if let Some(w) = watch {
                    w.bundles_done.fetch_add(1, Ordering::Relaxed);
                }
                tile
            })
        })
        .collect()
}

/// True when the tile whose top-left pixel is `(x0, y0)` overlaps the rectangle `[x0, x1, y0,
/// y1]` (ends excluded).
fn meets(r: [usize; 4], x0: usize, y0: usize) -> bool {
    x0 < r[1] && x0 + BUNDLE > r[0] && y0 < r[3] && y0 + BUNDLE > r[2]
}

/// Where pixel `j` of tile `i` (of [`tiles_of`], its pixels row by row) lies in a frame
/// `width` wide, row by row.
fn pixel_index(i: usize, j: usize, width: usize) -> usize {
    let tx = width.div_ceil(BUNDLE);
    let (x0, y0) = ((i % tx) * BUNDLE, (i / tx) * BUNDLE);
    let w = BUNDLE.min(width - x0);
    (y0 + j / w) * width + x0 + j % w
}

/// A frame seen from another thread: the flag that stops it and the bundles of rays done.
#[derive(Debug, Default)]
pub struct Watch {
    /// Set to stop the frame (it returns `None` soon after).
    pub stop: AtomicBool,
    /// Bundles of rays rendered so far (of [`Watch::bundles`] a frame).
    pub bundles_done: AtomicUsize,
}

impl Watch {
    /// The bundles of rays of a `width` x `height` frame: what `bundles_done` counts up to.
    pub fn bundles(width: usize, height: usize) -> usize {
        width.div_ceil(BUNDLE) * height.div_ceil(BUNDLE)
    }
}

/// Where a frame's walk goes (the trace, recorded when `REC`) and the watch that stops it.
struct Run<'t> {
    trace: &'t mut Trace,
    watch: Option<&'t Watch>,
    /// A brick's frame behind others: each pixel's transmittance in front of the brick.
    front: Option<&'t [f32]>,
}

impl<'t> Run<'t> {
    fn new(trace: &'t mut Trace, watch: Option<&'t Watch>) -> Run<'t> {
        Run {
            trace,
            watch,
            front: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vge_volume::{DType, Geometry, VoxelData};

    #[test]
    fn the_memory_estimate_covers_the_grid() {
        for (data, dtype) in [
            (VoxelData::U8(vec![0; 30 * 20 * 9]), DType::U8),
            (VoxelData::I16(vec![0; 30 * 20 * 9]), DType::I16),
            (VoxelData::F32(vec![0.0; 30 * 20 * 9]), DType::F32),
        ] {
            let v = Volume::new(Geometry::new([30, 20, 9], [1.0; 3]), data).unwrap();
            let r = Renderer::new(&v);
            let words = with_grid!(&r.grid, g => std::mem::size_of_val(g.words())) as u64;
            let est = memory_estimate(v.dims(), dtype);
            // The grid's words, and at most 10 bytes a voxel of maps beside them.
            let voxels = v.voxel_count() as u64;
            assert!(
                est >= words && est <= words + 10 * voxels,
                "{dtype}: {est} for {words}"
            );
        }
        assert_eq!(memory_estimate([usize::MAX; 3], DType::F64), u64::MAX);
    }

    #[test]
    fn borrowed_voxels_render_as_the_volume_and_a_stop_ends_the_frame() {
        let dims = [23, 17, 12];
        let data: Vec<u16> = (0..dims[0] * dims[1] * dims[2])
            .map(|i| ((i * 37) % 4000) as u16)
            .collect();
        let g = Geometry::new(dims, [1.0, 1.0, 1.5]);
        let v = Volume::new(g.clone(), VoxelData::U16(data.clone())).unwrap();
        let owned = Renderer::new(&v);
        let borrowed =
            Renderer::from_voxels(&g, VoxelSlice::U16(&data), MemoryLayout::default()).unwrap();
        let tf = vge_transfer::auto(&vge_transfer::VolumeStats::of(&v));
        let s = Settings::default();
        let cam = Camera::orbit(&g, &crate::Orbit::default());
        let a = owned.render(&owned.prepare(&tf, &s), &cam, 40, 30, &s);
        let pb = borrowed.prepare(&tf, &s);
        let b = borrowed.render(&pb, &cam, 40, 30, &s);
        assert_eq!(a.image, b.image);
        let go = Watch::default();
        let c = borrowed.render_until(&pb, &cam, (40, 30), &s, &go).unwrap();
        assert_eq!(c.image, b.image);
        // Every bundle of the frame is counted, once.
        assert_eq!(
            go.bundles_done.load(Ordering::Relaxed),
            Watch::bundles(40, 30)
        );
        let stop = Watch::default();
        stop.stop.store(true, Ordering::Relaxed);
        assert!(
            borrowed
                .render_until(&pb, &cam, (40, 30), &s, &stop)
                .is_none()
        );
        // A count that is not the dims' product is refused.
        assert!(
            Renderer::from_voxels(&g, VoxelSlice::U16(&data[1..]), MemoryLayout::default())
                .is_err()
        );
    }
}
