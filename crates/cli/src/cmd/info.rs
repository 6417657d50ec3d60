//! `vge info`: what a volume holds and how it was read.

use std::path::PathBuf;

use anyhow::Result;
use serde_json::json;
use vge_io::Loaded;

use crate::input::{self, LoadArgs};
use crate::numbers::significant;

/// Arguments of `vge info`.
#[derive(clap::Args)]
pub struct Args {
    /// A volume file or folder (DICOM series, TIFF or numbered raw slices). Default: the embedded
    /// engine CT.
    pub path: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Histogram bins.
    #[arg(long, default_value_t = 64, value_parser = clap::value_parser!(u32).range(1..=4096))]
    pub bins: u32,
    /// The volume is a segmentation: list its label values, names and voxel counts (a
    /// 3D Slicer .seg.nrrd's segments are listed without it).
    #[arg(long)]
    pub labels: bool,
    /// Names for the labels listed: an ITK-SNAP, Slicer or JSON label table.
    #[arg(long, value_name = "FILE")]
    pub label_colors: Option<PathBuf>,
    #[command(flatten)]
    pub load: LoadArgs,
}

const BARS: [char; 8] = ['▁', '▂', '▃', '▄', '▅', '▆', '▇', '█'];

/// A sparkline of counts on a log scale (so that small peaks next to the background show).
pub fn sparkline(counts: &[u64]) -> String {
    let logs: Vec<f64> = counts.iter().map(|&c| ((c as f64) + 1.0).ln()).collect();
    let max = logs.iter().cloned().fold(0.0, f64::max);
    logs.iter()
        .zip(counts)
        .map(|(l, &c)| {
            if c == 0 {
                ' '
            } else {
                let i = if max > 0.0 {
                    (l / max * 7.0).round() as usize
                } else {
                    0
                };
                BARS[i.min(7)]
            }
        })
        .collect()
}

fn human_bytes(b: usize) -> String {
    let mut v = b as f64;
    for unit in ["B", "KiB", "MiB", "GiB"] {
        if v < 1024.0 || unit == "GiB" {
            return if unit == "B" {
                format!("{b} B")
            } else {
                format!("{v:.1} {unit}")
            };
        }
        v /= 1024.0;
    }
    unreachable!()
}

fn fmt3(v: [f64; 3]) -> String {
    format!("{} x {} x {}", human(v[0]), human(v[1]), human(v[2]))
}

/// A number for people: 6 significant digits, without float noise (`1.4062499999999947` is
/// `1.40625`, `7.5e-16` is `0`), no trailing zeros. `--json` keeps full precision.
fn human(v: f64) -> String {
    significant(v, 6)
}

/// Runs `vge info`.
pub fn run(a: Args) -> Result<()> {
    let loaded = input::load(a.path.as_deref(), &a.load)?;
    let path = match &a.path {
        Some(p) => p.clone(),
        None => input::default_volume_path()?,
    };
    let labels = labels_of(&a, &loaded, &path)?;
    let pyramid = match loaded.format {
        vge_io::Format::OmeZarr => Some(vge_io::zarr::open(&path)?),
        _ => None,
    };
    if a.json {
        let mut j = to_json(&loaded, &path, a.bins as usize);
        if let Some(p) = &pyramid {
            j["ome_zarr"] = json!({
                "version": p.version,
                "name": p.name,
                "level_read": a.load.pyramid_level.unwrap_or(0),
                "levels": p.levels.iter().map(|l| json!({
                    "path": l.path,
                    "dims": l.dims,
                    "spacing": l.spacing,
                    "origin": l.origin,
                    "chunk": l.chunk,
                    "shard": l.shard,
                    "dtype": l.dtype.name(),
                    "codecs": l.codecs,
                })).collect::<Vec<_>>(),
            });
        }
        if let Some(l) = &labels {
            j["labels"] = l
                .iter()
                .map(|(v, name, n)| json!({"value": v, "name": name, "voxels": n}))
                .collect();
        }
        println!("{}", serde_json::to_string(&j)?);
    } else {
        print_text(&loaded, &path, a.bins as usize);
        if let Some(p) = &pyramid {
            print_levels(p, a.load.pyramid_level.unwrap_or(0));
        }
        if let Some(l) = &labels {
            let fg = l.iter().filter(|(v, _, _)| *v != 0).count();
            println!("labels     {fg}");
            for (v, name, n) in l {
                let name = if *v == 0 { "(background)" } else { name };
                println!("  {v:>8}  {name:<24} {n} voxels");
            }
        }
    }
    Ok(())
}

/// The label values, names and voxel counts when the volume is a segmentation: `--labels`, a
/// `--label-colors` table, or a `.seg.nrrd`'s segments.
fn labels_of(
    a: &Args,
    l: &Loaded,
    path: &std::path::Path,
) -> Result<Option<Vec<(u32, String, u64)>>> {
    use anyhow::Context;
    let segments = vge_io::segment_table(path).ok().flatten();
    let table = match &a.label_colors {
        Some(p) => Some(
            vge_io::LabelTable::read(p)
                .with_context(|| format!("--label-colors {}", p.display()))?
                .0,
        ),
        None => segments,
    };
    if !a.labels && table.is_none() {
        return Ok(None);
    }
    let v = &l.volume;
    let counts = vge_render::label_counts(v.dims(), v.data().as_slice())
        .with_context(|| format!("{}: not a label volume", path.display()))?;
    let table = table.unwrap_or_default();
    Ok(Some(
        counts
            .into_iter()
            .map(|(v, n)| {
                let name = table.labels.get(&v).map_or("", |l| l.name.as_str());
                (v, name.to_string(), n)
            })
            .collect(),
    ))
}

fn to_json(l: &Loaded, path: &std::path::Path, bins: usize) -> serde_json::Value {
    let v = &l.volume;
    let g = v.geometry();
    let h = v.histogram(bins);
    json!({
        "path": path.display().to_string(),
        "format": l.format.name(),
        "files": l.files.len(),
        "dims": g.dims,
        "spacing": g.spacing,
        "origin": g.origin,
        "direction": g.direction,
        "dtype": v.dtype().name(),
        "range": [v.range().0, v.range().1],
        "units": v.meta.units,
        "modality": v.meta.modality,
        "rescale": v.meta.rescale.map(|r| json!({"slope": r.slope, "intercept": r.intercept})),
        "voxels": v.voxel_count(),
        "bytes": v.size_in_bytes(),
        "renderer_bytes": vge_render::memory_estimate(g.dims, v.dtype()),
        "histogram": {"min": h.min, "max": h.max, "counts": h.counts},
        "time": l.series.as_ref().map(|s| json!({
            "points": s.times,
            "read": s.time,
            "step": s.time_step,
            "unit": s.time_unit,
        })),
        "channels": l.series.as_ref().map(|s| json!({"count": s.channels, "read": s.channel})),
        "notes": l.notes,
        "warnings": v.meta.warnings,
    })
}

/// `time       3 points (0..2), 2.5 s apart; point 1 read`, and the channels' line, when the
/// file has those axes.
fn series_lines(s: &vge_io::Series) -> Vec<String> {
    let mut lines = Vec::new();
    if s.times > 1 {
        let apart = match (s.time_step, &s.time_unit) {
            (Some(t), Some(u)) => format!(", {} {u} apart", human(t)),
            (Some(t), None) => format!(", {} apart", human(t)),
            _ => String::new(),
        };
        lines.push(format!(
            "time       {} points (0..{}){apart}; point {} read (--time T)",
            s.times,
            s.times - 1,
            s.time
        ));
    }
    if s.channels > 1 {
        lines.push(format!(
            "channels   {} (0..{}); channel {} read (--channel C)",
            s.channels,
            s.channels - 1,
            s.channel
        ));
    }
    lines
}

fn print_text(l: &Loaded, path: &std::path::Path, bins: usize) {
    let v = &l.volume;
    let g = v.geometry();
    let d = g.dims;
    println!("file       {}", path.display());
    let files = if l.files.len() > 1 {
        format!(" ({} files)", l.files.len())
    } else {
        String::new()
    };
    println!("reader     {}{files}", l.format);
    println!(
        "dims       {} x {} x {}  ({} voxels)",
        d[0],
        d[1],
        d[2],
        v.voxel_count()
    );
    for line in l.series.iter().flat_map(series_lines) {
        println!("{line}");
    }
    println!("type       {}", v.dtype());
    println!("spacing    {} mm", fmt3(g.spacing));
    println!(
        "origin     ({}, {}, {}) mm",
        human(g.origin[0]),
        human(g.origin[1]),
        human(g.origin[2])
    );
    let cols: Vec<String> = (0..3)
        .map(|c| {
            format!(
                "({}, {}, {})",
                human(g.direction[0][c]),
                human(g.direction[1][c]),
                human(g.direction[2][c])
            )
        })
        .collect();
    println!(
        "direction  {}  (i, j, k axes in LPS world space)",
        cols.join(" ")
    );
    let (lo, hi) = v.range();
    let units = v
        .meta
        .units
        .as_deref()
        .map_or(String::new(), |u| format!(" {u}"));
    println!("range      {} .. {}{units}", human(lo), human(hi));
    if let Some(r) = v.meta.rescale {
        let sign = if r.intercept < 0.0 { '-' } else { '+' };
        println!(
            "rescale    stored * {} {sign} {} (applied)",
            human(r.slope),
            human(r.intercept.abs())
        );
    }
    if let Some(m) = &v.meta.modality {
        println!("modality   {m}");
    }
    println!(
        "memory     {} (the renderer's about {} more)",
        human_bytes(v.size_in_bytes()),
        human_bytes(vge_render::memory_estimate(g.dims, v.dtype()) as usize)
    );
    let h = v.histogram(bins);
    println!(
        "histogram  {lo} |{}| {hi}  (log scale)",
        sparkline(&h.counts)
    );
    for n in &l.notes {
        println!("note       {n}");
    }
    for w in &v.meta.warnings {
        println!("warning    {w}");
    }
}

/// An OME-Zarr pyramid's levels, one line each, the one read marked.
fn print_levels(p: &vge_io::zarr::Pyramid, read: usize) {
    println!(
        "ome-zarr   {} ({} levels{}; --pyramid-level L reads another)",
        p.version,
        p.levels.len(),
        p.name
            .as_deref()
            .map_or(String::new(), |n| format!(", image '{n}'"))
    );
    for (i, l) in p.levels.iter().enumerate() {
        let [x, y, z] = l.dims;
        let [cx, cy, cz] = l.chunk;
        let shard = l.shard.map_or(String::new(), |[a, b, c]| {
            format!(" in shards of {a}x{b}x{c}")
        });
        println!(
            "  {} level {i}  {x} x {y} x {z}  spacing {} mm  chunks {cx}x{cy}x{cz}{shard}  {}  ({})",
            if i == read { '*' } else { ' ' },
            fmt3(l.spacing),
            l.codecs,
            l.path
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sparkline_is_log_scaled() {
        let s: Vec<char> = sparkline(&[0, 1, 1000, 1_000_000]).chars().collect();
        assert_eq!(s[0], ' ');
        assert_eq!(s[3], '█');
        assert!(s[2] > s[1]);
    }

    #[test]
    fn numbers_for_people_lose_float_noise() {
        assert_eq!(human(1.4062499999999947), "1.40625");
        assert_eq!(human(7.5e-16), "0");
        assert_eq!(human(6.1e-29), "0");
        assert_eq!(human(-127.5), "-127.5");
        assert_eq!(human(2.0), "2");
        assert_eq!(human(0.000123456789), "0.000123457");
        assert_eq!(human(123456.7), "123457");
        assert_eq!(human(-1e-12), "0");
    }
}
