//! A frame's options from Python's keyword arguments, checked and resolved as `vge render`
//! resolves its flags (the same defaults, the same automatic window, the same cameras), so
//! the same options give the same image.

use pyo3::prelude::*;
use vge_render::{
    AccelAlone, AxisView, Blend, Camera, Encoder, FrameOptions, Orbit, Settings, ShadingOptions,
    Up, Window,
};
use vge_volume::Geometry;

use crate::error::value_error;

/// `elevation` when not given: degrees above the horizontal plane (the command line's).
const DEFAULT_ELEVATION: f64 = 15.0;

/// The options of `Renderer.render`, as given.
#[derive(Clone, Debug)]
pub struct Options {
    pub width: usize,
    pub height: usize,
    pub azimuth: Option<f64>,
    pub elevation: Option<f64>,
    pub zoom: f64,
    pub pan: Option<[f64; 2]>,
    pub view: Option<String>,
    pub up: Option<String>,
    pub roll: f64,
    pub projection: String,
    pub fov: f64,
    pub mode: Blend,
    pub iso: Option<f64>,
    pub window: Option<[f64; 2]>,
    pub colormap: String,
    pub accel: Option<String>,
    pub integrator: Option<String>,
    pub step: f64,
    pub ert: f32,
    pub refine_tolerance: f32,
    pub epsilon: f32,
    pub reference: bool,
    pub jitter: Option<u64>,
    pub shading: bool,
    pub light: Option<[f64; 3]>,
    pub shadows: bool,
    pub ao: bool,
    pub ao_radius: Option<f32>,
    pub ambient: Option<f32>,
    pub diffuse: Option<f32>,
    pub specular: Option<f32>,
    pub shininess: Option<f32>,
    pub background: [f32; 3],
    pub crop: Option<([f64; 3], [f64; 3])>,
    pub simd: String,
}

/// A name of one of the library's name tables (mode, accel, view, ...), or a `ValueError`
/// saying which names there are.
pub fn parse_name<T: std::str::FromStr<Err = vge_render::UnknownName>>(s: &str) -> PyResult<T> {
    s.parse::<T>().map_err(|e| value_error(e.to_string()))
}

/// A background given as "black", "white" or (R, G, B) in 0..255.
pub fn background(ob: &Bound<'_, PyAny>) -> PyResult<[f32; 3]> {
    if let Ok(s) = ob.extract::<String>() {
        return match s.as_str() {
            "black" => Ok([0.0; 3]),
            "white" => Ok([1.0; 3]),
            _ => Err(value_error(format!(
                "background '{s}' is not 'black', 'white' or (R, G, B) in 0..255"
            ))),
        };
    }
    let v: [f64; 3] = ob
        .extract()
        .map_err(|_| value_error("background is 'black', 'white' or (R, G, B) in 0..255"))?;
    if v.iter().any(|c| !(0.0..=255.0).contains(c)) {
        return Err(value_error("background colour components must be 0..255"));
    }
    Ok([
        v[0] as f32 / 255.0,
        v[1] as f32 / 255.0,
        v[2] as f32 / 255.0,
    ])
}

impl Options {
    /// The frame settings, checked, for a volume of `geometry` and `range`: the library's
    /// resolution of the options ([`FrameOptions::settings_for`]), as the command line's.
    pub fn settings(&self, geometry: &Geometry, range: (f64, f64)) -> PyResult<Settings> {
        let options = FrameOptions {
            mode: self.mode,
            iso: self.iso,
            accel: self.accel.as_deref().map(parse_name).transpose()?,
            integrator: self.integrator.as_deref().map(parse_name).transpose()?,
            accel_alone: AccelAlone::OnlyAccel,
            encoder: Encoder::Heuristic,
            epsilon: self.epsilon,
            refine_tolerance: self.refine_tolerance,
            step: self.step,
            ert: self.ert,
            shading: self.shading.then_some(ShadingOptions {
                ambient: self.ambient,
                diffuse: self.diffuse,
                specular: self.specular,
                shininess: self.shininess,
                light: self.light,
                shadows: Some(self.shadows),
                ao: Some(self.ao),
                ao_radius: self.ao_radius,
            }),
            background: self.background,
            crop: self.crop,
            planes: Vec::new(),
            jitter: self.jitter,
            reference: self.reference,
            simd: parse_name(&self.simd)?,
            window: self.window()?,
        };
        options
            .settings_for(geometry.dims, range, geometry.min_spacing())
            .map_err(value_error)
    }

    /// The window `window` and `colormap` ask for (a range outside the projections is refused
    /// by the library).
    fn window(&self) -> PyResult<Window> {
        match self.colormap.as_str() {
            "tf" if self.window.is_some() && self.mode.is_projection() => Err(value_error(
                "colormap 'tf' shows the transfer function: window does not apply",
            )),
            "tf" if self.mode.is_projection() => Ok(Window::Table),
            "tf" | "gray" => Ok(self.window.map_or(Window::Auto, Window::Range)),
            c => Err(value_error(format!(
                "colormap '{c}' is not 'gray' (the window's grey ramp) or 'tf'"
            ))),
        }
    }

    /// One camera per frame: `frames` around the vertical axis from `azimuth`, or on `view`'s
    /// axis; a single slice face-on when no angle is given.
    pub fn cameras(&self, g: &Geometry, frames: usize) -> PyResult<Vec<Camera>> {
        for (name, v) in [
            ("azimuth", self.azimuth),
            ("elevation", self.elevation),
            ("roll", Some(self.roll)),
        ] {
            if v.is_some_and(|v| !v.is_finite()) {
                return Err(value_error(format!(
                    "{name} must be a finite number of degrees"
                )));
            }
        }
        if !(self.zoom > 0.0 && self.zoom <= vge_render::MAX_ZOOM) {
            return Err(value_error(format!(
                "zoom must be in (0, {}]",
                vge_render::MAX_ZOOM
            )));
        }
        let fov = vge_render::FOV_DEGREES;
        if !fov.contains(&self.fov) {
            return Err(value_error(format!(
                "fov must be {}..={} degrees",
                fov.start(),
                fov.end()
            )));
        }
        let perspective = match self.projection.as_str() {
            "perspective" => Some(self.fov),
            "parallel" => None,
            p => {
                return Err(value_error(format!(
                    "projection '{p}' is not 'perspective' or 'parallel'"
                )));
            }
        };
        let view = self
            .view
            .as_deref()
            .map(parse_name::<AxisView>)
            .transpose()?;
        let up = self.up.as_deref().map(parse_name::<Up>).transpose()?;
        if view.is_some() && frames > 1 {
            return Err(value_error(
                "view and a turntable do not combine (a turntable orbits)",
            ));
        }
        let orbit = |az: f64| Orbit {
            azimuth: az,
            elevation: self.elevation.unwrap_or(DEFAULT_ELEVATION),
            zoom: self.zoom,
            pan: self.pan.unwrap_or([0.0, 0.0]),
            perspective,
        };
        let orbiting = frames > 1 || self.azimuth.is_some() || self.elevation.is_some();
        (0..frames.max(1))
            .map(|i| {
                let az = self.azimuth.unwrap_or(0.0) + 360.0 * i as f64 / frames.max(1) as f64;
                let placed = match view {
                    Some(v) => Some(Camera::axis(g, v, &orbit(0.0))),
                    None => (!orbiting)
                        .then(|| Camera::face_on(g, &orbit(0.0)))
                        .flatten(),
                };
                let camera = match (placed, up) {
                    (Some(c), Some(u)) => c.with_up(u.vector()).ok_or_else(|| {
                        value_error(format!(
                            "up {u} is along the view direction: no picture keeps it up"
                        ))
                    })?,
                    (Some(c), None) => c,
                    (None, u) => Camera::orbit_about(g, &orbit(az), u.unwrap_or_default()),
                };
                let camera = camera.rolled(self.roll);
                camera
                    .validate()
                    .map_err(|e| value_error(format!("the camera options: {e}")))?;
                Ok(camera)
            })
            .collect()
    }
}
