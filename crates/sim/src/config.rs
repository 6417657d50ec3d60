//! The simulator's parameters, their defaults and where they come from, from the command line or
//! a TOML file (unknown keys are rejected).

use serde::Deserialize;

/// When new rays enter the queue.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Refill {
    /// The next 8x8 bundle only once every ray of the current one is done (the paper's
    /// bundle-at-a-time queue; its tails leave the pipeline idle).
    Strict,
    /// The next bundle's rays as soon as the queue holds fewer than `watermark` rays.
    Watermark,
}

/// How the next ray to issue is chosen among the ready ones.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Sort {
    /// The ready ray nearest the viewer (smallest depth along its ray): the paper's re-sorting
    /// by depth, which keeps a bundle's rays in the same memory pages.
    Depth,
    /// First ready, first issued.
    Fifo,
}

/// How a voxel memory's addresses map to its rows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RowLayout {
    /// A row holds a brick of `row_brick`³ half-resolution voxels (ALGORITHMS.md §4.3).
    Bricked,
    /// A row holds `row_brick`³ consecutive half-resolution voxels, x fastest.
    Linear,
}

vge_render::name_table!(Refill, "refill", [Strict => "strict", Watermark => "watermark"]);
vge_render::name_table!(Sort, "sort", [Depth => "depth", Fifo => "fifo"]);
vge_render::name_table!(RowLayout, "mem_layout", [Bricked => "bricked", Linear => "linear"]);

/// Every parameter of the model. Defaults: ALGORITHMS.md §4.2-4.3 (SDRAM-era timings at
/// 100 MHz; the paper gives only the 10 ns clock, the 8x8 bundles and depth sorting).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// Clock in MHz (the paper: 10 ns).
    pub clock_mhz: f64,
    /// Rays the queue holds (default one 8x8 bundle).
    pub queue: usize,
    /// Rays per bundle edge (the paper: 8).
    pub bundle: usize,
    /// Refill policy.
    pub refill: Refill,
    /// Watermark for `Refill::Watermark`.
    pub watermark: usize,
    /// Issue order.
    pub sort: Sort,
    /// Ready rays the address stage may try, in issue order, when the first one's banks are
    /// busy opening a row (1: strictly in order; the head ray blocks the pipeline).
    pub lookahead: usize,
    /// Cycles for popping a ray and generating its address.
    pub address: u32,
    /// Memory latency of a cube read when every bank hits its open row.
    pub mem_hit: u32,
    /// Memory latency when a bank misses (precharge + activate + CAS).
    pub mem_miss: u32,
    /// Banks per voxel memory (8 parity-interleaved memories, so a cube is one access each).
    pub banks: usize,
    /// Edge, in half-resolution voxels, of the brick that one memory row holds (8: 16³ voxels).
    pub row_brick: usize,
    /// Rows as bricks or as runs of consecutive addresses.
    pub layout: RowLayout,
    /// Cycles to update the ray position (t += code · Δs) and test its bounds.
    pub update: u32,
    /// Back end: trilinear interpolation.
    pub interpolate: u32,
    /// Back end: gradient.
    pub gradient: u32,
    /// Back end: classification (table lookup).
    pub classify: u32,
    /// Back end: shading.
    pub shade: u32,
    /// Back end: compositing (its result tells the address stage to stop the ray).
    pub composite: u32,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            clock_mhz: 100.0,
            queue: 64,
            bundle: 8,
            refill: Refill::Strict,
            watermark: 32,
            sort: Sort::Depth,
            lookahead: 1,
            address: 1,
            mem_hit: 4,
            mem_miss: 10,
            banks: 4,
            row_brick: 8,
            layout: RowLayout::Bricked,
            update: 2,
            interpolate: 3,
            gradient: 3,
            classify: 1,
            shade: 4,
            composite: 2,
        }
    }
}

/// The most rays the queue may hold: the model allocates per queued ray, so a huge queue is an
/// allocation the machine may not have (the paper's queue holds 64).
pub const MAX_QUEUE: usize = 1 << 16;

/// A parameter that cannot work.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct ConfigError(pub String);

impl Config {
    /// Reads a TOML file's text (keys as the field names; unknown keys are errors).
    pub fn from_toml(text: &str, source: &str) -> Result<Config, ConfigError> {
        let c: Config = toml::from_str(text).map_err(|e| ConfigError(format!("{source}: {e}")))?;
        c.validate()
            .map_err(|e| ConfigError(format!("{source}: {}", e.0)))?;
        Ok(c)
    }

    /// The issue-to-ready loop latency of a ray with all banks hitting.
    pub fn loop_latency(&self) -> u32 {
        self.address + self.mem_hit + self.update
    }

    /// Cycles from issue to the composite result (when a termination becomes known).
    pub fn feedback_latency(&self, mem: u32) -> u32 {
        self.address
            + mem
            + self.interpolate
            + self.gradient
            + self.classify
            + self.shade
            + self.composite
    }

    /// Rejects parameters that cannot work.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |m: &str| Err(ConfigError(m.to_string()));
        if !(self.clock_mhz.is_finite() && self.clock_mhz > 0.0 && self.clock_mhz <= 1e6) {
            return bad("clock_mhz must be in (0, 1000000]");
        }
        if self.queue == 0 || self.queue > MAX_QUEUE {
            return bad(&format!(
                "queue must hold 1..={MAX_QUEUE} rays (the paper's holds 64)"
            ));
        }
        if self.bundle == 0 || self.bundle > 64 {
            return bad("bundle must be 1..=64 rays per edge");
        }
        if self.watermark == 0 || self.watermark > self.queue {
            return bad("watermark must be 1..=queue");
        }
        if self.lookahead == 0 || self.lookahead > self.queue {
            return bad("lookahead must be 1..=queue");
        }
        if self.banks == 0 || self.banks > 64 {
            return bad("banks must be 1..=64");
        }
        if self.row_brick == 0 || !self.row_brick.is_power_of_two() {
            return bad("row_brick must be a power of two");
        }
        if self.mem_hit == 0 || self.mem_miss < self.mem_hit {
            return bad("mem_hit must be at least 1 and mem_miss at least mem_hit");
        }
        if self.row_brick > 64 {
            return bad("row_brick must be at most 64");
        }
        let latencies = [
            ("address", self.address),
            ("mem_miss", self.mem_miss),
            ("update", self.update),
            ("interpolate", self.interpolate),
            ("gradient", self.gradient),
            ("classify", self.classify),
            ("shade", self.shade),
            ("composite", self.composite),
        ];
        if let Some((name, v)) = latencies.iter().find(|(_, v)| *v > 1000) {
            return bad(&format!(
                "{name} = {v}: latencies above 1000 cycles are not supported"
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn toml_overrides_and_rejects_unknown_keys() {
        let c = Config::from_toml(
            "queue = 16\nmem_miss = 20\nrefill = \"watermark\"\nwatermark = 8\n",
            "t.toml",
        )
        .unwrap();
        assert_eq!((c.queue, c.mem_miss, c.refill), (16, 20, Refill::Watermark));
        assert_eq!(c.bundle, 8);
        let e = Config::from_toml("queue_size = 16\n", "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("t.toml") && e.contains("queue_size"), "{e}");
        assert!(Config::from_toml("queue = 0\n", "t").is_err());
        // Extreme values are refused by the check, naming the file and the key, before the
        // model allocates anything.
        for (toml, key) in [
            ("queue = 4294967295\n", "queue"),
            ("queue = 18446744073709551615\n", "queue"),
            ("shade = 4294967295\n", "shade"),
            ("row_brick = 1073741824\n", "row_brick"),
            ("clock_mhz = inf\n", "clock_mhz"),
            ("clock_mhz = nan\n", "clock_mhz"),
        ] {
            let e = Config::from_toml(toml, "x.toml").unwrap_err().0;
            assert!(e.starts_with("x.toml: ") && e.contains(key), "{toml}: {e}");
        }
        assert!(Config::from_toml("clock_mhz = 0.0\n", "t").is_err());
        assert!(Config::from_toml("mem_hit = 5\nmem_miss = 4\n", "t").is_err());
    }

    #[test]
    fn the_toml_names_are_the_name_tables() {
        for (r, n) in Refill::ALL.iter().zip(Refill::NAMES) {
            let c = Config::from_toml(&format!("refill = \"{n}\"\n"), "t").unwrap();
            assert_eq!((c.refill, n.parse::<Refill>().unwrap()), (*r, *r));
        }
        for (o, n) in Sort::ALL.iter().zip(Sort::NAMES) {
            let c = Config::from_toml(&format!("sort = \"{n}\"\n"), "t").unwrap();
            assert_eq!((c.sort, n.parse::<Sort>().unwrap()), (*o, *o));
        }
        for (l, n) in RowLayout::ALL.iter().zip(RowLayout::NAMES) {
            let c = Config::from_toml(&format!("layout = \"{n}\"\n"), "t").unwrap();
            assert_eq!((c.layout, n.parse::<RowLayout>().unwrap()), (*l, *l));
        }
    }
}
