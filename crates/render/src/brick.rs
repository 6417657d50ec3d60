//! Bricks: a volume cut into boxes by a k-d tree, one per process of a distributed render
//! ([`KdTree`]), each held with the ghost layers its samples need ([`Brick`]), and the order in
//! which the bricks' images composite for a camera ([`KdTree::visibility_order`]).
//!
//! A brick renders the whole volume's rays (the same lattice points, the same positions: see
//! `walk::Seams`) clipped to its own box, so that every lattice point of a ray is sampled by
//! exactly one brick and sampled there exactly as the whole volume samples it.

use vge_volume::Geometry;

use crate::camera::{Camera, Projection};
use crate::walk::RaySpace;

/// Where a brick, a box of a larger volume's voxels with its ghost layers, lies in the whole.
#[derive(Clone, Debug, PartialEq)]
pub struct Brick {
    /// The whole volume's geometry: rays, shading and the camera are the whole volume's.
    pub whole: Geometry,
    /// The whole volume's value range: the tables' domain and the gradients' scale.
    pub range: (f64, f64),
    /// The first voxel the brick's data holds (ghost layers included), in the whole volume.
    pub start: [usize; 3],
    /// The box of the whole volume's index space the brick renders, per axis `[lo, hi]` in
    /// voxel coordinates (a point on a seam belongs to the brick a ray enters there).
    pub owned: [[usize; 2]; 3],
    /// The box it renders when that is not whole voxels of `whole`: a brick of a coarser level
    /// of a pyramid, cut where a finer level's brick is ([`Brick::owned`] then holds it, its
    /// ends rounded outwards). `None`: `owned` itself.
    pub within: Option<[[f64; 2]; 3]>,
}

impl Brick {
    /// The box of the whole's index space the brick renders, per axis `[lo, hi]`.
    pub fn kept(&self) -> [[f64; 2]; 3] {
        self.within
            .unwrap_or(self.owned.map(|[lo, hi]| [lo as f64, hi as f64]))
    }
}

/// A rectangle `[x0, x1, y0, y1]` (ends excluded) of a `width` x `height` frame of `camera`
/// that holds every pixel whose ray meets the box `owned` of `g`'s index space (per axis
/// `[lo, hi]`) grown by `margin` voxels on every side; `None` when it lies outside the frame.
/// The box's 8 corners projected: in front of the eye the box's image is their convex hull,
/// so their bounding rectangle (and a pixel more each way, for rounding) holds it; with a
/// corner behind the eye, the whole frame. A brick samples only inside its box and up to one
/// step beyond (the tail of a ray leaving through a seam), so with a margin of its ghost
/// layers every pixel it puts anything into is inside. For a distributed frame's order:
/// bricks whose rectangles do not overlap never occlude each other.
pub fn footprint(
    g: &Geometry,
    camera: &Camera,
    (width, height): (usize, usize),
    owned: [[usize; 2]; 3],
    margin: [usize; 3],
) -> Option<[usize; 4]> {
    let rays = camera.rays(width, height);
    let lo = [0, 1, 2].map(|a| owned[a][0] as f64 - margin[a] as f64);
    let hi = [0, 1, 2].map(|a| owned[a][1] as f64 + margin[a] as f64);
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for c in 0..8 {
        let ijk = [0, 1, 2].map(|a| if c >> a & 1 == 0 { lo[a] } else { hi[a] });
        let Some((x, y)) = rays
            .project(g.index_to_world(ijk))
            .filter(|(x, y)| x.is_finite() && y.is_finite())
        else {
            return Some([0, width, 0, height]);
        };
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    let clamp = |v: f64, n: usize| v.max(0.0).min(n as f64) as usize;
    let r = [
        clamp(x0.floor() - 1.0, width),
        clamp(x1.ceil() + 2.0, width),
        clamp(y0.floor() - 1.0, height),
        clamp(y1.ceil() + 2.0, height),
    ];
    (r[0] < r[1] && r[2] < r[3]).then_some(r)
}

/// Voxels of ghost layer a brick needs on each side along each axis, for samples `step` world
/// units apart in `g`: the cube of a sample on the brick's far face reaches one voxel on,
/// central differences one more, and a ray that leaves through a seam samples one lattice
/// point beyond it (it closes the interval refinement and the iso-surface search integrate).
pub fn ghost_layers(g: &Geometry, step: f64) -> [usize; 3] {
    let space = RaySpace::new(g);
    // The index-space length of one step along a world direction is at most the row sums of
    // the inverse of direction x spacing.
    let mut out = [0; 3];
    for (a, o) in out.iter_mut().enumerate() {
        let e = [0, 1, 2].map(|c| {
            let mut d = [0.0; 3];
            d[c] = 1.0;
            space.dir_to_index(d)[a].abs()
        });
        let reach = step * (e[0] + e[1] + e[2]);
        *o = reach.ceil() as usize + 2;
    }
    out
}

/// A k-d tree over a volume's cells: each level cuts every box along its longest axis (z of
/// equals) into as
/// many slabs as that level's factor, of as equal a number of cells as whole voxels allow.
/// Leaf `i` (in the tree's left-to-right order) is brick `i`.
#[derive(Clone, Debug)]
pub struct KdTree {
    root: Node,
    leaves: Vec<[[usize; 2]; 3]>,
}

#[derive(Clone, Debug)]
enum Node {
    Leaf(usize),
    Cut {
        axis: usize,
        /// The planes between the children (voxel coordinates), ascending.
        planes: Vec<usize>,
        children: Vec<Node>,
    },
}

/// Why a volume cannot be cut as asked.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{dims:?} voxels cannot be cut into {parts} bricks at least {min} cells thick")]
pub struct SplitError {
    /// The volume's dims.
    pub dims: [usize; 3],
    /// The bricks asked for.
    pub parts: usize,
    /// The thinnest brick allowed, in cells.
    pub min: usize,
}

impl KdTree {
    /// The tree over a volume of `dims` voxels whose levels cut into `factors[0]`, then
    /// `factors[1]`, ... slabs (their product is the number of bricks), none thinner than
    /// `min_cells` cells along the axis it was cut on.
    pub fn new(
        dims: [usize; 3],
        factors: &[usize],
        min_cells: usize,
    ) -> Result<KdTree, SplitError> {
        let cells = dims.map(|n| n.max(2) - 1);
        let all = [[0, cells[0]], [0, cells[1]], [0, cells[2]]];
        let mut leaves = Vec::new();
        let parts = factors.iter().product();
        let err = SplitError {
            dims,
            parts,
            min: min_cells.max(1),
        };
        let root = split(all, factors, min_cells.max(1), &mut leaves).ok_or(err)?;
        Ok(KdTree { root, leaves })
    }

    /// The bricks' boxes (voxel coordinates, per axis `[lo, hi]`), brick by brick.
    pub fn boxes(&self) -> &[[[usize; 2]; 3]] {
        &self.leaves
    }

    /// The bricks front to back for `camera` in the index space of `g`: along any ray, the
    /// bricks it passes through come in this order (a brick a ray misses adds nothing to its
    /// pixel, so one order serves every pixel). At each cut, the slab holding the eye comes
    /// first, then the slabs beyond it on either side, each side in order away from the eye;
    /// in parallel projection the slabs come in the order the view direction crosses them.
    pub fn visibility_order(&self, g: &Geometry, camera: &Camera) -> Vec<usize> {
        let space = RaySpace::new(g);
        let view = match camera.projection {
            Projection::Perspective { .. } => View::Eye(space.to_index(camera.eye)),
            Projection::Parallel { .. } => {
                let fwd = crate::camera::sub(camera.target, camera.eye);
                View::Direction(space.dir_to_index(fwd))
            }
        };
        let mut out = Vec::with_capacity(self.leaves.len());
        order(&self.root, &view, &mut out);
        out
    }
}

enum View {
    Eye([f64; 3]),
    Direction([f64; 3]),
}

fn split(
    b: [[usize; 2]; 3],
    factors: &[usize],
    min: usize,
    leaves: &mut Vec<[[usize; 2]; 3]>,
) -> Option<Node> {
    let Some((&k, rest)) = factors.split_first() else {
        leaves.push(b);
        return Some(Node::Leaf(leaves.len() - 1));
    };
    if k <= 1 {
        return split(b, rest, min, leaves);
    }
    // The longest axis (of equals the slowest in the file, z, so that a brick's voxels are
    // few long runs of it), cut into k slabs of equal cells, the remainder spread one cell
    // each over the first slabs.
    let len = b.map(|[lo, hi]| hi - lo);
    let axis = (0..3)
        .rev()
        .fold(2, |m, a| if len[a] > len[m] { a } else { m });
    let (n, lo) = (len[axis], b[axis][0]);
    if n < k * min {
        return None;
    }
    let mut planes = Vec::with_capacity(k - 1);
    let mut children = Vec::with_capacity(k);
    let mut at = lo;
    for j in 0..k {
        let w = n / k + usize::from(j < n % k);
        let mut c = b;
        c[axis] = [at, at + w];
        children.push(split(c, rest, min, leaves)?);
        at += w;
        if j + 1 < k {
            planes.push(at);
        }
    }
    Some(Node::Cut {
        axis,
        planes,
        children,
    })
}

fn order(n: &Node, view: &View, out: &mut Vec<usize>) {
    match n {
        Node::Leaf(i) => out.push(*i),
        Node::Cut {
            axis,
            planes,
            children,
        } => {
            let k = children.len();
            let first = match view {
                View::Eye(e) => planes.iter().filter(|&&p| e[*axis] >= p as f64).count(),
                View::Direction(d) if d[*axis] < 0.0 => k - 1,
                View::Direction(_) => 0,
            };
            order(&children[first], view, out);
            for c in &children[first + 1..] {
                order(c, view, out);
            }
            for c in children[..first].iter().rev() {
                order(c, view, out);
            }
        }
    }
}

/// The factors of `n` for compositing rounds of at most `k` images each (radix-k, Peterka et
/// al. 2009): `n`'s prime factors, the smallest first, each merged into the previous round
/// while the product stays within `k`. `k = 2` with `n` a power of two is binary swap;
/// `k >= n` is a single round, direct send.
pub fn radix_factors(n: usize, k: usize) -> Vec<usize> {
    let mut primes = Vec::new();
    let (mut m, mut p) = (n.max(1), 2);
    while m > 1 {
        if p * p > m {
            primes.push(m);
            break;
        }
        if m % p == 0 {
            primes.push(p);
            m /= p;
        } else {
            p += 1;
        }
    }
    let mut out: Vec<usize> = Vec::new();
    for q in primes {
        match out.last_mut() {
            Some(last) if *last * q <= k.max(2) => *last *= q,
            _ => out.push(q),
        }
    }
    if out.is_empty() {
        out.push(1);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Orbit;

    #[test]
    fn trees_cover_the_volume_once() {
        for factors in [
            vec![1],
            vec![2],
            vec![3],
            vec![2, 2],
            vec![3, 2],
            vec![5],
            vec![2, 2, 2],
        ] {
            let t = KdTree::new([41, 30, 17], &factors, 4).unwrap();
            let n: usize = factors.iter().product();
            assert_eq!(t.boxes().len(), n);
            let cells: usize = t
                .boxes()
                .iter()
                .map(|b| b.iter().map(|[lo, hi]| hi - lo).product::<usize>())
                .sum();
            assert_eq!(cells, 40 * 29 * 16, "{factors:?}");
        }
        assert!(KdTree::new([9, 9, 9], &[5], 2).is_err());
    }

    #[test]
    fn the_visibility_order_is_a_permutation_with_the_eyes_brick_first() {
        let g = Geometry::new([64, 48, 40], [1.0, 1.0, 1.5]);
        let t = KdTree::new(g.dims, &[3, 2], 4).unwrap();
        for az in [0.0, 70.0, 160.0, 250.0] {
            for perspective in [Some(30.0), None] {
                let orbit = Orbit {
                    azimuth: az,
                    perspective,
                    ..Orbit::default()
                };
                let cam = Camera::orbit(&g, &orbit);
                let mut o = t.visibility_order(&g, &cam);
                o.sort_unstable();
                assert_eq!(o, (0..6).collect::<Vec<_>>());
            }
        }
        // An eye inside brick b sees b first.
        let mut cam = Camera::orbit(&g, &Orbit::default());
        cam.eye = [5.0, 40.0, 5.0];
        let first = t.visibility_order(&g, &cam)[0];
        let b = t.boxes()[first];
        let e = RaySpace::new(&g).to_index(cam.eye);
        assert!((0..3).all(|a| e[a] >= b[a][0] as f64 && e[a] <= b[a][1] as f64));
    }

    #[test]
    fn radix_factors_multiply_to_n() {
        assert_eq!(radix_factors(8, 2), vec![2, 2, 2]);
        assert_eq!(radix_factors(8, 4), vec![4, 2]);
        assert_eq!(radix_factors(12, 4), vec![4, 3]);
        assert_eq!(radix_factors(7, 4), vec![7]);
        assert_eq!(radix_factors(6, 64), vec![6]);
        assert_eq!(radix_factors(1, 4), vec![1]);
        for n in 1..100 {
            assert_eq!(radix_factors(n, 4).iter().product::<usize>(), n);
        }
    }
}
