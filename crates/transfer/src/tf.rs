//! The transfer function: piecewise-linear colour and opacity over the scalar, in the volume's
//! units, with opacity per unit length and an optional gradient-magnitude modulation.

use serde_json::{Value, json};

use crate::Error;

/// A 1D transfer function. Every curve is piecewise linear between its points and clamped
/// outside them.
#[derive(Clone, Debug, PartialEq)]
pub struct TransferFunction {
    /// `(value, opacity)` points, sorted by value; the opacity is that of a slab `unit_distance`
    /// thick.
    pub opacity: Vec<[f64; 2]>,
    /// `(value, r, g, b)` points, sorted by value, colours in 0..1.
    pub color: Vec<[f64; 4]>,
    /// The thickness (world units, e.g. mm) that the opacities refer to, like VTK's
    /// ScalarOpacityUnitDistance.
    pub unit_distance: f64,
    /// Optional `(gradient magnitude, factor)` points: opacity is multiplied by the factor at the
    /// sample's gradient magnitude (value units per world unit). Factors are in 0..1.
    pub gradient_opacity: Option<Vec<[f64; 2]>>,
}

/// Piecewise-linear, clamped evaluation of `(x, y...)` points at `x`, for column `col` (NaN
/// as the first point).
fn eval<const N: usize>(pts: &[[f64; N]], x: f64, col: usize) -> f64 {
    let first = &pts[0];
    if x.is_nan() || x <= first[0] {
        return first[col];
    }
    let last = &pts[pts.len() - 1];
    if x >= last[0] {
        return last[col];
    }
    // First point whose value exceeds x; x lies in [p[i-1], p[i]).
    let i = pts.partition_point(|p| p[0] <= x);
    let (a, b) = (&pts[i - 1], &pts[i]);
    let w = b[0] - a[0];
    if w <= 0.0 {
        return b[col];
    }
    let f = (x - a[0]) / w;
    a[col] + (b[col] - a[col]) * f
}

impl TransferFunction {
    /// Opacity (per `unit_distance`) at value `v`.
    pub fn opacity_at(&self, v: f64) -> f64 {
        eval(&self.opacity, v, 1)
    }

    /// Colour at value `v`.
    pub fn color_at(&self, v: f64) -> [f64; 3] {
        [
            eval(&self.color, v, 1),
            eval(&self.color, v, 2),
            eval(&self.color, v, 3),
        ]
    }

    /// The gradient-magnitude factor at `g` (1 when there is no gradient opacity).
    pub fn gradient_factor(&self, g: f64) -> f64 {
        match &self.gradient_opacity {
            Some(p) => eval(p, g, 1),
            None => 1.0,
        }
    }

    /// Checks sortedness, ranges and finiteness; `source` names the file in messages.
    pub fn validate(&self, source: &str) -> Result<(), Error> {
        let err = |path: String, msg: String| Error::Invalid {
            file: source.to_string(),
            path,
            msg,
        };
        if !(self.unit_distance.is_finite() && self.unit_distance > 0.0) {
            return Err(err(
                "unit_distance".into(),
                format!("{} must be positive", self.unit_distance),
            ));
        }
        check_points(&self.opacity, "opacity", (0.0, 1.0)).map_err(|(p, m)| err(p, m))?;
        check_points(&self.color, "color", (0.0, 1.0)).map_err(|(p, m)| err(p, m))?;
        if let Some(g) = &self.gradient_opacity {
            check_points(g, "gradient_opacity", (0.0, 1.0)).map_err(|(p, m)| err(p, m))?;
        }
        Ok(())
    }

    /// Parses a transfer function file: vge's own JSON (`opacity`, `color`, `unit_distance`,
    /// optional `gradient_opacity`), a peers' scene file (`transfer_function` with `color_rgb`
    /// and `opacity_per_distance`), or ParaView's exported colour-map JSON (`RGBPoints` and
    /// opacity `Points`). `source` names the file in errors.
    pub fn from_json(text: &str, source: &str) -> Result<TransferFunction, Error> {
        let v: Value = serde_json::from_str(text).map_err(|e| Error::Json {
            file: source.to_string(),
            line: e.line(),
            column: e.column(),
            msg: e.to_string(),
        })?;
        Self::from_value(&v, source)
    }

    /// Like [`TransferFunction::from_json`], from a parsed value.
    pub fn from_value(v: &Value, source: &str) -> Result<TransferFunction, Error> {
        let invalid = |path: &str, msg: &str| Error::Invalid {
            file: source.to_string(),
            path: path.to_string(),
            msg: msg.to_string(),
        };
        // ParaView: a list of colour maps, or one map object, with RGBPoints.
        let pv = match v {
            Value::Array(a) if a.first().is_some_and(|m| m.get("RGBPoints").is_some()) => a.first(),
            Value::Object(o) if o.contains_key("RGBPoints") => Some(v),
            _ => None,
        };
        if let Some(m) = pv {
            return paraview(m, source);
        }
        let obj = match v.get("transfer_function") {
            Some(inner) => inner,
            None => v,
        };
        let Some(o) = obj.as_object() else {
            return Err(invalid("", "a transfer function must be a JSON object"));
        };
        let known = [
            "opacity",
            "color",
            "color_rgb",
            "unit_distance",
            "opacity_per_distance",
            "gradient_opacity",
            "name",
            "preset",
            "units",
            "interpolation",
            "opacity_correction",
            "comment",
        ];
        if let Some(k) = o.keys().find(|k| !known.contains(&k.as_str())) {
            return Err(invalid(
                k,
                "unknown key (expected opacity, color, unit_distance, gradient_opacity)",
            ));
        }
        let opacity = points::<2>(o.get("opacity"), "opacity", source)?
            .ok_or_else(|| invalid("opacity", "missing: a list of [value, opacity] points"))?;
        let color = match (o.get("color"), o.get("color_rgb")) {
            (Some(c), _) => points::<4>(Some(c), "color", source)?,
            (None, Some(c)) => points::<4>(Some(c), "color_rgb", source)?,
            (None, None) => None,
        }
        .unwrap_or_else(|| vec![[0.0, 1.0, 1.0, 1.0]]);
        let unit = match o.get("unit_distance").or(o.get("opacity_per_distance")) {
            None => 1.0,
            Some(u) => u
                .as_f64()
                .ok_or_else(|| invalid("unit_distance", "must be a number"))?,
        };
        let gradient_opacity = match o.get("gradient_opacity") {
            None | Some(Value::Null) => None,
            g => points::<2>(g, "gradient_opacity", source)?,
        };
        let tf = TransferFunction {
            opacity,
            color,
            unit_distance: unit,
            gradient_opacity,
        };
        tf.validate(source)?;
        Ok(tf)
    }

    /// vge's JSON form (the one `from_json` reads first), its keys in alphabetical order:
    /// the same bytes whether or not serde_json keeps insertion order (its `preserve_order`
    /// feature, which the zarrs crate turns on for the whole workspace).
    pub fn to_json(&self) -> Value {
        let mut m = serde_json::Map::new();
        m.insert("color".into(), json!(self.color));
        if let Some(g) = &self.gradient_opacity {
            m.insert("gradient_opacity".into(), json!(g));
        }
        m.insert("opacity".into(), json!(self.opacity));
        m.insert("unit_distance".into(), json!(self.unit_distance));
        Value::Object(m)
    }
}

fn check_points<const N: usize>(
    pts: &[[f64; N]],
    name: &str,
    range: (f64, f64),
) -> Result<(), (String, String)> {
    if pts.is_empty() {
        return Err((name.into(), "needs at least one point".into()));
    }
    for (i, p) in pts.iter().enumerate() {
        for (j, x) in p.iter().enumerate() {
            if !x.is_finite() {
                return Err((
                    format!("{name}[{i}][{j}]"),
                    format!("{x} is not a finite number"),
                ));
            }
            if j > 0 && !(range.0..=range.1).contains(x) {
                return Err((
                    format!("{name}[{i}][{j}]"),
                    format!("{x} is outside {}..{}", range.0, range.1),
                ));
            }
        }
        if i > 0 && p[0] < pts[i - 1][0] {
            return Err((
                format!("{name}[{i}][0]"),
                format!(
                    "value {} is below the previous point's {}: points must be sorted",
                    p[0],
                    pts[i - 1][0]
                ),
            ));
        }
    }
    Ok(())
}

/// Reads a list of `[v, y...]` points of `N` numbers each.
fn points<const N: usize>(
    v: Option<&Value>,
    name: &str,
    source: &str,
) -> Result<Option<Vec<[f64; N]>>, Error> {
    let Some(v) = v else { return Ok(None) };
    let invalid = |path: String, msg: String| Error::Invalid {
        file: source.to_string(),
        path,
        msg,
    };
    let arr = v.as_array().ok_or_else(|| {
        invalid(
            name.into(),
            format!("must be a list of [{}] points", point_shape(N)),
        )
    })?;
    let mut out = Vec::with_capacity(arr.len());
    for (i, p) in arr.iter().enumerate() {
        let a = p.as_array().filter(|a| a.len() == N).ok_or_else(|| {
            invalid(
                format!("{name}[{i}]"),
                format!("must be [{}]", point_shape(N)),
            )
        })?;
        let mut q = [0.0; N];
        for (j, x) in a.iter().enumerate() {
            q[j] = x.as_f64().ok_or_else(|| {
                invalid(format!("{name}[{i}][{j}]"), format!("{x} is not a number"))
            })?;
        }
        out.push(q);
    }
    Ok(Some(out))
}

fn point_shape(n: usize) -> &'static str {
    if n == 2 { "value, y" } else { "value, r, g, b" }
}

/// ParaView's colour map: `RGBPoints` = x r g b ..., `Points` = x opacity midpoint sharpness ...
/// (midpoint and sharpness are ignored: vge's curves are piecewise linear).
fn paraview(m: &Value, source: &str) -> Result<TransferFunction, Error> {
    let invalid = |path: &str, msg: String| Error::Invalid {
        file: source.to_string(),
        path: path.to_string(),
        msg,
    };
    let flat = |key: &str, stride: usize| -> Result<Option<Vec<f64>>, Error> {
        let Some(v) = m.get(key) else { return Ok(None) };
        let a = v
            .as_array()
            .ok_or_else(|| invalid(key, "must be a list of numbers".into()))?;
        if a.is_empty() || a.len() % stride != 0 {
            return Err(invalid(
                key,
                format!("has {} numbers, not a multiple of {stride}", a.len()),
            ));
        }
        a.iter()
            .enumerate()
            .map(|(i, x)| {
                x.as_f64()
                    .ok_or_else(|| invalid(&format!("{key}[{i}]"), format!("{x} is not a number")))
            })
            .collect::<Result<Vec<f64>, Error>>()
            .map(Some)
    };
    let rgb = flat("RGBPoints", 4)?.expect("checked by the caller");
    let color: Vec<[f64; 4]> = rgb.chunks(4).map(|c| [c[0], c[1], c[2], c[3]]).collect();
    let opacity: Vec<[f64; 2]> = match flat("Points", 4)? {
        Some(p) => p.chunks(4).map(|c| [c[0], c[1]]).collect(),
        None => vec![[color[0][0], 0.0], [color[color.len() - 1][0], 1.0]],
    };
    let tf = TransferFunction {
        opacity,
        color,
        unit_distance: 1.0,
        gradient_opacity: None,
    };
    tf.validate(source)?;
    Ok(tf)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn evaluation_is_piecewise_linear_and_clamped() {
        let tf = TransferFunction::from_json(
            r#"{"opacity": [[10, 0], [20, 1]], "color": [[0, 0, 0, 0], [100, 1, 0.5, 0]]}"#,
            "t.json",
        )
        .unwrap();
        assert_eq!(tf.opacity_at(5.0), 0.0);
        assert_eq!(tf.opacity_at(15.0), 0.5);
        assert_eq!(tf.opacity_at(99.0), 1.0);
        assert_eq!(tf.color_at(50.0), [0.5, 0.25, 0.0]);
        assert_eq!(tf.unit_distance, 1.0);
        // Non-finite values clamp like any other (NaN to the first point), never panic.
        assert_eq!(tf.opacity_at(f64::NAN), 0.0);
        assert_eq!(tf.opacity_at(f64::INFINITY), 1.0);
        assert_eq!(tf.opacity_at(f64::NEG_INFINITY), 0.0);
    }

    #[test]
    fn reads_scene_and_paraview_forms() {
        let scene = r#"{"transfer_function": {"preset": "x", "units": "raw scalar", "opacity": [[0,0],[1,1]],
            "color_rgb": [[0, 1, 1, 1]], "opacity_per_distance": 2.0, "gradient_opacity": null}}"#;
        let tf = TransferFunction::from_json(scene, "s.json").unwrap();
        assert_eq!(tf.unit_distance, 2.0);
        let pv = r#"[{"ColorSpace": "RGB", "Name": "x", "RGBPoints": [0, 0, 0, 0, 10, 1, 1, 1],
            "Points": [0, 0, 0.5, 0, 10, 0.8, 0.5, 0]}]"#;
        let tf = TransferFunction::from_json(pv, "p.json").unwrap();
        assert_eq!(tf.opacity, vec![[0.0, 0.0], [10.0, 0.8]]);
        assert_eq!(tf.color_at(5.0), [0.5, 0.5, 0.5]);
    }

    #[test]
    fn malformed_files_name_the_place() {
        let e = |s: &str| {
            TransferFunction::from_json(s, "bad.json")
                .unwrap_err()
                .to_string()
        };
        assert!(e("{").contains("bad.json: line 1"), "{}", e("{"));
        assert!(e(r#"{"opacity": [[0, 2]]}"#).contains("opacity[0][1]"));
        assert!(e(r#"{"opacity": [[5, 0], [1, 1]]}"#).contains("must be sorted"));
        assert!(e(r#"{"opacity": [[0, 0, 1]]}"#).contains("opacity[0]"));
        assert!(e(r#"{"opacity": [[0, 0]], "unit_distance": 0}"#).contains("unit_distance"));
        assert!(e(r#"{"opacity": [[0, 0]], "colour": []}"#).contains("colour"));
        assert!(e(r#"{"color": []}"#).contains("opacity"));
        assert!(e(r#"[1, 2]"#).contains("object"));
    }
}
