//! The packet walk: the rays of a bundle 16 per AVX-512 instruction or 8 per AVX2 one
//! (`isa.rs`; the walk itself, written once, in `kernel.rs`). Each lane is one ray doing
//! exactly what the scalar walk (`walk.rs`) and the rectangle-rule visitor (`composite.rs`,
//! `classify.rs`) do, operation for operation in the same IEEE order (no FMA, no
//! reassociation), so a packet's pixels and counts equal the scalar ones bit for bit; a mask
//! holds the live lanes. Per step: clamp and locate the cell, read the block and cell distance
//! maps (leap, or skip an empty cell), gather the 2x2x2 cube's value+gradient words, trilinear
//! weights, the table (gathered), Blinn-Phong with the specular table, front-to-back
//! compositing and termination. The projections (MIP, MinIP, average) sample the value alone
//! at every lattice point, as `Projection` does.
//!
//! Refinement below one step (`kernel/refine_lanes.rs`) runs on the same rounds: a lane whose
//! interval jumps walks its tree of halvings, its midpoints sampled with the other lanes'
//! lattice points.
//!
//! What it covers: composite mode with the rectangle rule or refinement (gradient opacity
//! included), and the projections; the bricked layout, 8- and 16-bit words, with or without leaping and
//! termination, every camera, crop, clip plane and jitter (those only shape each ray's lattice,
//! built by the scalar code). Everything else takes the scalar walk, which stays the reference
//! and the simulator's source.

// Off x86-64 there is no instruction set to run packets on: `PacketFrame::new` always says no,
// and the kernel, written for the x86 instruction sets, is never reached.
#![cfg_attr(
    not(target_arch = "x86_64"),
    allow(dead_code, unused_variables, unreachable_code)
)]

use crate::grid::{Format, Layout, Word};
use crate::labels::{Extras, LabelNear};
use crate::prepare::Prepared;
use crate::rays::{BundleRays, MAX_RAYS};
use crate::settings::{Integrator, Settings, Simd};
use crate::shade::ShadeFrame;
use crate::walk::Medium;
use crate::work::{PacketWork, Tile};

/// Rays per bundle: the packets of a bundle are in flight together.
const BUNDLE_RAYS: usize = MAX_RAYS;

mod isa;
mod kernel;

pub(crate) use kernel::Lane;

#[cfg(target_arch = "x86_64")]
use isa::{Avx2, Avx512, Isa};

/// The instruction set a frame's packets run on.
#[derive(Clone, Copy)]
enum Path {
    #[cfg(target_arch = "x86_64")]
    Avx512(Avx512),
    #[cfg(target_arch = "x86_64")]
    Avx2(Avx2),
}

/// The instruction set `simd` asks for, when this CPU has it (`Auto`: the widest it has).
fn path(simd: Simd) -> Option<Path> {
    #[cfg(target_arch = "x86_64")]
    {
        let wide = || Avx512::detect().map(Path::Avx512);
        let narrow = || Avx2::detect().map(Path::Avx2);
        match simd {
            Simd::Auto => wide().or_else(narrow),
            Simd::Avx512 => wide(),
            Simd::Avx2 => narrow(),
            Simd::Scalar => None,
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = simd;
        None
    }
}

impl std::ops::AddAssign for PacketWork {
    fn add_assign(&mut self, o: PacketWork) {
        self.rays += o.rays;
        self.steps += o.steps;
        self.locates += o.locates;
    }
}

/// Gradient opacity's tables: per bin the extinction, per gradient magnitude the factor.
pub(crate) struct GradientOpacity<'a> {
    sigma: &'a [f32],
    factors: &'a [f32],
    scale: f32,
}

/// Everything a packet reads, checked once per frame: the grid's words and bricks, the leap
/// maps widened for gathers, the table and the shading frame.
pub(crate) struct PacketFrame<'a> {
    path: Path,
    /// The words as bytes.
    words: &'a [u8],
    /// How the words hold their lanes: [`Format::I8`] or [`Format::Packed16`].
    format: Format,
    /// One past the largest first word of a cube that lies inside the grid: the word count less
    /// the offset of a cube's last corner.
    cube_limit: i32,
    /// The grid's gradient unit (`SampleGrid::gradient_unit`), multiplied into scaled words'
    /// interpolated gradients.
    unit: f32,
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
    /// The table's gradient opacity, when it has one.
    gradient: Option<GradientOpacity<'a>>,
    /// A projection (MIP, MinIP, average): value-only samples, no leaping, no termination.
    project: bool,
    /// Refinement below one step (`Integrator::Refined`): its tolerance.
    refine: Option<f32>,
    /// Refinement: the cells' potential (bricked cell order, a multiple of 4 long, read as
    /// aligned dwords) and the opacity of each of its codes (potential.rs).
    potential: Option<(&'a [u8], &'a [f32; 256])>,
    /// The table's extinction per bin (refinement integrates it).
    sigma: &'a [f32],
    /// The frame's visible labels and overlay, and the cells they may show in
    /// (kernel/labels.rs).
    labels: Option<(Extras<'a>, &'a LabelNear)>,
    /// The light map (shadows, ambient occlusion), when the frame has one (kernel/light.rs).
    light: Option<kernel::light::LightLanes<'a>>,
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
        let path = path(s.simd)?;
        let project = s.mode.is_projection();
        // Projections see every lattice point (the tile walks them without maps).
        let leap = if project { None } else { leap };
        let usable = s.packets_allowed()
            && matches!(W::FORMAT, Format::I8 | Format::Packed16)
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
        // SAFETY: W is [i8; 4] or Packed16 ([u8; 5], transparent): plain integers without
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
        let refine = !project && s.integrator == Integrator::Refined;
        let potential = match &prep.potential {
            Some(p) if refine => {
                // The gathers rest on the map's length: one entry per cell, a multiple of 4.
                assert_eq!(
                    p.cells.len(),
                    grid.layout().cell_count(),
                    "a potential map for another grid"
                );
                if p.cells.len() % 4 != 0 {
                    return None;
                }
                Some((&p.cells[..], &*p.alpha))
            }
            _ => None,
        };
        let d = prep.lut.domain;
        // The gathers read the colour and extinction tables at bins up to the domain's last:
        // the tables must hold them (the fields are public, so a caller may have changed them).
        assert!(
            d.bins >= 1 && prep.lut.rgba.len() == d.bins && prep.lut.sigma.len() == d.bins,
            "a table of {} colours and {} extinctions for a domain of {} bins",
            prep.lut.rgba.len(),
            prep.lut.sigma.len(),
            d.bins
        );
        Some(PacketFrame {
            path,
            words,
            format: W::FORMAT,
            cube_limit: (words.len() / std::mem::size_of::<W>()) as i32 - kernel::cube::CORNERS[7],
            unit: grid.gradient_unit(),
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
            gradient: (!project && prep.lut.has_gradient_opacity()).then(|| {
                let (factors, scale) = prep.lut.gradient_table();
                GradientOpacity {
                    sigma: &prep.lut.sigma,
                    factors,
                    scale,
                }
            }),
            project,
            refine: refine.then_some(s.refine_tolerance),
            potential,
            sigma: &prep.lut.sigma,
            labels: None,
            light: None,
        })
        .and_then(|p| p.with_light(prep))
    }

    /// The frame with `prep`'s light map, when it has one: `None` when the map does not fit
    /// the grid or the gathers' offsets.
    fn with_light(mut self, prep: &'a Prepared) -> Option<PacketFrame<'a>> {
        let Some(m) = prep.light.as_deref() else {
            return Some(self);
        };
        let d = m.dims();
        let bytes = m.data.as_flattened();
        let fits = bytes.len() == 2 * d.iter().product::<usize>()
            && bytes.len() < i32::MAX as usize
            && d.iter()
                .zip(m.max_cell_f())
                .all(|(&n, c)| n >= 2 && c == (n - 2) as f32);
        if !fits {
            return None;
        }
        let (scale, offset) = m.scale_offset();
        self.light = Some(kernel::light::LightLanes {
            bytes,
            nx: d[0] as i32,
            nxy: (d[0] * d[1]) as i32,
            max_cell: m.max_cell_f(),
            scale,
            offset,
        });
        Some(self)
    }

    /// The frame with its visible labels and overlay (`extras`, under `prep`'s optics):
    /// `None` when their map of cells does not fit the grid.
    pub fn with_extras(
        mut self,
        extras: Option<Extras<'a>>,
        prep: &'a Prepared,
    ) -> Option<PacketFrame<'a>> {
        let Some(sampler) = extras else {
            return Some(self);
        };
        let near = prep.near.as_ref()?;
        let cells = near.cells;
        let fits = near.map.len() % 4 == 0
            && near.map.len() >= cells.iter().product::<usize>()
            && cells.iter().product::<usize>() < i32::MAX as usize
            && cells
                .iter()
                .zip(self.max_cell)
                .all(|(&n, m)| n >= 1 && (n - 1) as f32 == m);
        if !fits {
            return None;
        }
        self.labels = Some((sampler, near));
        Some(self)
    }

    /// The bundle's rays, as packets in flight together, into `tile`: each ray's pixel is
    /// `pixel` of what its lane ended with, in ray order.
    pub fn bundle(&self, rays: &BundleRays, tile: &mut Tile, pixel: impl Fn(&Lane) -> [f32; 4]) {
        tile.packets.rays += rays.n as u64;
        {
            let mut out = [Lane::default(); BUNDLE_RAYS];
            let (o, w) = (&mut out[..rays.n], &mut tile.packets);
            match self.path {
                #[cfg(target_arch = "x86_64")]
                // SAFETY: the path holds the `Avx512` that `detect` made: the CPU has AVX-512F.
                Path::Avx512(x) => unsafe { kernel::packets_avx512(x, self, rays, o, w) },
                #[cfg(target_arch = "x86_64")]
                // SAFETY: the path holds the `Avx2` that `detect` made: the CPU has AVX2.
                Path::Avx2(x) => unsafe { kernel::packets_avx2(x, self, rays, o, w) },
            }
            for l in &out[..rays.n] {
                tile.px.push(pixel(l));
                let c = l.counts;
                tile.counts.visits += c[0] as u64;
                tile.counts.samples += c[1] as u64;
                tile.counts.leaps += c[2] as u64;
                tile.counts.terminated += c[3] as u64;
            }
        }
    }
}
