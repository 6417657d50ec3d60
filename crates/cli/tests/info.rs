//! `vge info` on the embedded default and on real data.

mod common;
use common::*;

#[test]
fn info_without_path_uses_the_embedded_engine() {
    let r = vge::<&str>(&["info"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(r.stdout.contains("reader     nrrd"), "{}", r.stdout);
    assert!(r.stdout.contains("256 x 256 x 128"), "{}", r.stdout);
    assert!(r.stdout.contains("histogram"));
}

#[test]
fn info_json_has_the_documented_fields() {
    let r = vge(&["info", "--json"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let v: serde_json::Value = serde_json::from_str(&r.stdout).expect("one JSON object");
    assert_eq!(v["format"], "nrrd");
    assert_eq!(v["dims"], serde_json::json!([256, 256, 128]));
    assert_eq!(v["spacing"], serde_json::json!([1.0, 1.0, 1.0]));
    assert_eq!(v["dtype"], "u8");
    assert_eq!(v["range"], serde_json::json!([0.0, 255.0]));
}

#[test]
fn info_reads_cthead_slices_with_raw_parameters() {
    let Some(root) = datasets() else { return };
    let dir = root.join("cthead");
    let r = vge(&[
        "info".as_ref(),
        dir.as_os_str(),
        "--raw-dims".as_ref(),
        "256,256,113".as_ref(),
        "--raw-type".as_ref(),
        "u16".as_ref(),
        "--raw-endian".as_ref(),
        "big".as_ref(),
        "--json".as_ref(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let v: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    assert_eq!(v["format"], "raw-slices");
    assert_eq!(v["dims"], serde_json::json!([256, 256, 113]));
    assert_eq!(v["range"], serde_json::json!([0.0, 3272.0]));
    assert_eq!(v["files"], 113);
}

#[test]
fn help_lists_the_commands() {
    let r = vge(&["--help"]);
    assert_eq!(r.code, 0);
    for c in ["info", "convert"] {
        assert!(r.stdout.contains(c), "{}", r.stdout);
    }
    let r = vge(&["info", "--help"]);
    assert!(
        r.stdout.contains("--raw-dims") && r.stdout.contains("--max-voxels"),
        "{}",
        r.stdout
    );
}

#[test]
fn a_reader_that_closes_the_pipe_early_ends_the_output_without_a_panic() {
    use std::process::{Command, Stdio};
    // `vge info | head -0`: the read end is closed before vge writes (it reads the volume first).
    let mut child = Command::new(env!("CARGO_BIN_EXE_vge"))
        .args(["info", "--bins", "4096"])
        .arg(engine())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    // The exit status of a program ended by SIGPIPE, as a shell shows it (128 + 13), or 0 when
    // the output fitted before the pipe closed.
    assert!(
        matches!(out.status.code(), Some(141) | Some(0)),
        "{:?}",
        out.status
    );
}
