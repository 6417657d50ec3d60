//! The camera: perspective or parallel projection, orbiting the volume centre or placed
//! explicitly (as the peers' scene files do), and the primary ray of each pixel.

use vge_volume::Geometry;

/// How the image plane maps to rays.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    /// Rays from the eye; `fov_deg` is the vertical field of view.
    Perspective {
        /// Vertical field of view in degrees.
        fov_deg: f64,
    },
    /// Parallel rays; `half_height` is half the image height in world units.
    Parallel {
        /// Half the image height in world units.
        half_height: f64,
    },
}

/// A camera in world space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Eye position (for parallel projection, the centre of the image plane).
    pub eye: [f64; 3],
    /// The point looked at.
    pub target: [f64; 3],
    /// Up direction (need not be orthogonal to the view direction).
    pub up: [f64; 3],
    /// The projection.
    pub projection: Projection,
}

/// An axis view: the camera on that world axis, looking at the centre.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AxisView {
    /// From +x.
    PosX,
    /// From -x.
    NegX,
    /// From +y.
    PosY,
    /// From -y (anterior, in LPS).
    NegY,
    /// From +z (superior).
    PosZ,
    /// From -z.
    NegZ,
}

/// Where the camera is relative to the volume.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Orbit {
    /// Degrees around the world z axis, 0 = looking along +y (from the anterior side in LPS).
    pub azimuth: f64,
    /// Degrees above the horizontal plane.
    pub elevation: f64,
    /// Magnification: 1 frames the whole volume; 2 is twice as close.
    pub zoom: f64,
    /// Shift of the target in the image plane, in fractions of the image height (x right, y up).
    pub pan: [f64; 2],
    /// Perspective (with this field of view in degrees) or parallel.
    pub perspective: Option<f64>,
}

impl Default for Orbit {
    fn default() -> Self {
        Orbit {
            azimuth: 0.0,
            elevation: 0.0,
            zoom: 1.0,
            pan: [0.0, 0.0],
            perspective: Some(30.0),
        }
    }
}

#[inline(always)]
pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
#[inline(always)]
pub(crate) fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
#[inline(always)]
pub(crate) fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}
#[inline(always)]
pub(crate) fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
#[inline(always)]
pub(crate) fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
#[inline(always)]
pub(crate) fn normalize(a: [f64; 3]) -> [f64; 3] {
    let l = dot(a, a).sqrt();
    // Both sides computed, one kept: loops over rays vectorize.
    let b = scale(a, 1.0 / l);
    if l > 0.0 { b } else { a }
}

/// The world-space centre and bounding radius of a grid's voxel centres.
pub fn bounds(g: &Geometry) -> ([f64; 3], f64) {
    // A one-voxel-thin axis is a slab one voxel thick (stored twice, see grid.rs).
    let hi = g.dims.map(|n| (n.max(2) - 1) as f64);
    let centre = g.index_to_world([hi[0] / 2.0, hi[1] / 2.0, hi[2] / 2.0]);
    let corner = g.index_to_world(hi);
    let origin = g.index_to_world([0.0; 3]);
    (
        centre,
        (dot(sub(corner, origin), sub(corner, origin))).sqrt() / 2.0,
    )
}

impl Camera {
    /// A camera orbiting the volume centre, far enough to frame its bounding sphere at zoom 1.
    pub fn orbit(g: &Geometry, o: &Orbit) -> Camera {
        let (centre, radius) = bounds(g);
        let (az, el) = (o.azimuth.to_radians(), o.elevation.to_radians());
        // Azimuth 0 looks along +y; positive azimuth moves the eye towards +x.
        let back = [az.sin() * el.cos(), -az.cos() * el.cos(), el.sin()];
        let up = if el.cos().abs() < 1e-9 {
            [0.0, 1.0, 0.0]
        } else {
            [0.0, 0.0, 1.0]
        };
        Self::looking(centre, back, up, radius, o)
    }

    /// A camera on a world axis looking at the volume centre.
    pub fn axis(g: &Geometry, view: AxisView, o: &Orbit) -> Camera {
        let (centre, radius) = bounds(g);
        let (back, up) = match view {
            AxisView::PosX => ([1.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
            AxisView::NegX => ([-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
            AxisView::PosY => ([0.0, 1.0, 0.0], [0.0, 0.0, 1.0]),
            AxisView::NegY => ([0.0, -1.0, 0.0], [0.0, 0.0, 1.0]),
            AxisView::PosZ => ([0.0, 0.0, 1.0], [0.0, -1.0, 0.0]),
            AxisView::NegZ => ([0.0, 0.0, -1.0], [0.0, -1.0, 0.0]),
        };
        Self::looking(centre, back, up, radius, o)
    }

    /// For a volume one voxel thin along exactly one axis (a single slice), a camera looking
    /// at the slice face-on, along that axis's world direction: rows down the image for an axial
    /// (z-thin) slice, world +z up otherwise, as `--view +z`/`+x`/`+y` would show it. `None` for
    /// other volumes.
    pub fn face_on(g: &Geometry, o: &Orbit) -> Option<Camera> {
        let thin: Vec<usize> = (0..3).filter(|&a| g.dims[a] == 1).collect();
        let [a] = thin[..] else { return None };
        let axis = |c: usize| normalize([g.direction[0][c], g.direction[1][c], g.direction[2][c]]);
        let back = axis(a);
        let up = if a == 2 {
            scale(axis(1), -1.0)
        } else {
            [0.0, 0.0, 1.0]
        };
        // An in-plane axis along world z (a sagittal or coronal slice turned on its side).
        let up = if cross(back, up).iter().all(|x| x.abs() < 1e-9) {
            scale(axis(if a == 1 { 2 } else { 1 }), -1.0)
        } else {
            up
        };
        let (centre, radius) = bounds(g);
        Some(Self::looking(centre, back, up, radius, o))
    }

    fn looking(centre: [f64; 3], back: [f64; 3], up: [f64; 3], radius: f64, o: &Orbit) -> Camera {
        let zoom = o.zoom.max(1e-6);
        let (dist, projection) = match o.perspective {
            Some(fov) => {
                let half = (fov.clamp(1.0, 170.0) / 2.0).to_radians();
                (
                    radius / half.sin() / zoom,
                    Projection::Perspective { fov_deg: fov },
                )
            }
            None => (
                radius * 3.0,
                Projection::Parallel {
                    half_height: radius / zoom,
                },
            ),
        };
        // Pan moves the target in the image plane.
        let fwd = scale(back, -1.0);
        let right = normalize(cross(fwd, up));
        let true_up = cross(right, fwd);
        let h = match projection {
            Projection::Perspective { fov_deg } => dist * (fov_deg.to_radians() / 2.0).tan(),
            Projection::Parallel { half_height } => half_height,
        };
        let shift = add(
            scale(right, o.pan[0] * 2.0 * h),
            scale(true_up, o.pan[1] * 2.0 * h),
        );
        let target = add(centre, shift);
        Camera {
            eye: add(target, scale(back, dist)),
            target,
            up: true_up,
            projection,
        }
    }

    /// The ray generator for an image of `width` x `height` pixels.
    pub fn rays(&self, width: usize, height: usize) -> RayGen {
        let fwd = normalize(sub(self.target, self.eye));
        let right = normalize(cross(fwd, self.up));
        let up = cross(right, fwd);
        let aspect = width as f64 / height.max(1) as f64;
        let half = match self.projection {
            Projection::Perspective { fov_deg } => (fov_deg.to_radians() / 2.0).tan(),
            Projection::Parallel { half_height } => half_height,
        };
        RayGen {
            eye: self.eye,
            fwd,
            right,
            up,
            half,
            aspect,
            width,
            height,
            parallel: matches!(self.projection, Projection::Parallel { .. }),
        }
    }
}

/// Primary rays: origin and unit direction of every pixel, in world space.
#[derive(Clone, Copy, Debug)]
pub struct RayGen {
    eye: [f64; 3],
    /// Unit view direction.
    pub fwd: [f64; 3],
    right: [f64; 3],
    up: [f64; 3],
    half: f64,
    aspect: f64,
    width: usize,
    height: usize,
    parallel: bool,
}

impl RayGen {
    /// Origin and unit direction of the ray through the centre of pixel `(x, y)` (row 0 at the
    /// top).
    #[inline(always)]
    pub fn ray(&self, x: usize, y: usize) -> ([f64; 3], [f64; 3]) {
        self.ray_at(x as f64, y as f64)
    }

    /// [`RayGen::ray`] of the pixel in column `x`, row `y` (whole numbers), given as floats so
    /// that a loop over many rays vectorizes.
    #[inline(always)]
    pub(crate) fn ray_at(&self, x: f64, y: f64) -> ([f64; 3], [f64; 3]) {
        let sx = (2.0 * (x + 0.5) / self.width as f64 - 1.0) * self.aspect;
        let sy = 1.0 - 2.0 * (y + 0.5) / self.height as f64;
        if self.parallel {
            let o = add(
                self.eye,
                add(
                    scale(self.right, sx * self.half),
                    scale(self.up, sy * self.half),
                ),
            );
            (o, self.fwd)
        } else {
            let d = add(
                self.fwd,
                add(
                    scale(self.right, sx * self.half),
                    scale(self.up, sy * self.half),
                ),
            );
            (self.eye, normalize(d))
        }
    }

    /// True for parallel projection.
    pub fn is_parallel(&self) -> bool {
        self.parallel
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_orbit_looks_along_plus_y_at_the_centre() {
        let g = Geometry::new([256, 256, 128], [1.0; 3]);
        let c = Camera::orbit(&g, &Orbit::default());
        assert!((c.target[0] - 127.5).abs() < 1e-9 && (c.target[2] - 63.5).abs() < 1e-9);
        assert!(c.eye[1] < 0.0 && (c.eye[0] - 127.5).abs() < 1e-9);
        let r = c.rays(64, 64);
        let (_, d) = r.ray(32, 32);
        assert!(d[1] > 0.99);
        // Top rows look up, right columns look right (+x at azimuth 0).
        assert!(r.ray(32, 0).1[2] > 0.0);
        assert!(r.ray(63, 32).1[0] > 0.0);
    }

    #[test]
    fn azimuth_moves_the_eye_towards_plus_x() {
        let g = Geometry::new([10, 10, 10], [1.0; 3]);
        let c = Camera::orbit(
            &g,
            &Orbit {
                azimuth: 10.0,
                ..Orbit::default()
            },
        );
        assert!(c.eye[0] > 4.5);
    }

    #[test]
    fn parallel_rays_are_parallel_and_span_the_half_height() {
        let g = Geometry::new([11, 11, 11], [1.0; 3]);
        let c = Camera::axis(
            &g,
            AxisView::PosZ,
            &Orbit {
                perspective: None,
                ..Orbit::default()
            },
        );
        let r = c.rays(100, 50);
        let (o0, d0) = r.ray(0, 0);
        let (o1, d1) = r.ray(99, 49);
        assert_eq!(d0, d1);
        assert!((d0[2] + 1.0).abs() < 1e-12);
        let (_, radius) = bounds(&g);
        // Vertical extent: 49 of 50 pixel centres apart.
        let dy = dot(sub(o0, o1), c.up).abs();
        assert!((dy - 2.0 * radius * 49.0 / 50.0).abs() < 1e-9);
    }
}
