//! A job: a loaded volume with its renderer, transfer function, settings, image size and cameras,
//! built from the command line ([`SceneArgs::job`]) or from a `vge view` session
//! ([`Job::from_session`]); and the TF-dependent state it renders with ([`Job::prepare`]).

use std::path::Path;

use anyhow::{Context, Result, anyhow, bail};
use vge_io::Loaded;
use vge_render::{
    Accel, AccelAlone, Camera, FrameOptions, Orbit, Prepared, Renderer, Settings, ShadingOptions,
    Window,
};
use vge_transfer::{TransferFunction, VolumeStats};
use vge_volume::Geometry;

use crate::args::{Colormap, ProjectionKind, SceneArgs, flag_error};
use crate::input::{self, LoadArgs};
use crate::scene::Scene;
use crate::stepcache::VolumeKey;

/// `--elevation` when not given: degrees above the horizontal plane.
const DEFAULT_ELEVATION: f64 = 15.0;

/// A volume with everything needed to render frames of it.
pub struct Job {
    /// The reader that read the volume (its voxels are in the renderer's grid; the volume
    /// itself is not kept).
    pub format: vge_io::Format,
    /// The volume's geometry and value statistics.
    pub facts: Facts,
    /// The step-map cache's key of the volume, taken when adaptive steps may be asked for.
    pub volume_key: Option<crate::stepcache::VolumeKey>,
    /// Its renderer.
    pub renderer: Renderer,
    /// What it renders: TF, settings, image size, cameras.
    pub plan: Plan,
    /// The file's time and channel axes, when it has them.
    pub series: Option<vge_io::Series>,
}

/// What a job needs to know of its volume apart from its voxels: the geometry, the type and
/// the values' statistics (of the whole volume, when a process holds only a brick of it).
#[derive(Clone, Debug)]
pub struct Facts {
    /// The whole volume's geometry.
    pub geometry: Geometry,
    /// Its range, 256-bin histogram and units (the presets and the automatic TF read them).
    pub stats: VolumeStats,
    /// Its NaN and infinite voxels.
    pub non_finite: usize,
}

impl Facts {
    /// The facts of `vol`.
    pub fn of(vol: &vge_volume::Volume) -> Facts {
        Facts {
            geometry: vol.geometry().clone(),
            stats: VolumeStats::of(vol),
            non_finite: vol.non_finite(),
        }
    }
}

/// What a job renders, decided from its options and its volume's [`Facts`]: the TF and its
/// name, the settings, the image size and the cameras.
pub struct Plan {
    /// The transfer function in use.
    pub tf: TransferFunction,
    /// Where the TF came from, for reports.
    pub tf_name: String,
    /// Frame settings.
    pub settings: Settings,
    /// Image size.
    pub width: usize,
    /// Image size.
    pub height: usize,
    /// Cameras, one per frame.
    pub cameras: Vec<Camera>,
}

impl SceneArgs {
    /// Loads the volume (or the scene's) and resolves TF, settings and cameras; `frames` > 1 asks
    /// for a turntable of that many frames around the vertical axis.
    pub fn job(&self, path: Option<&Path>, load: &LoadArgs, frames: usize) -> Result<Job> {
        self.job_keyed(path, load, frames, self.accel == Some(Accel::Adaptive))
    }

    /// [`SceneArgs::job`], keeping the volume's step-map cache key when `key` (for a caller
    /// that turns adaptive steps on later).
    pub fn job_keyed(
        &self,
        path: Option<&Path>,
        load: &LoadArgs,
        frames: usize,
        key: bool,
    ) -> Result<Job> {
        let scene = match &self.scene {
            Some(p) => Some(Scene::read(p)?),
            None => None,
        };
        // The images' memory, checked before the volume is loaded.
        let (w, h, n) = match &scene {
            Some(s) => (s.width, s.height, s.cameras.len()),
            None => (self.size.0, self.size.1, frames),
        };
        vge_render::check_pixel_budget(w, h, n, self.max_pixels).map_err(|e| match &scene {
            Some(s) => anyhow!("{}: image: {e}", s.path.display()),
            None => anyhow!("--size: {e}"),
        })?;
        let loaded = match (&scene, path) {
            (Some(s), None) => s.load_volume(load.max_voxels)?,
            (_, p) => input::load(p, load)?,
        };
        let vol = &loaded.volume;
        let facts = Facts::of(vol);
        let mut plan = self.plan(&facts, scene.as_ref(), frames)?;
        if self.labels.labels_only {
            plan.tf = crate::labels::transparent_tf();
            plan.tf_name = "none (--labels-only)".into();
        }
        check_memory(vol.dims(), vol.dtype(), self.max_memory)?;
        let volume_key = (key || plan.settings.adaptive()).then(|| VolumeKey::of(vol));
        // The volume read, by the path given (a scene's own volume: its first file).
        let scan_path = match path {
            Some(p) => p.to_path_buf(),
            None if scene.is_some() => loaded.files.first().cloned().unwrap_or_default(),
            None => input::default_volume_path()?,
        };
        let mut renderer = Renderer::with_layout(vol, self.layout);
        // The voxels are in the renderer's grid now: the volume goes.
        drop(loaded.volume);
        if let Some(labels) =
            self.labels
                .load(&facts.geometry, load.max_voxels, &plan.settings, &scan_path)?
        {
            labels.apply(&mut renderer)?;
        }
        if let Some(o) =
            self.labels
                .load_overlay(&facts.geometry, load.max_voxels, &plan.settings)?
        {
            renderer.set_overlay(Some(o)).context("--overlay")?;
        }
        Ok(Job {
            format: loaded.format,
            facts,
            volume_key,
            renderer,
            plan,
            series: loaded.series,
        })
    }

    /// Resolves TF, settings and cameras for a volume of `facts`, from the options and
    /// `scene`; `frames` > 1 asks for a turntable of that many frames.
    pub fn plan(&self, facts: &Facts, scene: Option<&Scene>, frames: usize) -> Result<Plan> {
        let (lo, hi) = facts.stats.range;
        if facts.non_finite > 0 {
            eprintln!(
                "note: {} voxels are NaN or infinite; they render as the nearest end of the finite range {lo} .. {hi} (NaN as {lo})",
                facts.non_finite
            );
        }
        let (tf, tf_name) = match scene {
            Some(s) if !self.transfer.given() => (s.tf.clone(), format!("scene {}", s.name)),
            _ => crate::args::resolve_tf_for(
                self.transfer.preset.as_deref(),
                self.transfer.tf.as_deref(),
                &facts.stats,
            )?,
        };
        let min_spacing = facts.geometry.min_spacing();
        let mut settings = self
            .frame_options()?
            .settings_for(facts.geometry.dims, facts.stats.range, min_spacing)
            .map_err(flag_error)?;
        let (width, height, cameras) = match scene {
            Some(s) => {
                self.apply_scene(&mut settings, s);
                settings
                    .validate(min_spacing)
                    .map_err(|e| self.scene_error(s, e, min_spacing))?;
                (s.width, s.height, s.cameras.clone())
            }
            None => (
                self.size.0,
                self.size.1,
                self.turntable(&facts.geometry, frames)?,
            ),
        };
        if scene.is_some() && (self.up.is_some() || self.roll != 0.0) {
            bail!("--up and --roll do not apply to a --scene (its cameras are given)");
        }
        if self.view.is_some() && frames > 1 {
            bail!("--view and --turntable do not combine (a turntable orbits)");
        }
        if let Some(c) = cameras.first() {
            settings.light_from(c);
        }
        Ok(Plan {
            tf,
            tf_name,
            settings,
            width,
            height,
            cameras,
        })
    }

    /// The camera options are numbers that make a picture: finite angles, a positive zoom, a
    /// field of view the camera takes.
    fn check_camera(&self) -> Result<()> {
        for (flag, v) in [
            ("--azimuth", self.azimuth),
            ("--elevation", self.elevation),
            ("--roll", Some(self.roll)),
        ] {
            if v.is_some_and(|v| !v.is_finite()) {
                bail!("{flag} must be a finite number of degrees");
            }
        }
        if !(self.zoom > 0.0 && self.zoom <= vge_render::MAX_ZOOM) {
            bail!("--zoom must be in (0, {}]", vge_render::MAX_ZOOM);
        }
        let fov = vge_render::FOV_DEGREES;
        if !fov.contains(&self.fov) {
            bail!("--fov must be {}..={} degrees", fov.start(), fov.end());
        }
        Ok(())
    }

    /// The frame's options as the flags give them, for the library to resolve
    /// ([`FrameOptions::settings_for`]); the flags that contradict each other are refused here.
    pub fn frame_options(&self) -> Result<FrameOptions> {
        Ok(FrameOptions {
            mode: self.mode,
            iso: self.iso,
            accel: self.accel,
            integrator: self.integrator,
            accel_alone: AccelAlone::PaperStep,
            encoder: self.encoder,
            epsilon: self.epsilon,
            refine_tolerance: self.refine_tolerance,
            step: self.step,
            ert: self.ert,
            shading: self.shading.on().then_some(self.shading_given()),
            background: self.background,
            crop: self.crop,
            planes: self.clip.clone(),
            jitter: self.jitter,
            reference: self.reference,
            simd: self.simd,
            window: self.window()?,
        })
    }

    /// The shading weights and light given on the command line.
    fn shading_given(&self) -> ShadingOptions {
        ShadingOptions {
            ambient: self.ambient,
            diffuse: self.diffuse,
            specular: self.specular,
            shininess: self.shininess,
            light: self.light,
            shadows: Some(self.shadows.on()),
            ao: Some(self.ao.on()),
            ao_radius: Some(self.ao_radius),
        }
    }

    /// The projection window the flags ask for: the range given (`--range`, or `--window` and
    /// `--level`), the transfer function's table with `--colormap tf`, or the automatic one.
    fn window(&self) -> Result<Window> {
        let given = match (self.window, self.level, self.range) {
            (Some(w), Some(l), _) => Some([l - w / 2.0, l + w / 2.0]),
            (_, _, r) => r,
        };
        if self.colormap == Colormap::Tf && self.mode.is_projection() {
            if given.is_some() {
                bail!(
                    "--colormap tf shows the transfer function: --window, --level and --range do not apply"
                );
            }
            return Ok(Window::Table);
        }
        Ok(given.map_or(Window::Auto, Window::Range))
    }

    /// A scene's settings out of range, named as the scene's fields (the step also as
    /// `--step`'s factor when one is given).
    fn scene_error(
        &self,
        s: &Scene,
        e: vge_render::SettingsError,
        min_spacing: f64,
    ) -> anyhow::Error {
        match e {
            vge_render::SettingsError::Step => {
                let times = if self.step != 1.0 {
                    format!(" times --step {}", self.step)
                } else {
                    String::new()
                };
                anyhow!(
                    "{}: sampling.sample_distance {}{times} is {} voxels of {min_spacing}: {e}",
                    s.path.display(),
                    s.step,
                    crate::numbers::significant(s.step * self.step / min_spacing, 3),
                )
            }
            e => anyhow!("{}: {e}", s.path.display()),
        }
    }

    /// The scene fixes what it describes (step, shading, background); `--step` scales its step,
    /// explicit shading options still override its values, `--shading off` turns them off. The
    /// scene's own values were checked when it was read.
    fn apply_scene(&self, settings: &mut Settings, s: &Scene) {
        settings.step = s.step * self.step;
        settings.shading = if self.shading.on() {
            s.shading.map(|sh| self.shading_given().over(sh))
        } else {
            None
        };
        settings.background = s.background;
    }

    /// One camera per frame: around the vertical axis from `--azimuth`, or on `--view`'s axis;
    /// a single slice face-on when no angle is given.
    fn turntable(&self, g: &Geometry, frames: usize) -> Result<Vec<Camera>> {
        self.check_camera()?;
        let orbit = |az: f64| Orbit {
            azimuth: az,
            elevation: self.elevation.unwrap_or(DEFAULT_ELEVATION),
            zoom: self.zoom,
            pan: self.pan.unwrap_or([0.0, 0.0]),
            perspective: (self.projection == ProjectionKind::Perspective).then_some(self.fov),
        };
        let orbiting = frames > 1 || self.azimuth.is_some() || self.elevation.is_some();
        (0..frames.max(1))
            .map(|i| {
                let az = self.azimuth.unwrap_or(0.0) + 360.0 * i as f64 / frames.max(1) as f64;
                let placed = match self.view {
                    Some(v) => Some(Camera::axis(g, v, &orbit(0.0))),
                    None => (!orbiting)
                        .then(|| Camera::face_on(g, &orbit(0.0)))
                        .flatten(),
                };
                let camera = match (placed, self.up) {
                    // An axis or face-on view with --up: that up, unless the view is along it.
                    (Some(c), Some(up)) => c.with_up(up.vector()).ok_or_else(|| {
                        anyhow!("--up {up} is along the view direction: no picture keeps it up")
                    })?,
                    (Some(c), None) => c,
                    (None, up) => Camera::orbit_about(g, &orbit(az), up.unwrap_or_default()),
                };
                let camera = camera.rolled(self.roll);
                // A scene's cameras were checked when it was read; these come from the flags.
                camera
                    .validate()
                    .map_err(|e| anyhow!("the camera options: {e}"))?;
                Ok(camera)
            })
            .collect()
    }
}

/// Refuses a volume whose renderer would not fit in `budget` bytes (default: the memory
/// available), before the renderer is built.
pub fn check_memory(dims: [usize; 3], dtype: vge_volume::DType, budget: Option<u64>) -> Result<()> {
    let need = vge_render::memory_estimate(dims, dtype);
    let (limit, what) = match budget {
        Some(b) => (b, "the limit of --max-memory"),
        None => match vge_io::available_memory() {
            Some(a) => (a, "the memory available (set a budget with --max-memory)"),
            None => return Ok(()),
        },
    };
    if need > limit {
        let [x, y, z] = dims;
        let hint = if dtype.is_float() {
            "; as 16-bit data it needs half (vge convert --type u16 --rescale auto)"
        } else {
            ""
        };
        bail!(
            "rendering this {x}x{y}x{z} {} volume needs about {:.2} GB (the sample grid of values and gradients, and its maps), more than {what}, {:.2} GB{hint}",
            dtype,
            need as f64 / 1e9,
            limit as f64 / 1e9
        );
    }
    Ok(())
}

/// A `vge view` session and its volume, loaded.
pub fn read_session(path: &Path) -> Result<(vge_session::Session, Loaded)> {
    let s = vge_session::Session::read(path).map_err(anyhow::Error::msg)?;
    let o = s.volume.options().map_err(anyhow::Error::msg)?;
    let loaded = vge_io::load(&s.volume.path, &o)
        .with_context(|| format!("{}: loading its volume", path.display()))?;
    Ok((s, loaded))
}

impl Job {
    /// The job a `vge view` session describes.
    pub fn from_session(path: &Path) -> Result<Job> {
        let (s, loaded) = read_session(path)?;
        let vol = &loaded.volume;
        let min_spacing = vol.min_spacing();
        let mut settings = s
            .render
            .settings(min_spacing)
            .map_err(|e| anyhow!("{}: render: {e}", path.display()))?;
        let cameras = vec![s.camera.camera(vol.geometry())];
        settings.light_from(&cameras[0]);
        cameras[0]
            .validate()
            .map_err(|e| anyhow!("{}: camera: {e}", path.display()))?;
        check_memory(vol.dims(), vol.dtype(), None)?;
        let mut renderer = Renderer::new(vol);
        if let Some(l) = &s.labels {
            if let Some(what) = settings.labels_unsupported() {
                bail!(
                    "{}: labels are drawn in composite mode by the refined integrator or the rectangle rule; not with {what}",
                    path.display()
                );
            }
            crate::labels::from_session(l, vol.geometry(), vge_io::DEFAULT_MAX_VOXELS, path)?
                .apply(&mut renderer)?;
        }
        let volume_key = settings.adaptive().then(|| VolumeKey::of(vol));
        let facts = Facts::of(vol);
        Ok(Job {
            format: loaded.format,
            facts,
            volume_key,
            renderer,
            plan: Plan {
                tf: s.tf,
                tf_name: format!("session {}", path.display()),
                settings,
                width: s.render.width,
                height: s.render.height,
                cameras,
            },
            series: loaded.series,
        })
    }

    /// The TF-dependent state, with adaptive step maps through the cache.
    pub fn prepare(&self, no_cache: bool) -> (Prepared, Option<crate::stepcache::Report>) {
        if self.plan.settings.adaptive() {
            let key = self
                .volume_key
                .as_ref()
                .expect("a job with adaptive steps keeps its volume's key");
            let (codes, report) = crate::stepcache::codes(
                &self.renderer,
                key,
                &self.plan.tf,
                &self.plan.settings,
                !no_cache,
            );
            let mut p = self
                .renderer
                .prepare_with(&self.plan.tf, &self.plan.settings, Some(codes));
            p.encode_ms = report.encode_ms;
            (p, Some(report))
        } else {
            (
                self.renderer.prepare(&self.plan.tf, &self.plan.settings),
                None,
            )
        }
    }
}
