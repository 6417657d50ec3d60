//! The segments of a 3D Slicer segmentation (`.seg.nrrd`): an NRRD label map whose header's
//! key/value pairs name each segment (`SegmentN_Name:=bone`), its label value in the voxels
//! (`SegmentN_LabelValue:=1`), its colour (`SegmentN_Color:=0.9 0.8 0.7`, components 0..1) and
//! its layer (`SegmentN_Layer:=0`). Read as a [`LabelTable`], opacity 1, every segment visible.

use std::collections::BTreeMap;
use std::path::Path;

use crate::error::{Error, Result};
use crate::header::read_lines;
use crate::labels::{Label, LabelTable, MAX_LABEL};

/// The most segments a header may describe (Slicer's are numbered from 0).
const MAX_SEGMENTS: usize = 1 << 16;

/// The segment table of the NRRD at `path`, or `None` when its header describes no segments
/// (an NRRD that is not a Slicer segmentation). Errors name the file and the header line.
pub fn segment_table(path: &Path) -> Result<Option<LabelTable>> {
    let (lines, _) = read_lines(path, str::is_empty)?;
    match lines.first() {
        Some(l) if l.text.starts_with("NRRD000") => {}
        _ => return Ok(None),
    }
    // Segment number -> (label value, name, colour, layer), each with its line.
    #[derive(Default)]
    struct Seg {
        value: Option<(u32, usize)>,
        name: String,
        rgb: Option<[f32; 3]>,
        layer: Option<(i64, usize)>,
        line: usize,
    }
    let mut segs: BTreeMap<usize, Seg> = BTreeMap::new();
    for l in &lines {
        let Some((key, value)) = l.text.split_once(":=") else {
            continue;
        };
        let Some(rest) = key.trim().strip_prefix("Segment") else {
            continue;
        };
        let Some((n, field)) = rest.split_once('_') else {
            continue;
        };
        let Ok(n) = n.parse::<usize>() else {
            continue;
        };
        if n >= MAX_SEGMENTS {
            return Err(Error::header(
                path,
                l.number,
                format!("segment {n}: more segments than {MAX_SEGMENTS}"),
            ));
        }
        let bad = |m: String| Error::header(path, l.number, format!("Segment{n}_{field}: {m}"));
        let s = segs.entry(n).or_default();
        s.line = s.line.max(l.number);
        let value = value.trim();
        match field {
            "LabelValue" => {
                let v = value
                    .parse::<i64>()
                    .ok()
                    .filter(|v| (0..=i64::from(MAX_LABEL)).contains(v))
                    .ok_or_else(|| {
                        bad(format!("'{value}' is not a label value 0 .. {MAX_LABEL}"))
                    })?;
                s.value = Some((v as u32, l.number));
            }
            "Name" => s.name = value.to_string(),
            "Color" => {
                let c: Vec<f32> = value
                    .split_whitespace()
                    .map(|x| x.parse::<f32>().ok().filter(|c| (0.0..=1.0).contains(c)))
                    .collect::<Option<_>>()
                    .filter(|c: &Vec<f32>| c.len() == 3)
                    .ok_or_else(|| bad(format!("'{value}' is not three numbers 0 .. 1")))?;
                s.rgb = Some([c[0], c[1], c[2]]);
            }
            "Layer" => {
                let v = value
                    .parse::<i64>()
                    .map_err(|_| bad(format!("'{value}' is not a layer number")))?;
                s.layer = Some((v, l.number));
            }
            _ => {}
        }
    }
    if segs.is_empty() {
        return Ok(None);
    }
    let mut table = LabelTable::default();
    for (n, s) in segs {
        if let Some((layer, line)) = s.layer
            && layer != 0
        {
            return Err(Error::header(
                path,
                line,
                format!(
                    "Segment{n}_Layer: layer {layer}: overlapping segments in layers are not read yet (vge reads one-layer segmentations; in Slicer, Segmentations > Advanced > uncheck 'overlapping segments' before saving)"
                ),
            ));
        }
        let Some((value, line)) = s.value else {
            return Err(Error::header(
                path,
                s.line,
                format!("Segment{n} has no Segment{n}_LabelValue"),
            ));
        };
        let label = Label {
            name: s.name,
            rgb: s.rgb.unwrap_or([1.0; 3]),
            opacity: 1.0,
            visible: true,
        };
        if table.labels.insert(value, label).is_some() {
            return Err(Error::header(
                path,
                line,
                format!("Segment{n}_LabelValue: label {value} belongs to another segment too"),
            ));
        }
    }
    Ok(Some(table))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(header: &str) -> Result<Option<LabelTable>> {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.seg.nrrd");
        std::fs::write(&p, format!("{header}\n\n")).unwrap();
        segment_table(&p)
    }

    #[test]
    fn slicer_segments_are_read_with_values_names_and_colours() {
        let t = table(
            "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n\
             Segment0_Color:=0.5 0.25 1\nSegment0_ID:=Segment_1\nSegment0_LabelValue:=1\n\
             Segment0_Layer:=0\nSegment0_Name:=bone\nSegment1_LabelValue:=4\nSegment1_Name:=vessel",
        )
        .unwrap()
        .unwrap();
        assert_eq!(t.labels.len(), 2);
        assert_eq!(t.labels[&1].name, "bone");
        assert_eq!(t.labels[&1].rgb, [0.5, 0.25, 1.0]);
        assert_eq!(t.labels[&4].name, "vessel");
        assert!(table("NRRD0004\ntype: uchar").unwrap().is_none());
    }

    #[test]
    fn bad_segments_are_named_by_line() {
        let e = table("NRRD0004\nSegment0_LabelValue:=-2").unwrap_err();
        assert!(e.to_string().contains("line 2"), "{e}");
        let e = table("NRRD0004\nSegment0_LabelValue:=1\nSegment0_Color:=1 2").unwrap_err();
        assert!(e.to_string().contains("Segment0_Color"), "{e}");
        let e = table("NRRD0004\nSegment0_Name:=x").unwrap_err();
        assert!(e.to_string().contains("no Segment0_LabelValue"), "{e}");
        let e = table("NRRD0004\nSegment0_LabelValue:=1\nSegment1_LabelValue:=1").unwrap_err();
        assert!(e.to_string().contains("another segment"), "{e}");
        let e = table("NRRD0004\nSegment0_LabelValue:=1\nSegment0_Layer:=1").unwrap_err();
        assert!(e.to_string().contains("layer 1"), "{e}");
    }
}
