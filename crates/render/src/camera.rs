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

// The view by an axis or, in LPS, by the patient's side the eye is on (or its initial).
crate::name_table!(AxisView, "view", [
    PosX => "+x" | "x" | "left" | "l",
    NegX => "-x" | "right" | "r",
    PosY => "+y" | "y" | "posterior" | "p",
    NegY => "-y" | "anterior" | "a",
    PosZ => "+z" | "z" | "superior" | "s",
    NegZ => "-z" | "inferior" | "i",
]);

/// A world axis as the camera's up: the axis an orbit turns about, and the one the picture
/// keeps pointing up.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Up {
    /// +x.
    PosX,
    /// -x.
    NegX,
    /// +y.
    PosY,
    /// -y.
    NegY,
    /// +z (the default).
    #[default]
    PosZ,
    /// -z.
    NegZ,
}

crate::name_table!(Up, "up", [
    PosX => "+x" | "x",
    NegX => "-x",
    PosY => "+y" | "y",
    NegY => "-y",
    PosZ => "+z" | "z",
    NegZ => "-z",
]);

impl Up {
    /// The orbit's frame as signed world axes `(axis, sign)`: the side (where a positive azimuth
    /// moves the eye), the look direction at azimuth 0, and up; side = look × up. For +z: +x,
    /// +y, +z (azimuth 0 looks along +y).
    fn frame(self) -> [(usize, f64); 3] {
        match self {
            Up::PosZ => [(0, 1.0), (1, 1.0), (2, 1.0)],
            Up::NegZ => [(0, -1.0), (1, 1.0), (2, -1.0)],
            Up::PosY => [(0, 1.0), (2, -1.0), (1, 1.0)],
            Up::NegY => [(0, 1.0), (2, 1.0), (1, -1.0)],
            Up::PosX => [(2, -1.0), (1, 1.0), (0, 1.0)],
            Up::NegX => [(2, 1.0), (1, 1.0), (0, -1.0)],
        }
    }

    /// The unit vector.
    pub fn vector(self) -> [f64; 3] {
        let (a, sign) = self.frame()[2];
        let mut v = [0.0; 3];
        v[a] = sign;
        v
    }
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
    // A one-voxel-thin axis is a slab one voxel thick (stored twice, see grid/build.rs).
    let hi = g.dims.map(|n| (n.max(2) - 1) as f64);
    let centre = g.index_to_world([hi[0] / 2.0, hi[1] / 2.0, hi[2] / 2.0]);
    let corner = g.index_to_world(hi);
    let origin = g.index_to_world([0.0; 3]);
    (
        centre,
        (dot(sub(corner, origin), sub(corner, origin))).sqrt() / 2.0,
    )
}

/// The largest orbit zoom flags and sessions take (the eye then sits a thousandth of the
/// framing distance away; beyond, it meets the focal point in floating point).
pub const MAX_ZOOM: f64 = 1000.0;

/// The perspective view angles, in degrees, a camera takes (flags, scene files, sessions).
pub const FOV_DEGREES: std::ops::RangeInclusive<f64> = 1.0..=170.0;

/// A camera that cannot make a picture; the message names the field as scene files do.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum CameraError {
    /// A coordinate is NaN or infinite.
    #[error("{0} must be finite numbers")]
    NotFinite(&'static str),
    /// The eye is at the point looked at: no view direction.
    #[error("the eye is at the focal point: there is no direction to look in")]
    EyeAtTarget,
    /// The up vector is zero or along the view direction.
    #[error("up is zero or along the view direction: no picture can keep it up")]
    UpAlongView,
    /// The perspective angle is outside [`FOV_DEGREES`].
    #[error("the view angle {0} must be {lo}..={hi} degrees", lo = FOV_DEGREES.start(), hi = FOV_DEGREES.end())]
    Fov(f64),
    /// The parallel half height is not positive and finite.
    #[error("the parallel scale {0} must be a positive number")]
    HalfHeight(f64),
}

impl Camera {
    /// Checks that the camera makes a picture: finite eye, target and up, an eye away from the
    /// target, an up off the view direction, a view angle of 1..=170 degrees or a positive
    /// parallel scale. The CLI's flags, scene files and sessions all pass through it.
    pub fn validate(&self) -> Result<(), CameraError> {
        for (name, v) in [
            ("eye", self.eye),
            ("focal point", self.target),
            ("up", self.up),
        ] {
            if !v.iter().all(|x| x.is_finite()) {
                return Err(CameraError::NotFinite(name));
            }
        }
        let d = sub(self.target, self.eye);
        let len = dot(d, d).sqrt();
        let scale_of = dot(self.eye, self.eye)
            .max(dot(self.target, self.target))
            .sqrt();
        if !(len.is_finite() && len > 1e-9 * scale_of.max(1.0)) {
            return Err(CameraError::EyeAtTarget);
        }
        let up_len = dot(self.up, self.up).sqrt();
        let c = cross(scale(d, 1.0 / len), self.up);
        if !(up_len > 0.0 && dot(c, c).sqrt() > 1e-6 * up_len) {
            return Err(CameraError::UpAlongView);
        }
        match self.projection {
            Projection::Perspective { fov_deg } if !FOV_DEGREES.contains(&fov_deg) => {
                Err(CameraError::Fov(fov_deg))
            }
            Projection::Parallel { half_height }
                if !(half_height.is_finite() && half_height > 0.0) =>
            {
                Err(CameraError::HalfHeight(half_height))
            }
            _ => Ok(()),
        }
    }

    /// A camera orbiting the volume centre about world +z, far enough to frame its bounding
    /// sphere at zoom 1.
    pub fn orbit(g: &Geometry, o: &Orbit) -> Camera {
        Self::orbit_about(g, o, Up::PosZ)
    }

    /// A camera orbiting the volume centre about the world axis `up`, which the picture keeps
    /// pointing up: the azimuth turns about it, the elevation tilts towards it. For +z,
    /// azimuth 0 looks along +y and a positive azimuth moves the eye towards +x (`Up::frame`
    /// gives the other axes' frames).
    pub fn orbit_about(g: &Geometry, o: &Orbit, up: Up) -> Camera {
        let (centre, radius) = bounds(g);
        let (az, el) = (o.azimuth.to_radians(), o.elevation.to_radians());
        // In the orbit's frame (side, look, up) the +z formula; then to world axes by a signed
        // permutation, exact (the +z frame is the identity).
        let local_back = [az.sin() * el.cos(), -az.cos() * el.cos(), el.sin()];
        let local_up = if el.cos().abs() < 1e-9 {
            [0.0, 1.0, 0.0]
        } else {
            [0.0, 0.0, 1.0]
        };
        let to_world = |l: [f64; 3]| {
            let mut w = [0.0; 3];
            for ((a, sign), v) in up.frame().into_iter().zip(l) {
                w[a] = if sign > 0.0 { v } else { -v };
            }
            w
        };
        Self::looking(centre, to_world(local_back), to_world(local_up), radius, o)
    }

    /// This camera with `up` as its up direction, or `None` when `up` is along the view
    /// direction (no picture can keep it up).
    pub fn with_up(self, up: [f64; 3]) -> Option<Camera> {
        let fwd = normalize(sub(self.target, self.eye));
        let c = cross(fwd, normalize(up));
        (dot(c, c) > 1e-12).then_some(Camera { up, ..self })
    }

    /// This camera rolled by `degrees` about its view direction: the picture turns
    /// counter-clockwise by that angle (the world's up then points up and to the left).
    pub fn rolled(self, degrees: f64) -> Camera {
        if degrees == 0.0 {
            return self;
        }
        let fwd = normalize(sub(self.target, self.eye));
        let right = normalize(cross(fwd, self.up));
        let up = cross(right, fwd);
        let (s, c) = degrees.to_radians().sin_cos();
        // Rodrigues about fwd, for up ⟂ fwd: up cos + (fwd × up) sin, and fwd × up = right.
        let up = add(scale(up, c), scale(right, s));
        Camera { up, ..self }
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

    /// Where world point `p` lies in the image: the (fractional) pixel coordinates `(x, y)`
    /// whose ray ([`RayGen::ray`], between pixel centres) passes through it; `None` when it is
    /// not in front of the eye (perspective).
    pub fn project(&self, p: [f64; 3]) -> Option<(f64, f64)> {
        let v = sub(p, self.eye);
        let z = dot(v, self.fwd);
        let (mut a, mut b) = (dot(v, self.right), dot(v, self.up));
        if !self.parallel {
            if z <= 0.0 {
                return None;
            }
            (a, b) = (a / z, b / z);
        }
        let (sx, sy) = (a / self.half, b / self.half);
        let x = (sx / self.aspect + 1.0) * self.width as f64 / 2.0 - 0.5;
        let y = (1.0 - sy) * self.height as f64 / 2.0 - 0.5;
        Some((x, y))
    }
}

#[cfg(test)]
mod tests {

    #[test]
    fn validation_refuses_cameras_that_make_no_picture() {
        let ok = Camera {
            eye: [0.0, -10.0, 0.0],
            target: [0.0; 3],
            up: [0.0, 0.0, 1.0],
            projection: Projection::Perspective { fov_deg: 30.0 },
        };
        assert_eq!(ok.validate(), Ok(()));
        let bad = |c: Camera| c.validate().unwrap_err();
        assert_eq!(
            bad(Camera {
                eye: [0.0; 3],
                ..ok
            }),
            CameraError::EyeAtTarget
        );
        let far = [1e300, 0.0, 0.0];
        assert_eq!(
            bad(Camera {
                eye: far,
                target: far,
                ..ok
            }),
            CameraError::EyeAtTarget
        );
        assert_eq!(
            bad(Camera {
                up: [0.0, 2.0, 0.0],
                ..ok
            }),
            CameraError::UpAlongView
        );
        assert_eq!(bad(Camera { up: [0.0; 3], ..ok }), CameraError::UpAlongView);
        let nan = [f64::NAN, 0.0, 0.0];
        assert_eq!(
            bad(Camera { eye: nan, ..ok }),
            CameraError::NotFinite("eye")
        );
        assert_eq!(
            bad(Camera { target: nan, ..ok }),
            CameraError::NotFinite("focal point")
        );
        let fov = |f| Projection::Perspective { fov_deg: f };
        assert!(matches!(
            bad(Camera {
                projection: fov(f64::INFINITY),
                ..ok
            }),
            CameraError::Fov(_)
        ));
        assert!(matches!(
            bad(Camera {
                projection: fov(0.0),
                ..ok
            }),
            CameraError::Fov(_)
        ));
        let par = |h| Projection::Parallel { half_height: h };
        assert!(matches!(
            bad(Camera {
                projection: par(-1.0),
                ..ok
            }),
            CameraError::HalfHeight(_)
        ));
        assert_eq!(
            Camera {
                projection: par(5.0),
                ..ok
            }
            .validate(),
            Ok(())
        );
    }

    /// The picture's right and up of a camera.
    fn image_axes(c: &Camera) -> ([f64; 3], [f64; 3]) {
        let fwd = normalize(sub(c.target, c.eye));
        let right = normalize(cross(fwd, c.up));
        (right, cross(right, fwd))
    }

    #[test]
    fn views_and_up_axes_parse_by_axis_side_or_initial_and_errors_list_them() {
        for (s, want) in [
            ("+x", AxisView::PosX),
            ("x", AxisView::PosX),
            ("left", AxisView::PosX),
            ("L", AxisView::PosX),
            ("right", AxisView::NegX),
            ("Posterior", AxisView::PosY),
            ("-y", AxisView::NegY),
            ("anterior", AxisView::NegY),
            ("A", AxisView::NegY),
            ("superior", AxisView::PosZ),
            ("-z", AxisView::NegZ),
            ("i", AxisView::NegZ),
        ] {
            assert_eq!(s.parse::<AxisView>(), Ok(want), "{s}");
        }
        for (s, want) in [
            ("+z", Up::PosZ),
            ("z", Up::PosZ),
            ("-Z", Up::NegZ),
            ("y", Up::PosY),
        ] {
            assert_eq!(s.parse::<Up>(), Ok(want), "{s}");
        }
        assert_eq!(Up::NegZ.to_string(), "-z");
        assert!("left".parse::<Up>().is_err() && "front".parse::<AxisView>().is_err());
        assert_eq!(
            "q".parse::<Up>().unwrap_err().to_string(),
            "up 'q' is not one of +x, -x, +y, -y, +z, -z (or x, y, z)"
        );
        let e = "front".parse::<AxisView>().unwrap_err().to_string();
        assert!(
            e.starts_with("view 'front' is not one of +x, -x, +y, -y, +z, -z (or x, left, l, ")
                && e.contains("anterior"),
            "{e}"
        );
    }

    #[test]
    fn every_up_axis_stays_up_and_the_default_is_unchanged() {
        let g = Geometry::new([30, 20, 10], [1.0, 1.5, 2.0]);
        for (az, el) in [(0.0, 0.0), (37.0, 15.0), (-120.0, -40.0), (10.0, 90.0)] {
            let o = Orbit {
                azimuth: az,
                elevation: el,
                ..Orbit::default()
            };
            assert_eq!(Camera::orbit_about(&g, &o, Up::PosZ), Camera::orbit(&g, &o));
            for &up in Up::ALL {
                let name = up.name();
                let c = Camera::orbit_about(&g, &o, up);
                let (_, pic_up) = image_axes(&c);
                let u = up.vector();
                if el < 89.0 {
                    assert!(dot(pic_up, u) > 0.5, "{name} at {az},{el}: {pic_up:?}");
                }
                // The elevation tilts the eye towards up.
                let back = normalize(sub(c.eye, c.target));
                assert!(
                    (dot(back, u) - el.to_radians().sin()).abs() < 1e-9,
                    "{name}"
                );
            }
        }
        // Azimuth 0 looks along the frame's look axis; +90 moves the eye to the side axis.
        let c = Camera::orbit_about(&g, &Orbit::default(), Up::PosY);
        let back = normalize(sub(c.eye, c.target));
        assert!(
            (back[2] - 1.0).abs() < 1e-12,
            "+y: azimuth 0 looks along -z: {back:?}"
        );
    }

    #[test]
    fn a_positive_roll_turns_the_picture_counter_clockwise() {
        let g = Geometry::new([30, 20, 10], [1.0; 3]);
        let c = Camera::orbit(&g, &Orbit::default());
        assert_eq!(c.rolled(0.0), c);
        let (right, _) = image_axes(&c.rolled(90.0));
        // World +z, up before, now points to the picture's left.
        assert!(
            (dot(right, [0.0, 0.0, 1.0]) + 1.0).abs() < 1e-9,
            "{right:?}"
        );
        let (_, up) = image_axes(&c.rolled(180.0));
        assert!((up[2] + 1.0).abs() < 1e-9);
    }

    #[test]
    fn an_up_along_the_view_is_refused() {
        let g = Geometry::new([30, 20, 10], [1.0; 3]);
        let c = Camera::axis(&g, AxisView::PosZ, &Orbit::default());
        assert!(c.with_up([0.0, 0.0, 1.0]).is_none());
        assert_eq!(c.with_up([1.0, 0.0, 0.0]).unwrap().up, [1.0, 0.0, 0.0]);
    }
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
