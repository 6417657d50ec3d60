//! The ray walk: what one ray does, in one place. It enters the volume on the sample lattice,
//! leaps where the distance map proves space empty, samples (trilinear value and gradient from the
//! 2x2x2 cube), hands each sample to a [`Visitor`] (which classifies, shades and composites, and
//! says when to terminate), and exits. The renderer, the adaptive renderer and the VGE simulator all
//! consume this walk, so their sample streams are the same by construction.

use vge_volume::Geometry;

use crate::camera::{dot, sub};
use crate::grid::{Layout, SampleGrid, Word};

/// A ray in the grid's index space with its sample lattice `t_k = offset + k * step`
/// (t in world units along the ray, from the eye or the image plane).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IndexRay {
    /// Index-space position at t = 0.
    pub origin: [f32; 3],
    /// Index-space displacement per world unit of t.
    pub dir: [f32; 3],
    /// World-space distance between samples.
    pub step: f32,
    /// Lattice offset (jitter), in world units, in `0..step`.
    pub offset: f32,
    /// First lattice index inside the volume (and the crop box and clip planes).
    pub k_first: u32,
    /// Last lattice index inside; the ray is empty when `k_first > k_last`.
    pub k_last: u32,
    /// `1 / max(|dir|)`: world distance per index unit along the ray's fastest axis.
    pub inv_linf: f32,
    /// `inv_linf / step`: lattice steps per index unit along the fastest axis.
    pub leap_scale: f32,
    /// A brick's first voxel in the whole volume's index space (zero for a whole volume): the
    /// ray and its positions are the whole volume's, less this, so a brick samples exactly
    /// where the whole volume does (the subtraction of an integer is exact).
    pub shift: [f32; 3],
    /// The ray goes on into another brick: its last lattice point only closes the interval
    /// before it (refinement composites that interval here), it is not composited as its own.
    pub tail: bool,
}

impl IndexRay {
    /// t of lattice point `k`.
    #[inline(always)]
    pub fn t(&self, k: u32) -> f32 {
        // Lattice indices stay far below 2^31; a signed conversion is one instruction.
        self.t_at((k as i32) as f32)
    }

    /// t of lattice coordinate `k` (between lattice points when fractional).
    #[inline(always)]
    pub fn t_at(&self, k: f32) -> f32 {
        self.offset + k * self.step
    }

    /// Index-space position at `t`.
    #[inline(always)]
    pub fn position(&self, t: f32) -> [f32; 3] {
        [
            (self.origin[0] + t * self.dir[0]) - self.shift[0],
            (self.origin[1] + t * self.dir[1]) - self.shift[1],
            (self.origin[2] + t * self.dir[2]) - self.shift[2],
        ]
    }

    /// Index-space position of lattice point `k`. Always computed from `k`, never accumulated,
    /// so a point reached by a leap is bit-identical to the same point reached by unit steps.
    #[inline(always)]
    pub fn point(&self, k: u32) -> [f32; 3] {
        self.position(self.t(k))
    }

    /// True when the ray misses the volume.
    pub fn is_empty(&self) -> bool {
        self.k_first > self.k_last
    }
}

/// A world-space half-space `normal · (p - point) >= 0` that is kept.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClipPlane {
    /// A point on the plane.
    pub point: [f64; 3],
    /// The normal, pointing into the kept side.
    pub normal: [f64; 3],
}

/// Maps world rays into a grid's index space and clips them.
#[derive(Clone, Debug)]
pub struct RaySpace {
    inv: [[f64; 3]; 3],
    origin: [f64; 3],
    /// Index-space box kept (voxel-centre coordinates), by default the whole grid.
    pub lo: [f64; 3],
    /// Upper corner of the kept box.
    pub hi: [f64; 3],
    /// Extra half-spaces.
    pub planes: Vec<ClipPlane>,
    /// When the grid is one brick of a larger volume: the seams between bricks.
    pub seams: Option<Seams>,
}

/// A brick's seams with the other bricks of its volume. The ray space is the whole volume's and
/// the kept box (`RaySpace::lo`, `hi`) the brick's own part of it; each lattice point of a ray
/// belongs to exactly one brick: the one it enters (a point on a seam belongs to the brick the
/// ray enters there, not to the one it leaves).
#[derive(Clone, Debug)]
pub struct Seams {
    /// The whole volume's kept box (with the crop), whose faces are not seams.
    pub lo: [f64; 3],
    /// Upper corner of the whole kept box.
    pub hi: [f64; 3],
    /// The brick's first voxel, in the whole volume's index space.
    pub shift: [f64; 3],
    /// Rays that leave through a seam walk one lattice point more, which closes their last
    /// interval (`IndexRay::tail`): for the visitors that integrate between samples.
    pub tail: bool,
}

fn invert(m: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    let c =
        |r0: usize, c0: usize, r1: usize, c1: usize| m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0];
    let inv = [
        [c(1, 1, 2, 2), -c(0, 1, 2, 2), c(0, 1, 1, 2)],
        [-c(1, 0, 2, 2), c(0, 0, 2, 2), -c(0, 0, 1, 2)],
        [c(1, 0, 2, 1), -c(0, 0, 2, 1), c(0, 0, 1, 1)],
    ];
    inv.map(|r| r.map(|x| x / det))
}

impl RaySpace {
    /// The index space of `g`, the whole grid kept.
    pub fn new(g: &Geometry) -> RaySpace {
        let mut m = [[0.0; 3]; 3];
        for (r, row) in m.iter_mut().enumerate() {
            for (c, cell) in row.iter_mut().enumerate() {
                *cell = g.direction[r][c] * g.spacing[c];
            }
        }
        RaySpace {
            inv: invert(m),
            origin: g.origin,
            lo: [0.0; 3],
            // A one-voxel-thin axis is stored twice (grid/build.rs): a slab one voxel thick.
            hi: g.dims.map(|n| (n.max(2) - 1) as f64),
            planes: Vec::new(),
            seams: None,
        }
    }

    /// World point to index space.
    #[inline(always)]
    pub fn to_index(&self, p: [f64; 3]) -> [f64; 3] {
        let d = sub(p, self.origin);
        self.inv.map(|r| dot(r, d))
    }

    /// True when index-space point `p` of a volume of geometry `g` is in the kept box and on
    /// the kept side of every plane.
    pub(crate) fn keeps(&self, p: [f64; 3], g: &Geometry) -> bool {
        let inside = (0..3).all(|a| p[a] >= self.lo[a] && p[a] <= self.hi[a]);
        inside
            && (self.planes.is_empty() || {
                let w = g.index_to_world(p);
                self.planes
                    .iter()
                    .all(|c| dot(c.normal, sub(w, c.point)) >= 0.0)
            })
    }

    /// World direction to index space.
    #[inline(always)]
    pub fn dir_to_index(&self, d: [f64; 3]) -> [f64; 3] {
        self.inv.map(|r| dot(r, d))
    }

    /// The index ray of world ray `(o, d)` (d a unit vector) with samples `step` apart, the first
    /// lattice point at `offset + k * step`, clipped to the kept box and half-spaces.
    #[inline(always)]
    #[cfg(test)]
    pub fn ray(&self, o: [f64; 3], d: [f64; 3], step: f64, offset: f64) -> IndexRay {
        let oi = self.to_index(o);
        let di = self.dir_to_index(d);
        let (mut t0, mut t1) = self.box_span(oi, di);
        for p in &self.planes {
            (t0, t1) = plane_span(p, o, d, t0, t1);
        }
        lattice(oi, di, t0, t1, step, offset)
    }

    /// The span `t0..t1` of index ray `(oi, di)` inside the kept box (empty when `t1 < t0`).
    /// Written without branches (both sides computed, one kept) so that a loop over a bundle's
    /// rays vectorizes; the values are those of the obvious branching code.
    #[inline(always)]
    pub(crate) fn box_span(&self, oi: [f64; 3], di: [f64; 3]) -> (f64, f64) {
        span_in(self.lo, self.hi, oi, di)
    }
}

/// The span `t0..t1` of index ray `(oi, di)` inside the box `lo..hi` (see
/// [`RaySpace::box_span`]).
#[inline(always)]
pub(crate) fn span_in(lo: [f64; 3], hi: [f64; 3], oi: [f64; 3], di: [f64; 3]) -> (f64, f64) {
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    for a in 0..3 {
        let (ta, tb) = ((lo[a] - oi[a]) / di[a], (hi[a] - oi[a]) / di[a]);
        let parallel = di[a].abs() < 1e-12;
        let outside = (oi[a] < lo[a]) | (oi[a] > hi[a]);
        let (n0, n1) = (t0.max(ta.min(tb)), t1.min(ta.max(tb)));
        // A ray parallel to the slab keeps its span when it lies within it, else is empty.
        t1 = if parallel {
            if outside { -1.0 } else { t1 }
        } else {
            n1
        };
        t0 = if parallel { t0 } else { n0 };
        // An empty box (a brick wholly outside the crop box: its low end past its high end)
        // holds no ray; the slab test alone would take the inverted slab for a real one.
        t1 = if lo[a] > hi[a] { -1.0 } else { t1 };
    }
    (t0, t1)
}

/// Span `t0..t1` of world ray `(o, d)` cut by half-space `p`, without branches (see
/// [`RaySpace::box_span`]).
#[inline(always)]
pub(crate) fn plane_span(p: &ClipPlane, o: [f64; 3], d: [f64; 3], t0: f64, t1: f64) -> (f64, f64) {
    let den = dot(p.normal, d);
    let num = dot(p.normal, sub(p.point, o));
    let q = num / den;
    let parallel = den.abs() < 1e-12;
    // Parallel and outside: empty.
    let t1p = if num > 0.0 { -1.0 } else { t1 };
    let t0 = if !parallel & (den > 0.0) {
        t0.max(q)
    } else {
        t0
    };
    let t1 = if parallel {
        t1p
    } else if den > 0.0 {
        t1
    } else {
        t1.min(q)
    };
    (t0, t1)
}

/// The index ray `(oi, di)` with its lattice `offset + k * step` limited to the span `t0..t1`,
/// without branches (see [`RaySpace::box_span`]).
#[inline(always)]
pub(crate) fn lattice(
    oi: [f64; 3],
    di: [f64; 3],
    t0: f64,
    t1: f64,
    step: f64,
    offset: f64,
) -> IndexRay {
    let linf = 0.0f64
        .max(di[0].abs())
        .max(di[1].abs())
        .max(di[2].abs())
        .max(1e-12);
    let kf = ((t0 - offset) / step).ceil().max(0.0);
    let kl = ((t1 - offset) / step).floor();
    let inside = (t1 >= t0) & (kl >= kf) & (kl < u32::MAX as f64);
    // Inside, 0 <= kf <= kl < 2^32: the conversions are exact.
    let (k_first, k_last) = if inside {
        (kf as u32, kl as u32)
    } else {
        (1, 0)
    };
    IndexRay {
        origin: oi.map(|x| x as f32),
        dir: di.map(|x| x as f32),
        step: step as f32,
        offset: offset as f32,
        k_first,
        k_last,
        inv_linf: (1.0 / linf) as f32,
        leap_scale: (1.0 / linf / step) as f32,
        shift: [0.0; 3],
        tail: false,
    }
}

/// What a ray's consumer does with each step of the walk.
pub trait Visitor {
    /// True when the visitor integrates segments between consecutive samples (pre-integration):
    /// a leap then lands one lattice point early, on a point still inside the proven-empty region,
    /// so the first segment after the leap has its true front sample.
    const SEGMENTS: bool = false;
    /// A sample at lattice point `k` (t in world units): lane 0 the value, lanes 1-3 the gradient
    /// per voxel step. Return false to terminate the ray.
    fn sample(&mut self, k: u32, t: f32, s: [f32; 4]) -> bool;
    /// A leap from lattice point `from` (in an empty cell) to `to`; every point in between is in
    /// a cell proven empty. Return false to terminate the ray (a leap may close a segment that
    /// makes it opaque). The default ignores it.
    #[inline(always)]
    fn leap(&mut self, _from: u32, _to: u32) -> bool {
        true
    }
    /// Like [`Visitor::sample`], also told how many lattice steps away the next sample will be
    /// (the step code under adaptive sampling, else 1). The default ignores it.
    #[inline(always)]
    fn sample_step(&mut self, k: u32, t: f32, s: [f32; 4], next: u32) -> bool {
        let _ = next;
        self.sample(k, t, s)
    }
    /// Like [`Visitor::sample_step`], also told the sample's cell as the walk located it (in the
    /// grid's cell order). The default ignores it.
    #[inline(always)]
    fn sample_in(&mut self, k: u32, t: f32, s: [f32; 4], next: u32, cell: usize) -> bool {
        let _ = cell;
        self.sample_step(k, t, s, next)
    }
    /// Samples the visitor took itself, between the walk's (refinement); the default takes none.
    fn extra_samples(&self) -> u64 {
        0
    }
    /// The ray left the volume (not called after a termination). The default does nothing.
    #[inline(always)]
    fn end(&mut self) {}
    /// Moves the segments (opacity, colour) composited since the last call to `out`, when the
    /// visitor logs them (for the simulator's trace). The default logs nothing.
    fn drain_segments(&mut self, out: &mut Vec<[f32; 4]>) {
        let _ = out;
    }
}

/// What one walk did: the paper's units of work.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counts {
    /// Positions where the ray read its cube or its distance value (leaps included).
    pub visits: u64,
    /// Samples: cubes read, interpolated and handed to the visitor.
    pub samples: u64,
    /// Leaps taken.
    pub leaps: u64,
    /// Rays that ended by early termination.
    pub terminated: u64,
}

impl std::ops::AddAssign for Counts {
    fn add_assign(&mut self, o: Counts) {
        self.visits += o.visits;
        self.samples += o.samples;
        self.leaps += o.leaps;
        self.terminated += o.terminated;
    }
}

/// Index-space points this far inside a leap's proven-empty radius are the last skipped; the
/// margin absorbs float rounding in the positions, so leaping can never skip a visible cell.
pub(crate) const LEAP_MARGIN: f32 = 1e-3;

/// The longest leap, in lattice steps: far more than any ray has (at most 64 steps a voxel), and
/// small enough for a signed 32-bit conversion (the packet walk's).
pub(crate) const LEAP_MAX: f32 = 1.0e9;

/// `ceil` for non-negative x without a libm call (x86-64's baseline has no rounding instruction).
// max/min rather than clamp: they map NaN to the bound instead of propagating it.
#[allow(clippy::manual_clamp)]
#[inline(always)]
fn ceil_u32(x: f32) -> u32 {
    let x = x.max(0.0).min(LEAP_MAX);
    // SAFETY: x is finite and in 0..=LEAP_MAX, which fits u32.
    let t = unsafe { x.to_int_unchecked::<u32>() };
    t + ((t as f32) < x) as u32
}

/// The distance maps a walk leaps with: per cell in the grid's cell order (see
/// [`SampleGrid::cell_order`]) and per block of [`BLOCK`]³ cells, x fastest. The block map is
/// small enough to stay in the first-level cache and is read first; the cell map only near
/// visible blocks.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LeapMap<'a> {
    /// Chessboard distance per cell, in the grid's cell order.
    pub cells: &'a [u8],
    /// Chessboard distance per block, in blocks.
    pub blocks: &'a [u8],
    /// Blocks along x, y, z.
    pub block_dims: [usize; 3],
    /// Adaptive sampling: per cell (grid cell order) the step code, the lattice steps to the next
    /// sample (the smallest code of the cell's 8 corners); `None` samples every lattice point.
    pub codes: Option<&'a [u8]>,
}

/// Cells per block edge of the coarse distance map.
pub const BLOCK: usize = crate::grid::BRICK;

/// A map that does not fit the grid it is walked with.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{what} has {got} entries, the grid needs {want}")]
pub(crate) struct MapMismatch {
    what: &'static str,
    got: String,
    want: String,
}

/// What a walk reads: the sample grid and, when leaping, its maps. The maps are checked against
/// the grid once, here, so that [`Walker::step`] may read them without bounds checks; the fields
/// are private so that nothing unchecked reaches the walk.
pub(crate) struct Medium<'a, W: Word, L: Layout> {
    grid: &'a SampleGrid<W, L>,
    leap: Option<LeapMap<'a>>,
}

impl<W: Word, L: Layout> Clone for Medium<'_, W, L> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<W: Word, L: Layout> Copy for Medium<'_, W, L> {}

impl<'a, W: Word, L: Layout> Medium<'a, W, L> {
    /// `grid` with the leap maps `leap`, or an error naming the map whose length does not fit:
    /// the cell map and the step codes need one entry per cell of the grid's layout
    /// ([`Layout::cell_count`]), the block map `cells.div_ceil(BLOCK)` blocks.
    pub fn new(grid: &'a SampleGrid<W, L>, leap: Option<LeapMap<'a>>) -> Result<Self, MapMismatch> {
        if let Some(m) = leap {
            let cells = grid.layout().cell_count();
            let mismatch = |what, got: usize, want: usize| MapMismatch {
                what,
                got: got.to_string(),
                want: want.to_string(),
            };
            if m.cells.len() != cells {
                return Err(mismatch("the cell distance map", m.cells.len(), cells));
            }
            if let Some(c) = m.codes
                && c.len() != cells
            {
                return Err(mismatch("the step-code map", c.len(), cells));
            }
            let want = grid.cells().map(|n| n.div_ceil(BLOCK));
            if m.block_dims != want {
                return Err(MapMismatch {
                    what: "the block map",
                    got: format!("{:?} blocks", m.block_dims),
                    want: format!("{want:?}"),
                });
            }
            let blocks = want.iter().product::<usize>();
            if m.blocks.len() != blocks {
                return Err(mismatch("the block map", m.blocks.len(), blocks));
            }
        }
        Ok(Medium { grid, leap })
    }

    /// The grid.
    #[inline(always)]
    pub fn grid(&self) -> &'a SampleGrid<W, L> {
        self.grid
    }

    /// The leap maps, checked against the grid.
    pub fn leap(&self) -> Option<LeapMap<'a>> {
        self.leap
    }
}

/// A ray's progress through the walk: its next lattice point and what it did so far.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Walker {
    /// The next lattice point.
    pub k: u32,
    /// True once the ray left the volume or the visitor terminated it.
    pub done: bool,
    /// The work done.
    pub counts: Counts,
}

impl Walker {
    /// A walker at the first lattice point of `ray` (done at once if the ray misses).
    pub fn new(ray: &IndexRay) -> Walker {
        Walker {
            k: ray.k_first,
            done: ray.is_empty(),
            counts: Counts::default(),
        }
    }

    /// One visit: at lattice point `k`, locate the cell and read its distance value; leap, or
    /// read the cube and hand the sample to `visitor`.
    #[inline(always)]
    pub fn step<W: Word, L: Layout, V: Visitor>(
        &mut self,
        medium: Medium<'_, W, L>,
        ray: &IndexRay,
        visitor: &mut V,
    ) {
        let k = self.k;
        if k > ray.k_last {
            visitor.end();
            self.done = true;
            return;
        }
        let grid = medium.grid;
        // c is within the grid's cells: locate clamps every coordinate to 0..=max_cell (NaN
        // included), and the layout maps such a cell to `cell < cell_count()` (Layout's contract).
        let (c, f) = grid.locate(ray.point(k));
        let (base, cell) = grid.layout().base_and_cell(c);
        self.counts.visits += 1;
        if let Some(map) = medium.leap {
            let bd = map.block_dims;
            let b = (c[0] as usize / BLOCK)
                + bd[0] * ((c[1] as usize / BLOCK) + bd[1] * (c[2] as usize / BLOCK));
            // SAFETY: c[a] < cells[a] and bd[a] = cells[a].div_ceil(BLOCK) (checked by
            // Medium::new), so c[a] / BLOCK < bd[a] and b < bd[0]·bd[1]·bd[2] = blocks.len().
            let nb = unsafe { *map.blocks.get_unchecked(b) };
            // Every cell within BLOCK·(nb-1) of this one is empty (a block within nb-1 blocks
            // is empty), and every cell within its own distance minus one: the larger bound
            // holds (the cell's is exact but clamped to 255, the block's may be longer).
            // SAFETY: cell < cell_count() (above) = cells.len() (checked by Medium::new).
            let rc = (unsafe { *map.cells.get_unchecked(cell) } as f32) - 1.0;
            let reach = if nb >= 2 {
                ((BLOCK as f32) * (nb - 1) as f32).max(rc)
            } else {
                rc
            };
            if reach >= 1.0 {
                // Enter, leap: every lattice point closer than reach/‖u‖∞ lies in an empty cell;
                // land on the lattice.
                let m = ceil_u32((reach - LEAP_MARGIN) * ray.leap_scale).max(1);
                let to = k.saturating_add(m - V::SEGMENTS as u32);
                if to > k {
                    self.counts.leaps += 1;
                    self.k = to;
                    if !visitor.leap(k, to) {
                        self.counts.terminated += 1;
                        self.done = true;
                    }
                    return;
                }
            }
            if reach == 0.0 && !V::SEGMENTS {
                // The cell itself is empty (only its neighbourhood is not): its sample would be
                // transparent, so the cube is not read. Segment visitors need it as a front.
                self.counts.leaps += 1;
                self.k = k + 1;
                if !visitor.leap(k, k + 1) {
                    self.counts.terminated += 1;
                    self.done = true;
                }
                return;
            }
        }
        self.counts.samples += 1;
        let s = grid.sample_base(base, f);
        // Adaptive sampling: the cell's step code says how far the next sample may be; the last
        // segment is clamped to the last lattice point.
        let m = match medium.leap.and_then(|d| d.codes) {
            // SAFETY: cell < cell_count() = codes.len() (checked by Medium::new).
            Some(c) => (unsafe { *c.get_unchecked(cell) } as u32).max(1),
            None => 1,
        };
        let next = if m > 1 && k < ray.k_last {
            (k + m).min(ray.k_last)
        } else {
            k + 1
        };
        if visitor.sample_in(k, ray.t(k), s, next - k, cell) {
            self.k = next;
        } else {
            self.counts.terminated += 1;
            self.done = true;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rays_are_clipped_to_the_grid_on_the_lattice() {
        let g = Geometry::new([11, 11, 11], [1.0, 1.0, 2.0]);
        let s = RaySpace::new(&g);
        // Along +z from below, through the centre: world z from 0 to 20.
        let r = s.ray([5.0, 5.0, -10.0], [0.0, 0.0, 1.0], 1.0, 0.0);
        assert_eq!((r.k_first, r.k_last), (10, 30));
        assert_eq!(r.point(10), [5.0, 5.0, 0.0]);
        assert_eq!(r.point(30)[2], 10.0);
        assert_eq!(r.inv_linf, 2.0);
        // Missing the grid entirely.
        assert!(
            s.ray([50.0, 5.0, -10.0], [0.0, 0.0, 1.0], 1.0, 0.0)
                .is_empty()
        );
        // A clip plane keeping z >= 10 (world).
        let mut c = s.clone();
        c.planes.push(ClipPlane {
            point: [0.0, 0.0, 10.0],
            normal: [0.0, 0.0, 1.0],
        });
        assert_eq!(
            c.ray([5.0, 5.0, -10.0], [0.0, 0.0, 1.0], 1.0, 0.0).k_first,
            20
        );
    }
}

#[cfg(test)]
mod medium_tests {
    use super::*;
    use crate::grid::{AnyGrid, Bricked, Linear};
    use vge_volume::{Volume, VoxelData};

    fn volume(dims: [usize; 3]) -> Volume {
        let n = dims.iter().product();
        Volume::new(Geometry::new(dims, [1.0; 3]), VoxelData::U8(vec![7; n])).unwrap()
    }

    fn maps_fit<L: Layout>(dims: [usize; 3]) {
        let (AnyGrid::I8(g), _) = AnyGrid::<L>::new(&volume(dims), volume(dims).range()) else {
            panic!("u8 data makes an i8 grid")
        };
        let cells = vec![0u8; g.layout().cell_count()];
        let bd = g.cells().map(|n| n.div_ceil(BLOCK));
        let blocks = vec![0u8; bd.iter().product()];
        let map = |cells, blocks, codes| LeapMap {
            cells,
            blocks,
            block_dims: bd,
            codes,
        };
        assert!(Medium::new(&g, None).is_ok());
        assert!(Medium::new(&g, Some(map(&cells, &blocks, Some(&cells)))).is_ok());
        // One entry short, in each map: refused with the map's name.
        let short = &cells[..cells.len() - 1];
        let e = Medium::new(&g, Some(map(short, &blocks, None)))
            .err()
            .unwrap();
        assert!(e.to_string().contains("cell distance map"), "{e}");
        let e = Medium::new(&g, Some(map(&cells, &blocks, Some(short))))
            .err()
            .unwrap();
        assert!(e.to_string().contains("step-code map"), "{e}");
        let e = Medium::new(&g, Some(map(&cells, &blocks[1..], None)))
            .err()
            .unwrap();
        assert!(e.to_string().contains("block map"), "{e}");
        let mut m = map(&cells, &blocks, None);
        m.block_dims[0] += 1;
        assert!(Medium::new(&g, Some(m)).is_err());
    }

    #[test]
    fn maps_that_do_not_fit_the_grid_are_refused() {
        for dims in [[2, 2, 2], [9, 17, 3], [1, 30, 5], [33, 1, 1]] {
            maps_fit::<Bricked>(dims);
            maps_fit::<Linear>(dims);
        }
    }

    /// The walk's unchecked reads rest on this: every cell the walk can locate maps to an index
    /// below the layout's cell count.
    fn cells_in_range<L: Layout>(dims: [usize; 3]) {
        let (AnyGrid::I8(g), _) = AnyGrid::<L>::new(&volume(dims), volume(dims).range()) else {
            panic!("u8 data makes an i8 grid")
        };
        let n = g.layout().cell_count();
        // The cube read (grid/sample.rs, sample_base) rests on this: x neighbours adjacent, the
        // offsets increasing, the last one the largest.
        let o = g.layout().corners();
        assert!((0..4).all(|i| o[2 * i + 1] == o[2 * i] + 1), "{o:?}");
        assert!(o.windows(2).all(|p| p[0] < p[1]), "{o:?}");
        let far = [-1e30, -1.0, 0.0, 0.5, 1e9, f32::NAN, f32::INFINITY];
        let [mx, my, mz] = g.cells().map(|n| (n - 1) as f32);
        let xs = far.iter().copied().chain([mx, mx + 0.99]);
        for x in xs {
            for y in far.iter().copied().chain([my, my + 0.5]) {
                for z in far.iter().copied().chain([mz, mz + 0.5]) {
                    let (c, _) = g.locate([x, y, z]);
                    let (_, cell) = g.layout().base_and_cell(c);
                    assert!(cell < n, "{dims:?} {x} {y} {z}: cell {cell} of {n}");
                }
            }
        }
    }

    #[test]
    fn every_located_cell_is_inside_the_layout() {
        for dims in [[2, 2, 2], [9, 17, 3], [1, 30, 5], [33, 1, 1], [64, 64, 9]] {
            cells_in_range::<Bricked>(dims);
            cells_in_range::<Linear>(dims);
        }
    }
}
