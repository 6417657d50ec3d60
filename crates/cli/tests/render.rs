//! `vge render`, `vge compare` and `vge bench` from the command line, and their bad input.

mod common;
use common::*;

fn json(r: &Run) -> serde_json::Value {
    assert_eq!(r.code, 0, "{}", r.stderr);
    serde_json::from_str(r.stdout.trim()).expect("one JSON object")
}

#[test]
fn render_writes_a_png_and_reports_the_counts() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("e.png");
    let pfm = d.path().join("e.pfm");
    let r = vge(&[
        "render".as_ref(),
        "--size".as_ref(),
        "64".as_ref(),
        "--out".as_ref(),
        out.as_os_str(),
        "--out-float".as_ref(),
        pfm.as_os_str(),
        "--json".as_ref(),
    ]);
    let v = json(&r);
    for k in ["ms", "rays", "samples", "visits", "samples_per_voxel"] {
        assert!(v[k].is_number(), "{k} missing: {v}");
    }
    assert_eq!(v["rays"], 64 * 64);
    assert_eq!(v["integrator"], "refined", "the default: {v}");
    // Leaping skips lattice points; refinement adds samples between them.
    assert!(v["samples"].as_u64().unwrap() > 0);
    assert!(v["visits"].as_u64().unwrap() > 0);
    let img = vge_render::Image::read(&out, vge_render::DEFAULT_MAX_PIXELS).unwrap();
    assert_eq!((img.width, img.height), (64, 64));
    assert!(img.rgb.iter().any(|p| p[0] > 0.1), "the engine is visible");
    assert_eq!(
        vge_render::Image::read(&pfm, vge_render::DEFAULT_MAX_PIXELS)
            .unwrap()
            .width,
        64
    );
}

#[test]
fn every_simd_path_writes_the_same_bytes() {
    let d = tempfile::tempdir().unwrap();
    let render = |simd: &str| {
        let out = d.path().join(format!("{simd}.png"));
        let r = vge(&[
            "render".as_ref(),
            "--size".as_ref(),
            "61x47".as_ref(),
            "--simd".as_ref(),
            simd.as_ref(),
            "--out".as_ref(),
            out.as_os_str(),
            "--json".as_ref(),
        ]);
        (r, out)
    };
    let (scalar, scalar_png) = render("scalar");
    assert_eq!(json(&scalar)["packet_rays"], 0);
    let (auto, auto_png) = render("auto");
    let auto = json(&auto);
    for path in vge_render::Simd::PACKETS {
        let simd = path.to_string();
        let (forced, png) = render(&simd);
        if path.is_available() {
            assert_eq!(json(&forced)["packet_rays"], 61 * 47, "{simd}");
            assert_eq!(
                std::fs::read(&png).unwrap(),
                std::fs::read(&scalar_png).unwrap()
            );
        } else {
            let feature = path.missing_feature().expect("a path this CPU lacks");
            eprintln!("the {simd} packet path is refused here: this CPU lacks {feature}");
            assert_ne!(forced.code, 0);
            assert!(forced.stderr.contains(feature), "{}", forced.stderr);
        }
    }
    if vge_render::Simd::PACKETS.iter().any(|p| p.is_available()) {
        assert_eq!(auto["packet_rays"], 61 * 47, "{auto}");
    }
    assert_eq!(
        std::fs::read(&auto_png).unwrap(),
        std::fs::read(&scalar_png).unwrap()
    );
}

#[test]
fn a_default_render_ends_with_a_one_line_summary() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("e.png");
    let r = vge(&[
        "render".as_ref(),
        "--size".as_ref(),
        "48".as_ref(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(
        r.stdout, "",
        "the summary goes to stderr, stdout stays for --stats and --json"
    );
    // wrote E.png (48x48, 1 frame): 4.2 ms, 20.3 k samples, TF soft (auto)
    let line = r.stderr.lines().last().unwrap_or_default();
    let head = format!("wrote {} (48x48, 1 frame): ", out.display());
    let rest = line.strip_prefix(&head).unwrap_or_else(|| panic!("{line}"));
    let (ms, rest) = rest.split_once(" ms, ").unwrap_or_else(|| panic!("{line}"));
    assert!(ms.parse::<f64>().unwrap() >= 0.0, "{line}");
    let (samples, tf) = rest
        .split_once(" samples, TF ")
        .unwrap_or_else(|| panic!("{line}"));
    let (n, unit) = samples.split_once(' ').unwrap_or((samples, ""));
    assert!(
        n.parse::<f64>().unwrap() > 0.0 && ["", "k", "M"].contains(&unit),
        "{line}"
    );
    // The embedded engine has no units, so the automatic TF is the histogram's semi-transparent one.
    assert_eq!(tf, "soft (auto)", "{line}");
    // The counts agree with --json's.
    let j = json(&vge(&[
        "render".as_ref(),
        "--size".as_ref(),
        "48".as_ref(),
        "--out".as_ref(),
        out.as_os_str(),
        "--json".as_ref(),
    ]));
    let k = j["samples"].as_f64().unwrap();
    let shown = n.parse::<f64>().unwrap()
        * if unit == "k" {
            1e3
        } else if unit == "M" {
            1e6
        } else {
            1.0
        };
    assert!(
        (shown - k).abs() <= 0.05 * k.max(1.0),
        "{line} against {k} samples"
    );
    assert_eq!(j["tf"], "soft (auto)");
}

#[test]
fn compare_reports_the_metrics_and_writes_a_heatmap() {
    let d = tempfile::tempdir().unwrap();
    let a = d.path().join("a.pfm");
    let b = d.path().join("b.pfm");
    let heat = d.path().join("heat.png");
    for (f, extra) in [(&a, vec![]), (&b, vec!["--reference"])] {
        let mut argv: Vec<std::ffi::OsString> = vec![
            "render".into(),
            "--size".into(),
            "48".into(),
            "--out".into(),
            d.path().join("x.png").into(),
            "--out-float".into(),
            f.into(),
        ];
        argv.extend(extra.iter().map(|s| s.into()));
        assert_eq!(vge(&argv).code, 0);
    }
    let v = json(&vge(&[
        "compare".as_ref(),
        a.as_os_str(),
        b.as_os_str(),
        "--json".as_ref(),
        "--diff".as_ref(),
        heat.as_os_str(),
    ]));
    for k in ["e_rel", "nrmse", "psnr", "ssim", "max_diff", "p99_diff"] {
        assert!(v[k].is_number(), "{k} missing: {v}");
    }
    assert!(
        v["e_rel"].as_f64().unwrap() > 0.0 && v["e_rel"].as_f64().unwrap() < 10.0,
        "{v}"
    );
    assert!(heat.exists());
    let same = json(&vge(&[
        "compare".as_ref(),
        a.as_os_str(),
        a.as_os_str(),
        "--json".as_ref(),
    ]));
    assert_eq!(same["e_rel"], 0.0);
    assert_eq!(same["ssim"], 1.0);
}

#[test]
fn turntable_writes_frames_and_an_animated_png() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("t.png");
    let r = vge(&[
        "render".as_ref(),
        "--size".as_ref(),
        "32".as_ref(),
        "--turntable".as_ref(),
        "3".as_ref(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    for i in 0..3 {
        assert!(d.path().join(format!("t_{i:03}.png")).exists());
    }
    let bytes = std::fs::read(&out).unwrap();
    assert!(bytes.windows(4).any(|w| w == b"acTL"), "animated PNG");
}

#[test]
fn every_mode_and_camera_option_runs_and_changes_the_picture_as_it_says() {
    // Each option set must run and change the picture as it says: every picture differs from
    // the default one and from every other; the ones that say more are checked for it.
    let d = tempfile::tempdir().unwrap();
    let render = |extra: &[&str]| {
        let out = d.path().join("m.png");
        let mut args: Vec<std::ffi::OsString> = vec![
            "render".into(),
            "--size".into(),
            "32".into(),
            "--out".into(),
            out.clone().into(),
        ];
        args.extend(extra.iter().map(|s| s.into()));
        let r = vge(&args);
        assert_eq!(r.code, 0, "{extra:?}: {}", r.stderr);
        vge_render::Image::read(&out, vge_render::DEFAULT_MAX_PIXELS).unwrap()
    };
    let lit = |img: &vge_render::Image| {
        img.rgb
            .iter()
            .filter(|p| p.iter().any(|&c| c > 0.02))
            .count()
    };
    let base = render(&[]);
    let cases: &[&[&str]] = &[
        &["--mode", "mip"],
        &["--mode", "minip"],
        &["--mode", "average"],
        &["--mode", "iso", "--iso", "150"],
        &["--view", "-z", "--projection", "parallel"],
        &["--accel", "none", "--shading", "off"],
        &["--crop", "0,0,0,128,128,64", "--clip", "128,128,64,1,0,0"],
        &[
            "--jitter",
            "3",
            "--background",
            "white",
            "--integrator",
            "preintegrated",
        ],
        &[
            "--fov", "45", "--zoom", "2", "--pan", "0.1,-0.1", "--light", "1,0,1",
        ],
        &["--preset", "opaque", "--step", "0.5", "--ert", "0.9"],
        &["--reference"],
    ];
    let mut seen = vec![(&[][..], base.rgb.clone())];
    for &extra in cases {
        let img = render(extra);
        for (other, rgb) in &seen {
            assert_ne!(&img.rgb, rgb, "{extra:?} gives the picture of {other:?}");
        }
        match extra[0] {
            // A white background shows at the corner, where no ray meets the engine.
            "--jitter" => assert_eq!(img.rgb[0], [1.0; 3], "{extra:?}"),
            // Cropped to an eighth and clipped: less of the engine is on screen.
            "--crop" => assert!(
                lit(&img) < lit(&base),
                "{extra:?}: {} of {}",
                lit(&img),
                lit(&base)
            ),
            // Twice as near: more of the picture is the engine.
            "--fov" => assert!(
                lit(&img) > lit(&base),
                "{extra:?}: {} of {}",
                lit(&img),
                lit(&base)
            ),
            _ => {}
        }
        seen.push((extra, img.rgb));
    }
}

#[test]
fn malformed_transfer_functions_and_bad_options_are_rejected() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("x.png");
    let bad = [
        ("{", "line 1"),
        (r#"{"opacity": [[0, 1.5]]}"#, "opacity[0][1]"),
        (r#"{"opacity": [[10, 0], [5, 1]]}"#, "sorted"),
        (
            r#"{"opacity": [[0, 0]], "unit_distance": -1}"#,
            "unit_distance",
        ),
        (r#"{"opacity": [[0, 0]], "colour": []}"#, "unknown key"),
        (r#"{"opacity": "none"}"#, "opacity"),
    ];
    for (i, (text, needle)) in bad.iter().enumerate() {
        let tf = write(d.path(), &format!("tf{i}.json"), text.as_bytes());
        let r = vge(&[
            "render".as_ref(),
            "--tf".as_ref(),
            tf.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
        ]);
        assert_fails(&r, &[&format!("tf{i}.json"), needle]);
    }
    assert_fails(
        &vge(&["render", "--preset", "ct-nonsense"]),
        &["unknown preset 'ct-nonsense'", "ct-bone"],
    );
    // A non-square size works.
    let r = vge(&[
        "render".as_ref(),
        "--size".as_ref(),
        "40x30".as_ref(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let img = vge_render::Image::read(&out, vge_render::DEFAULT_MAX_PIXELS).unwrap();
    assert_eq!((img.width, img.height), (40, 30));
    assert_fails(&vge(&["render", "--mode", "iso"]), &["--iso"]);
    assert_fails(&vge(&["render", "--step", "0"]), &["--step"]);
    assert_fails(&vge(&["render", "--frame", "2"]), &["--scene"]);
    for args in [
        vec!["render", "--size", "0"],
        vec!["render", "--size", "12x"],
        vec!["render", "--view", "+w"],
        vec!["render", "--accel", "warp"],
        vec!["render", "--background", "300,0,0"],
        vec!["render", "--crop", "1,2,3"],
        vec!["render", "--clip", "0,0,0,0,0,0"],
        vec!["render", "--threads", "0"],
        // Billions of threads hung while the pool tried to start them.
        vec!["render", "--threads", "4294967295"],
    ] {
        let r = vge(&args);
        assert_eq!(r.code, 2, "{args:?}: {}", r.stderr);
        assert!(!r.stderr.contains("panicked"));
    }
}

#[test]
fn render_never_overwrites_a_file_that_is_not_an_image() {
    let d = tempfile::tempdir().unwrap();
    let notes = write(d.path(), "notes.png", b"my notes, not a picture");
    assert_fails(
        &vge(&[
            "render".as_ref(),
            "--size".as_ref(),
            "16".as_ref(),
            "--out".as_ref(),
            notes.as_os_str(),
        ]),
        &["notes.png", "not a PNG or PFM"],
    );
    assert_eq!(std::fs::read(&notes).unwrap(), b"my notes, not a picture");
}

#[test]
fn scenes_replay_and_bench_reports_medians() {
    let Some(root) = datasets() else { return };
    let scene = root.join("../peers/scenes/engine-semi_256.json");
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("s.png");
    let v = json(&vge(&[
        "render".as_ref(),
        "--scene".as_ref(),
        scene.as_os_str(),
        "--frame".as_ref(),
        "3".as_ref(),
        "--out".as_ref(),
        out.as_os_str(),
        "--json".as_ref(),
    ]));
    assert_eq!(
        (v["width"].as_u64(), v["height"].as_u64()),
        (Some(256), Some(256))
    );
    let b = json(&vge(&[
        "bench".as_ref(),
        "frame".as_ref(),
        "--scene".as_ref(),
        scene.as_os_str(),
        "--frames".as_ref(),
        "2".as_ref(),
        "--warmup".as_ref(),
        "0".as_ref(),
        "--json".as_ref(),
    ]));
    for k in ["median_ms", "min_ms", "max_ms", "samples_per_s"] {
        assert!(b[k].as_f64().unwrap() > 0.0, "{k}: {b}");
    }
    let b = json(&vge(&[
        "bench", "frame", "--frames", "2", "--warmup", "0", "--size", "32", "--json",
    ]));
    assert!(b["median_ms"].as_f64().unwrap() > 0.0);
}

#[test]
fn encode_reports_codes_and_writes_them_as_a_volume() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("codes.nrrd");
    let v = json(&vge(&[
        "encode".as_ref(),
        "--preset".as_ref(),
        "semi".as_ref(),
        "--json".as_ref(),
        "--out".as_ref(),
        out.as_os_str(),
    ]));
    assert_eq!(v["voxels"], 256 * 256 * 128);
    assert!(v["encode_ms"].as_f64().unwrap() > 0.0);
    let hist = v["histogram"].as_object().unwrap();
    let total: u64 = hist.values().map(|n| n.as_u64().unwrap()).sum();
    assert_eq!(total, 256 * 256 * 128);
    assert!(
        hist.keys()
            .all(|k| (1..=9).contains(&k.parse::<u32>().unwrap()))
    );
    let info = json(&vge(&["info".as_ref(), out.as_os_str(), "--json".as_ref()]));
    assert_eq!(info["dtype"], "u8");
    assert_eq!(info["dims"], serde_json::json!([256, 256, 128]));
    // The renderer's expected memory: its bricked words alone are over 4 bytes a voxel.
    let rb = info["renderer_bytes"].as_u64().unwrap();
    assert!(
        rb > 4 * 256 * 256 * 128 && rb < 20 * 256 * 256 * 128,
        "{rb}"
    );
    // Never overwrites.
    assert_fails(
        &vge(&["encode".as_ref(), "--out".as_ref(), out.as_os_str()]),
        &["codes.nrrd", "--force"],
    );
    let e = json(&vge(&[
        "encode",
        "--method",
        "exhaustive",
        "--sample",
        "300",
        "--json",
    ]));
    assert_eq!(e["extrapolated"], true);
    assert!(e["agreement_with_heuristic"].as_f64().unwrap() > 0.5);
    assert_fails(
        &vge(&["encode", "--sample", "10"]),
        &["--method exhaustive"],
    );
    assert_fails(&vge(&["encode", "--epsilon", "-1"]), &["--epsilon"]);
}

#[test]
fn adaptive_rendering_uses_and_validates_the_step_map_cache() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("a.png");
    let run = || {
        let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_vge"));
        c.env("VGE_CACHE", d.path().join("cache"));
        c.args([
            "render", "--accel", "adaptive", "--size", "32", "--json", "--out",
        ])
        .arg(&out);
        let o = c.output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        (v, String::from_utf8_lossy(&o.stderr).into_owned())
    };
    let (first, _) = run();
    assert_eq!(first["step_map_cached"], false);
    let (second, _) = run();
    assert_eq!(second["step_map_cached"], true);
    assert_eq!(second["encode_ms"], 0.0);
    // Corrupt the cached file: it is detected, rebuilt, and the image is unchanged.
    let file = std::path::PathBuf::from(second["step_map_file"].as_str().unwrap());
    let mut bytes = std::fs::read(&file).unwrap();
    let n = bytes.len();
    bytes[n - 5] ^= 0x55;
    std::fs::write(&file, &bytes).unwrap();
    let (third, stderr) = run();
    assert_eq!(third["step_map_cached"], false);
    assert!(stderr.contains("checksum"), "{stderr}");
    std::fs::write(&file, &bytes[..40]).unwrap();
    let (fourth, stderr) = run();
    assert_eq!(fourth["step_map_cached"], false);
    assert!(stderr.contains("truncated"), "{stderr}");
}

#[test]
fn bench_paper_quick_writes_its_tables_and_plot() {
    if datasets().is_none() {
        return;
    }
    let d = tempfile::tempdir().unwrap();
    let r = vge(&[
        "bench".as_ref(),
        "paper".as_ref(),
        "--quick".as_ref(),
        "--out".as_ref(),
        d.path().as_os_str(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let tables = std::fs::read_to_string(d.path().join("tables.md")).unwrap();
    assert!(
        tables.contains("Table 1")
            && tables.contains("Table 2")
            && tables.contains("marschnerlobb")
    );
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.path().join("paper.json")).unwrap())
            .unwrap();
    assert_eq!(j["table2"].as_array().unwrap().len(), 4);
    // Refinement is reported beside the paper's codes, each point with its equal-cost uniform
    // step (finer than one step: refinement takes more samples).
    let refined = j["sweep"]["refined"].as_array().unwrap();
    let finer = j["sweep"]["uniform_equal_cost_refined"].as_array().unwrap();
    assert_eq!((refined.len(), finer.len()), (2, 2));
    assert!(finer.iter().all(|p| p["step"].as_f64().unwrap() <= 1.0));
    assert!(tables.contains("Refinement below one step"));
    let png = vge_render::Image::read(
        &d.path().join("speed-error.png"),
        vge_render::DEFAULT_MAX_PIXELS,
    )
    .unwrap();
    assert_eq!((png.width, png.height), (900, 600));
}

/// Comma lists whose first value is negative are values, not flags.
#[test]
fn comma_lists_take_negative_values() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("o.png");
    let e = common::engine();
    for extra in [
        &["--pan", "-0.1,0.1"][..],
        &["--light", "-1,-2,3"],
        &["--clip", "-10,100,50,-1,0,0"],
        &["--crop", "-5,0,0,200,200,100"],
        &["--mode", "mip", "--range", "-20,200"],
    ] {
        let mut a = vec![
            "render",
            e.to_str().unwrap(),
            "--size",
            "32",
            "--out",
            out.to_str().unwrap(),
        ];
        a.extend_from_slice(extra);
        let r = vge(&a);
        assert_eq!(r.code, 0, "{extra:?}: {}", r.stderr);
    }
}

/// `--view` by the patient's side is the axis view of LPS; `--up` along the view is refused;
/// non-finite camera numbers are refused.
#[test]
fn named_views_are_the_lps_axis_views_and_bad_cameras_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let e = common::engine();
    let e = e.to_str().unwrap();
    let png = |name: &str, extra: &[&str]| {
        let out = d.path().join(name);
        let mut a = vec!["render", e, "--size", "40", "--out", out.to_str().unwrap()];
        a.extend_from_slice(extra);
        let r = vge(&a);
        assert_eq!(r.code, 0, "{extra:?}: {}", r.stderr);
        std::fs::read(&out).unwrap()
    };
    for (side, axis) in [
        ("anterior", "-y"),
        ("posterior", "+y"),
        ("left", "+x"),
        ("Right", "-x"),
        ("S", "+z"),
        ("inferior", "-z"),
    ] {
        assert_eq!(
            png("a.png", &["--view", side]),
            png("b.png", &["--view", axis]),
            "{side}"
        );
    }
    let out = d.path().join("x.png");
    let bad = |extra: &[&str], needle: &str| {
        let mut a = vec!["render", e, "--size", "40", "--out", out.to_str().unwrap()];
        a.extend_from_slice(extra);
        assert_fails(&vge(&a), &[needle]);
    };
    bad(&["--view", "+z", "--up", "-z"], "along the view direction");
    bad(&["--azimuth", "nan"], "--azimuth must be a finite");
    bad(&["--roll", "inf"], "--roll must be a finite");
    bad(&["--zoom", "0"], "--zoom must be in (0, 1000]");
    bad(&["--zoom", "1e308"], "--zoom must be in (0, 1000]");
    bad(&["--fov", "180"], "--fov must be 1..=170");
    assert!(!out.exists());
}

/// The bonsai stands upright with `--up +y`: its pot (the densest part) is in the lower half
/// of the picture, and in the upper half with `--up -y`.
#[test]
fn the_bonsai_stands_upright_with_up_plus_y() {
    let Some(ds) = datasets() else { return };
    let v = ds.join("volvis-bonsai/bonsai.nhdr");
    let d = tempfile::tempdir().unwrap();
    let mut lower_share = Vec::new();
    for up in ["+y", "-y"] {
        let out = d.path().join(format!("b{up}.png"));
        let r = vge(&[
            "render",
            v.to_str().unwrap(),
            "--up",
            up,
            "--size",
            "96",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(r.code, 0, "{}", r.stderr);
        let img = vge_render::Image::read(&out, vge_render::DEFAULT_MAX_PIXELS).unwrap();
        let weight = |rows: std::ops::Range<usize>| -> f64 {
            rows.flat_map(|y| img.rgb[y * img.width..(y + 1) * img.width].iter())
                .map(|p| (p[0] + p[1] + p[2]) as f64)
                .sum()
        };
        let h = img.height;
        lower_share.push(weight(h / 2..h) / weight(0..h));
    }
    assert!(lower_share[0] > 0.6, "+y: pot below, {lower_share:?}");
    assert!(lower_share[1] < 0.4, "-y: pot above, {lower_share:?}");
}

/// Options that would give a silly result without a word are refused, naming the flag and the
/// volume's extent: an inverted or outside crop box, an isovalue the values never reach, an
/// output name whose extension is not what vge writes there.
#[test]
fn options_that_would_do_something_silly_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let e = common::engine();
    let e = e.to_str().unwrap();
    let png = d.path().join("o.png");
    let png = png.to_str().unwrap();
    let run = |extra: &[&str]| {
        let mut a = vec!["render", e, "--size", "32"];
        a.extend_from_slice(extra);
        vge(&a)
    };
    assert_fails(
        &run(&["--out", png, "--crop", "100,0,0,50,255,112"]),
        &["--crop: X0 = 100 is above X1 = 50"],
    );
    assert_fails(
        &run(&["--out", png, "--crop", "300,300,0,400,400,10"]),
        &["outside the volume's voxels 0..255 along X"],
    );
    assert_fails(
        &run(&["--out", png, "--mode", "iso", "--iso", "99999"]),
        &["--iso 99999 is outside the volume's values 0 .. 255"],
    );
    let jpg = d.path().join("e.jpg");
    assert_fails(&run(&["--out", jpg.to_str().unwrap()]), &["(.png)"]);
    assert!(!jpg.exists());
    let pfm = d.path().join("f.png");
    assert_fails(
        &run(&["--out", png, "--out-float", pfm.to_str().unwrap()]),
        &["(.pfm)"],
    );
    assert!(!std::path::Path::new(png).exists());
}

/// The iso crossing is refined on the trilinear field, so the surface does not depend on the
/// sample lattice: on the head CT's skull (a bone edge jumps a thousand HU inside a voxel) step
/// 1 and step 0.25 agree within E_rel 1 % (one linear interpolation gave 3.5 % and rings).
#[test]
fn iso_surfaces_agree_across_steps_without_rings() {
    let Some(ds) = datasets() else { return };
    let v = ds.join("cthead-dicom");
    let d = tempfile::tempdir().unwrap();
    let mut outs = Vec::new();
    for step in ["1", "0.25"] {
        let out = d.path().join(format!("iso_{step}.png"));
        let r = vge(&[
            "render",
            v.to_str().unwrap(),
            "--mode",
            "iso",
            "--iso",
            "400",
            "--view",
            "+x",
            "--size",
            "256",
            "--step",
            step,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(r.code, 0, "{}", r.stderr);
        outs.push(out);
    }
    let r = vge(&[
        "compare",
        outs[0].to_str().unwrap(),
        outs[1].to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let m: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    // In percent.
    let e = m["e_rel"].as_f64().unwrap();
    assert!(e < 1.0, "E_rel {e} % between step 1 and 0.25");
}

#[test]
fn shadows_and_occlusion_change_the_picture_and_are_reported() {
    let d = tempfile::tempdir().unwrap();
    let run = |name: &str, extra: &[&str]| {
        let out = d.path().join(name);
        let mut args = vec!["render", "--size", "64", "--json", "--out"];
        let out_s = out.to_str().unwrap().to_string();
        args.push(&out_s);
        args.extend_from_slice(extra);
        let v = json(&vge(&args));
        (v, std::fs::read(&out).unwrap())
    };
    let (plain, a) = run("plain.png", &[]);
    assert_eq!(
        (plain["shadows"].as_bool(), plain["ao"].as_bool()),
        (Some(false), Some(false))
    );
    assert_eq!(plain["light_ms"], 0.0);
    let (lit, b) = run(
        "lit.png",
        &["--shadows", "on", "--ao", "on", "--ao-radius", "4"],
    );
    assert_eq!(
        (lit["shadows"].as_bool(), lit["ao"].as_bool()),
        (Some(true), Some(true))
    );
    assert!(lit["light_ms"].as_f64().unwrap() > 0.0, "{lit}");
    // Without --light, shadows take the light from the first camera's upper left.
    let l = lit["light"].as_array().expect("the light used");
    assert_eq!(l.len(), 3);
    assert_ne!(a, b, "shadows and occlusion changed nothing");
    // The same light given, the same picture.
    let given: Vec<String> = l.iter().map(|x| x.to_string()).collect();
    let light = format!("--light={}", given.join(","));
    let (_, c) = run(
        "given.png",
        &["--shadows", "on", "--ao", "on", "--ao-radius", "4", &light],
    );
    assert_eq!(b, c);
    // Projections ignore them.
    let (_, m1) = run("m1.png", &["--mode", "mip"]);
    let (_, m2) = run(
        "m2.png",
        &["--mode", "mip", "--shadows", "on", "--ao", "on"],
    );
    assert_eq!(m1, m2);
    // Bad values: named flags, exit 1.
    let out = d.path().join("bad.png");
    let bad = |extra: &[&str]| {
        let mut args = vec!["render", "--size", "16", "--out", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        vge(&args)
    };
    assert_fails(&bad(&["--ao", "on", "--ao-radius", "0"]), &["--ao-radius"]);
    // The parser's own refusals (clap's usage errors, status 2).
    for (args, flag) in [
        (&["--shadows", "on", "--light=0,0,0"][..], "--light"),
        (&["--shadows", "maybe"][..], "--shadows"),
    ] {
        let r = bad(args);
        assert_eq!(r.code, 2, "{}", r.stderr);
        assert!(
            r.stderr.contains(flag) && !r.stderr.contains("panicked"),
            "{}",
            r.stderr
        );
    }
}

/// The time-series fixtures (nibabel's 4-D NIfTI, pynrrd's 4-D NRRD and each point alone).
fn time_fixture(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../io/tests/data/time")
        .join(name)
}

#[test]
fn a_time_point_renders_as_that_point_saved_alone() {
    let d = tempfile::tempdir().unwrap();
    let render = |file: &str, extra: &[&str], out: &str| {
        let out = d.path().join(out);
        let mut args: Vec<std::ffi::OsString> = vec![
            "render".into(),
            time_fixture(file).into(),
            "--size".into(),
            "48".into(),
            "--azimuth".into(),
            "30".into(),
            "--out".into(),
            out.clone().into(),
        ];
        args.extend(extra.iter().map(Into::into));
        let r = vge(&args.iter().map(|a| a.as_os_str()).collect::<Vec<_>>());
        assert_eq!(r.code, 0, "{}", r.stderr);
        std::fs::read(out).unwrap()
    };
    let alone = render("ball_t2.nrrd", &[], "alone.png");
    for file in ["ball4d.nii.gz", "ball4d.nrrd"] {
        assert_eq!(render(file, &["--time", "2"], "t2.png"), alone, "{file}");
        assert_ne!(render(file, &["--time", "0"], "t0.png"), alone, "{file}");
    }
    // The series: one frame a point, each the point rendered alone (a fixed window, so the
    // first point's automatic one is not what differs), and an animated PNG of them.
    let mip = ["--mode", "mip", "--range", "0,1100"];
    let out = d.path().join("series.png");
    let mut args: Vec<std::ffi::OsString> = vec![
        "render".into(),
        time_fixture("ball4d.nrrd").into(),
        "--time-series".into(),
        "--size".into(),
        "48".into(),
        "--azimuth".into(),
        "30".into(),
        "--json".into(),
        "--out".into(),
        out.clone().into(),
    ];
    args.extend(mip.iter().map(Into::into));
    let r = vge(&args.iter().map(|a| a.as_os_str()).collect::<Vec<_>>());
    assert_eq!(json(&r)["frames"], 3);
    for t in 0..3 {
        let mut extra = vec!["--time".to_string(), t.to_string()];
        extra.extend(mip.iter().map(|s| s.to_string()));
        let extra: Vec<&str> = extra.iter().map(String::as_str).collect();
        let one = render("ball4d.nrrd", &extra, "one.png");
        let frame = std::fs::read(d.path().join(format!("series_{t:03}.png"))).unwrap();
        assert_eq!(frame, one, "time point {t}");
    }
    let apng = std::fs::read(&out).unwrap();
    assert!(apng.windows(4).any(|w| w == b"acTL"), "an animated PNG");
    // A file of one volume has no series, and no time point 1.
    let r = vge(&[
        "render".as_ref(),
        time_fixture("ball_t0.nrrd").as_os_str(),
        "--time-series".as_ref(),
        "--out".as_ref(),
        d.path().join("no.png").as_os_str(),
    ]);
    assert_eq!(r.code, 1);
    assert!(r.stderr.contains("has no time axis"), "{}", r.stderr);
    let r = vge(&[
        "info".as_ref(),
        time_fixture("ball_t0.nrrd").as_os_str(),
        "--time".as_ref(),
        "1".as_ref(),
    ]);
    assert_eq!(r.code, 1);
    assert!(r.stderr.contains("time point 1"), "{}", r.stderr);
}

/// `vge render ARGS --json`, its exit code asserted 0; the JSON it printed.
fn render_json(args: &[std::ffi::OsString]) -> serde_json::Value {
    let mut all: Vec<std::ffi::OsString> = vec!["render".into()];
    all.extend_from_slice(args);
    all.push("--json".into());
    json(&vge(&all))
}

#[test]
fn out_of_core_renders_the_in_core_picture_within_its_budget() {
    let d = tempfile::tempdir().unwrap();
    let vol = d.path().join("phantom.nrrd");
    let r = vge(&[
        "synth".as_ref(),
        "phantom".as_ref(),
        vol.as_os_str(),
        "--size".as_ref(),
        "144,128,112".as_ref(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let file = |name: &str| d.path().join(name).into_os_string();
    let read = |p: &std::ffi::OsString| {
        vge_render::Image::read(p.as_ref(), vge_render::DEFAULT_MAX_PIXELS).unwrap()
    };
    for (mode, frames) in [("composite", "2"), ("mip", "1")] {
        let common: Vec<std::ffi::OsString> = [
            "--size",
            "96",
            "--mode",
            mode,
            "--turntable",
            frames,
            "--elevation",
            "25",
        ]
        .iter()
        .map(Into::into)
        .chain([vol.clone().into_os_string()])
        .collect();
        let (inside, outside) = (
            file(&format!("in-{mode}.pfm")),
            file(&format!("out-{mode}.pfm")),
        );
        let mut a = common.clone();
        a.extend([
            "--out".into(),
            file(&format!("in-{mode}.png")),
            "--out-float".into(),
            inside.clone(),
        ]);
        let j = render_json(&a);
        assert!(j["out_of_core"].is_null(), "in core: {j}");
        let mut b = common.clone();
        b.extend([
            "--out".into(),
            file(&format!("out-{mode}.png")),
            "--out-float".into(),
            outside.clone(),
            "--max-memory".into(),
            "34M".into(),
        ]);
        let j = render_json(&b);
        assert_eq!(j["out_of_core"], true, "{j}");
        let bricks = j["bricks"].as_u64().unwrap();
        assert!(bricks >= 4, "{j}");
        // A turntable reads each brick once when they all fit at once, else once a frame.
        let loads = j["brick_loads"].as_u64().unwrap();
        assert!(loads >= bricks && loads <= bricks * 2, "{j}");
        let peak = j["peak_rss"].as_u64().unwrap();
        assert!(peak <= 34 << 20, "peak {peak} bytes resident: {j}");
        let m = vge_render::compare(&read(&inside), &read(&outside), [0.0; 3]).unwrap();
        assert!(m.e_rel <= 0.05, "{mode}: E_rel {} %", m.e_rel);
    }
    // What a brick cannot do is refused by name.
    let r = vge(&[
        "render".as_ref(),
        vol.as_os_str(),
        "--max-memory".as_ref(),
        "40M".as_ref(),
        "--shadows".as_ref(),
        "on".as_ref(),
        "--out".as_ref(),
        file("no.png").as_os_str(),
    ]);
    assert_eq!(r.code, 1);
    assert!(
        r.stderr.contains("out of core") && r.stderr.contains("--shadows"),
        "{}",
        r.stderr
    );
    let r = vge(&[
        "render".as_ref(),
        vol.as_os_str(),
        "--max-memory".as_ref(),
        "12Q".as_ref(),
    ]);
    assert_eq!(r.code, 2);
    assert!(r.stderr.contains("suffix"), "{}", r.stderr);
}

#[test]
fn level_of_detail_keeps_the_frame_within_its_error_bound() {
    let d = tempfile::tempdir().unwrap();
    let zarr = engine_pyramid(d.path());
    let file = |name: &str| d.path().join(name).into_os_string();
    let read = |p: &std::ffi::OsString| {
        vge_render::Image::read(p.as_ref(), vge_render::DEFAULT_MAX_PIXELS).unwrap()
    };
    let common: Vec<std::ffi::OsString> = ["--size", "96", "--azimuth", "30", "--elevation", "20"]
        .iter()
        .map(Into::into)
        .chain([zarr.clone().into_os_string()])
        .collect();
    let with = |extra: &[&str], name: &str| {
        let mut a = common.clone();
        a.extend(extra.iter().map(Into::into));
        a.extend([
            "--out".into(),
            file(&format!("{name}.png")),
            "--out-float".into(),
            file(&format!("{name}.pfm")),
        ]);
        (render_json(&a), read(&file(&format!("{name}.pfm"))))
    };
    let (_, whole) = with(&[], "in-core");
    // At 0 every brick is level 0: the in-core picture.
    let (j, full) = with(&["--max-error", "0"], "full");
    assert_eq!(
        j["lod"]["frames"][0]["bricks_at_level"][0], j["bricks"],
        "{j}"
    );
    let m = vge_render::compare(&full, &whole, [0.0; 3]).unwrap();
    assert!(m.e_rel <= 0.05, "E_rel {} %", m.e_rel);
    for e in [1.0, 3.0] {
        let (j, lod) = with(&["--max-error", &e.to_string()], &format!("lod{e}"));
        let f = &j["lod"]["frames"][0];
        let bound = f["bound"].as_f64().unwrap();
        assert!(bound <= e, "{j}");
        let coarse: u64 = f["bricks_at_level"].as_array().unwrap()[1..]
            .iter()
            .map(|c| c.as_u64().unwrap())
            .sum();
        assert!(coarse > 0, "some brick coarser than level 0: {j}");
        let m = vge_render::compare(&lod, &full, [0.0; 3]).unwrap();
        assert!(
            m.e_rel > 0.0 && m.e_rel <= e,
            "--max-error {e}: E_rel {} % against full resolution (bound {bound}): {j}",
            m.e_rel
        );
    }
    // A file without a pyramid, or a percentage out of range, is refused.
    let r = vge(&[
        "render".as_ref(),
        engine().as_os_str(),
        "--max-error".as_ref(),
        "1".as_ref(),
        "--out".as_ref(),
        file("no.png").as_os_str(),
    ]);
    assert_fails(&r, &["OME-Zarr pyramid", "vge convert"]);
    let r = vge(&[
        "render".as_ref(),
        zarr.as_os_str(),
        "--max-error".as_ref(),
        "150".as_ref(),
    ]);
    assert_eq!(r.code, 2);
    assert!(r.stderr.contains("percentage"), "{}", r.stderr);
    // What the bricks cannot do is refused by name; so is a pyramid of one level.
    let r = vge(&[
        "render".as_ref(),
        zarr.as_os_str(),
        "--max-error".as_ref(),
        "1".as_ref(),
        "--shadows".as_ref(),
        "on".as_ref(),
        "--out".as_ref(),
        file("no.png").as_os_str(),
    ]);
    assert_fails(&r, &["--max-error", "--shadows"]);
    let one = d.path().join("one.ome.zarr");
    let r = vge(&[
        "convert".as_ref(),
        engine().as_os_str(),
        one.as_os_str(),
        "--levels".as_ref(),
        "1".as_ref(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let r = vge(&[
        "render".as_ref(),
        one.as_os_str(),
        "--max-error".as_ref(),
        "1".as_ref(),
        "--out".as_ref(),
        file("no.png").as_os_str(),
    ]);
    assert_fails(&r, &["has one level"]);
}
