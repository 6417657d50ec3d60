//! The arguments of `vge render`, shared by the one-process run and the distributed one.

use std::path::PathBuf;

use anyhow::{Result, anyhow};
use vge_render::Camera;

use crate::args::{SceneArgs, names};
use crate::input::LoadArgs;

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
    /// Render every time point of a file with a time axis (a 4-D NIfTI, NRRD or OME-Zarr),
    /// with the same camera and transfer function: OUT_000.png ... and an animated PNG at OUT.
    #[arg(long, conflicts_with_all = ["turntable", "time", "distributed", "session"], help_heading = "Output")]
    pub time_series: bool,
    /// Milliseconds each frame of an animated PNG shows.
    #[arg(long, value_name = "MS", default_value_t = 100, value_parser = clap::value_parser!(u16).range(1..), help_heading = "Output")]
    pub frame_ms: u16,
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
    /// Render over MPI ranks (started by mpirun): each rank reads and renders one brick of
    /// the volume, the bricks' images are composited sort-last and rank 0 writes the outputs.
    /// Needs a vge built with `--features mpi`.
    #[arg(long, help_heading = "Distributed")]
    pub distributed: bool,
    /// How the ranks' images composite: radix-k (rounds of at most --radix images), binary
    /// swap (rounds of 2: a power-of-two number of ranks), or direct send (one round).
    #[arg(
        long,
        default_value_t = Compositing::RadixK,
        value_parser = names::<Compositing>(),
        help_heading = "Distributed"
    )]
    pub compositing: Compositing,
    /// Where a brick's rays stop and refine in compositing mode: `global` (each rank first
    /// takes the opacity of the bricks in front of it that overlap it on screen, so its rays
    /// terminate and refine as one process's do: the same picture, but a rank waits for the
    /// ranks in front), or `local` (every rank on its own at once: no waiting, its rays
    /// integrate as if nothing were in front, a picture up to about 0.2 % E_rel from one
    /// process's and closer to the converged one).
    #[arg(
        long,
        value_enum,
        default_value = "global",
        help_heading = "Distributed"
    )]
    pub termination: Termination,
    /// The most images a radix-k round composites.
    #[arg(
        long,
        value_name = "K",
        default_value_t = 4,
        help_heading = "Distributed"
    )]
    pub radix: usize,
    /// How long a rank waits for the others at a step before it ends the run (a rank that
    /// died or never started would otherwise hang it).
    #[arg(long, value_name = "SECONDS", default_value_t = 600.0, value_parser = parse_timeout, help_heading = "Distributed")]
    pub rank_timeout: f64,
    /// Level of detail: render each brick of an OME-Zarr pyramid at the coarsest level that
    /// keeps the frame's E_rel against full resolution within PERCENT, by a bound estimated
    /// on a probe of a sixteenth of the rays (docs/big-data.md). 0 renders every brick at
    /// level 0.
    #[arg(long, value_name = "PERCENT", value_parser = parse_max_error, conflicts_with_all = ["session", "time_series", "distributed", "pyramid_level"], help_heading = "Big data")]
    pub max_error: Option<f64>,
    #[command(flatten)]
    // The frame's options (scene, camera, settings).
    pub options: SceneArgs,
    #[command(flatten)]
    pub load: LoadArgs,
}

/// `--max-error`: a percentage from 0 to 100.
fn parse_max_error(s: &str) -> Result<f64, String> {
    match s.trim_end_matches('%').parse::<f64>() {
        Ok(e) if (0.0..=100.0).contains(&e) => Ok(e),
        _ => Err(format!("'{s}' is not a percentage from 0 to 100")),
    }
}

/// `--rank-timeout`: a positive, finite number of seconds, at most a day.
fn parse_timeout(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(t) if t > 0.0 && t <= 86_400.0 => Ok(t),
        _ => Err(format!("'{s}' is not a number of seconds from 0 to 86400")),
    }
}

/// `--compositing`: the sort-last schedule of a distributed render.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Compositing {
    /// Radix-k rounds (any number of ranks).
    RadixK,
    /// Binary swap (a power of two).
    BinarySwap,
    /// Every rank sends to every other at once.
    DirectSend,
}

vge_render::name_table!(Compositing, "compositing", [
    RadixK => "radix-k",
    BinarySwap => "binary-swap",
    DirectSend => "direct-send",
]);

/// `--termination`: whether a distributed render's ranks take the opacity in front of them.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Termination {
    Global,
    Local,
}

/// The cameras to render: the job's, or one frame of a scene (`--frame K`, else its first unless
/// `--turntable` asks for its path).
impl Args {
    pub fn cameras(&self, all: &[Camera]) -> Result<Vec<Camera>> {
        let mut cameras = all.to_vec();
        if let Some(k) = self.frame {
            let c = *cameras
                .get(k)
                .ok_or_else(|| anyhow!("--frame {k}: the scene has {} frames", cameras.len()))?;
            cameras = vec![c];
        } else if self.options.scene.is_some() && self.turntable.is_none() {
            cameras.truncate(1);
        }
        Ok(cameras)
    }
}
