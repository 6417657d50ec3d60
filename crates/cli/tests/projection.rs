//! Projections (MIP, MinIP, average) as greyscale through a window: automatic from the
//! frame's projected values, or `--window/--level`, or `--range`; `--colormap tf` for the
//! transfer function.

mod common;

use common::{assert_fails, datasets, vge};
use std::path::Path;

fn json(args: &[&str]) -> serde_json::Value {
    let r = vge(args);
    assert_eq!(r.code, 0, "vge {args:?}: {}", r.stderr);
    serde_json::from_str(&r.stdout).expect("JSON on stdout")
}

/// A 6x6x6 u8 volume of one value with a one-voxel border of 0.
fn cube(dir: &Path, value: u8) -> String {
    let n = 6;
    let mut b = vec![0u8; n * n * n];
    for z in 1..n - 1 {
        for y in 1..n - 1 {
            for x in 1..n - 1 {
                b[x + n * (y + n * z)] = value;
            }
        }
    }
    let p = dir.join("cube.raw");
    std::fs::write(&p, b).unwrap();
    p.to_str().unwrap().to_string()
}

/// The window maps the projected value linearly to grey: a MIP through a cube of 100 with
/// `--range 0,200` is 0.5 where it crosses the cube, and the same with `--window 200 --level 100`.
#[test]
fn the_window_maps_the_projected_value_to_grey() {
    let d = tempfile::tempdir().unwrap();
    let v = cube(d.path(), 100);
    let pfm = d.path().join("o.pfm");
    let out = d.path().join("o.png");
    let (pfm_s, out_s) = (pfm.to_str().unwrap(), out.to_str().unwrap());
    for window in [
        &["--range", "0,200"][..],
        &["--window", "200", "--level", "100"],
    ] {
        let mut args = vec![
            "render",
            &v,
            "--raw-dims",
            "6,6,6",
            "--raw-type",
            "u8",
            "--mode",
            "mip",
            "--view",
            "+z",
            "--projection",
            "parallel",
            "--size",
            "32",
            "--out",
            out_s,
            "--out-float",
            pfm_s,
            "--json",
        ];
        args.extend_from_slice(window);
        let j = json(&args);
        assert_eq!(j["window"], serde_json::json!([0.0, 200.0]));
        let img = vge_render::Image::read(&pfm, vge_render::DEFAULT_MAX_PIXELS).unwrap();
        let c = img.rgb[img.width * (img.height / 2) + img.width / 2];
        assert_eq!(c, [0.5; 3], "the centre ray's maximum is 100");
        assert!(img.rgb.iter().all(|p| p[0] == p[1] && p[1] == p[2]), "grey");
    }
}

/// Without a window the automatic one is used and reported; it lies inside the value range;
/// the image is grey; `--colormap tf` shows the transfer function instead (not grey).
#[test]
fn projections_are_grey_through_the_automatic_window_by_default() {
    let Some(ds) = datasets() else { return };
    let v = ds.join("cthead-dicom");
    let v = v.to_str().unwrap();
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("mip.png");
    let out_s = out.to_str().unwrap();
    for mode in ["mip", "minip", "average"] {
        let j = json(&[
            "render", v, "--mode", mode, "--size", "64", "--out", out_s, "--json",
        ]);
        let w = j["window"].as_array().expect("a window");
        let (lo, hi) = (w[0].as_f64().unwrap(), w[1].as_f64().unwrap());
        assert!(
            -1024.0 <= lo && lo < hi && hi <= 2248.0,
            "{mode}: {lo} {hi}"
        );
        let img = vge_render::Image::read(&out, vge_render::DEFAULT_MAX_PIXELS).unwrap();
        let odd = img.rgb.iter().find(|p| !(p[0] == p[1] && p[1] == p[2]));
        assert!(odd.is_none(), "{mode}: grey, not {odd:?}");
        let values: std::collections::BTreeSet<u32> =
            img.rgb.iter().map(|p| (p[0] * 255.0) as u32).collect();
        // A head's MinIP is the air around it, nearly uniform; the other two show the head.
        if mode != "minip" {
            assert!(
                values.len() > 20,
                "{mode}: a range of greys, not a silhouette"
            );
        }
    }
    let j = json(&[
        "render",
        v,
        "--mode",
        "mip",
        "--colormap",
        "tf",
        "--size",
        "64",
        "--out",
        out_s,
        "--json",
    ]);
    assert!(j["window"].is_null());
    let img = vge_render::Image::read(&out, vge_render::DEFAULT_MAX_PIXELS).unwrap();
    assert!(img.rgb.iter().any(|p| p[0] != p[2]), "ct-bone's colours");
    let j = json(&["render", v, "--size", "32", "--out", out_s, "--json"]);
    assert!(j["window"].is_null(), "composite has no window");
}

/// A head CT's MIP through the automatic window is not washed out: nearly every ray through a
/// head crosses the skull, so a window from the voxels' histogram (as before) put 67 % of the
/// head's pixels above 200 of 255 and saturated 4.5 % of them; the window from the projected
/// values themselves leaves at most a fifth of the projection's pixels on either side of it.
#[test]
fn a_head_ct_mip_through_the_automatic_window_is_not_washed_out() {
    let Some(ds) = datasets() else { return };
    let v = ds.join("cthead-dicom");
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("mip.png");
    let (v, o) = (v.to_str().unwrap(), out.to_str().unwrap());
    let j = json(&[
        "render", v, "--mode", "mip", "--size", "128", "--out", o, "--json",
    ]);
    let w = j["window"].as_array().expect("a window");
    let (lo, hi) = (w[0].as_f64().unwrap(), w[1].as_f64().unwrap());
    let img = vge_render::Image::read(&out, vge_render::DEFAULT_MAX_PIXELS).unwrap();
    // The head: pixels whose projected value (back through the window) is above 0 HU.
    let grey: Vec<f64> = img
        .rgb
        .iter()
        .map(|p| (p[0] * 255.0).round() as f64)
        .collect();
    let head: Vec<f64> = (grey.iter())
        .copied()
        .filter(|g| lo + g / 255.0 * (hi - lo) > 0.0)
        .collect();
    assert!(head.len() > 2000, "a head: {} pixels", head.len());
    let share =
        |f: &dyn Fn(f64) -> bool| head.iter().filter(|&&g| f(g)).count() as f64 / head.len() as f64;
    let (bright, white) = (share(&|g| g > 200.0), share(&|g| g >= 255.0));
    assert!(
        bright < 0.35 && white < 0.02,
        "window {lo} .. {hi}: {:.1} % of the head above 200, {:.2} % white",
        bright * 100.0,
        white * 100.0
    );
    // The window is the projection's: about half a percent of all its pixels are white.
    let all_white = grey.iter().filter(|&&g| g >= 255.0).count() as f64 / grey.len() as f64;
    assert!((0.001..0.02).contains(&all_white), "{all_white}");
}

#[test]
fn window_options_that_do_not_apply_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let v = cube(d.path(), 100);
    let out = d.path().join("o.png");
    let base = [
        "render",
        v.as_str(),
        "--raw-dims",
        "6,6,6",
        "--raw-type",
        "u8",
        "--out",
        out.to_str().unwrap(),
    ];
    let run = |extra: &[&str]| {
        let mut a = base.to_vec();
        a.extend_from_slice(extra);
        vge(&a)
    };
    assert_fails(&run(&["--range", "0,200"]), &["apply to --mode mip"]);
    assert_fails(
        &run(&["--mode", "mip", "--colormap", "tf", "--range", "0,200"]),
        &["--colormap tf"],
    );
    assert_fails(
        &run(&["--mode", "mip", "--window", "0", "--level", "5"]),
        &["--window must be positive"],
    );
    assert_fails(&run(&["--mode", "mip", "--range", "9,3"]), &["LO below HI"]);
    // --window without --level is a usage error (clap: status 2), not a silent default.
    let r = run(&["--mode", "mip", "--window", "50"]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("--level"), "{}", r.stderr);
    assert!(!out.exists(), "nothing written");
}
