//! `vge view` headless under a display (CI runs the tests under Xvfb), sessions, and bad input.

mod common;
use common::*;

/// An X display to draw on: `None` (skip) locally without one, a failure under CI.
fn display() -> Option<()> {
    if std::env::var_os("DISPLAY").is_some() || std::env::var_os("WAYLAND_DISPLAY").is_some() {
        Some(())
    } else if std::env::var_os("CI").is_some() {
        panic!("CI is set but there is no DISPLAY: .ci/run runs the tests under xvfb-run");
    } else {
        eprintln!("skipping: no DISPLAY");
        None
    }
}

#[test]
fn the_headless_viewer_orbits_draws_and_its_session_renders_the_same_image() {
    if display().is_none() {
        return;
    }
    let d = tempfile::tempdir().unwrap();
    let (shot, win, sess, again) = (
        d.path().join("shot.png"),
        d.path().join("window.png"),
        d.path().join("s.json"),
        d.path().join("again.png"),
    );
    let r = vge(&[
        "view".as_ref(),
        "--frames".as_ref(),
        "8".as_ref(),
        "--orbit".as_ref(),
        "--size".as_ref(),
        "160x120".as_ref(),
        "--window".as_ref(),
        "800x600".as_ref(),
        "--screenshot".as_ref(),
        shot.as_os_str(),
        "--window-shot".as_ref(),
        win.as_os_str(),
        "--save-session".as_ref(),
        sess.as_os_str(),
        "--json".as_ref(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let v: serde_json::Value = serde_json::from_str(r.stdout.trim()).unwrap();
    assert_eq!(v["frames"], 8);
    assert!(v["fps"].as_f64().unwrap() > 0.5, "{v}");
    // The screenshot is the full-quality frame, and not blank.
    let img = vge_render::Image::read(&shot, vge_render::DEFAULT_MAX_PIXELS).unwrap();
    assert_eq!((img.width, img.height), (160, 120));
    let lit = img.rgb.iter().filter(|p| p[0] + p[1] + p[2] > 0.3).count();
    assert!(lit > img.rgb.len() / 20, "{lit} lit pixels");
    // The window's picture holds the panel and the frame.
    let w = vge_render::Image::read(&win, vge_render::DEFAULT_MAX_PIXELS).unwrap();
    assert_eq!((w.width, w.height), (800, 600));
    assert!(w.rgb.iter().any(|p| p[0] > 0.5));
    // The session renders exactly what the viewer showed; the camera turned.
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&sess).unwrap()).unwrap();
    assert!((s["camera"]["azimuth"].as_f64().unwrap() - 360.0).abs() < 1e-6);
    let r = vge(&[
        "render".as_ref(),
        "--session".as_ref(),
        sess.as_os_str(),
        "--out".as_ref(),
        again.as_os_str(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(
        vge_render::Image::read(&again, vge_render::DEFAULT_MAX_PIXELS)
            .unwrap()
            .rgb,
        img.rgb,
        "vge render --session gives the viewer's pixels"
    );
}

#[test]
fn extreme_zoom_and_a_tiny_window_do_not_break_the_viewer() {
    if display().is_none() {
        return;
    }
    let d = tempfile::tempdir().unwrap();
    let sess = d.path().join("s.json");
    let r = vge(&[
        "view".as_ref(),
        "--frames".as_ref(),
        "1".as_ref(),
        "--size".as_ref(),
        "32".as_ref(),
        "--save-session".as_ref(),
        sess.as_os_str(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let text = std::fs::read_to_string(&sess).unwrap();
    for zoom in ["100.0", "0.05"] {
        let s = text.replace("\"zoom\": 1.5", &format!("\"zoom\": {zoom}"));
        assert_ne!(s, text);
        std::fs::write(&sess, &s).unwrap();
        let r = vge(&[
            "view".as_ref(),
            "--session".as_ref(),
            sess.as_os_str(),
            "--frames".as_ref(),
            "3".as_ref(),
            "--orbit".as_ref(),
            "--window".as_ref(),
            "60x40".as_ref(),
        ]);
        assert_eq!(r.code, 0, "zoom {zoom}: {}", r.stderr);
        assert!(r.stdout.contains("3 frames"), "{}", r.stdout);
    }
}

#[test]
fn bad_sessions_and_options_fail_cleanly() {
    let d = tempfile::tempdir().unwrap();
    let bad = write(d.path(), "bad.json", b"{\"vge_session\": 1, \"volume\": 3}");
    for cmd in ["render", "view"] {
        assert_fails(
            &vge(&[cmd.as_ref(), "--session".as_ref(), bad.as_os_str()]),
            &["bad.json", "line 1"],
        );
    }
    let missing = d.path().join("nope.json");
    assert_fails(
        &vge(&["render".as_ref(), "--session".as_ref(), missing.as_os_str()]),
        &["nope.json"],
    );
    assert_fails(&vge(&["view", "--frames", "0"]), &["--frames"]);
    assert_fails(
        &vge(&["view", "--target-fps", "0", "--frames", "1"]),
        &["target-fps"],
    );
    // A screenshot never replaces a file that is not an image.
    let notes = write(d.path(), "notes.png", b"my notes");
    assert_fails(
        &vge(&[
            "view".as_ref(),
            "--frames".as_ref(),
            "1".as_ref(),
            "--screenshot".as_ref(),
            notes.as_os_str(),
        ]),
        &["notes.png", "will not overwrite"],
    );
    assert_eq!(std::fs::read(&notes).unwrap(), b"my notes");
}

/// A single slice opens face-on in the viewer, the same picture `vge render` shows by default.
#[test]
fn a_single_slice_opens_face_on_as_render_shows_it() {
    if display().is_none() {
        return;
    }
    let d = tempfile::tempdir().unwrap();
    for dims in ["48,40,1", "1,48,40", "48,1,40"] {
        let n: usize = dims
            .split(',')
            .map(|x| x.parse::<usize>().unwrap())
            .product();
        let raw = d.path().join("slice.raw");
        std::fs::write(
            &raw,
            (0..n).map(|i| (i * 7 % 251) as u8).collect::<Vec<u8>>(),
        )
        .unwrap();
        let raw_s = raw.to_str().unwrap();
        let sess = d.path().join("s.json");
        let r = vge(&[
            "view",
            raw_s,
            "--raw-dims",
            dims,
            "--raw-type",
            "u8",
            "--frames",
            "2",
            "--size",
            "96",
            "--save-session",
            sess.to_str().unwrap(),
        ]);
        assert_eq!(r.code, 0, "{dims}: {}", r.stderr);
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&sess).unwrap()).unwrap();
        let size = format!("{}x{}", s["render"]["width"], s["render"]["height"]);
        let (a, b) = (d.path().join("a.png"), d.path().join("b.png"));
        let r = vge(&[
            "render",
            "--session",
            sess.to_str().unwrap(),
            "--out",
            a.to_str().unwrap(),
        ]);
        assert_eq!(r.code, 0, "{}", r.stderr);
        let r = vge(&[
            "render",
            raw_s,
            "--raw-dims",
            dims,
            "--raw-type",
            "u8",
            "--size",
            &size,
            "--out",
            b.to_str().unwrap(),
        ]);
        assert_eq!(r.code, 0, "{}", r.stderr);
        let (ia, ib) = (
            vge_render::Image::read(&a, vge_render::DEFAULT_MAX_PIXELS).unwrap(),
            vge_render::Image::read(&b, vge_render::DEFAULT_MAX_PIXELS).unwrap(),
        );
        let m = vge_render::compare(&ia, &ib, [0.0; 3]).unwrap();
        assert!(
            m.e_rel < 0.01,
            "{dims}: the viewer's first view differs from render's: {m:?}"
        );
    }
}

#[test]
fn a_pyramid_opens_coarse_and_refines_to_its_finest_level() {
    if display().is_none() {
        return;
    }
    let d = tempfile::tempdir().unwrap();
    let zarr = engine_pyramid(d.path());
    let run = |extra: &[&str], name: &str| {
        let (shot, sess) = (
            d.path().join(format!("{name}.png")),
            d.path().join(format!("{name}.json")),
        );
        let mut args: Vec<std::ffi::OsString> = vec![
            "view".into(),
            zarr.clone().into(),
            "--frames".into(),
            "3".into(),
            "--size".into(),
            "96x80".into(),
            "--screenshot".into(),
            shot.clone().into(),
            "--save-session".into(),
            sess.clone().into(),
            "--json".into(),
        ];
        args.extend(extra.iter().map(Into::into));
        let r = vge(&args);
        assert_eq!(r.code, 0, "{}", r.stderr);
        let v: serde_json::Value = serde_json::from_str(r.stdout.trim()).unwrap();
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&sess).unwrap()).unwrap();
        (v, s, shot, sess)
    };
    // 256x256x128 voxels: level 1 (128x128x64) opens first, then level 0 replaces it.
    let (v, s, shot, sess) = run(&[], "progressive");
    assert_eq!(v["levels_shown"], serde_json::json!([1, 0]), "{v}");
    assert!(
        s["volume"]["level"].is_null(),
        "the session is of level 0: {s}"
    );
    let again = d.path().join("again.png");
    let r = vge(&[
        "render".as_ref(),
        "--session".as_ref(),
        sess.as_os_str(),
        "--out".as_ref(),
        again.as_os_str(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let read =
        |p: &std::path::Path| vge_render::Image::read(p, vge_render::DEFAULT_MAX_PIXELS).unwrap();
    assert_eq!(read(&again).rgb, read(&shot).rgb);
    // Off, or a level asked for, opens that level alone; the session keeps the level.
    let (v, s, _, _) = run(&["--progressive", "off"], "off");
    assert_eq!(v["levels_shown"], serde_json::json!([]), "{v}");
    assert!(s["volume"]["level"].is_null(), "{s}");
    let (v, s, _, _) = run(&["--pyramid-level", "2"], "two");
    assert_eq!(v["levels_shown"], serde_json::json!([]), "{v}");
    assert_eq!(s["volume"]["level"], 2, "{s}");
}
