//! The viewer's whole state as a plain JSON file: the volume and how to load it, the transfer
//! function, the camera and the render settings. `vge render --session FILE` renders exactly what
//! the viewer showed. A crate of its own, without a window, so that whatever reads or writes a
//! session (the CLI, the viewer) does not need the GUI.
#![forbid(unsafe_code)]

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use vge_io::{LoadOptions, RawParams};
use vge_render::{
    Accel, Blend, Camera, FrameOptions, Integrator, Mode, ModeError, Orbit, Settings, Shading,
    ShadingOptions, Up, Window,
};
use vge_transfer::TransferFunction;
use vge_volume::Rescale;

/// The version this build writes and reads.
pub const SESSION_VERSION: u32 = 1;

/// Where the volume comes from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VolumeSource {
    /// The file or folder.
    pub path: PathBuf,
    /// Headerless data: dims, type, byte order, spacing, offset.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub raw: Option<RawSpec>,
    /// A DICOM series UID.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub series: Option<String>,
    /// The voxel limit.
    pub max_voxels: u64,
    /// Of a file with a time axis, the time point shown (`None`: the first).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time: Option<usize>,
    /// Of an OME-Zarr pyramid, the level shown (`None`: level 0, the finest).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub level: Option<usize>,
}

/// [`RawParams`] in plain fields.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSpec {
    pub dims: [u64; 3],
    /// A type name as `--raw-type` takes it (u8, i16, f32, ...).
    pub dtype: String,
    pub big_endian: bool,
    #[serde(default)]
    pub spacing: Option<[f64; 3]>,
    #[serde(default)]
    pub offset: u64,
    /// `[slope, intercept]`, as `--raw-rescale`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rescale: Option<[f64; 2]>,
    /// As `--units`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub units: Option<String>,
}

impl VolumeSource {
    /// The loader options.
    pub fn options(&self) -> Result<LoadOptions, String> {
        let raw = match &self.raw {
            None => None,
            Some(r) => Some(RawParams {
                dims: r.dims,
                dtype: r.dtype.parse().map_err(|e| format!("raw.dtype: {e}"))?,
                big_endian: r.big_endian,
                spacing: r.spacing,
                offset: r.offset,
                rescale: r
                    .rescale
                    .map(|[slope, intercept]| Rescale { slope, intercept }),
                units: r.units.clone(),
            }),
        };
        Ok(LoadOptions {
            raw,
            series: self.series.clone(),
            max_voxels: self.max_voxels,
            progress: false,
            region: None,
            time: self.time,
            channel: None,
            level: self.level,
        })
    }

    /// From loader options.
    pub fn new(path: &Path, o: &LoadOptions) -> VolumeSource {
        VolumeSource {
            path: path.to_path_buf(),
            raw: o.raw.as_ref().map(|r| RawSpec {
                dims: r.dims,
                dtype: r.dtype.to_string(),
                big_endian: r.big_endian,
                spacing: r.spacing,
                offset: r.offset,
                rescale: r.rescale.map(|r| [r.slope, r.intercept]),
                units: r.units.clone(),
            }),
            series: o.series.clone(),
            max_voxels: o.max_voxels,
            time: o.time,
            level: o.level.filter(|&l| l > 0),
        }
    }
}

/// The orbit camera.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraState {
    pub azimuth: f64,
    pub elevation: f64,
    pub zoom: f64,
    pub pan: [f64; 2],
    /// Field of view in degrees, or `None` for parallel projection.
    pub perspective: Option<f64>,
    /// The world axis the picture keeps up and the orbit turns about (`+z` when absent).
    #[serde(
        default,
        skip_serializing_if = "is_default_up",
        serialize_with = "names::serialize",
        deserialize_with = "names::deserialize"
    )]
    pub up: Up,
    /// Degrees the picture is turned counter-clockwise (0 when absent).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub roll: f64,
}

fn is_default_up(u: &Up) -> bool {
    *u == Up::default()
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

impl Default for CameraState {
    fn default() -> Self {
        CameraState {
            azimuth: 0.0,
            elevation: 15.0,
            zoom: 1.5,
            pan: [0.0, 0.0],
            perspective: Some(30.0),
            up: Up::default(),
            roll: 0.0,
        }
    }
}

impl CameraState {
    /// Checks the orbit makes a picture: finite angles, pan and roll, a positive zoom, a field
    /// of view of 1..=170 degrees (as `--fov`), and a camera [`Camera::validate`] accepts.
    pub fn validate(&self) -> Result<(), String> {
        let finite = [
            self.azimuth,
            self.elevation,
            self.pan[0],
            self.pan[1],
            self.roll,
        ];
        if !finite.iter().all(|x| x.is_finite()) {
            return Err("azimuth, elevation, pan and roll must be finite".into());
        }
        if !(self.zoom > 0.0 && self.zoom <= vge_render::MAX_ZOOM) {
            return Err(format!(
                "zoom {} must be in (0, {}]",
                self.zoom,
                vge_render::MAX_ZOOM
            ));
        }
        let fov = vge_render::FOV_DEGREES;
        if let Some(f) = self.perspective
            && !fov.contains(&f)
        {
            return Err(format!(
                "perspective {f} must be {}..={} degrees",
                fov.start(),
                fov.end()
            ));
        }
        // The orbit about a unit cube: what is left to check does not depend on the volume.
        let probe = vge_volume::Geometry::new([2, 2, 2], [1.0; 3]);
        self.camera(&probe).validate().map_err(|e| e.to_string())
    }

    /// The camera for a volume of geometry `g`: the orbit about `up`, rolled.
    pub fn camera(&self, g: &vge_volume::Geometry) -> Camera {
        Camera::orbit_about(g, &self.orbit(), self.up).rolled(self.roll)
    }

    /// The renderer's orbit.
    pub fn orbit(&self) -> Orbit {
        Orbit {
            azimuth: self.azimuth,
            elevation: self.elevation,
            zoom: self.zoom,
            pan: self.pan,
            perspective: self.perspective,
        }
    }
}

/// Phong weights, the light, shadows and ambient occlusion. The light and the lighting are not
/// written while they are the defaults (a headlight, both off), so that older files are
/// written back unchanged.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShadeState {
    pub ambient: f32,
    pub diffuse: f32,
    pub specular: f32,
    pub shininess: f32,
    /// Towards the light, world space; `None`: a headlight (with shadows: from the camera's
    /// upper left, vge_render::Shading::resolved).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub light: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "is_false")]
    pub shadows: bool,
    #[serde(default, skip_serializing_if = "is_false")]
    pub ao: bool,
    /// The occlusion radius, voxels.
    #[serde(
        default = "default_ao_radius",
        skip_serializing_if = "is_default_ao_radius"
    )]
    pub ao_radius: f32,
}

fn is_false(b: &bool) -> bool {
    !*b
}

fn default_ao_radius() -> f32 {
    vge_render::DEFAULT_AO_RADIUS
}

fn is_default_ao_radius(r: &f32) -> bool {
    *r == vge_render::DEFAULT_AO_RADIUS
}

impl Default for ShadeState {
    fn default() -> Self {
        let s = Shading::default();
        ShadeState {
            ambient: s.ambient,
            diffuse: s.diffuse,
            specular: s.specular,
            shininess: s.shininess,
            light: s.light,
            shadows: s.shadows,
            ao: s.ao,
            ao_radius: s.ao_radius,
        }
    }
}

/// Everything about a frame but the camera and the transfer function.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RenderState {
    /// The blend mode, by name. A [`Blend`], not a [`Mode`]: the isovalue is kept apart in
    /// [`Self::iso`], so that it survives a visit to another mode.
    #[serde(with = "names")]
    pub mode: Blend,
    /// The isovalue of `iso` (kept, and ignored, in the other modes).
    #[serde(default)]
    pub iso: Option<f64>,
    /// The accelerations, by name.
    #[serde(with = "names")]
    pub accel: Accel,
    /// How the segments between samples are integrated, by name. A file from before it was
    /// written (when the rectangle rule was the default) takes the rectangle rule, so that it
    /// still renders exactly as it did; the rectangle rule is therefore not written, and older
    /// files are written back unchanged. New sessions start with refinement.
    #[serde(
        with = "names",
        default = "RenderState::legacy_integrator",
        skip_serializing_if = "RenderState::is_legacy_integrator"
    )]
    pub integrator: Integrator,
    pub epsilon: f32,
    /// Sample distance in units of the smallest voxel spacing.
    pub step: f64,
    pub ert: f32,
    /// Phong shading, or `None` for none.
    pub shading: Option<ShadeState>,
    pub background: [f32; 3],
    /// Index-space crop box.
    #[serde(default)]
    pub crop: Option<([f64; 3], [f64; 3])>,
    /// Projections: the values shown black and white, `None` for the automatic window (from
    /// each frame's projected values: `vge_render::Window::Auto`). Not written when automatic,
    /// so that older files are written back unchanged.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub window: Option<[f64; 2]>,
    /// The full-quality image size.
    pub width: usize,
    pub height: usize,
}

impl Default for RenderState {
    fn default() -> Self {
        let s = Settings::default();
        RenderState {
            mode: s.mode.blend(),
            iso: None,
            accel: s.accel,
            integrator: s.integrator,
            epsilon: s.epsilon,
            step: 1.0,
            ert: s.ert,
            shading: Some(ShadeState::default()),
            background: s.background,
            crop: None,
            window: None,
            width: 512,
            height: 512,
        }
    }
}

/// The largest width and height a session takes.
pub const MAX_SIZE: usize = 16384;

impl RenderState {
    /// The integrator of a session file that names none.
    fn legacy_integrator() -> Integrator {
        Integrator::Rectangle
    }

    /// True for [`RenderState::legacy_integrator`] (not written).
    fn is_legacy_integrator(i: &Integrator) -> bool {
        *i == Self::legacy_integrator()
    }

    /// The blend mode: the name with the isovalue if the name is `iso`.
    pub fn mode(&self) -> Result<Mode, ModeError> {
        let iso = self.iso.filter(|_| self.needs_iso());
        Mode::of(self.mode, iso)
    }

    /// True when the mode is a projection (MIP, MinIP, average), the ones with a window.
    pub fn is_projection(&self) -> bool {
        self.mode.is_projection()
    }

    /// True when the mode is `iso`, the one that takes a value.
    pub fn needs_iso(&self) -> bool {
        self.mode == Blend::Iso
    }

    /// The renderer's settings for a volume whose smallest spacing is `min_spacing`, checked by
    /// [`Settings::validate`] (and the size, which is the session's own).
    pub fn settings(&self, min_spacing: f64) -> Result<Settings, String> {
        self.mode().map_err(|e| e.to_string())?;
        if !(1..=MAX_SIZE).contains(&self.width) || !(1..=MAX_SIZE).contains(&self.height) {
            return Err(format!("width and height must be 1..={MAX_SIZE}"));
        }
        vge_render::check_pixel_budget(self.width, self.height, 1, vge_render::DEFAULT_MAX_PIXELS)
            .map_err(|_| {
                format!(
                    "width and height {}x{} are more than {} pixels, the most a session takes",
                    self.width,
                    self.height,
                    vge_render::DEFAULT_MAX_PIXELS
                )
            })?;
        let options = FrameOptions {
            mode: self.mode,
            iso: self.iso.filter(|_| self.needs_iso()),
            accel: Some(self.accel),
            integrator: Some(self.integrator),
            epsilon: self.epsilon,
            step: self.step,
            ert: self.ert,
            shading: self.shading.map(|s| ShadingOptions {
                ambient: Some(s.ambient),
                diffuse: Some(s.diffuse),
                specular: Some(s.specular),
                shininess: Some(s.shininess),
                light: s.light,
                shadows: Some(s.shadows),
                ao: Some(s.ao),
                ao_radius: Some(s.ao_radius),
            }),
            background: self.background,
            crop: self.crop,
            window: self.window.map_or(Window::Auto, Window::Range),
            ..FrameOptions::default()
        };
        let settings = options.settings(min_spacing).map_err(|e| e.to_string())?;
        Ok(settings)
    }
}

/// Settings (de)serialised by their names in vge-render's tables.
mod names {
    use std::fmt::Display;
    use std::str::FromStr;

    use serde::de::Error;
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<T: Display, S: Serializer>(value: &T, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(value)
    }

    pub fn deserialize<'de, T, D>(d: D) -> Result<T, D::Error>
    where
        T: FromStr<Err: Display>,
        D: Deserializer<'de>,
    {
        String::deserialize(d)?.parse().map_err(D::Error::custom)
    }
}

/// The viewer's state.
#[derive(Clone, Debug, PartialEq)]
pub struct Session {
    pub volume: VolumeSource,
    pub tf: TransferFunction,
    pub camera: CameraState,
    pub render: RenderState,
    /// A segmentation drawn with the volume, and its labels' look.
    pub labels: Option<LabelsState>,
}

/// A session's segmentation: its file and each label's look (sessions before it have none).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabelsState {
    /// The label volume's file.
    pub path: PathBuf,
    /// Each label's look, by value.
    pub looks: Vec<LabelLookState>,
    /// The factor on every label's opacity, 0..1.
    pub opacity: f32,
}

/// One label's look in a session.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabelLookState {
    /// The label value.
    pub value: u32,
    /// Colour, 0..1 each.
    pub color: [f32; 3],
    /// Opacity over the TF's unit distance, 0..1.
    pub opacity: f32,
    /// Shown.
    pub visible: bool,
}

impl LabelsState {
    /// The one check: label values up to 2^24 - 1, colours and opacities in 0..1.
    pub fn validate(&self) -> Result<(), String> {
        let unit = |x: f32| (0.0..=1.0).contains(&x);
        if !unit(self.opacity) {
            return Err(format!("labels: opacity {} is not in 0..1", self.opacity));
        }
        for l in &self.looks {
            if l.value > vge_render::MAX_LABEL_VALUE {
                return Err(format!(
                    "labels: value {} is larger than {}",
                    l.value,
                    vge_render::MAX_LABEL_VALUE
                ));
            }
            if !l.color.iter().all(|&c| unit(c)) || !unit(l.opacity) {
                return Err(format!(
                    "labels: label {}: colour and opacity are 0..1",
                    l.value
                ));
            }
        }
        Ok(())
    }

    /// The labels' look as the renderer takes it.
    pub fn style(&self) -> vge_render::LabelStyle {
        vge_render::LabelStyle {
            looks: self
                .looks
                .iter()
                .map(|l| {
                    (
                        l.value,
                        vge_render::LabelLook {
                            rgb: l.color,
                            opacity: l.opacity,
                            visible: l.visible,
                        },
                    )
                })
                .collect(),
            opacity: self.opacity,
            ..vge_render::LabelStyle::default()
        }
    }
}

/// A session file as stored (the TF in vge's TF JSON).
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Stored {
    vge_session: u32,
    volume: VolumeSource,
    tf: serde_json::Value,
    camera: CameraState,
    render: RenderState,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    labels: Option<LabelsState>,
}

impl Session {
    /// The session as JSON text.
    pub fn to_json(&self) -> String {
        let s = Stored {
            vge_session: SESSION_VERSION,
            volume: self.volume.clone(),
            tf: self.tf.to_json(),
            camera: self.camera.clone(),
            render: self.render.clone(),
            labels: self.labels.clone(),
        };
        serde_json::to_string_pretty(&s).expect("a session serialises") + "\n"
    }

    /// Parses a session; `source` names the file in errors.
    pub fn from_json(text: &str, source: &str) -> Result<Session, String> {
        let s: Stored = serde_json::from_str(text).map_err(|e| format!("{source}: {e}"))?;
        if s.vge_session != SESSION_VERSION {
            return Err(format!(
                "{source}: session version {} (this vge reads {SESSION_VERSION})",
                s.vge_session
            ));
        }
        let tf = TransferFunction::from_value(&s.tf, &format!("{source}: tf"))
            .map_err(|e| e.to_string())?;
        s.render
            .settings(1.0)
            .map_err(|e| format!("{source}: render: {e}"))?;
        s.camera
            .validate()
            .map_err(|e| format!("{source}: camera: {e}"))?;
        if let Some(l) = &s.labels {
            l.validate().map_err(|e| format!("{source}: {e}"))?;
        }
        Ok(Session {
            volume: s.volume,
            tf,
            camera: s.camera,
            render: s.render,
            labels: s.labels,
        })
    }

    /// Reads a session file.
    pub fn read(path: &Path) -> Result<Session, String> {
        let text = vge_volume::read_text(path).map_err(|e| format!("{}: {e}", path.display()))?;
        Session::from_json(&text, &path.display().to_string())
    }

    /// Writes the session atomically; refuses to replace a file that is not a session.
    pub fn write(&self, path: &Path) -> Result<(), String> {
        if path.exists() {
            let ours = vge_volume::read_text(path)
                .ok()
                .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
                .is_some_and(|v| v.get("vge_session").is_some());
            if !ours {
                return Err(format!(
                    "{}: exists and is not a vge session; not overwritten",
                    path.display()
                ));
            }
        }
        vge_render::write_file(path, self.to_json().as_bytes()).map_err(|e| e.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn session() -> Session {
        Session {
            volume: VolumeSource {
                path: "a.nrrd".into(),
                raw: Some(RawSpec {
                    dims: [4, 5, 6],
                    dtype: "i16".into(),
                    big_endian: true,
                    spacing: Some([1.0, 1.0, 2.0]),
                    offset: 0,
                    rescale: Some([1.0, -1024.0]),
                    units: Some("HU".into()),
                }),
                series: None,
                max_voxels: 1000,
                time: None,
                level: None,
            },
            tf: TransferFunction {
                opacity: vec![[0.0, 0.0], [100.0, 0.5]],
                color: vec![[0.0, 1.0, 0.5, 0.25], [100.0, 1.0, 1.0, 1.0]],
                unit_distance: 2.0,
                gradient_opacity: None,
            },
            camera: CameraState {
                azimuth: 33.0,
                perspective: None,
                ..CameraState::default()
            },
            render: RenderState {
                mode: Blend::Mip,
                crop: Some(([1.0, 2.0, 3.0], [4.0, 5.0, 6.0])),
                ..RenderState::default()
            },
            labels: None,
        }
    }

    #[test]
    fn labels_survive_a_round_trip_and_bad_looks_are_refused() {
        let mut s = session();
        s.labels = Some(LabelsState {
            path: "seg.nrrd".into(),
            looks: vec![LabelLookState {
                value: 3,
                color: [0.5, 0.25, 1.0],
                opacity: 0.75,
                visible: false,
            }],
            opacity: 0.5,
        });
        let back = Session::from_json(&s.to_json(), "t.json").unwrap();
        assert_eq!(back, s);
        let style = back.labels.as_ref().unwrap().style();
        assert!(!style.look(3).visible);
        assert_eq!(style.look(3).opacity, 0.375);
        // A session without labels has none (the older files).
        assert!(!session().to_json().contains("labels"));
        let bad = s.to_json().replace("0.75", "1.5");
        let e = Session::from_json(&bad, "t.json").unwrap_err();
        assert!(e.contains("label 3"), "{e}");
    }

    #[test]
    fn the_lighting_survives_a_round_trip_and_is_not_written_when_off() {
        let mut s = session();
        let plain = s.to_json();
        assert!(
            !plain.contains("shadows") && !plain.contains("ao_radius"),
            "{plain}"
        );
        let sh = s.render.shading.as_mut().unwrap();
        (sh.shadows, sh.ao, sh.ao_radius, sh.light) = (true, true, 9.0, Some([1.0, -1.0, 2.0]));
        let back = Session::from_json(&s.to_json(), "t.json").unwrap();
        assert_eq!(back, s);
        let settings = back.render.settings(1.0).unwrap();
        let lit = settings.shading.unwrap();
        assert_eq!((lit.shadows, lit.ao, lit.ao_radius), (true, true, 9.0));
        assert_eq!(lit.light, Some([1.0, -1.0, 2.0]));
        // A radius out of range is the library's refusal.
        s.render.shading.as_mut().unwrap().ao_radius = 100.0;
        assert!(
            s.render
                .settings(1.0)
                .unwrap_err()
                .contains("occlusion radius")
        );
    }

    #[test]
    fn a_session_survives_a_round_trip() {
        let s = session();
        let back = Session::from_json(&s.to_json(), "t.json").unwrap();
        assert_eq!(back, s);
        assert!(s.volume.options().unwrap().raw.unwrap().big_endian);
    }

    #[test]
    fn a_session_from_before_the_integrator_renders_as_it_did() {
        let s = session();
        assert_eq!(
            s.render.integrator,
            Integrator::Refined,
            "new sessions refine"
        );
        let json = s.to_json();
        assert!(json.contains("\"integrator\": \"refined\""), "{json}");
        let old: String = json
            .lines()
            .filter(|l| !l.contains("\"integrator\""))
            .map(|l| format!("{l}\n"))
            .collect();
        assert!(!old.contains("integrator"), "{old}");
        let back = Session::from_json(&old, "old.json").unwrap();
        assert_eq!(back.render.integrator, Integrator::Rectangle);
        // Written back unchanged: the rectangle rule is what a file without the field means.
        assert_eq!(back.to_json(), old);
    }

    #[test]
    fn bad_sessions_are_refused_with_the_file_and_the_field() {
        let good = s_json();
        for (bad, needle) in [
            (good.replace("\"mip\"", "\"glow\""), "glow"),
            (
                good.replace("\"vge_session\": 1", "\"vge_session\": 9"),
                "version 9",
            ),
            (good.replace("\"azimuth\"", "\"azimut\""), "azimut"),
            (good.replace("\"step\": 1.0", "\"step\": -1.0"), "step"),
            // Found by fuzzing: an f32 out of range was read as infinity and written back as
            // null. It is now a parse error with its place, and absurd weights are refused.
            (
                good.replace("\"diffuse\": 0.75", "\"diffuse\": 6e49"),
                "line",
            ),
            (
                good.replace("\"diffuse\": 0.75", "\"diffuse\": 600.0"),
                "shading",
            ),
            (
                good.replace("\"azimuth\": 33.0", "\"azimuth\": 1e999"),
                "t.json",
            ),
            ("{".to_string(), "t.json"),
            // Checked like the flags: the step's floor, the image's pixel budget, the camera.
            (good.replace("\"step\": 1.0", "\"step\": 1e-6"), "step"),
            (
                good.replace("\"width\": 512", "\"width\": 16384")
                    .replace("\"height\": 512", "\"height\": 16384"),
                "the most a session takes",
            ),
            (good.replace("\"zoom\": 1.5", "\"zoom\": 0.0"), "zoom"),
            (
                good.replace("\"perspective\": null", "\"perspective\": 175.0"),
                "perspective",
            ),
            (
                {
                    let mut v: serde_json::Value = serde_json::from_str(&good).unwrap();
                    v["render"]["crop"] = serde_json::json!([[1, 2, 3], [4, -5, 6]]);
                    v.to_string()
                },
                "crop",
            ),
        ] {
            let e = Session::from_json(&bad, "t.json").unwrap_err();
            assert!(e.contains("t.json") && e.contains(needle), "{e}");
        }
    }

    fn s_json() -> String {
        session().to_json()
    }

    #[test]
    fn names_are_refused_where_they_stand_in_the_file() {
        let e = Session::from_json(&s_json().replace("\"leap+ert\"", "\"fast\""), "t.json")
            .unwrap_err();
        assert!(
            e.contains("accel 'fast' is not one of") && e.contains("line"),
            "{e}"
        );
        let e = Session::from_json(&s_json().replace("\"mip\"", "\"glow\""), "t.json").unwrap_err();
        assert!(
            e.contains("mode 'glow' is not one of") && e.contains("line"),
            "{e}"
        );
    }

    #[test]
    fn the_settings_are_checked_by_the_library_and_the_size_by_the_session() {
        let r = RenderState::default();
        let s = r.settings(0.3).unwrap();
        assert_eq!(
            (s.mode, s.accel, s.step),
            (Mode::Composite, Accel::LeapErt, 0.3)
        );
        // The step is bounded in voxels, exactly, whatever the spacing.
        let r = RenderState {
            step: 64.0,
            ..RenderState::default()
        };
        assert!(r.settings(0.3).is_ok());
        for (bad, needle) in [
            (
                RenderState {
                    step: 64.5,
                    ..r.clone()
                },
                "step",
            ),
            (
                RenderState {
                    ert: 0.0,
                    ..r.clone()
                },
                "ert",
            ),
            (
                RenderState {
                    epsilon: -1.0,
                    ..r.clone()
                },
                "epsilon",
            ),
            (
                RenderState {
                    background: [2.0; 3],
                    ..r.clone()
                },
                "background",
            ),
            (
                RenderState {
                    width: 0,
                    ..r.clone()
                },
                "width",
            ),
            (
                RenderState {
                    height: MAX_SIZE + 1,
                    ..r.clone()
                },
                "height",
            ),
            (
                RenderState {
                    mode: Blend::Iso,
                    ..r.clone()
                },
                "iso value",
            ),
            (
                RenderState {
                    mode: Blend::Iso,
                    iso: Some(f64::NAN),
                    ..r.clone()
                },
                "iso",
            ),
        ] {
            let e = bad.settings(1.0).unwrap_err();
            assert!(e.contains(needle), "{e}");
        }
        // An isovalue left from mode iso does not bother the others.
        let mip = RenderState {
            mode: Blend::Mip,
            iso: Some(3.0),
            ..RenderState::default()
        };
        assert_eq!(mip.settings(1.0).unwrap().mode, Mode::Mip);
        assert!(!mip.needs_iso());
    }

    #[test]
    fn projections_take_the_session_window_or_the_automatic_one() {
        let mut mip = RenderState {
            mode: Blend::Mip,
            ..RenderState::default()
        };
        assert!(mip.is_projection());
        assert_eq!(mip.settings(1.0).unwrap().window, Window::Auto);
        mip.window = Some([0.0, 50.0]);
        assert_eq!(
            mip.settings(1.0).unwrap().window,
            Window::Range([0.0, 50.0])
        );
        // Refused when empty.
        mip.window = Some([5.0, 5.0]);
        assert!(mip.settings(1.0).unwrap_err().contains("window"));
        // Through a session file and back, with the camera's up and roll.
        let cam = CameraState {
            up: Up::NegX,
            roll: 12.5,
            ..CameraState::default()
        };
        let back: CameraState =
            serde_json::from_str(&serde_json::to_string(&cam).unwrap()).unwrap();
        assert_eq!(back, cam);
        mip.window = Some([-3.5, 7.25]);
        let text = serde_json::to_string(&mip).unwrap();
        let back: RenderState = serde_json::from_str(&text).unwrap();
        assert_eq!(back.window, Some([-3.5, 7.25]));
    }
}
