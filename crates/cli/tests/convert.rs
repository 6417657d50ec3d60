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
