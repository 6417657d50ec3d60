//! `vge view`: the interactive window (vge-view), and its headless scripted runs.

use std::path::PathBuf;

use anyhow::{Result, bail};
use serde_json::json;
use vge_session::{CameraState, RenderState, Session, VolumeSource};
use vge_view::{Headless, Options};

use crate::args::{Switch, TfArgs, parse_size};
use crate::input::{self, LoadArgs};
use crate::job::read_session;

/// Arguments of `vge view`.
#[derive(clap::Args)]
pub struct Args {
    /// The volume (file or folder). Default: the embedded engine CT.
    pub path: Option<PathBuf>,
    #[command(flatten)]
    pub transfer: TfArgs,
    /// Open a saved session (volume, TF, camera, settings) instead.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["path", "preset", "tf"])]
    pub session: Option<PathBuf>,
    /// The world axis kept up, which the orbit turns about: +x, -x, +y, -y, +z, -z [default: +z].
    #[arg(long, value_name = "AXIS", value_parser = |s: &str| s.parse::<vge_render::Up>(), allow_hyphen_values = true, conflicts_with = "session")]
    pub up: Option<vge_render::Up>,
    /// Render at this fixed size (N or WxH) instead of the window's.
    #[arg(long, value_name = "N|WxH", value_parser = parse_size)]
    pub size: Option<(usize, usize)>,
    /// The window's size in points, WxH.
    #[arg(long, value_name = "WxH", default_value = "1280x800", value_parser = parse_size)]
    pub window: (usize, usize),
    /// Level of detail while the view moves: smaller frames to hold --target-fps.
    #[arg(long, value_enum, default_value_t = Switch::On)]
    pub lod: Switch,
    /// The frame rate level of detail aims for.
    #[arg(long, default_value_t = 30.0)]
    pub target_fps: f32,
    /// Of an OME-Zarr pyramid: open a coarse level at once (the finest of at most 128^3
    /// voxels), then load and show the finer ones, one at a time, down to the finest that fits
    /// in memory. Off, or with --pyramid-level, the level asked for (0 by default) is opened.
    #[arg(long, value_enum, default_value_t = Switch::On)]
    pub progressive: Switch,
    /// Headless run: draw N frames, then exit (with --orbit, turning the camera 360/N degrees a frame).
    #[arg(long, value_name = "N")]
    pub frames: Option<usize>,
    /// Headless run: orbit the camera.
    #[arg(long, requires = "frames")]
    pub orbit: bool,
    /// Headless run: write the last frame at full quality to this PNG.
    #[arg(long, value_name = "PNG", requires = "frames")]
    pub screenshot: Option<PathBuf>,
    /// Headless run: write a picture of the whole window at the end (PNG).
    #[arg(long, value_name = "PNG", requires = "frames")]
    pub window_shot: Option<PathBuf>,
    /// Headless run: save the final state as a session (`vge render --session` renders it).
    #[arg(long, value_name = "FILE", requires = "frames")]
    pub save_session: Option<PathBuf>,
    /// Print the headless run's measurements as one JSON object.
    #[arg(long, requires = "frames")]
    pub json: bool,
    #[command(flatten)]
    pub labels: crate::labels::LabelArgs,
    #[command(flatten)]
    pub load: LoadArgs,
}

/// The orbit that shows a volume one voxel thin along exactly one axis face-on, as
/// `Camera::face_on` does for axis-aligned volumes (an axial slice from above with anterior up,
/// the others with +z up); `None` for other volumes.
fn face_on(dims: [usize; 3]) -> Option<CameraState> {
    let thin: Vec<usize> = (0..3).filter(|&a| dims[a] == 1).collect();
    let (up, azimuth) = match thin[..] {
        [0] => (vge_render::Up::PosZ, 90.0),
        [1] => (vge_render::Up::PosZ, 180.0),
        [2] => (vge_render::Up::NegY, 180.0),
        _ => return None,
    };
    Some(CameraState {
        up,
        azimuth,
        elevation: 0.0,
        ..CameraState::default()
    })
}

/// Voxels of the level progressive refinement opens first (at most).
const FIRST_LEVEL_VOXELS: u64 = 128 * 128 * 128;

/// Progressive refinement of `path`: the level to open first and the finest to refine down to
/// (the finest whose renderer fits in memory); `None` when the file is not a pyramid of more
/// than one level, or the first would be level 0.
fn progressive(a: &Args, path: &std::path::Path) -> Result<Option<(usize, usize)>> {
    let opts = a.load.options()?;
    if !a.progressive.on()
        || a.session.is_some()
        || a.load.pyramid_level.is_some()
        || a.labels.labels.is_some()
        || a.labels.overlay.is_some()
        || vge_io::format_of(path, &opts)? != Some(vge_io::Format::OmeZarr)
    {
        return Ok(None);
    }
    let levels = vge_io::zarr::open(path)?.levels;
    let voxels = |l: &vge_io::zarr::Level| l.dims.iter().map(|&d| d as u64).product::<u64>();
    let first = levels
        .iter()
        .position(|l| voxels(l) <= FIRST_LEVEL_VOXELS)
        .unwrap_or(levels.len() - 1);
    let finest = levels
        .iter()
        .position(|l| crate::job::check_memory(l.dims, l.dtype, None).is_ok())
        .unwrap_or(first)
        .min(first);
    Ok((first > finest).then_some((first, finest)))
}

/// The session a command line describes, its volume, the preset its TF came from (empty
/// for a session or a TF file), the file's time points, and the level progressive refinement
/// goes down to.
fn initial(a: &Args) -> Result<(Session, vge_volume::Volume, String, usize, Option<usize>)> {
    if let Some(p) = &a.session {
        let (s, loaded) = read_session(p)?;
        let times = loaded.series.map_or(1, |s| s.times);
        return Ok((s, loaded.volume, String::new(), times, None));
    }
    let path = match &a.path {
        Some(p) => p.clone(),
        None => input::default_volume_path()?,
    };
    let refine = progressive(a, &path)?;
    let mut load = a.load.clone();
    if let Some((first, _)) = refine {
        load.pyramid_level = Some(first);
    }
    let loaded = input::load(Some(&path), &load)?;
    let (tf, name) = a.transfer.resolve(&loaded.volume)?;
    // The preset in effect: the one asked for, or the automatic one; a TF file is none.
    let preset = match (&a.transfer.preset, &a.transfer.tf) {
        (Some(p), _) => p.to_ascii_lowercase(),
        (None, Some(_)) => String::new(),
        (None, None) => name.trim_end_matches(crate::args::AUTO_SUFFIX).to_string(),
    };
    let path = path.canonicalize().unwrap_or(path);
    let s = Session {
        volume: VolumeSource::new(&path, &load.options()?),
        tf,
        camera: match (a.up, face_on(loaded.volume.dims())) {
            // A single slice, face-on (as `vge render` shows it), unless an up is asked for.
            (None, Some(c)) => c,
            (up, _) => CameraState {
                up: up.unwrap_or_default(),
                ..CameraState::default()
            },
        },
        render: RenderState::default(),
        labels: None,
    };
    let times = loaded.series.map_or(1, |s| s.times);
    Ok((s, loaded.volume, preset, times, refine.map(|r| r.1)))
}

/// Runs `vge view`.
pub fn run(a: Args) -> Result<()> {
    if a.frames == Some(0) {
        bail!("--frames needs at least 1");
    }
    if !(a.target_fps.is_finite() && a.target_fps > 0.0 && a.target_fps <= 240.0) {
        bail!("--target-fps must be in (0, 240]");
    }
    for p in a.screenshot.iter().chain(&a.window_shot) {
        crate::output::check_output(p, crate::output::Kind::Png)?;
    }
    vge_view::check_display()?;
    let (mut session, volume, preset, times, refine_to) = initial(&a)?;
    crate::job::check_memory(volume.dims(), volume.dtype(), None)?;
    let settings = vge_render::Settings::default();
    let g = volume.geometry().clone();
    let scan_path = session.volume.path.clone();
    let labels = match (&session.labels, &a.session) {
        (Some(state), Some(file)) if a.labels.labels.is_none() => Some(
            crate::labels::from_session(state, &g, a.load.max_voxels, file)?,
        ),
        _ => a
            .labels
            .load(&g, a.load.max_voxels, &settings, &scan_path)?,
    }
    .map(|l| vge_view::Labels {
        map: l.map,
        style: l.style,
        names: l.names,
        path: l.path.canonicalize().unwrap_or(l.path),
    });
    let overlay = a.labels.load_overlay(&g, a.load.max_voxels, &settings)?;
    if a.labels.labels_only {
        session.tf = crate::labels::transparent_tf();
    }
    let o = Options {
        times,
        refine_to,
        labels,
        overlay,
        preset,
        session,
        window: [a.window.0 as f32, a.window.1 as f32],
        size: a.size,
        lod: a.lod.on(),
        target_fps: a.target_fps,
        headless: a.frames.map(|frames| Headless {
            frames,
            orbit: a.orbit,
            screenshot: a.screenshot.clone(),
            window_shot: a.window_shot.clone(),
        }),
    };
    let out = vge_view::run(volume, o)?;
    if let Some(e) = out.error {
        bail!(e);
    }
    if let Some(n) = a.frames {
        if out.frames < n {
            bail!("the window closed after {} of {n} frames", out.frames);
        }
        if let (Some(p), Some(s)) = (&a.save_session, &out.session) {
            s.write(p).map_err(anyhow::Error::msg)?;
        }
        if a.json {
            println!(
                "{}",
                json!({
                    "frames": out.frames, "fps": out.fps, "last_ms": out.last_ms,
                    "lod": a.lod.on(), "lod_scale": out.lod_scale,
                    "screenshot": out.screenshot,
                    "levels_shown": out.levels,
                })
            );
        } else {
            println!(
                "{} frames at {:.1} fps (last frame {:.1} ms, level of detail {}{})",
                out.frames,
                out.fps,
                out.last_ms,
                a.lod,
                if a.lod.on() {
                    format!(", scale {:.2}", out.lod_scale)
                } else {
                    String::new()
                }
            );
            if let Some(p) = out.screenshot {
                println!("wrote {}", p.display());
            }
        }
    }
    Ok(())
}
