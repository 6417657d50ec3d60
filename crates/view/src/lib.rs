//! The vge viewer: an eframe/egui window (the glow backend, which also runs on Mesa's software
//! OpenGL under Xvfb) around vge-render.
//!
//! - A background thread renders ([`worker`]), so the interface never waits for a frame; the
//!   latest finished frame is shown.
//! - While the view moves, frames are rendered smaller to hold a target frame rate, then once at
//!   full size when it rests. Screenshots are always full quality.
//! - A transfer-function edit rebuilds the acceleration maps on a helper thread; meanwhile frames
//!   use a safe mode (no leaping), never stale maps.
//! - The whole state is a [`Session`], saved and loaded as JSON; `vge render --session` renders it.
//! - Headless runs (`--frames N --orbit --screenshot`) drive a scripted orbit, for tests and demos
//!   ([`Headless`]).
#![forbid(unsafe_code)]

mod app;
mod playback;
mod script;
pub mod tfedit;
pub mod worker;

use std::path::PathBuf;
use std::sync::{Arc, Mutex};

pub use script::Headless;
pub use vge_session as session;
pub use vge_session::Session;
use vge_volume::Volume;

/// How to open the window.
pub struct Options {
    /// The initial state (its volume is the one given to [`run`]).
    pub session: Session,
    /// The window's inner size, points.
    pub window: [f32; 2],
    /// A fixed render size instead of the panel's.
    pub size: Option<(usize, usize)>,
    /// Level of detail while moving.
    pub lod: bool,
    /// Its target frame rate.
    pub target_fps: f32,
    /// A scripted run, or `None` for a user's session.
    pub headless: Option<Headless>,
    /// The name of the preset the transfer function came from (`--preset`, or the automatic
    /// one), shown in the preset box; empty when it came from elsewhere.
    pub preset: String,
    /// A segmentation drawn with the volume (`vge view --labels`), its look edited in the panel.
    pub labels: Option<Labels>,
    /// An overlay drawn with the volume through its TF (`vge view --overlay`).
    pub overlay: Option<(vge_render::Overlay, vge_transfer::TransferFunction)>,
    /// The time points of the volume's file (1 without a time axis): more than one shows a
    /// time slider and play/pause.
    pub times: usize,
    /// The volume given is a coarser level of an OME-Zarr pyramid (its session's
    /// `volume.level`): load the finer levels one at a time on a helper thread, each shown as it
    /// arrives with the view and transfer function kept, down to this one (progressive
    /// refinement; the window never waits for a level).
    pub refine_to: Option<usize>,
}

/// A segmentation for the window: the label map on the volume's grid, the labels' look, and
/// their names.
pub struct Labels {
    /// The label map ([`vge_render::LabelMap::new`] for the volume given to [`run`]).
    pub map: vge_render::LabelMap,
    /// How the labels look at the start.
    pub style: vge_render::LabelStyle,
    /// The labels' names, by value, where a table gives them.
    pub names: std::collections::BTreeMap<u32, String>,
    /// The label volume's file (a saved session names it).
    pub path: std::path::PathBuf,
}

/// What a run measured.
#[derive(Clone, Debug, Default)]
pub struct Outcome {
    /// Frames drawn by the scripted run.
    pub frames: usize,
    /// Their rate.
    pub fps: f64,
    /// The render time of the last one, ms.
    pub last_ms: f64,
    /// The level-of-detail scale at the end (1: full size).
    pub lod_scale: f32,
    /// The screenshot written.
    pub screenshot: Option<PathBuf>,
    /// The pyramid levels progressive refinement showed, in turn (empty without it).
    pub levels: Vec<usize>,
    /// An error of the run (a screenshot that could not be written).
    pub error: Option<String>,
    /// The state at the end, its size that of the last full-quality frame.
    pub session: Option<Session>,
}

/// What to do without a display, for the messages that need it.
const NO_DISPLAY_HINT: &str = "run it on a desktop, or under a virtual display: \
    xvfb-run -a vge view ... (headless runs too: --frames N --screenshot out.png); \
    vge render needs no display";

/// Refuses, before any work, when no display can be reached: on Linux and the BSDs neither
/// `DISPLAY` nor `WAYLAND_DISPLAY` nor `WAYLAND_SOCKET` is set.
pub fn check_display() -> anyhow::Result<()> {
    if cfg!(all(unix, not(target_os = "macos")))
        && ["DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"]
            .iter()
            .all(|v| std::env::var_os(v).is_none_or(|x| x.is_empty()))
    {
        anyhow::bail!(
            "no display found (DISPLAY and WAYLAND_DISPLAY are not set): {NO_DISPLAY_HINT}"
        );
    }
    Ok(())
}

/// Opens the window on `volume` and runs until it is closed (or the scripted run ends).
pub fn run(volume: Volume, o: Options) -> anyhow::Result<Outcome> {
    check_display()?;
    let outcome = Arc::new(Mutex::new(Outcome::default()));
    let out = outcome.clone();
    let source = o.session.volume.clone();
    let mut loaded = app::Loaded::new(volume, source, o.times);
    let labels = o.labels.as_ref().map(app::LabelPanel::new);
    if let Some(l) = &o.labels {
        // The window is the renderer's only user yet: it takes the map before it is shared.
        std::sync::Arc::get_mut(&mut loaded.renderer)
            .expect("a new renderer has one owner")
            .set_labels(Some(l.map.clone()))
            .map_err(|e| anyhow::anyhow!("--labels: {e}"))?;
    }
    if let Some(ov) = &o.overlay {
        std::sync::Arc::get_mut(&mut loaded.renderer)
            .expect("a new renderer has one owner")
            .set_overlay(Some(ov.clone()))
            .map_err(|e| anyhow::anyhow!("--overlay: {e}"))?;
    }
    let native = eframe::NativeOptions {
        viewport: eframe::egui::ViewportBuilder::default()
            .with_inner_size(o.window)
            .with_title("vge"),
        renderer: eframe::Renderer::Glow,
        ..Default::default()
    };
    eframe::run_native(
        "vge",
        native,
        Box::new(move |cc| Ok(Box::new(app::App::new(cc, loaded, o, out, labels)))),
    )
    .map_err(|e| anyhow::anyhow!("the window could not open ({e}): {NO_DISPLAY_HINT}"))?;
    let o = outcome.lock().expect("outcome").clone();
    Ok(o)
}
