//! `Renderer(volume, labels=...)`: a segmentation for the renderer, as `vge render --labels`
//! makes it (the same label map, table and style, so the same bytes): its colours from a table
//! file, the given looks, a `.seg.nrrd`'s segments or the palette; the labels shown and hidden
//! by value or name; the opacity factor.

use pyo3::prelude::*;
use vge_io::{Label, LabelTable};
use vge_render::{LabelLook, LabelMap, LabelStyle};
use vge_volume::Geometry;

use crate::error::{io_error, value_error};
use crate::volume::PyVolume;

/// A label named in `show_labels=`/`hide_labels=`: its value or its name.
#[derive(FromPyObject)]
pub enum LabelRef {
    /// A label value.
    Value(u32),
    /// A label's name in the table.
    Name(String),
}

/// How the caller gave the labels' colours.
#[derive(FromPyObject)]
pub enum Colors {
    /// A table file (ITK-SNAP, Slicer, JSON).
    Path(std::path::PathBuf),
    /// Looks by value: (value, (r, g, b), opacity, visible, name).
    Looks(Vec<(u32, [f32; 3], f32, bool, String)>),
}

/// The label map of `labels` on the grid of a scan placed by `scan`, and the labels' style.
pub fn labels_for(
    py: Python<'_>,
    scan: &Geometry,
    labels: &PyVolume,
    colors: Option<Colors>,
    (show, hide, opacity): (Option<Vec<LabelRef>>, Option<Vec<LabelRef>>, f32),
) -> PyResult<(LabelMap, LabelStyle)> {
    let g = labels.geometry().clone();
    let map = labels
        .with_voxels(py, |v| LabelMap::new(&g, v, scan))?
        .map_err(|e| value_error(format!("labels: {e}")))?;
    let table = match colors {
        Some(Colors::Path(p)) => LabelTable::read(&p).map_err(io_error)?.0,
        Some(Colors::Looks(looks)) => {
            let mut t = LabelTable::default();
            for (value, rgb, opacity, visible, name) in looks {
                t.labels.insert(
                    value,
                    Label {
                        name,
                        rgb,
                        opacity,
                        visible,
                    },
                );
            }
            t
        }
        None => labels
            .path()
            .and_then(|p| {
                vge_io::segment_table(std::path::Path::new(p))
                    .ok()
                    .flatten()
            })
            .unwrap_or_default(),
    };
    let present = map.values();
    let resolve = |what: &str, list: Option<Vec<LabelRef>>| -> PyResult<Option<Vec<u32>>> {
        let Some(list) = list else { return Ok(None) };
        let mut out = Vec::new();
        for r in list {
            match r {
                LabelRef::Value(v) if present.contains(&v) || table.labels.contains_key(&v) => {
                    out.push(v)
                }
                LabelRef::Value(v) => {
                    return Err(value_error(format!(
                        "{what}: label {v} is not in the segmentation (it holds {present:?})"
                    )));
                }
                LabelRef::Name(n) => {
                    let found: Vec<u32> = table
                        .labels
                        .iter()
                        .filter(|(_, l)| l.name.eq_ignore_ascii_case(&n))
                        .map(|(&v, _)| v)
                        .collect();
                    if found.is_empty() {
                        let names: Vec<&str> =
                            table.labels.values().map(|l| l.name.as_str()).collect();
                        return Err(value_error(format!(
                            "{what}: '{n}' is not a label's name ({names:?})"
                        )));
                    }
                    out.extend(found);
                }
            }
        }
        Ok(Some(out))
    };
    if !(0.0..=1.0).contains(&opacity) {
        return Err(value_error(format!(
            "label_opacity is a number from 0 to 1, not {opacity}"
        )));
    }
    let style = LabelStyle {
        looks: table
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
            .collect(),
        opacity,
        shown: resolve("show_labels", show)?,
        hidden: resolve("hide_labels", hide)?.unwrap_or_default(),
    };
    Ok((map, style))
}
