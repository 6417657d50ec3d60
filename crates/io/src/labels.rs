//! Label colour tables: which colour, opacity, visibility and name each label value of a
//! segmentation has. Three forms are read, told apart by their content:
//!
//! - ITK-SNAP label descriptions: `IDX -R- -G- -B- -A-- VIS MSH "LABEL"` per line, colours
//!   0..255, A the opacity 0..1, VIS 0 hides the label, MSH (mesh visibility) is read and not
//!   used; `#` starts a comment.
//! - 3D Slicer colour tables (`.ctbl`, `.txt`): `index name r g b a` per line, all four 0..255;
//!   `#` starts a comment.
//! - vge's JSON: `{"labels": [{"value": 1, "name": "bone", "color": [r, g, b], "opacity": 1.0,
//!   "visible": true}, ...]}`, colours and opacity 0..1, name, opacity and visible optional.
//!
//! Every error names the file and the line (for JSON, the entry).

use std::collections::BTreeMap;
use std::path::Path;

use crate::error::{Error, ErrorKind};

/// The largest label value a table may name (labels index tables of this size).
pub const MAX_LABEL: u32 = (1 << 24) - 1;

/// A label table file larger than this is refused before it is read.
const MAX_BYTES: u64 = 16 << 20;

/// One label's look.
#[derive(Clone, Debug, PartialEq)]
pub struct Label {
    /// The label's name ("" when the table gives none).
    pub name: String,
    /// Colour, components 0..1.
    pub rgb: [f32; 3],
    /// Opacity 0..1.
    pub opacity: f32,
    /// False: the label is hidden (ITK-SNAP's VIS 0, JSON's `"visible": false`).
    pub visible: bool,
}

/// The labels of a table by value, in value order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LabelTable {
    /// Each label value's look.
    pub labels: BTreeMap<u32, Label>,
}

/// The form a table was written in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LabelFormat {
    /// ITK-SNAP's label description file.
    ItkSnap,
    /// A 3D Slicer colour table.
    Slicer,
    /// vge's JSON.
    Json,
}

impl LabelTable {
    /// Reads a table file (see the module's documentation for the forms).
    pub fn read(path: &Path) -> Result<(LabelTable, LabelFormat), Error> {
        let len = std::fs::metadata(path)
            .map_err(|e| Error::io(path, e))?
            .len();
        if len > MAX_BYTES {
            return Err(Error::file(
                ErrorKind::TooLarge,
                path,
                format!("{len} bytes: larger than a label table can be ({MAX_BYTES} bytes)"),
            ));
        }
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        let text = std::str::from_utf8(&bytes).map_err(|e| {
            Error::at_byte(
                ErrorKind::Format,
                path,
                e.valid_up_to() as u64,
                "not UTF-8 text: not a label table",
            )
        })?;
        LabelTable::parse(text, path)
    }

    /// Parses a table's text; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<(LabelTable, LabelFormat), Error> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        if text.trim_start().starts_with('{') {
            return parse_json(text, path).map(|t| (t, LabelFormat::Json));
        }
        let rows: Vec<(usize, &str)> = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'))
            .collect();
        let Some((_, first)) = rows.first() else {
            return Err(Error::file(
                ErrorKind::Format,
                path,
                "no label in the table",
            ));
        };
        // ITK-SNAP's second field is a number (red); Slicer's is the label's name.
        let itk = first
            .split_whitespace()
            .nth(1)
            .is_some_and(|f| f.parse::<f64>().is_ok());
        let mut table = LabelTable::default();
        for (line, row) in rows {
            let (value, label) = if itk {
                itk_row(row).map_err(|m| Error::header(path, line, m))?
            } else {
                slicer_row(row).map_err(|m| Error::header(path, line, m))?
            };
            if table.labels.insert(value, label).is_some() {
                return Err(Error::header(path, line, format!("label {value} again")));
            }
        }
        let format = if itk {
            LabelFormat::ItkSnap
        } else {
            LabelFormat::Slicer
        };
        Ok((table, format))
    }
}

/// A label value as a table writes it: a whole number 0..=MAX_LABEL.
fn label_value(field: &str) -> Result<u32, String> {
    match field.parse::<i64>() {
        Ok(v) if v < 0 => Err(format!(
            "label {v} is negative: labels are 0 .. {MAX_LABEL}"
        )),
        Ok(v) if v > i64::from(MAX_LABEL) => Err(format!(
            "label {v} is larger than {MAX_LABEL}, the largest vge takes"
        )),
        Ok(v) => Ok(v as u32),
        Err(_) => Err(format!("'{field}' is not a label value (a whole number)")),
    }
}

/// A number in `lo..=hi` named `what`.
fn number(f: &str, what: &str, lo: f64, hi: f64) -> Result<f64, String> {
    let v: f64 = f
        .parse()
        .map_err(|_| format!("{what} '{f}' is not a number"))?;
    if !(lo..=hi).contains(&v) {
        return Err(format!("{what} {v} is outside {lo} .. {hi}"));
    }
    Ok(v)
}

/// `IDX -R- -G- -B- -A-- VIS MSH "LABEL"`.
fn itk_row(row: &str) -> Result<(u32, Label), String> {
    const FORM: &str = "an ITK-SNAP row is IDX R G B A VIS MSH \"LABEL\"";
    let (fields, name) = match row.find('"') {
        Some(q) => {
            let rest = &row[q + 1..];
            let end = rest
                .find('"')
                .ok_or_else(|| format!("the label's name has no closing quote ({FORM})"))?;
            (&row[..q], rest[..end].to_string())
        }
        None => (row, String::new()),
    };
    let f: Vec<&str> = fields.split_whitespace().collect();
    if f.len() != 7 {
        return Err(format!("{} fields before the name: {FORM}", f.len()));
    }
    let value = label_value(f[0])?;
    let rgb = [
        number(f[1], "red", 0.0, 255.0)?,
        number(f[2], "green", 0.0, 255.0)?,
        number(f[3], "blue", 0.0, 255.0)?,
    ];
    let opacity = number(f[4], "opacity (A)", 0.0, 1.0)?;
    let visible = match f[5] {
        "0" => false,
        "1" => true,
        v => return Err(format!("VIS is 0 or 1, not '{v}'")),
    };
    match f[6] {
        "0" | "1" => {}
        v => return Err(format!("MSH is 0 or 1, not '{v}'")),
    }
    Ok((
        value,
        Label {
            name,
            rgb: rgb.map(|c| (c / 255.0) as f32),
            opacity: opacity as f32,
            visible,
        },
    ))
}

/// `index name r g b a`.
fn slicer_row(row: &str) -> Result<(u32, Label), String> {
    const FORM: &str = "a Slicer colour table row is index name r g b a";
    let f: Vec<&str> = row.split_whitespace().collect();
    if f.len() != 6 {
        return Err(format!("{} fields: {FORM}", f.len()));
    }
    let value = label_value(f[0])?;
    let c = |i: usize, what: &str| number(f[i], what, 0.0, 255.0).map(|v| (v / 255.0) as f32);
    let opacity = c(5, "alpha")?;
    Ok((
        value,
        Label {
            name: f[1].to_string(),
            rgb: [c(2, "red")?, c(3, "green")?, c(4, "blue")?],
            opacity,
            // Slicer's tables have no visibility column; a clear label shows nothing anyway.
            visible: true,
        },
    ))
}

fn parse_json(text: &str, path: &Path) -> Result<LabelTable, Error> {
    let bad = |m: String| Error::file(ErrorKind::Format, path, m);
    let doc: serde_json::Value =
        serde_json::from_str(text).map_err(|e| Error::header(path, e.line(), e.to_string()))?;
    let entries = doc
        .get("labels")
        .and_then(|l| l.as_array())
        .ok_or_else(|| bad("a JSON label table is {\"labels\": [...]}".into()))?;
    let mut table = LabelTable::default();
    for (i, e) in entries.iter().enumerate() {
        let at = |m: String| bad(format!("labels[{i}]: {m}"));
        let value = match e.get("value") {
            Some(serde_json::Value::Number(n)) => label_value(&n.to_string()).map_err(at)?,
            _ => return Err(at("\"value\" (a whole number) is missing".into())),
        };
        let rgb: Vec<f64> = e
            .get("color")
            .and_then(|c| c.as_array())
            .map(|c| c.iter().filter_map(|x| x.as_f64()).collect())
            .unwrap_or_default();
        if rgb.len() != 3 || rgb.iter().any(|c| !(0.0..=1.0).contains(c)) {
            return Err(at("\"color\" is [r, g, b] with components 0..1".into()));
        }
        let opacity = match e.get("opacity") {
            None => 1.0,
            Some(o) => match o.as_f64() {
                Some(v) if (0.0..=1.0).contains(&v) => v,
                _ => return Err(at("\"opacity\" is a number 0..1".into())),
            },
        };
        let visible = match e.get("visible") {
            None => true,
            Some(serde_json::Value::Bool(b)) => *b,
            Some(_) => return Err(at("\"visible\" is true or false".into())),
        };
        let name = match e.get("name") {
            None => String::new(),
            Some(serde_json::Value::String(s)) => s.clone(),
            Some(_) => return Err(at("\"name\" is a string".into())),
        };
        let label = Label {
            name,
            rgb: [rgb[0] as f32, rgb[1] as f32, rgb[2] as f32],
            opacity: opacity as f32,
            visible,
        };
        if table.labels.insert(value, label).is_some() {
            return Err(at(format!("label {value} again")));
        }
    }
    Ok(table)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<(LabelTable, LabelFormat), String> {
        LabelTable::parse(text, Path::new("t.txt")).map_err(|e| e.to_string())
    }

    #[test]
    fn an_itk_snap_label_file_as_itk_snap_saves_it() {
        let text = "################################################\n\
            # ITK-SnAP Label Description File\n\
            #    IDX   -R-  -G-  -B-  -A--  VIS MSH  LABEL\n\
            ################################################\n\
                0     0    0    0        0  0  0    \"Clear Label\"\n\
                1   255    0    0        1  1  1    \"Label 1\"\n\
                2     0  255    0      0.5  0  1    \"vessel tree\"\n";
        let (t, f) = parse(text).unwrap();
        assert_eq!(f, LabelFormat::ItkSnap);
        assert_eq!(t.labels.len(), 3);
        let l1 = &t.labels[&1];
        assert_eq!(
            (l1.name.as_str(), l1.rgb, l1.opacity, l1.visible),
            ("Label 1", [1.0, 0.0, 0.0], 1.0, true)
        );
        let l2 = &t.labels[&2];
        assert_eq!(
            (l2.name.as_str(), l2.opacity, l2.visible),
            ("vessel tree", 0.5, false)
        );
    }

    #[test]
    fn a_slicer_colour_table() {
        let text = "# Color table file GenericColors.ctbl\n# 3 values\n\
            0 Background 0 0 0 0\n1 tissue 128 174 128 255\n2 bone 241 214 145 127\n";
        let (t, f) = parse(text).unwrap();
        assert_eq!(f, LabelFormat::Slicer);
        assert_eq!(t.labels[&2].name, "bone");
        assert!((t.labels[&2].opacity - 127.0 / 255.0).abs() < 1e-6);
        assert!((t.labels[&1].rgb[1] - 174.0 / 255.0).abs() < 1e-6);
    }

    #[test]
    fn vges_json_table() {
        let text = r#"{"labels": [{"value": 3, "name": "liver", "color": [0.8, 0.4, 0.2]},
            {"value": 7, "color": [0, 0, 1], "opacity": 0.25, "visible": false}]}"#;
        let (t, f) = parse(text).unwrap();
        assert_eq!(f, LabelFormat::Json);
        assert_eq!((t.labels[&3].opacity, t.labels[&3].visible), (1.0, true));
        assert_eq!(
            (
                t.labels[&7].opacity,
                t.labels[&7].visible,
                t.labels[&7].name.as_str()
            ),
            (0.25, false, "")
        );
    }

    #[test]
    fn bad_rows_are_named_by_line_and_field() {
        let itk = "# head\n1 255 0 0 1 1 1 \"a\"\n2 255 0 0 1 1 \"short\"\n";
        let e = parse(itk).unwrap_err();
        assert!(e.contains("t.txt: line 3: 6 fields before the name"), "{e}");
        for (text, words) in [
            (
                "1 300 0 0 1 1 1 \"a\"\n",
                "line 1: red 300 is outside 0 .. 255",
            ),
            (
                "1 25 0 0 1.5 1 1 \"a\"\n",
                "opacity (A) 1.5 is outside 0 .. 1",
            ),
            ("1 25 0 0 1 2 1 \"a\"\n", "VIS is 0 or 1, not '2'"),
            ("1 25 0 0 1 1 1 \"a\n", "no closing quote"),
            ("-4 25 0 0 1 1 1 \"a\"\n", "label -4 is negative"),
            ("99999999999 25 0 0 1 1 1 \"a\"\n", "larger than 16777215"),
            (
                "1 25 0 0 1 1 1 \"a\"\n1 2 3 4 1 1 1 \"b\"\n",
                "line 2: label 1 again",
            ),
            (
                "0 Background 0 0 0 0\n1 tissue 128 174 x 255\n",
                "line 2: blue 'x' is not a number",
            ),
            (
                "0 Background 0 0 0\n",
                "line 1: 5 fields: a Slicer colour table row",
            ),
            ("# only comments\n\n", "no label in the table"),
            (
                "{\"labels\": [{\"value\": 1, \"color\": [2, 0, 0]}]}",
                "labels[0]: \"color\" is [r, g, b]",
            ),
            (
                "{\"labels\": [{\"value\": -1, \"color\": [1, 0, 0]}]}",
                "labels[0]: label -1 is negative",
            ),
            (
                "{\"labels\": [{\"value\": 1.5, \"color\": [1, 0, 0]}]}",
                "'1.5' is not a label value",
            ),
            ("{\"labels\": 3}", "{\"labels\": [...]}"),
            ("{\"labels\": [", "t.txt: line 1"),
        ] {
            let e = parse(text).unwrap_err();
            assert!(e.contains(words), "{text:?}: {e}");
        }
    }

    #[test]
    fn a_file_that_is_not_text_is_refused_and_a_missing_one_is_an_io_error() {
        let dir = std::env::temp_dir().join(format!("vge-labels-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let bin = dir.join("x.txt");
        std::fs::write(&bin, [0xff, 0xfe, 0x00, 0x31]).unwrap();
        let e = LabelTable::read(&bin).unwrap_err().to_string();
        assert!(e.contains("x.txt: byte 0: not UTF-8 text"), "{e}");
        let e = LabelTable::read(&dir.join("missing.txt")).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Io);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
