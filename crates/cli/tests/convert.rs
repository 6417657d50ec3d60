//! `vge convert`: round trips keep voxels and geometry; nothing is overwritten without --force.

mod common;
use common::*;

fn json_info(path: &std::path::Path) -> serde_json::Value {
    let r = vge(&["info".as_ref(), path.as_os_str(), "--json".as_ref()]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    serde_json::from_str(&r.stdout).unwrap()
}

#[test]
fn round_trip_through_every_written_format() {
    let d = tempfile::tempdir().unwrap();
    let src = engine();
    let before = json_info(&src);
    for name in ["e.nrrd", "e.nhdr", "e.mha", "e.mhd"] {
        let out = d.path().join(name);
        let r = vge(&["convert".as_ref(), src.as_os_str(), out.as_os_str()]);
        assert_eq!(r.code, 0, "{}", r.stderr);
        let after = json_info(&out);
        for k in [
            "dims",
            "spacing",
            "origin",
            "direction",
            "dtype",
            "range",
            "histogram",
        ] {
            assert_eq!(before[k], after[k], "{name}: {k}");
        }
        // Converting the copy again changes nothing either.
        let again = d.path().join(format!("again-{name}"));
        assert_eq!(
            vge(&["convert".as_ref(), out.as_os_str(), again.as_os_str()]).code,
            0
        );
        assert_eq!(
            json_info(&again)["histogram"],
            before["histogram"],
            "{name}"
        );
    }
}

#[test]
fn anisotropic_oriented_volume_round_trips() {
    let Some(root) = datasets() else { return };
    let d = tempfile::tempdir().unwrap();
    let src = root.join("lidc-chest-ct/LIDC2.mha");
    let before = json_info(&src);
    for name in ["c.nrrd", "c.mhd"] {
        let out = d.path().join(name);
        assert_eq!(
            vge(&["convert".as_ref(), src.as_os_str(), out.as_os_str()]).code,
            0
        );
        let after = json_info(&out);
        for k in [
            "dims",
            "spacing",
            "origin",
            "direction",
            "range",
            "histogram",
        ] {
            assert_eq!(before[k], after[k], "{name}: {k}");
        }
    }
}

#[test]
fn type_conversion_refuses_loss_unless_rescaled() {
    let Some(root) = datasets() else { return };
    let d = tempfile::tempdir().unwrap();
    let src = root.join("vtk-headsq/quarter.nhdr"); // i16 0..3926
    let out = d.path().join("h.nrrd");
    let r = vge(&[
        "convert".as_ref(),
        src.as_os_str(),
        out.as_os_str(),
        "--type".as_ref(),
        "u8".as_ref(),
    ]);
    assert_fails(&r, &["do not fit in u8"]);
    assert!(!out.exists());
    let r = vge(&[
        "convert".as_ref(),
        src.as_os_str(),
        out.as_os_str(),
        "--type".as_ref(),
        "u8".as_ref(),
        "--rescale".as_ref(),
        "auto".as_ref(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let v = json_info(&out);
    assert_eq!(v["dtype"], "u8");
    assert_eq!(v["range"], serde_json::json!([0.0, 255.0]));
    let f = d.path().join("h.mha");
    let r = vge(&[
        "convert".as_ref(),
        src.as_os_str(),
        f.as_os_str(),
        "--type".as_ref(),
        "f32".as_ref(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(json_info(&f)["range"], serde_json::json!([0.0, 3926.0]));
}

#[test]
fn never_overwrites_without_force() {
    let d = tempfile::tempdir().unwrap();
    let out = write(d.path(), "mine.nrrd", b"my precious notes");
    let r = vge(&["convert".as_ref(), engine().as_os_str(), out.as_os_str()]);
    assert_fails(&r, &["mine.nrrd", "--force"]);
    assert_eq!(std::fs::read(&out).unwrap(), b"my precious notes");
    let r = vge(&[
        "convert".as_ref(),
        engine().as_os_str(),
        out.as_os_str(),
        "--force".as_ref(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(json_info(&out)["dims"], serde_json::json!([256, 256, 128]));
}

#[test]
fn unknown_output_extension_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("x.png");
    assert_fails(
        &vge(&["convert".as_ref(), engine().as_os_str(), out.as_os_str()]),
        &["x.png", ".nrrd"],
    );
}

#[test]
fn an_ome_zarr_pyramid_lists_its_levels_and_renders_as_its_source() {
    let d = tempfile::tempdir().unwrap();
    let nrrd = d.path().join("t.nrrd");
    let r = vge(&[
        "synth".as_ref(),
        "phantom".as_ref(),
        nrrd.as_os_str(),
        "--size".as_ref(),
        "70,60,50".as_ref(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let zarr = d.path().join("t.ome.zarr");
    let r = vge(&[
        "convert".as_ref(),
        nrrd.as_os_str(),
        zarr.as_os_str(),
        "--chunk".as_ref(),
        "16".as_ref(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(
        r.stderr.contains("streaming"),
        "a NRRD streams: {}",
        r.stderr
    );
    let r = vge(&["info".as_ref(), zarr.as_os_str(), "--json".as_ref()]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let j: serde_json::Value = serde_json::from_str(r.stdout.trim()).unwrap();
    assert_eq!(j["format"], "ome-zarr");
    let levels = j["ome_zarr"]["levels"].as_array().unwrap();
    assert!(levels.len() >= 3, "{j}");
    assert_eq!(levels[0]["dims"], serde_json::json!([70, 60, 50]));
    assert_eq!(levels[1]["dims"], serde_json::json!([35, 30, 25]));
    // The same picture from the pyramid's level 0 as from its source; a coarser level differs.
    let render = |input: &std::path::Path, extra: &[&str], name: &str| {
        let out = d.path().join(name);
        let mut args: Vec<std::ffi::OsString> = vec![
            "render".into(),
            input.into(),
            "--size".into(),
            "48".into(),
            "--azimuth".into(),
            "20".into(),
            "--out".into(),
            out.clone().into(),
        ];
        args.extend(extra.iter().map(Into::into));
        let r = vge(&args);
        assert_eq!(r.code, 0, "{}", r.stderr);
        std::fs::read(out).unwrap()
    };
    let source = render(&nrrd, &[], "nrrd.png");
    assert_eq!(render(&zarr, &[], "zarr.png"), source);
    assert_ne!(
        render(&zarr, &["--pyramid-level", "1"], "coarse.png"),
        source
    );
    // Out of core from the store's chunks: the same picture.
    assert_eq!(render(&zarr, &["--max-memory", "25M"], "ooc.png"), source);
    let r = vge(&[
        "render".as_ref(),
        zarr.as_os_str(),
        "--size".as_ref(),
        "48".as_ref(),
        "--max-memory".as_ref(),
        "25M".as_ref(),
        "--json".as_ref(),
        "--out".as_ref(),
        d.path().join("ooc2.png").as_os_str(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let j: serde_json::Value = serde_json::from_str(r.stdout.trim()).unwrap();
    assert_eq!(j["out_of_core"], true, "{j}");
    assert!(j["bricks"].as_u64().unwrap() >= 2, "{j}");
    // A second convert refuses to overwrite; a level the pyramid lacks is named.
    let r = vge(&["convert".as_ref(), nrrd.as_os_str(), zarr.as_os_str()]);
    assert_eq!(r.code, 1);
    assert!(r.stderr.contains("exists"), "{}", r.stderr);
    let r = vge(&[
        "info".as_ref(),
        zarr.as_os_str(),
        "--pyramid-level".as_ref(),
        "9".as_ref(),
    ]);
    assert_eq!(r.code, 1);
    assert!(r.stderr.contains("level 9"), "{}", r.stderr);
}
