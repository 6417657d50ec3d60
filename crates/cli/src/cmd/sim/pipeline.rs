//! The simulator's parameters on the command line ([`HwArgs`]) and where they come from: the
//! defaults, then a TOML file, then the options ([`config`]).

use std::path::Path;

use crate::args::names;
use anyhow::{Context, Result};
use vge_sim::{Config, Refill, RowLayout, Sort};

/// Every pipeline parameter (defaults: docs/vge-sim.md).
#[derive(clap::Args, Default)]
pub struct HwArgs {
    /// Clock, MHz [default: 100, the paper's 10 ns].
    #[arg(long, help_heading = "Pipeline")]
    pub clock_mhz: Option<f64>,
    /// Rays the queue holds [default: 64, one 8x8 bundle].
    #[arg(long, help_heading = "Pipeline")]
    pub queue: Option<usize>,
    /// Rays per bundle edge [default: 8].
    #[arg(long, help_heading = "Pipeline")]
    pub bundle: Option<usize>,
    /// When rays enter: strict (the next bundles once the queue is empty) or watermark (as soon
    /// as fewer than --watermark rays are queued) [default: strict].
    #[arg(long, value_parser = names::<Refill>(), help_heading = "Pipeline")]
    pub refill: Option<Refill>,
    /// Occupancy below which watermark refill lets rays in [default: 32].
    #[arg(long, help_heading = "Pipeline")]
    pub watermark: Option<usize>,
    /// Issue order: depth (nearest the viewer first, the paper's re-sorting) or fifo
    /// [default: depth].
    #[arg(long, value_parser = names::<Sort>(), help_heading = "Pipeline")]
    pub sort: Option<Sort>,
    /// Ready rays the address stage may try, nearest first, when the first one's memory banks
    /// are busy opening a row [default: 1: strictly in order, the head ray blocks].
    #[arg(long, help_heading = "Pipeline")]
    pub lookahead: Option<usize>,
    /// Cycles to pop a ray and generate its address [default: 1].
    #[arg(long, help_heading = "Pipeline")]
    pub address: Option<u32>,
    /// Memory latency of a cube read when every row is open, cycles [default: 4]. A miss costs
    /// --mem-miss (by default this plus 6).
    #[arg(long, help_heading = "Pipeline")]
    pub mem_latency: Option<u32>,
    /// Memory latency when a row must be opened, cycles [default: 10].
    #[arg(long, help_heading = "Pipeline")]
    pub mem_miss: Option<u32>,
    /// Banks (open rows) per voxel memory [default: 4].
    #[arg(long, help_heading = "Pipeline")]
    pub banks: Option<usize>,
    /// Edge of the brick of half-resolution voxels one row holds, a power of two [default: 8].
    #[arg(long, help_heading = "Pipeline")]
    pub row_brick: Option<usize>,
    /// Row layout: bricked or linear [default: bricked].
    #[arg(long, value_parser = names::<RowLayout>(), help_heading = "Pipeline")]
    pub mem_layout: Option<RowLayout>,
    /// Cycles to update a ray's position and test its bounds [default: 2].
    #[arg(long, help_heading = "Pipeline")]
    pub update: Option<u32>,
    /// Back-end latencies, cycles: interpolation [default: 3].
    #[arg(long, help_heading = "Pipeline")]
    pub interpolate: Option<u32>,
    /// Gradient [default: 3].
    #[arg(long, help_heading = "Pipeline")]
    pub gradient: Option<u32>,
    /// Classification [default: 1].
    #[arg(long, help_heading = "Pipeline")]
    pub classify: Option<u32>,
    /// Shading [default: 4].
    #[arg(long, help_heading = "Pipeline")]
    pub shade: Option<u32>,
    /// Compositing [default: 2].
    #[arg(long, help_heading = "Pipeline")]
    pub composite: Option<u32>,
}

impl HwArgs {
    /// `base` with the given options applied.
    fn apply(&self, mut c: Config) -> Config {
        macro_rules! set {
            ($($f:ident),*) => { $( if let Some(v) = self.$f { c.$f = v; } )* };
        }
        set!(
            clock_mhz,
            queue,
            bundle,
            watermark,
            lookahead,
            address,
            mem_miss,
            banks,
            row_brick,
            update,
            interpolate,
            gradient,
            classify,
            shade,
            composite
        );
        if let Some(l) = self.mem_latency {
            if self.mem_miss.is_none() {
                c.mem_miss = l + c.mem_miss.saturating_sub(c.mem_hit);
            }
            c.mem_hit = l;
        }
        if let Some(r) = self.refill {
            c.refill = r;
        }
        if let Some(s) = self.sort {
            c.sort = s;
        }
        if let Some(l) = self.mem_layout {
            c.layout = l;
        }
        // A queue smaller than the default watermark lowers the watermark with it.
        if self.watermark.is_none() && c.watermark > c.queue {
            c.watermark = c.queue;
        }
        c
    }
}

/// The pipeline configuration: defaults, then the TOML file, then the command line.
pub fn config(path: Option<&Path>, hw: &HwArgs) -> Result<Config> {
    let base = match path {
        Some(p) => {
            let text =
                vge_volume::read_text(p).with_context(|| format!("reading {}", p.display()))?;
            let c: Config = toml::from_str(&text)
                .map_err(|e| anyhow::anyhow!("{}: {}", p.display(), e.to_string().trim_end()))?;
            c
        }
        None => Config::default(),
    };
    let c = hw.apply(base);
    c.validate().map_err(|e| match path {
        Some(p) => anyhow::anyhow!(
            "{} (with the command line's values): invalid pipeline parameter: {e}",
            p.display()
        ),
        None => anyhow::anyhow!("invalid pipeline parameter: {e}"),
    })?;
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_command_line_overrides_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("vge.toml");
        std::fs::write(&p, "queue = 16\nmem_miss = 30\n").unwrap();
        let hw = HwArgs {
            queue: Some(32),
            ..HwArgs::default()
        };
        let c = config(Some(&p), &hw).unwrap();
        assert_eq!((c.queue, c.mem_miss, c.watermark), (32, 30, 32));
        std::fs::write(&p, "queue = 16\nqueue_size = 3\n").unwrap();
        let e = config(Some(&p), &HwArgs::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("vge.toml") && e.contains("queue_size"), "{e}");
        let zero = HwArgs {
            clock_mhz: Some(0.0),
            ..HwArgs::default()
        };
        let e = config(None, &zero).unwrap_err().to_string();
        assert!(e.contains("clock_mhz"), "{e}");
    }
}
