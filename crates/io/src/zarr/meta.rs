//! The OME multiscales metadata of a group, parsed from its bytes alone (so that it can be
//! fuzzed without files): `.zattrs` of a Zarr v2 group (OME-Zarr 0.4) or `zarr.json` of a
//! Zarr v3 group (OME-Zarr 0.5, under `attributes.ome`).

use std::path::Path;

use serde_json::{Map, Value};

use crate::error::{Error, ErrorKind, Location, Result};

/// The first multiscale image of an OME-Zarr group, as its metadata describes it.
#[derive(Clone, Debug, PartialEq)]
pub struct Multiscales {
    /// The OME-Zarr version: `"0.4"` (Zarr v2) or `"0.5"` (Zarr v3).
    pub version: &'static str,
    /// The image's `name`, when given.
    pub name: Option<String>,
    /// The axes in the arrays' order: `"zyx"`, `"czyx"`, `"tzyx"` or `"tczyx"`.
    pub axes: &'static str,
    /// The unit of the time axis (`second`, `millisecond`, ...), when it has one.
    pub time_unit: Option<String>,
    /// The values' units vge wrote into its own `vge` attribute (`HU`, ...), when present.
    pub units: Option<String>,
    /// The levels, finest first.
    pub datasets: Vec<Dataset>,
}

/// One level of a multiscale image: where its array is and where its voxels sit.
#[derive(Clone, Debug, PartialEq)]
pub struct Dataset {
    /// The array's path inside the group (`0`, `s1`, ...).
    pub path: String,
    /// Per axis, in [`Multiscales::axes`] order: the size of one voxel (millimetres for the
    /// spatial axes), the multiscale-level transform applied.
    pub scale: Vec<f64>,
    /// Per axis: the position of voxel 0 (millimetres for the spatial axes).
    pub translation: Vec<f64>,
}

/// The axis orders vge reads.
const LAYOUTS: [&str; 4] = ["zyx", "czyx", "tzyx", "tczyx"];

/// Millimetres per spatial unit (the UDUNITS names OME-Zarr lists that a scan can use).
fn unit_mm(unit: &str) -> Option<f64> {
    Some(match unit {
        "millimeter" => 1.0,
        "micrometer" => 1e-3,
        "nanometer" => 1e-6,
        "picometer" => 1e-9,
        "angstrom" => 1e-7,
        "centimeter" => 10.0,
        "decimeter" => 100.0,
        "meter" => 1000.0,
        "kilometer" => 1e6,
        "inch" => 25.4,
        "foot" => 304.8,
        _ => return None,
    })
}

/// Parses the OME multiscales metadata in `bytes`, the contents of `path` (a `.zattrs` or a
/// group's `zarr.json`; `path` only names the file in errors). Reads `multiscales[0]`: its axes
/// (an order vge reads, with spatial units converted to millimetres), and every dataset's path
/// and `scale`/`translation` with the multiscale-level transform, if any, composed in.
pub fn parse_multiscales(bytes: &[u8], path: &Path) -> Result<Multiscales> {
    let root: Value = serde_json::from_slice(bytes).map_err(|e| {
        Error::new(
            ErrorKind::Header,
            path,
            Location::Line(e.line().max(1)),
            format!("not valid JSON: {e}"),
        )
    })?;
    let bad = |msg: String| Error::file(ErrorKind::Header, path, msg);
    let root = root
        .as_object()
        .ok_or_else(|| bad("the metadata is not a JSON object".into()))?;
    let (version, ms, at) = ome_attributes(path, root)?;
    let (axes, factors, time_unit) = parse_axes(path, ms, &at)?;
    let whole = match ms.get("coordinateTransformations") {
        None | Some(Value::Null) => None,
        Some(v) => Some(transforms(
            path,
            v,
            &format!("{at}.coordinateTransformations"),
            axes.len(),
        )?),
    };
    let list = ms
        .get("datasets")
        .and_then(Value::as_array)
        .filter(|d| !d.is_empty())
        .ok_or_else(|| bad(format!("{at}.datasets is missing or empty")))?;
    let mut datasets = Vec::new();
    for (i, d) in list.iter().enumerate() {
        let at = format!("{at}.datasets[{i}]");
        datasets.push(dataset(path, d, &at, axes, &factors, whole.as_ref())?);
    }
    // vge's own attribute sits beside `ome` (Zarr v3) or `multiscales` (Zarr v2).
    let units = root
        .get("attributes")
        .unwrap_or(&Value::Null)
        .get("vge")
        .or_else(|| root.get("vge"))
        .and_then(|v| v.get("units"))
        .and_then(Value::as_str)
        .map(str::to_string);
    Ok(Multiscales {
        version,
        name: ms.get("name").and_then(Value::as_str).map(str::to_string),
        axes,
        time_unit,
        units,
        datasets,
    })
}

/// The OME-Zarr version, `multiscales[0]` (in the group's attributes in Zarr v2, under
/// `attributes.ome` in Zarr v3) and the path to it for messages.
type Found<'a> = (&'static str, &'a Map<String, Value>, String);

fn ome_attributes<'a>(path: &Path, root: &'a Map<String, Value>) -> Result<Found<'a>> {
    let bad = |msg: String| Error::file(ErrorKind::Header, path, msg);
    let (version, attrs, at) = if root.get("zarr_format").and_then(Value::as_u64) == Some(3) {
        let ome = root
            .get("attributes")
            .and_then(|a| a.get("ome"))
            .and_then(Value::as_object)
            .ok_or_else(|| {
                Error::file(
                    ErrorKind::Format,
                    path,
                    "a Zarr v3 group without attributes.ome: not an OME-Zarr image",
                )
            })?;
        match ome.get("version") {
            Some(Value::String(v)) if v == "0.5" => {}
            Some(v) => {
                return Err(Error::file(
                    ErrorKind::Unsupported,
                    path,
                    format!("attributes.ome.version is {v}: vge reads OME-Zarr 0.4 and 0.5"),
                ));
            }
            None => return Err(bad("attributes.ome has no version".into())),
        }
        ("0.5", ome, "attributes.ome.")
    } else {
        ("0.4", root, "")
    };
    let ms = attrs
        .get("multiscales")
        .ok_or_else(|| {
            Error::file(
                ErrorKind::Format,
                path,
                format!("no {at}multiscales: not an OME-Zarr image"),
            )
        })?
        .as_array()
        .and_then(|a| a.first())
        .and_then(Value::as_object)
        .ok_or_else(|| bad(format!("{at}multiscales is not a list of objects")))?;
    let at = format!("{at}multiscales[0]");
    if version == "0.4" {
        match ms.get("version") {
            None => {}
            Some(Value::String(v)) if v == "0.4" => {}
            Some(v) => {
                return Err(Error::file(
                    ErrorKind::Unsupported,
                    path,
                    format!("{at}.version is {v}: vge reads OME-Zarr 0.4 and 0.5"),
                ));
            }
        }
    }
    Ok((version, ms, at))
}

/// One `datasets` entry: its path and transforms, `whole` (the multiscale-level transform)
/// composed in and the spatial axes in millimetres.
fn dataset(
    path: &Path,
    d: &Value,
    at: &str,
    axes: &str,
    factors: &[f64],
    whole: Option<&(Vec<f64>, Vec<f64>)>,
) -> Result<Dataset> {
    let bad = |msg: String| Error::file(ErrorKind::Header, path, msg);
    let p = d
        .get("path")
        .and_then(Value::as_str)
        .ok_or_else(|| bad(format!("{at}.path is missing or not a string")))?;
    check_path(p).map_err(|m| bad(format!("{at}.path \"{p}\": {m}")))?;
    let ct = d
        .get("coordinateTransformations")
        .ok_or_else(|| bad(format!("{at}.coordinateTransformations is missing")))?;
    let (mut scale, mut translation) = transforms(
        path,
        ct,
        &format!("{at}.coordinateTransformations"),
        axes.len(),
    )?;
    // The multiscale-level transform applies after the dataset's own.
    if let Some((s2, t2)) = whole {
        for a in 0..axes.len() {
            translation[a] = s2[a] * translation[a] + t2[a];
            scale[a] *= s2[a];
        }
    }
    for a in 0..axes.len() {
        scale[a] *= factors[a];
        translation[a] *= factors[a];
    }
    if let Some(a) = (0..axes.len()).find(|&a| !(scale[a].is_finite() && scale[a] > 0.0)) {
        return Err(bad(format!(
            "{at}: the scale of axis {} is {}, not a positive size",
            &axes[a..a + 1],
            scale[a]
        )));
    }
    if translation.iter().any(|t| !t.is_finite()) {
        return Err(bad(format!("{at}: the translation is not finite")));
    }
    Ok(Dataset {
        path: p.to_string(),
        scale,
        translation,
    })
}

/// A dataset path must stay inside the group: relative, no `..`, no empty segment.
fn check_path(p: &str) -> std::result::Result<(), &'static str> {
    if p.is_empty() || p.starts_with('/') || p.contains('\\') {
        return Err("must be a relative path inside the group");
    }
    if p.split('/').any(|s| s.is_empty() || s == "." || s == "..") {
        return Err("must not have empty, '.' or '..' segments");
    }
    Ok(())
}

/// The axes: their order (one of [`LAYOUTS`]), the millimetres per unit of each (1 for time
/// and channel) and the time unit.
fn parse_axes(
    path: &Path,
    ms: &Map<String, Value>,
    at: &str,
) -> Result<(&'static str, Vec<f64>, Option<String>)> {
    let bad = |msg: String| Error::file(ErrorKind::Header, path, msg);
    let list = ms
        .get("axes")
        .and_then(Value::as_array)
        .ok_or_else(|| bad(format!("{at}.axes is missing or not a list")))?;
    let mut order = String::new();
    let mut factors = Vec::new();
    let mut time_unit = None;
    for (i, ax) in list.iter().enumerate() {
        let (name, kind, unit) = match ax {
            Value::String(n) => (n.as_str(), None, None),
            Value::Object(o) => (
                o.get("name")
                    .and_then(Value::as_str)
                    .ok_or_else(|| bad(format!("{at}.axes[{i}].name is missing")))?,
                o.get("type").and_then(Value::as_str),
                o.get("unit").and_then(Value::as_str),
            ),
            _ => return Err(bad(format!("{at}.axes[{i}] is not an axis"))),
        };
        let letter = match (kind, name) {
            (Some("time"), _) | (None, "t") => 't',
            (Some("channel"), _) | (None, "c") => 'c',
            (Some("space") | None, "z" | "y" | "x") => name.chars().next().unwrap_or('?'),
            _ => {
                return Err(Error::file(
                    ErrorKind::Unsupported,
                    path,
                    format!(
                        "{at}.axes[{i}] is \"{name}\" of type {}: vge reads axes t, c, z, y, x",
                        kind.unwrap_or("(none)")
                    ),
                ));
            }
        };
        order.push(letter);
        let factor = match (letter, unit) {
            ('t', u) => {
                time_unit = u.map(str::to_string);
                1.0
            }
            ('c', _) | (_, None) => 1.0,
            (_, Some(u)) => unit_mm(u).ok_or_else(|| {
                Error::file(
                    ErrorKind::Unsupported,
                    path,
                    format!(
                        "{at}.axes[{i}].unit is \"{u}\": vge reads lengths in meter, millimeter, \
                         micrometer, nanometer, ... (UDUNITS names)"
                    ),
                )
            })?,
        };
        factors.push(factor);
    }
    let Some(layout) = LAYOUTS.into_iter().find(|l| *l == order) else {
        return Err(Error::file(
            ErrorKind::Unsupported,
            path,
            format!(
                "{at}.axes are \"{order}\": vge reads the orders {}",
                LAYOUTS.join(", ")
            ),
        ));
    };
    Ok((layout, factors, time_unit))
}

/// A list of coordinate transformations: one `scale`, then at most one `translation`
/// (`identity` entries are skipped). Returns (scale, translation), `rank` values each.
fn transforms(path: &Path, v: &Value, at: &str, rank: usize) -> Result<(Vec<f64>, Vec<f64>)> {
    let bad = |msg: String| Error::file(ErrorKind::Header, path, msg);
    let list = v
        .as_array()
        .ok_or_else(|| bad(format!("{at} is not a list")))?;
    let mut scale: Option<Vec<f64>> = None;
    let mut translation: Option<Vec<f64>> = None;
    for (i, t) in list.iter().enumerate() {
        let at = format!("{at}[{i}]");
        let kind = t
            .get("type")
            .and_then(Value::as_str)
            .ok_or_else(|| bad(format!("{at}.type is missing")))?;
        if kind == "identity" {
            continue;
        }
        if kind != "scale" && kind != "translation" {
            return Err(Error::file(
                ErrorKind::Unsupported,
                path,
                format!("{at}.type is \"{kind}\": vge reads scale and translation"),
            ));
        }
        if t.get("path").is_some() {
            return Err(Error::file(
                ErrorKind::Unsupported,
                path,
                format!("{at}: a {kind} stored in a file (path) is not read by vge"),
            ));
        }
        let values = t
            .get(kind)
            .and_then(Value::as_array)
            .ok_or_else(|| bad(format!("{at}.{kind} is missing or not a list")))?;
        if values.len() != rank {
            return Err(bad(format!(
                "{at}.{kind} has {} values for {rank} axes",
                values.len()
            )));
        }
        let values = values
            .iter()
            .map(Value::as_f64)
            .collect::<Option<Vec<f64>>>()
            .ok_or_else(|| bad(format!("{at}.{kind} holds a value that is not a number")))?;
        let slot = if kind == "scale" {
            if translation.is_some() {
                return Err(bad(format!(
                    "{at}: the scale must come before the translation"
                )));
            }
            &mut scale
        } else {
            &mut translation
        };
        if slot.is_some() {
            return Err(bad(format!("{at}: a second {kind}")));
        }
        *slot = Some(values);
    }
    let scale = scale.ok_or_else(|| bad(format!("{at} has no scale")))?;
    Ok((scale, translation.unwrap_or_else(|| vec![0.0; rank])))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<Multiscales> {
        parse_multiscales(s.as_bytes(), Path::new("g/.zattrs"))
    }

    const V04: &str = r#"{"multiscales": [{"version": "0.4", "name": "n",
        "axes": [{"name": "t", "type": "time", "unit": "second"},
                 {"name": "z", "type": "space", "unit": "micrometer"},
                 {"name": "y", "type": "space", "unit": "micrometer"},
                 {"name": "x", "type": "space", "unit": "micrometer"}],
        "datasets": [{"path": "0", "coordinateTransformations": [
            {"type": "scale", "scale": [2.5, 2.0, 0.8, 0.5]},
            {"type": "translation", "translation": [0, 10, -5, 3]}]}],
        "coordinateTransformations": [{"type": "scale", "scale": [2, 1, 1, 1]}]}]}"#;

    #[test]
    fn reads_axes_units_and_composed_transforms() {
        let m = parse(V04).unwrap();
        assert_eq!(m.version, "0.4");
        assert_eq!(m.axes, "tzyx");
        assert_eq!(m.time_unit.as_deref(), Some("second"));
        assert_eq!(m.name.as_deref(), Some("n"));
        let d = &m.datasets[0];
        assert_eq!(d.path, "0");
        assert_eq!(d.scale, vec![5.0, 0.002, 0.0008, 0.0005]);
        assert_eq!(d.translation, vec![0.0, 0.01, -0.005, 0.003]);
    }

    #[test]
    fn reads_v05_under_attributes_ome() {
        let s = r#"{"zarr_format": 3, "node_type": "group", "attributes": {"ome": {
            "version": "0.5", "multiscales": [{"axes": [{"name": "z"}, {"name": "y"}, {"name": "x"}],
            "datasets": [{"path": "s0", "coordinateTransformations": [{"type": "scale", "scale": [1, 2, 3]}]}]}]},
            "vge": {"units": "HU"}}}"#;
        let m = parse_multiscales(s.as_bytes(), Path::new("g/zarr.json")).unwrap();
        assert_eq!((m.version, m.axes), ("0.5", "zyx"));
        assert_eq!(m.datasets[0].translation, vec![0.0; 3]);
        assert_eq!(
            m.units.as_deref(),
            Some("HU"),
            "vge's attribute, beside ome"
        );
    }

    proptest::proptest! {
        /// What the fuzz target checks, on the seed with every axis kind, bytes replaced.
        #[test]
        fn mutated_metadata_parses_or_errs(edits in proptest::collection::vec((0usize..2000, 0u8..128), 1..6)) {
            let mut bytes = V04.as_bytes().to_vec();
            for (at, b) in edits {
                let i = at % bytes.len();
                bytes[i] = b;
            }
            if let Ok(m) = parse_multiscales(&bytes, Path::new("p")) {
                for d in &m.datasets {
                    proptest::prop_assert_eq!(d.scale.len(), m.axes.len());
                    proptest::prop_assert!(d.scale.iter().all(|s| s.is_finite() && *s > 0.0));
                    proptest::prop_assert!(check_path(&d.path).is_ok());
                }
            }
        }
    }

    #[test]
    fn refuses_with_the_field_named() {
        let cases = [
            ("{", "not valid JSON"),
            (r#"{"foo": 1}"#, "no multiscales"),
            (
                r#"{"multiscales": [{"axes": [], "datasets": []}]}"#,
                "axes are \"\"",
            ),
            (
                &V04.replace(
                    r#""name": "t", "type": "time""#,
                    r#""name": "q", "type": "other""#,
                ),
                "axes[0] is \"q\"",
            ),
            (&V04.replace("micrometer", "parsec"), "unit is \"parsec\""),
            (
                &V04.replace("[2.5, 2.0, 0.8, 0.5]", "[2.0, 0.8, 0.5]"),
                "has 3 values for 4 axes",
            ),
            (
                &V04.replace("[2.5, 2.0, 0.8, 0.5]", "[2.5, 0, 0.8, 0.5]"),
                "axis z is 0",
            ),
            (
                &V04.replace(r#""path": "0""#, r#""path": "../x""#),
                "datasets[0].path",
            ),
            (
                &V04.replace(r#""version": "0.4""#, r#""version": "0.3""#),
                "version is \"0.3\"",
            ),
            (
                &V04.replace(r#"{"type": "scale", "scale": [2.5, 2.0, 0.8, 0.5]},"#, ""),
                "has no scale",
            ),
        ];
        for (text, want) in cases {
            let e = parse(text).unwrap_err();
            assert!(e.to_string().contains(want), "{e} lacks {want}");
        }
    }
}
