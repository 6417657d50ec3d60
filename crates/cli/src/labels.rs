//! `--labels SEG` and `--overlay FILE` and their options: a segmentation read, checked and placed on the scan's grid
//! (`vge_render::LabelMap`), its colours from `--label-colors`, a `.seg.nrrd`'s segments or the
//! palette, and the labels shown, hidden and their opacity.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use vge_io::{LabelTable, LoadOptions};
use vge_render::{LabelLook, LabelMap, LabelStyle, Overlay, Renderer, Settings};
use vge_transfer::TransferFunction;

/// The label options shared by `render`, `bench frame` and `view`.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct LabelArgs {
    /// A segmentation to render with the scan, in the same rays: an integer label volume in
    /// any format vge reads (3D Slicer's .seg.nrrd with its segments' names and colours),
    /// placed by its own geometry (another grid, spacing or extent than the scan's is fine).
    #[arg(long, value_name = "FILE", help_heading = "Labels")]
    pub labels: Option<PathBuf>,
    /// The labels' colours: an ITK-SNAP label description file (IDX R G B A VIS MSH "LABEL"),
    /// a 3D Slicer colour table (index name r g b a) or vge's JSON [default: a .seg.nrrd's
    /// segment colours, else a distinct colour per label].
    #[arg(
        long,
        value_name = "FILE",
        requires = "labels",
        help_heading = "Labels"
    )]
    pub label_colors: Option<PathBuf>,
    /// Show only these labels: values, ranges (3-7) or names, comma-separated.
    #[arg(
        long,
        value_name = "LIST",
        requires = "labels",
        help_heading = "Labels"
    )]
    pub show_labels: Option<String>,
    /// Hide these labels: values, ranges (3-7) or names, comma-separated.
    #[arg(
        long,
        value_name = "LIST",
        requires = "labels",
        help_heading = "Labels"
    )]
    pub hide_labels: Option<String>,
    /// Draw the labels alone: the scan is made fully transparent. Without --labels the volume
    /// itself is the label map (`vge render seg.nrrd --labels-only`).
    #[arg(long, help_heading = "Labels")]
    pub labels_only: bool,
    /// A second intensity volume (PET on CT, a dose) drawn with the scan in the same rays
    /// through its own --overlay-tf, placed by its own geometry.
    #[arg(long, value_name = "FILE", help_heading = "Labels")]
    pub overlay: Option<PathBuf>,
    /// The overlay's transfer function: a TF file or a preset's name [default: a hot ramp,
    /// transparent below the middle of the overlay's range, half opaque at its top].
    #[arg(
        long,
        value_name = "FILE|PRESET",
        requires = "overlay",
        help_heading = "Labels"
    )]
    pub overlay_tf: Option<String>,
    /// Multiply every label's opacity by this (0 .. 1).
    #[arg(long, value_name = "X", default_value_t = 1.0, value_parser = parse_unit, requires = "labels", help_heading = "Labels")]
    pub label_opacity: f32,
}

/// A number in 0..=1.
fn parse_unit(s: &str) -> Result<f32, String> {
    match s.parse::<f32>() {
        Ok(v) if (0.0..=1.0).contains(&v) => Ok(v),
        _ => Err(format!("'{s}' is not a number from 0 to 1")),
    }
}

/// A segmentation ready for a renderer: the map on the scan's grid and the labels' style.
pub struct Labels {
    /// The label volume on the scan's grid.
    pub map: LabelMap,
    /// How the labels look.
    pub style: LabelStyle,
    /// The labels' names, by value, where the table gives them.
    pub names: std::collections::BTreeMap<u32, String>,
    /// The segmentation file.
    pub path: PathBuf,
}

impl LabelArgs {
    /// The overlay for a scan placed by `scan` with its TF, or `None` without `--overlay`.
    pub fn load_overlay(
        &self,
        scan: &vge_volume::Geometry,
        max_voxels: u64,
        settings: &Settings,
    ) -> Result<Option<(Overlay, TransferFunction)>> {
        let Some(path) = &self.overlay else {
            return Ok(None);
        };
        if let Some(what) = settings.labels_unsupported() {
            bail!(
                "--overlay: an overlay is drawn in composite mode by the refined integrator (the default) or the rectangle rule, with leap+ERT, leap or no acceleration; not with {what}"
            );
        }
        let opts = LoadOptions {
            max_voxels,
            progress: true,
            ..LoadOptions::default()
        };
        let at = || format!("--overlay {}", path.display());
        let loaded = vge_io::load(path, &opts).with_context(at)?;
        let vol = &loaded.volume;
        let stats = vge_transfer::VolumeStats::of(vol);
        let tf = match &self.overlay_tf {
            None => hot(stats.range),
            Some(t) if std::path::Path::new(t).is_file() => {
                crate::tf_choice::resolve_tf_for(None, Some(std::path::Path::new(t)), &stats)
                    .context("--overlay-tf")?
                    .0
            }
            Some(t) => {
                crate::tf_choice::resolve_tf_for(Some(t), None, &stats)
                    .context("--overlay-tf")?
                    .0
            }
        };
        let overlay = Overlay::new(vol.geometry(), vol.data().as_slice(), scan).with_context(at)?;
        Ok(Some((overlay, tf)))
    }

    /// The segmentation for a scan placed by `scan` (read from `scan_path`), or `None` without
    /// `--labels` or `--labels-only`; `settings` must composite with an integrator that draws
    /// labels.
    pub fn load(
        &self,
        scan: &vge_volume::Geometry,
        max_voxels: u64,
        settings: &Settings,
        scan_path: &std::path::Path,
    ) -> Result<Option<Labels>> {
        let path = match (&self.labels, self.labels_only) {
            (Some(p), _) => p,
            (None, true) => scan_path,
            (None, false) => return Ok(None),
        };
        check_settings(settings)?;
        let opts = LoadOptions {
            max_voxels,
            progress: true,
            ..LoadOptions::default()
        };
        let loaded =
            vge_io::load(path, &opts).with_context(|| format!("--labels {}", path.display()))?;
        let vol = &loaded.volume;
        let map = LabelMap::new(vol.geometry(), vol.data().as_slice(), scan)
            .with_context(|| format!("--labels {}", path.display()))?;
        let table = match &self.label_colors {
            Some(p) => {
                LabelTable::read(p)
                    .with_context(|| format!("--label-colors {}", p.display()))?
                    .0
            }
            None => vge_io::segment_table(path)
                .ok()
                .flatten()
                .unwrap_or_default(),
        };
        let style = self.style(&table, map.values())?;
        let names = table
            .labels
            .iter()
            .map(|(&v, l)| (v, l.name.clone()))
            .collect();
        Ok(Some(Labels {
            map,
            style,
            names,
            path: path.to_path_buf(),
        }))
    }

    /// The labels' style: the table's looks, the shown and hidden lists, the opacity.
    fn style(&self, table: &LabelTable, present: &[u32]) -> Result<LabelStyle> {
        let looks = table
            .labels
            .iter()
            .map(|(&v, l)| {
                (
                    v,
                    LabelLook {
                        rgb: l.rgb,
                        opacity: l.opacity,
                        visible: l.visible,
                    },
                )
            })
            .collect();
        let list = |flag: &str, s: &Option<String>| -> Result<Option<Vec<u32>>> {
            s.as_deref()
                .map(|s| parse_labels(s, table, present).with_context(|| format!("--{flag}")))
                .transpose()
        };
        Ok(LabelStyle {
            looks,
            opacity: self.label_opacity,
            shown: list("show-labels", &self.show_labels)?,
            hidden: list("hide-labels", &self.hide_labels)?.unwrap_or_default(),
        })
    }
}

/// The segmentation a session names (`vge_session::LabelsState`), for a scan placed by `scan`;
/// errors name the session file.
pub fn from_session(
    state: &vge_session::LabelsState,
    scan: &vge_volume::Geometry,
    max_voxels: u64,
    session: &std::path::Path,
) -> Result<Labels> {
    let at = || format!("{}: labels {}", session.display(), state.path.display());
    let opts = LoadOptions {
        max_voxels,
        progress: true,
        ..LoadOptions::default()
    };
    let loaded = vge_io::load(&state.path, &opts).with_context(at)?;
    let vol = &loaded.volume;
    let map = LabelMap::new(vol.geometry(), vol.data().as_slice(), scan).with_context(at)?;
    let names = vge_io::segment_table(&state.path)
        .ok()
        .flatten()
        .unwrap_or_default()
        .labels
        .into_iter()
        .map(|(v, l)| (v, l.name))
        .collect();
    Ok(Labels {
        map,
        style: state.style(),
        names,
        path: state.path.clone(),
    })
}

/// The overlay's default TF over its value range `(lo, hi)`: transparent below the middle, then
/// rising to half opaque at the top, from red through orange to yellow.
fn hot((lo, hi): (f64, f64)) -> TransferFunction {
    let (mid, top) = (lo + 0.5 * (hi - lo), hi.max(lo + 1e-9));
    let json = serde_json::json!({
        "opacity": [[lo, 0.0], [mid, 0.0], [top, 0.5]],
        "color": [[mid, 0.9, 0.1, 0.0], [lo + 0.75 * (hi - lo), 1.0, 0.5, 0.0], [top, 1.0, 1.0, 0.3]],
    });
    TransferFunction::from_json(&json.to_string(), "hot (overlay default)").expect("a valid TF")
}

/// The scan's TF under `--labels-only`: nothing of the scan shows.
pub fn transparent_tf() -> TransferFunction {
    TransferFunction::from_json(r#"{"opacity": [[0, 0], [1, 0]]}"#, "--labels-only")
        .expect("a valid TF")
}

impl Labels {
    /// Gives the renderer the labels.
    pub fn apply(self, renderer: &mut Renderer) -> Result<()> {
        renderer
            .set_labels(Some(self.map))
            .with_context(|| format!("--labels {}", self.path.display()))?;
        renderer.set_label_style(self.style);
        Ok(())
    }
}

/// Refuses settings whose frames would not draw the labels.
fn check_settings(s: &Settings) -> Result<()> {
    if let Some(what) = s.labels_unsupported() {
        bail!(
            "--labels: labels are drawn in composite mode by the refined integrator (the default) or the rectangle rule, with leap+ERT, leap or no acceleration; not with {what}"
        );
    }
    Ok(())
}

/// A list of labels: values, ranges `a-b`, names (case-insensitive, from `table`) or `all`,
/// comma-separated; each must be one of the labels `present` or the table's.
fn parse_labels(s: &str, table: &LabelTable, present: &[u32]) -> Result<Vec<u32>> {
    let known = |v: u32| present.contains(&v) || table.labels.contains_key(&v);
    let mut out = Vec::new();
    for item in s.split(',').map(str::trim).filter(|x| !x.is_empty()) {
        if item.eq_ignore_ascii_case("all") {
            out.extend(present.iter().copied().filter(|&v| v != 0));
            continue;
        }
        if let Some((a, b)) = item.split_once('-')
            && let (Ok(a), Ok(b)) = (a.trim().parse::<u32>(), b.trim().parse::<u32>())
        {
            if a > b {
                bail!("'{item}': the range is empty");
            }
            out.extend((a..=b).filter(|&v| known(v)));
            continue;
        }
        if let Ok(v) = item.parse::<u32>() {
            if !known(v) {
                bail!("label {v} is not in the segmentation (it holds {present:?})");
            }
            out.push(v);
            continue;
        }
        let by_name: Vec<u32> = table
            .labels
            .iter()
            .filter(|(_, l)| l.name.eq_ignore_ascii_case(item))
            .map(|(&v, _)| v)
            .collect();
        if by_name.is_empty() {
            let names: Vec<&str> = table.labels.values().map(|l| l.name.as_str()).collect();
            bail!("'{item}' is neither a label value nor a label's name ({names:?})");
        }
        out.extend(by_name);
    }
    Ok(out)
}
