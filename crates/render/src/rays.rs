//! A bundle's rays, set up together: the primary ray of each pixel (`RayGen`), its index ray
//! clipped to the kept box and half-spaces (`RaySpace`) and its shading vectors (`ShadeFrame`),
//! for all the bundle's pixels at once, as arrays. Every ray gets exactly the operations the
//! one-ray functions do (they are the same inlined, branch-free functions), but over arrays the
//! compiler turns the f64 divisions and square roots into vector ones: done one ray at a time
//! they cost a fifth of an opaque frame.

use crate::camera::RayGen;
use crate::shade::ShadeFrame;
use crate::walk::{IndexRay, RaySpace, lattice, plane_span, span_in};

/// The edge of the ray bundles (tiles) that walk together: 8x8, the VGE's.
pub(crate) const BUNDLE: usize = 8;

/// The most rays in a bundle.
pub(crate) const MAX_RAYS: usize = BUNDLE * BUNDLE;

/// Array length: room past the last ray for a packet-wide load starting at any packet of a
/// bundle (the entries past `n` hold empty rays).
const LEN: usize = MAX_RAYS + 16;

/// The rays of one bundle, one entry per ray in pixel order (row by row), as arrays.
pub(crate) struct BundleRays {
    /// Rays held.
    pub n: usize,
    /// World distance between samples (the same for every ray).
    pub step: f32,
    /// `IndexRay::origin`, per axis.
    pub o: [[f32; LEN]; 3],
    /// `IndexRay::dir`, per axis.
    pub d: [[f32; LEN]; 3],
    /// `IndexRay::offset`.
    pub offset: [f32; LEN],
    /// `IndexRay::inv_linf`.
    pub inv_linf: [f32; LEN],
    /// `IndexRay::leap_scale`.
    pub leap_scale: [f32; LEN],
    /// `IndexRay::k_first`.
    pub k_first: [u32; LEN],
    /// `IndexRay::k_last`.
    pub k_last: [u32; LEN],
    /// `ShadeRay::l` and `ShadeRay::h`, per axis.
    pub l: [[f32; LEN]; 3],
    pub h: [[f32; LEN]; 3],
    /// The unit world direction, per axis.
    world: [[f64; LEN]; 3],
    /// `IndexRay::shift` (the same for every ray).
    pub shift: [f32; 3],
    /// `IndexRay::tail`, as 0 or 1.
    pub tail: [u32; LEN],
    /// The opacity at which each ray terminates: none until the tile sets the frame's, then as
    /// [`BundleRays::behind`] sets it.
    pub ert: [f32; LEN],
    /// The transmittance in front of each ray (1, or as [`BundleRays::behind`] sets it).
    pub t_in: [f32; LEN],
}

/// Per-ray inputs and intermediates, f64 arrays of a bundle.
type Lane64 = [f64; MAX_RAYS];

impl BundleRays {
    /// The rays of the pixels `x0..x1` x `y0..y1` (at most [`BUNDLE`] on
    /// each side), samples `step` apart, each with its lattice offset from `offset(x, y)`.
    // The loops index a dozen parallel arrays by ray; iterators over all of them would hide
    // the plain counted loops that vectorize.
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    pub fn new(
        camera: &RayGen,
        space: &RaySpace,
        shade: &ShadeFrame,
        (x0, x1): (usize, usize),
        (y0, y1): (usize, usize),
        step: f64,
        offset: impl Fn(usize, usize) -> f64,
    ) -> BundleRays {
        let n = ((x1 - x0) * (y1 - y0)).min(MAX_RAYS);
        let zero = [0f64; MAX_RAYS];
        // The loops below run over all MAX_RAYS entries (a constant trip count, no bounds
        // checks: they vectorize); the entries past `n` repeat the first pixel and are dropped.
        let (mut px, mut py, mut off) = ([x0 as f64; MAX_RAYS], [y0 as f64; MAX_RAYS], zero);
        let mut i = 0;
        for y in y0..y1 {
            for x in x0..x1 {
                if i < n {
                    (px[i], py[i], off[i]) = (x as f64, y as f64, offset(x, y));
                }
                i += 1;
            }
        }
        // Primary rays and their spans in the box: vectorizable.
        let (mut o, mut d): ([Lane64; 3], [Lane64; 3]) = ([zero; 3], [zero; 3]);
        let (mut oi, mut di): ([Lane64; 3], [Lane64; 3]) = ([zero; 3], [zero; 3]);
        let (mut t0, mut t1) = (zero, zero);
        for i in 0..MAX_RAYS {
            let (wo, wd) = camera.ray_at(px[i], py[i]);
            let (io, id) = (space.to_index(wo), space.dir_to_index(wd));
            (t0[i], t1[i]) = space.box_span(io, id);
            for a in 0..3 {
                (o[a][i], d[a][i], oi[a][i], di[a][i]) = (wo[a], wd[a], io[a], id[a]);
            }
        }
        // The half-spaces, in order, each over every ray.
        for p in &space.planes {
            for i in 0..MAX_RAYS {
                let (wo, wd) = ([o[0][i], o[1][i], o[2][i]], [d[0][i], d[1][i], d[2][i]]);
                (t0[i], t1[i]) = plane_span(p, wo, wd, t0[i], t1[i]);
            }
        }
        let mut r = BundleRays {
            n,
            step: step as f32,
            o: [[0.0; LEN]; 3],
            d: [[0.0; LEN]; 3],
            offset: [0.0; LEN],
            inv_linf: [0.0; LEN],
            leap_scale: [0.0; LEN],
            k_first: [1; LEN],
            k_last: [0; LEN],
            l: [[0.0; LEN]; 3],
            h: [[0.0; LEN]; 3],
            world: [[0.0; LEN]; 3],
            shift: [0.0; 3],
            tail: [0; LEN],
            ert: [f32::INFINITY; LEN],
            t_in: [1.0; LEN],
        };
        // The lattices: vectorizable.
        for i in 0..MAX_RAYS {
            let io = [oi[0][i], oi[1][i], oi[2][i]];
            let id = [di[0][i], di[1][i], di[2][i]];
            let ray = lattice(io, id, t0[i], t1[i], step, off[i]);
            for a in 0..3 {
                r.o[a][i] = ray.origin[a];
                r.d[a][i] = ray.dir[a];
            }
            r.offset[i] = ray.offset;
            r.inv_linf[i] = ray.inv_linf;
            r.leap_scale[i] = ray.leap_scale;
            r.k_first[i] = ray.k_first;
            r.k_last[i] = ray.k_last;
        }
        if space.seams.is_some() {
            r.seams(space, (&oi, &di), &t1, (&o, &d), &off, step);
        }
        // The shading vectors: vectorizable.
        let light = shade.light_dir();
        for i in 0..MAX_RAYS {
            let wd = [d[0][i], d[1][i], d[2][i]];
            let sr = shade.ray_lit(light, wd);
            for a in 0..3 {
                r.l[a][i] = sr.l[a];
                r.h[a][i] = sr.h[a];
                r.world[a][i] = wd[a];
            }
        }
        // The entries past the last ray are empty.
        r.k_first[n..].fill(1);
        r.k_last[n..].fill(0);
        r
    }

    /// A brick's rays: a lattice point on a seam belongs to the brick the ray enters there, so
    /// a ray that leaves through a seam does not keep a last point that lies on it; with
    /// `Seams::tail` it walks on to the next point of the whole ray (in the next brick, within
    /// the ghost layers), which closes its last interval.
    #[inline(never)]
    fn seams(
        &mut self,
        space: &RaySpace,
        (oi, di): (&[Lane64; 3], &[Lane64; 3]),
        t1: &Lane64,
        (o, d): (&[Lane64; 3], &[Lane64; 3]),
        off: &Lane64,
        step: f64,
    ) {
        let seams = space.seams.as_ref().expect("a brick's seams");
        self.shift = seams.shift.map(|x| x as f32);
        for i in 0..self.n {
            let io = [oi[0][i], oi[1][i], oi[2][i]];
            let id = [di[0][i], di[1][i], di[2][i]];
            let (mut w0, mut w1) = span_in(seams.lo, seams.hi, io, id);
            for p in &space.planes {
                let (wo, wd) = ([o[0][i], o[1][i], o[2][i]], [d[0][i], d[1][i], d[2][i]]);
                (w0, w1) = plane_span(p, wo, wd, w0, w1);
            }
            let (kf, kl) = (self.k_first[i], self.k_last[i]);
            if kf > kl || t1[i] >= w1 {
                continue;
            }
            // Leaves through a seam: a last point exactly on it is the next brick's.
            let q = (t1[i] - off[i]) / step;
            let kl = if q == q.floor() && kl > 0 { kl - 1 } else { kl };
            let whole_last = ((w1 - off[i]) / step).floor();
            if kl < kf {
                (self.k_first[i], self.k_last[i]) = (1, 0);
            } else if seams.tail && ((kl + 1) as f64) <= whole_last {
                (self.k_last[i], self.tail[i]) = (kl + 1, 1);
            } else {
                self.k_last[i] = kl;
            }
        }
    }

    /// The rays of pixels `x0..x1` x `y0..y1` (as given to [`BundleRays::new`]) behind other
    /// bricks, `front(x, y)` the transmittance they leave: the whole ray, whose front part
    /// composited opacity `1 - t_in`, terminates here once its opacity in this brick reaches
    /// `1 - (1 - ert) / t_in` (the whole ray's `ert`), and a ray whose front already reached
    /// `ert` is not walked (the single walk stopped in front). Nothing changes where `t_in` is 1.
    pub fn behind(
        &mut self,
        front: impl Fn(usize, usize) -> f32,
        (x0, x1): (usize, usize),
        (y0, _): (usize, usize),
    ) {
        let w = x1 - x0;
        for i in 0..self.n {
            let t = front(x0 + i % w, y0 + i / w);
            if t >= 1.0 {
                continue;
            }
            let e = self.ert[i];
            self.t_in[i] = t;
            if 1.0 - t >= e || t <= 0.0 {
                (self.k_first[i], self.k_last[i]) = (1, 0);
            } else if e.is_finite() {
                self.ert[i] = 1.0 - (1.0 - e) / t;
            }
        }
    }

    /// Ray `i` (below `n`) as an index ray, with its unit world direction.
    #[inline(always)]
    pub fn ray(&self, i: usize) -> (IndexRay, [f64; 3]) {
        let ray = IndexRay {
            origin: [self.o[0][i], self.o[1][i], self.o[2][i]],
            dir: [self.d[0][i], self.d[1][i], self.d[2][i]],
            step: self.step,
            offset: self.offset[i],
            k_first: self.k_first[i],
            k_last: self.k_last[i],
            inv_linf: self.inv_linf[i],
            leap_scale: self.leap_scale[i],
            shift: self.shift,
            tail: self.tail[i] != 0,
        };
        (ray, [self.world[0][i], self.world[1][i], self.world[2][i]])
    }

    /// The rays that enter the volume.
    pub fn hits(&self) -> u64 {
        (0..self.n)
            .filter(|&i| self.k_first[i] <= self.k_last[i])
            .count() as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{Camera, Orbit, bounds};
    use crate::shade::Shading;
    use crate::walk::ClipPlane;
    use vge_volume::Geometry;

    /// The bundle's rays equal the one-ray functions' bit for bit, for both projections, a crop
    /// box and clip planes (one of them parallel to some rays), with and without jitter.
    #[test]
    fn bundle_rays_equal_the_one_ray_functions() {
        let g = Geometry::new([40, 30, 20], [0.9, 1.1, 1.7]);
        for (perspective, planes) in [(Some(30.0), false), (None, true), (Some(60.0), true)] {
            let orbit = Orbit {
                azimuth: 33.0,
                elevation: 21.0,
                zoom: 1.4,
                perspective,
                ..Orbit::default()
            };
            let camera = Camera::orbit(&g, &orbit).rays(37, 19);
            let mut space = RaySpace::new(&g);
            space.lo = [3.0, 2.5, 0.0];
            space.hi = [30.0, 29.0, 15.5];
            if planes {
                let c = bounds(&g).0;
                space.planes = vec![
                    ClipPlane {
                        point: c,
                        normal: [0.3, -0.5, 0.8],
                    },
                    ClipPlane {
                        point: c,
                        normal: camera.fwd.map(|x| -x),
                    },
                    ClipPlane {
                        point: [c[0] + 2.0, c[1], c[2]],
                        normal: [1.0, 0.0, 0.0],
                    },
                ];
            }
            let shade = ShadeFrame::new(Shading::default(), &g, (0.0, 255.0));
            for jitter in [false, true] {
                let offset = |x: usize, y: usize| {
                    if jitter {
                        ((x * 7 + y * 13) % 10) as f64 / 10.0 * 0.5
                    } else {
                        0.0
                    }
                };
                for (x0, y0) in [(0, 0), (32, 8), (16, 16)] {
                    let (x1, y1) = ((x0 + 8).min(37), (y0 + 8).min(19));
                    let b =
                        BundleRays::new(&camera, &space, &shade, (x0, x1), (y0, y1), 0.5, offset);
                    assert_eq!(b.n, (x1 - x0) * (y1 - y0));
                    let mut i = 0;
                    for y in y0..y1 {
                        for x in x0..x1 {
                            let (o, d) = camera.ray(x, y);
                            let want = space.ray(o, d, 0.5, offset(x, y));
                            let (got, gd) = b.ray(i);
                            assert_eq!(got, want, "ray {i} at ({x}, {y})");
                            assert_eq!(gd, d);
                            let sr = shade.ray(d);
                            let l = [b.l[0][i], b.l[1][i], b.l[2][i]];
                            let h = [b.h[0][i], b.h[1][i], b.h[2][i]];
                            assert_eq!((l, h), (sr.l, sr.h));
                            i += 1;
                        }
                    }
                    assert!(
                        b.k_first[b.n..]
                            .iter()
                            .zip(&b.k_last[b.n..])
                            .all(|(f, l)| f > l)
                    );
                }
            }
        }
    }
}
