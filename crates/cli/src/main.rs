//! The `vge` command line: load, inspect, convert (and, as vge grows, render, compare, encode,
//! bench, sim, view) volumes.
#![forbid(unsafe_code)]

mod args;
mod cmd;
mod input;
mod job;
mod labels;
mod numbers;
mod output;
mod plot;
mod rss;
mod stepcache;
mod tf_choice;

use vge_cli::scene;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// vge: a real-time CPU volume renderer with adaptive, error-bounded sampling.
///
/// With no volume given, commands use the embedded default: the GE engine block CT
/// (256x256x128, u8; volvis.org).
#[derive(Parser)]
#[command(name = "vge", version, about, long_about = None, propagate_version = true)]
struct Cli {
    /// Worker threads (default: one per core). Results are identical whatever the count.
    #[arg(long, global = true, value_name = "N")]
    threads: Option<usize>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Show what a volume file holds: reader used, dims, type, spacing, orientation, value range,
    /// memory and a histogram.
    Info(cmd::info::Args),
    /// Convert a volume to NRRD (.nrrd, .nhdr; gzip) or MetaImage (.mha, .mhd), optionally to
    /// another voxel type.
    Convert(cmd::convert::Args),
    /// Render a volume to PNG (and PFM), one frame or a turntable, with statistics.
    Render(Box<cmd::render::Args>),
    /// Image error metrics of an image against a reference (E_rel, NRMSE, PSNR, SSIM, max, p99)
    /// and a difference heatmap.
    Compare(cmd::compare::Args),
    /// The paper's adaptive step codes: encode a volume under a transfer function (heuristic or
    /// exhaustive), with timings and the histogram of codes.
    Encode(cmd::encode::Args),
    /// Benchmarks: `bench frame` times frames of a turntable or of a peers' scene.
    Bench(cmd::bench::Args),
    /// The VGE hardware pipeline, simulated cycle by cycle on the renderer's own rays: cycles,
    /// efficiency, frame rate at the clock, samples, page hits, queue occupancy, stall causes;
    /// parameter sweeps with plots.
    Sim(Box<cmd::sim::Args>),
    /// A procedural volume of any size (Marschner-Lobb, a CT-like phantom, turbulence) written as
    /// NRRD slice by slice, never held in memory; the same bytes for the same arguments.
    Synth(cmd::synth::Args),
    /// The interactive window: orbit, zoom and pan with the mouse, presets and a transfer-function
    /// editor, level of detail, sessions, screenshots; `--frames N --orbit --screenshot` for
    /// headless scripted runs.
    View(Box<cmd::view::Args>),
}

/// The most worker threads `--threads` starts (each has its own stack; billions never start).
const MAX_THREADS: usize = 1024;

/// Output piped into a reader that stops early (`vge info | head -3`) ends the run quietly:
/// Rust ignores SIGPIPE, so printing to the closed pipe panics; this hook turns exactly that
/// panic into a silent exit, as a program killed by SIGPIPE would end, and leaves every other
/// panic to the default hook.
fn quiet_on_closed_stdout() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let p = info.payload();
        let msg = p
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| p.downcast_ref::<&str>().copied())
            .unwrap_or("");
        if msg.starts_with("failed printing to stdout") && msg.contains("Broken pipe") {
            std::process::exit(141);
        }
        default(info);
    }));
}

fn main() -> ExitCode {
    quiet_on_closed_stdout();
    let cli = Cli::parse();
    if let Some(n) = cli.threads {
        if !(1..=MAX_THREADS).contains(&n) {
            eprintln!("error: --threads must be 1..={MAX_THREADS}");
            return ExitCode::from(2);
        }
        if let Err(e) = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
        {
            eprintln!("error: cannot start {n} threads: {e}");
            return ExitCode::FAILURE;
        }
    }
    let result = match cli.command {
        Command::Info(a) => cmd::info::run(a),
        Command::Convert(a) => cmd::convert::run(a),
        Command::Synth(a) => cmd::synth::run(a),
        Command::Render(a) => cmd::render::run(*a),
        Command::Bench(a) => cmd::bench::run(a),
        Command::Compare(a) => cmd::compare::run(a),
        Command::Encode(a) => cmd::encode::run(a),
        Command::Sim(a) => cmd::sim::run(*a),
        Command::View(a) => cmd::view::run(*a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        // A distributed render failed; rank 0 has said why.
        #[cfg(feature = "mpi")]
        Err(e) if e.is::<cmd::render::distributed::Reported>() => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("error: {e}");
            for cause in e.chain().skip(1) {
                let (msg, top) = (cause.to_string(), e.to_string());
                if !top.contains(&msg) {
                    eprintln!("  caused by: {msg}");
                }
            }
            ExitCode::FAILURE
        }
    }
}
