//! `vge render`: one image (or a turntable) of a volume.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use serde_json::json;
use vge_io::Loaded;
use vge_render::{
    Accel, AxisView, Camera, ClipPlane, Encoder, Frame, Integrator, MemoryLayout, Mode, Orbit,
    Renderer, Settings, Shading, write_apng,
};
use vge_transfer::{TransferFunction, VolumeStats};

use crate::input::{self, LoadArgs};
use crate::scene::Scene;

/// The transfer function a user picks, shared by every command that classifies a volume.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct TfArgs {
    /// A named transfer function: ct-bone, ct-soft-tissue, ct-muscle, ct-lung, mr-default (in the
    /// volume's units: HU for CT), or opaque, semi, transparent (placed from the histogram).
    #[arg(
        long,
        value_name = "NAME",
        conflicts_with = "tf",
        help_heading = "Transfer function"
    )]
    pub preset: Option<String>,
    /// A transfer function file: {"opacity": [[v, a], ...], "color": [[v, r, g, b], ...],
    /// "unit_distance": 1.0, "gradient_opacity": [[g, f], ...]}, a peers' scene file, or
    /// ParaView's colour-map JSON. Default: chosen from the histogram.
    #[arg(long, value_name = "FILE", help_heading = "Transfer function")]
    pub tf: Option<PathBuf>,
}

impl TfArgs {
    /// True if either option was given.
    pub fn given(&self) -> bool {
        self.preset.is_some() || self.tf.is_some()
    }

    /// The transfer function for `vol` and its name ([`resolve_tf`]).
    pub fn resolve(&self, vol: &vge_volume::Volume) -> Result<(TransferFunction, String)> {
        resolve_tf(self.preset.as_deref(), self.tf.as_deref(), vol)
    }
}

/// The transfer function, camera and quality options shared by `render` and `bench frame`.
#[derive(clap::Args, Clone, Debug)]
pub struct ViewArgs {
    #[command(flatten)]
    pub transfer: TfArgs,

    /// Image size: N (square) or WxH.
    #[arg(long, value_name = "N|WxH", default_value = "512", value_parser = parse_size, help_heading = "Camera")]
    pub size: (usize, usize),
    /// Degrees around the vertical (z) axis; 0 looks along +y.
    #[arg(
        long,
        default_value_t = 0.0,
        allow_negative_numbers = true,
        help_heading = "Camera"
    )]
    pub azimuth: f64,
    /// Degrees above the horizontal plane.
    #[arg(
        long,
        default_value_t = 15.0,
        allow_negative_numbers = true,
        help_heading = "Camera"
    )]
    pub elevation: f64,
    /// Magnification (1 fits the volume's bounding sphere; the default 1.5 fills the image).
    #[arg(long, default_value_t = 1.5, help_heading = "Camera")]
    pub zoom: f64,
    /// Shift in the image plane, in image heights: X,Y.
    #[arg(long, value_name = "X,Y", value_parser = parse_pair, allow_negative_numbers = true, help_heading = "Camera")]
    pub pan: Option<[f64; 2]>,
    /// Put the camera on an axis looking at the centre: +x, -x, +y, -y, +z, -z.
    #[arg(long, value_name = "AXIS", value_parser = parse_view, allow_hyphen_values = true, help_heading = "Camera")]
    pub view: Option<AxisView>,
    /// Projection.
    #[arg(long, value_name = "perspective|parallel", default_value = "perspective", value_parser = ["perspective", "parallel"], help_heading = "Camera")]
    pub projection: String,
    /// Vertical field of view in degrees (perspective).
    #[arg(long, default_value_t = 30.0, help_heading = "Camera")]
    pub fov: f64,

    /// Blend mode.
    #[arg(long, default_value = "composite", value_parser = ["composite", "mip", "minip", "average", "iso"], help_heading = "Rendering")]
    pub mode: String,
    /// The isovalue for --mode iso (volume units).
    #[arg(long, allow_negative_numbers = true, help_heading = "Rendering")]
    pub iso: Option<f64>,
    /// Acceleration: none, leap (space leaping), leap+ert (and early ray termination), adaptive
    /// (and the paper's adaptive sampling by per-voxel step codes).
    #[arg(long, default_value = "leap+ert", value_parser = ["none", "leap", "leap+ert", "adaptive"], help_heading = "Rendering")]
    pub accel: String,
    /// Adaptive sampling: the error bound ε of the step codes, in optical-depth units.
    #[arg(long, default_value_t = vge_render::DEFAULT_EPSILON, allow_negative_numbers = true, help_heading = "Rendering")]
    pub epsilon: f32,
    /// Adaptive sampling: heuristic (the paper's fast encoder, slice-parallel), sequential (the same
    /// in raster order), exhaustive (98 directions from half the volume size; small volumes only).
    #[arg(long, default_value = "heuristic", value_parser = ["heuristic", "sequential", "exhaustive"], help_heading = "Rendering")]
    pub encoder: String,
    /// How segments between samples are integrated: rectangle (one opacity-corrected sample per
    /// step: the paper's and VTK's method, the default) or preintegrated (exact through the TF for
    /// a value varying linearly between samples; see docs/benchmarks.md for when it pays).
    #[arg(long, default_value = "rectangle", value_parser = ["rectangle", "preintegrated"], help_heading = "Rendering")]
    pub integrator: String,
    /// Early termination threshold (accumulated opacity).
    #[arg(long, default_value_t = vge_render::DEFAULT_ERT, help_heading = "Rendering")]
    pub ert: f32,
    /// Sample distance in units of the smallest voxel spacing.
    #[arg(long, default_value_t = 1.0, help_heading = "Rendering")]
    pub step: f64,
    /// The ground-truth render: step / 16, f64, exact transfer function, no leaping or termination.
    #[arg(long, help_heading = "Rendering")]
    pub reference: bool,
    /// Seeded per-pixel jitter of the sample positions against wood-grain artefacts.
    #[arg(long, value_name = "SEED", help_heading = "Rendering")]
    pub jitter: Option<u64>,
    /// Phong shading on or off.
    #[arg(long, default_value = "on", value_parser = ["on", "off"], help_heading = "Shading")]
    pub shading: String,
    /// Ambient weight (default 0.15).
    #[arg(long, value_name = "W", help_heading = "Shading")]
    pub ambient: Option<f32>,
    /// Diffuse weight (default 0.75).
    #[arg(long, value_name = "W", help_heading = "Shading")]
    pub diffuse: Option<f32>,
    /// Specular weight (default 0.25).
    #[arg(long, value_name = "W", help_heading = "Shading")]
    pub specular: Option<f32>,
    /// Specular exponent (default 16).
    #[arg(long, value_name = "W", help_heading = "Shading")]
    pub shininess: Option<f32>,
    /// Direction towards the light, world X,Y,Z (default: a headlight).
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_negative_numbers = true, help_heading = "Shading")]
    pub light: Option<[f64; 3]>,
    /// Background: black, white or R,G,B (0..255).
    #[arg(long, default_value = "black", value_parser = parse_background, help_heading = "Output")]
    pub background: [f32; 3],
    /// Keep only voxels in this index box: X0,Y0,Z0,X1,Y1,Z1.
    #[arg(long, value_name = "X0,Y0,Z0,X1,Y1,Z1", value_parser = parse_box, help_heading = "Clipping")]
    pub crop: Option<([f64; 3], [f64; 3])>,
    /// Keep the world half-space in front of a plane: PX,PY,PZ,NX,NY,NZ (point, normal). Up to 6.
    #[arg(long, value_name = "PX,PY,PZ,NX,NY,NZ", value_parser = parse_plane, allow_negative_numbers = true, help_heading = "Clipping")]
    pub clip: Vec<ClipPlane>,
    /// Adaptive sampling: do not read or write the step-map cache (see `vge encode`).
    #[arg(long, help_heading = "Rendering")]
    pub no_cache: bool,
    /// Memory layout of the sample grid (for measurements): bricked or linear.
    #[arg(long, default_value = "bricked", value_parser = ["bricked", "linear"], help_heading = "Rendering")]
    pub layout: String,
    /// Replay a peers' scene file (its TF, shading, step, image size and camera path).
    #[arg(long, value_name = "FILE", help_heading = "Scene")]
    pub scene: Option<PathBuf>,
}

pub fn parse_size(s: &str) -> Result<(usize, usize), String> {
    let p = |x: &str| {
        x.parse::<usize>()
            .ok()
            .filter(|&v| (1..=16384).contains(&v))
            .ok_or_else(|| format!("'{x}' is not a size from 1 to 16384"))
    };
    match s.split_once('x') {
        Some((w, h)) => Ok((p(w)?, p(h)?)),
        None => {
            let n = p(s)?;
            Ok((n, n))
        }
    }
}

fn floats(s: &str, n: usize) -> Result<Vec<f64>, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| {
            x.trim()
                .parse::<f64>()
                .map_err(|_| format!("'{x}' is not a number"))
        })
        .collect::<Result<_, _>>()?;
    if v.len() != n || v.iter().any(|x| !x.is_finite()) {
        return Err(format!("expected {n} comma-separated finite numbers"));
    }
    Ok(v)
}

fn parse_pair(s: &str) -> Result<[f64; 2], String> {
    let v = floats(s, 2)?;
    Ok([v[0], v[1]])
}

fn parse_vec3(s: &str) -> Result<[f64; 3], String> {
    let v = floats(s, 3)?;
    if v.iter().all(|x| *x == 0.0) {
        return Err("the direction must not be zero".into());
    }
    Ok([v[0], v[1], v[2]])
}

fn parse_box(s: &str) -> Result<([f64; 3], [f64; 3]), String> {
    let v = floats(s, 6)?;
    Ok(([v[0], v[1], v[2]], [v[3], v[4], v[5]]))
}

fn parse_plane(s: &str) -> Result<ClipPlane, String> {
    let v = floats(s, 6)?;
    if v[3..].iter().all(|x| *x == 0.0) {
        return Err("the plane normal must not be zero".into());
    }
    Ok(ClipPlane {
        point: [v[0], v[1], v[2]],
        normal: [v[3], v[4], v[5]],
    })
}

fn parse_view(s: &str) -> Result<AxisView, String> {
    Ok(match s {
        "+x" | "x" => AxisView::PosX,
        "-x" => AxisView::NegX,
        "+y" | "y" => AxisView::PosY,
        "-y" => AxisView::NegY,
        "+z" | "z" => AxisView::PosZ,
        "-z" => AxisView::NegZ,
        _ => return Err(format!("'{s}' is not one of +x, -x, +y, -y, +z, -z")),
    })
}

pub fn parse_background(s: &str) -> Result<[f32; 3], String> {
    match s {
        "black" => Ok([0.0; 3]),
        "white" => Ok([1.0; 3]),
        _ => {
            let v = floats(s, 3).map_err(|_| format!("'{s}' is not black, white or R,G,B"))?;
            if v.iter().any(|c| !(0.0..=255.0).contains(c)) {
                return Err("colour components must be 0..255".into());
            }
            Ok([
                v[0] as f32 / 255.0,
                v[1] as f32 / 255.0,
                v[2] as f32 / 255.0,
            ])
        }
    }
}

/// The transfer function a user asked for: a preset, a file, or the automatic choice; and its
/// name for reports.
pub fn resolve_tf(
    preset: Option<&str>,
    file: Option<&Path>,
    vol: &vge_volume::Volume,
) -> Result<(TransferFunction, String)> {
    let stats = VolumeStats::of(vol);
    Ok(match (preset, file) {
        (Some(p), _) => (vge_transfer::preset(p, &stats)?, p.to_string()),
        (None, Some(f)) => {
            let text =
                std::fs::read_to_string(f).with_context(|| format!("reading {}", f.display()))?;
            (
                TransferFunction::from_json(&text, &f.display().to_string())?,
                f.display().to_string(),
            )
        }
        (None, None) => {
            let name = if stats.units.as_deref() == Some("HU") {
                "ct-bone (auto)"
            } else {
                "semi (auto)"
            };
            (vge_transfer::auto(&stats), name.to_string())
        }
    })
}

/// A volume with everything needed to render frames of it.
pub struct Job {
    /// The loaded volume.
    pub loaded: Loaded,
    /// Its renderer.
    pub renderer: Renderer,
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
    /// Cameras: one per frame (one for a still, N for a turntable or a scene).
    pub cameras: Vec<Camera>,
}

impl ViewArgs {
    /// Loads the volume (or the scene's) and resolves TF, settings and cameras; `frames` > 1 asks
    /// for a turntable of that many frames around the vertical axis.
    pub fn job(&self, path: Option<&Path>, load: &LoadArgs, frames: usize) -> Result<Job> {
        let scene = match &self.scene {
            Some(p) => Some(Scene::read(p)?),
            None => None,
        };
        let loaded = match (&scene, path) {
            (Some(s), None) => s.load_volume(load.max_voxels)?,
            (_, p) => input::load(p, load)?,
        };
        let vol = &loaded.volume;
        let (tf, tf_name) = match &scene {
            Some(s) if !self.transfer.given() => (s.tf.clone(), format!("scene {}", s.name)),
            _ => self.transfer.resolve(vol)?,
        };
        let min_spacing = vol.min_spacing();
        if !(self.step.is_finite() && self.step > 0.0 && self.step <= 64.0) {
            bail!("--step must be in (0, 64]");
        }
        if !(self.epsilon.is_finite() && self.epsilon >= 0.0) {
            bail!("--epsilon must be a non-negative number");
        }
        if !(self.ert > 0.0 && self.ert <= 1.0) {
            bail!("--ert must be in (0, 1]");
        }
        if self.clip.len() > 6 {
            bail!("at most 6 --clip planes");
        }
        let mode = match self.mode.as_str() {
            "composite" => Mode::Composite,
            "mip" => Mode::Mip,
            "minip" => Mode::Minip,
            "average" => Mode::Average,
            _ => Mode::Iso(
                self.iso
                    .ok_or_else(|| anyhow!("--mode iso needs --iso VALUE"))?,
            ),
        };
        if self.iso.is_some() && !matches!(mode, Mode::Iso(_)) {
            bail!("--iso only applies to --mode iso");
        }
        // Explicit shading options override the defaults (or a scene's values).
        let shade_with = |base: Shading| Shading {
            ambient: self.ambient.unwrap_or(base.ambient),
            diffuse: self.diffuse.unwrap_or(base.diffuse),
            specular: self.specular.unwrap_or(base.specular),
            shininess: self.shininess.unwrap_or(base.shininess),
            light: self.light.or(base.light),
        };
        let shading = (self.shading == "on").then(|| shade_with(Shading::default()));
        let mut settings = Settings {
            mode,
            accel: match self.accel.as_str() {
                "none" => Accel::None,
                "leap" => Accel::Leap,
                "adaptive" => Accel::Adaptive,
                _ => Accel::LeapErt,
            },
            epsilon: self.epsilon,
            encoder: match self.encoder.as_str() {
                "sequential" => Encoder::HeuristicSequential,
                "exhaustive" => Encoder::Exhaustive,
                _ => Encoder::Heuristic,
            },
            integrator: if self.integrator == "rectangle" {
                Integrator::Rectangle
            } else {
                Integrator::PreIntegrated
            },
            step: self.step * min_spacing,
            ert: self.ert,
            shading,
            background: self.background,
            crop: self.crop,
            planes: self.clip.clone(),
            jitter: self.jitter,
            reference: self.reference,
        };
        let (mut width, mut height) = self.size;
        let cameras = match &scene {
            Some(s) => {
                // The scene fixes what it describes; explicit TF and shading options still override it.
                settings.step = s.step * self.step;
                settings.shading = if self.shading == "off" {
                    None
                } else {
                    s.shading.map(shade_with)
                };
                settings.background = s.background;
                (width, height) = (s.width, s.height);
                s.cameras.clone()
            }
            None => {
                let orbit = |az: f64| Orbit {
                    azimuth: az,
                    elevation: self.elevation,
                    zoom: self.zoom,
                    pan: self.pan.unwrap_or([0.0, 0.0]),
                    perspective: (self.projection == "perspective").then_some(self.fov),
                };
                let g = vol.geometry();
                (0..frames.max(1))
                    .map(|i| {
                        let az = self.azimuth + 360.0 * i as f64 / frames.max(1) as f64;
                        match self.view {
                            Some(v) => Camera::axis(g, v, &orbit(0.0)),
                            None => Camera::orbit(g, &orbit(az)),
                        }
                    })
                    .collect()
            }
        };
        if self.view.is_some() && frames > 1 {
            bail!("--view and --turntable do not combine (a turntable orbits)");
        }
        let layout = if self.layout == "linear" {
            MemoryLayout::Linear
        } else {
            MemoryLayout::Bricked
        };
        let renderer = Renderer::with_layout(vol, layout);
        Ok(Job {
            loaded,
            renderer,
            tf,
            tf_name,
            settings,
            width,
            height,
            cameras,
        })
    }
}

/// A `vge view` session and its volume, loaded.
pub fn read_session(path: &Path) -> Result<(vge_view::Session, Loaded)> {
    let s = vge_view::Session::read(path).map_err(anyhow::Error::msg)?;
    let o = s.volume.options().map_err(anyhow::Error::msg)?;
    let loaded = vge_io::load(&s.volume.path, &o)
        .with_context(|| format!("{}: loading its volume", path.display()))?;
    Ok((s, loaded))
}

/// The job a `vge view` session describes.
pub fn session_job(path: &Path) -> Result<Job> {
    let (s, loaded) = read_session(path)?;
    let vol = &loaded.volume;
    let min_spacing = vol.min_spacing();
    let settings = s
        .render
        .settings(min_spacing)
        .map_err(|e| anyhow!("{}: render: {e}", path.display()))?;
    let cameras = vec![Camera::orbit(vol.geometry(), &s.camera.orbit())];
    let renderer = Renderer::new(vol);
    Ok(Job {
        renderer,
        tf: s.tf,
        tf_name: format!("session {}", path.display()),
        settings,
        width: s.render.width,
        height: s.render.height,
        cameras,
        loaded,
    })
}

/// Arguments of `vge render`.
#[derive(clap::Args)]
pub struct Args {
    /// The volume (file or folder). Default: the embedded engine CT.
    pub path: Option<PathBuf>,
    /// The PNG to write.
    #[arg(long, default_value = "vge.png", help_heading = "Output")]
    pub out: PathBuf,
    /// Also write the linear float image (RGB PFM).
    #[arg(long, value_name = "FILE", help_heading = "Output")]
    pub out_float: Option<PathBuf>,
    /// Render N frames around the volume: OUT_000.png ... and an animated PNG at OUT.
    #[arg(long, value_name = "N", help_heading = "Output")]
    pub turntable: Option<usize>,
    /// Which frame of a --scene to render.
    #[arg(long, value_name = "K", help_heading = "Scene")]
    pub frame: Option<usize>,
    /// Render a `vge view` session (volume, TF, camera, settings and size) exactly as the viewer
    /// showed it.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["path", "scene", "preset", "tf", "turntable"], help_heading = "Scene")]
    pub session: Option<PathBuf>,
    /// Print the statistics.
    #[arg(long, help_heading = "Output")]
    pub stats: bool,
    /// Print the statistics as one JSON object.
    #[arg(long, help_heading = "Output")]
    pub json: bool,
    #[command(flatten)]
    pub view: ViewArgs,
    #[command(flatten)]
    pub load: LoadArgs,
}

impl Job {
    /// The TF-dependent state, with adaptive step maps through the cache.
    pub fn prepare(
        &self,
        no_cache: bool,
    ) -> (vge_render::Prepared, Option<crate::stepcache::Report>) {
        if self.settings.accel == Accel::Adaptive && !self.settings.reference {
            let (codes, report) = crate::stepcache::codes(
                &self.renderer,
                &self.loaded.volume,
                &self.tf,
                &self.settings,
                !no_cache,
            );
            let mut p = self
                .renderer
                .prepare_with(&self.tf, &self.settings, Some(codes));
            p.encode_ms = report.encode_ms;
            (p, Some(report))
        } else {
            (self.renderer.prepare(&self.tf, &self.settings), None)
        }
    }
}

/// Refuses to replace a file that is not an image vge could have written.
pub fn check_output(path: &Path) -> Result<()> {
    if path.is_dir() {
        bail!("{}: is a folder", path.display());
    }
    if !vge_render::may_replace(path) {
        bail!(
            "{}: exists and is not a PNG or PFM image; vge will not overwrite it (choose another --out)",
            path.display()
        );
    }
    Ok(())
}

/// The JSON statistics of a frame.
pub fn stats_json(job: &Job, frame: &Frame, prep_ms: (f64, f64, f64)) -> serde_json::Value {
    let s = &frame.stats;
    json!({
        "ms": s.ms,
        "rays": s.rays,
        "rays_hit": s.rays_hit,
        "samples": s.counts.samples,
        "visits": s.counts.visits,
        "leaps": s.counts.leaps,
        "terminated": s.counts.terminated,
        "samples_per_voxel": s.samples_per_voxel(),
        "visits_per_voxel": s.visits_per_voxel(),
        "voxels": s.voxels,
        "dims": job.loaded.volume.dims(),
        "format": job.loaded.format.name(),
        "width": frame.image.width,
        "height": frame.image.height,
        "tf": job.tf_name,
        "step": job.settings.step,
        "accel": format!("{:?}", job.settings.accel),
        "reference": job.settings.reference,
        "mask_ms": prep_ms.0,
        "distance_ms": prep_ms.1,
        "encode_ms": prep_ms.2,
    })
}

/// Runs `vge render`.
pub fn run(a: Args) -> Result<()> {
    let frames = a.turntable.unwrap_or(1);
    if a.turntable == Some(0) {
        bail!("--turntable needs at least 1 frame");
    }
    if a.frame.is_some() && a.view.scene.is_none() {
        bail!("--frame selects a frame of a --scene");
    }
    let job = match &a.session {
        Some(p) => session_job(p)?,
        None => a.view.job(a.path.as_deref(), &a.load, frames)?,
    };
    let mut cameras = job.cameras.clone();
    if let Some(k) = a.frame {
        let c = *cameras
            .get(k)
            .ok_or_else(|| anyhow!("--frame {k}: the scene has {} frames", cameras.len()))?;
        cameras = vec![c];
    } else if a.view.scene.is_some() && a.turntable.is_none() {
        cameras.truncate(1);
    }
    check_output(&a.out)?;
    if let Some(f) = &a.out_float {
        check_output(f)?;
    }
    let (prep, cache) = job.prepare(a.view.no_cache);
    let mut images = Vec::new();
    let mut last = None;
    for (i, cam) in cameras.iter().enumerate() {
        let frame = job
            .renderer
            .render(&prep, cam, job.width, job.height, &job.settings);
        if cameras.len() > 1 {
            let p = numbered(&a.out, i);
            check_output(&p)?;
            frame.image.write_png(&p)?;
        }
        images.push(frame.image.clone());
        last = Some(frame);
    }
    let frame = last.expect("at least one camera");
    if images.len() > 1 {
        write_apng(&a.out, &images, 100)?;
    } else {
        frame.image.write_png(&a.out)?;
    }
    if let Some(f) = &a.out_float {
        frame.image.write_pfm(f)?;
    }
    let mut j = stats_json(
        &job,
        &frame,
        (prep.mask_ms, prep.distance_ms, prep.encode_ms),
    );
    if let Some(c) = &cache {
        j["step_map_cached"] = serde_json::json!(c.hit);
        j["step_map_file"] = serde_json::json!(c.path.display().to_string());
        if let Some(m) = &c.miss {
            j["step_map_rebuilt_because"] = serde_json::json!(m);
        }
    }
    if a.json {
        println!("{j}");
    } else {
        eprintln!(
            "wrote {} ({}x{}, {} frame{})",
            a.out.display(),
            job.width,
            job.height,
            images.len(),
            if images.len() > 1 { "s" } else { "" }
        );
        if a.stats {
            let s = &frame.stats;
            println!(
                "ms {:.1}  rays {}  samples {}  visits {}  leaps {}  samples/voxel {:.3}  tf {}",
                s.ms,
                s.rays,
                s.counts.samples,
                s.counts.visits,
                s.counts.leaps,
                s.samples_per_voxel(),
                job.tf_name
            );
        }
    }
    Ok(())
}

/// `out.png` -> `out_007.png`.
fn numbered(out: &Path, i: usize) -> PathBuf {
    let stem = out.file_stem().unwrap_or_default().to_string_lossy();
    let ext = out
        .extension()
        .map_or(String::from("png"), |e| e.to_string_lossy().into_owned());
    out.with_file_name(format!("{stem}_{i:03}.{ext}"))
}
