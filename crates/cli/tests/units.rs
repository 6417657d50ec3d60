//! Units: presets that expect Hounsfield units warn on data without them, raw data can be
//! rescaled and given units, and conversion keeps the units.

mod common;

use common::{datasets, engine, vge};

#[test]
fn a_ct_preset_on_data_without_units_warns_naming_the_range() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("o.png");
    let e = engine();
    let r = vge(&[
        "render",
        e.to_str().unwrap(),
        "--preset",
        "ct-bone",
        "--size",
        "24",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(
        r.stderr
            .contains("warning: --preset ct-bone is in Hounsfield units")
            && r.stderr.contains("without units, 0 .. 255"),
        "{}",
        r.stderr
    );
    // A fitting preset says nothing.
    let r = vge(&[
        "render",
        e.to_str().unwrap(),
        "--preset",
        "semi",
        "--size",
        "24",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!r.stderr.contains("warning"), "{}", r.stderr);
}

/// Stanford's raw CT head is stored as HU + 1024: `--raw-rescale 1,-1024 --units HU` makes it
/// HU (the automatic TF becomes ct-bone), and a conversion to MetaImage and NRRD keeps the units.
#[test]
fn raw_data_takes_a_rescale_and_units_and_conversion_keeps_them() {
    let Some(ds) = datasets() else { return };
    let c = ds.join("cthead");
    let d = tempfile::tempdir().unwrap();
    let raw = [
        "--raw-dims",
        "256,256,113",
        "--raw-type",
        "u16",
        "--raw-endian",
        "big",
        "--raw-spacing",
        "1,1,2",
        "--raw-rescale",
        "1,-1024",
        "--units",
        "HU",
    ];
    let mut a = vec!["info", c.to_str().unwrap(), "--json"];
    a.extend_from_slice(&raw);
    let r = vge(&a);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let j: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    assert_eq!(j["units"], "HU", "{j}");
    assert_eq!(j["range"], serde_json::json!([-1024.0, 2248.0]), "{j}");
    for name in ["head.mha", "head.nrrd"] {
        let out = d.path().join(name);
        let mut a = vec!["convert", c.to_str().unwrap(), out.to_str().unwrap()];
        a.extend_from_slice(&raw);
        let r = vge(&a);
        assert_eq!(r.code, 0, "{}", r.stderr);
        let r = vge(&["info", out.to_str().unwrap(), "--json"]);
        let j: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
        assert_eq!(j["units"], "HU", "{name}: {j}");
        let png = d.path().join("h.png");
        let r = vge(&[
            "render",
            out.to_str().unwrap(),
            "--size",
            "24",
            "--out",
            png.to_str().unwrap(),
            "--json",
        ]);
        let j: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
        assert_eq!(j["tf"], "ct-bone (auto)", "{name}");
    }
    // A rescale without raw data is refused: other formats carry their own.
    let r = vge(&[
        "info",
        d.path().join("head.mha").to_str().unwrap(),
        "--units",
        "HU",
    ]);
    common::assert_fails(&r, &["need --raw-dims"]);
}
