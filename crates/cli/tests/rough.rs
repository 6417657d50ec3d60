//! The small things a new user meets: messages that say what to do, names in any case, numbers
//! for people.

mod common;

use common::{assert_fails, engine, vge};

#[test]
fn the_viewer_without_a_display_says_how_to_run_it() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_vge"))
        .args(["view", "--frames", "1"])
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .env_remove("WAYLAND_SOCKET")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("no display found") && err.contains("xvfb-run"),
        "{err}"
    );
}

#[test]
fn preset_names_take_any_case_and_a_typo_gets_a_suggestion() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("o.png");
    let e = engine();
    let run = |p: &str| {
        vge(&[
            "render",
            e.to_str().unwrap(),
            "--preset",
            p,
            "--size",
            "16",
            "--out",
            out.to_str().unwrap(),
        ])
    };
    assert_eq!(run("Semi").code, 0);
    assert_fails(&run("bone"), &["did you mean ct-bone?"]);
}

#[test]
fn encode_says_which_transfer_function_it_used() {
    let r = vge(&["encode", engine().to_str().unwrap(), "--preset", "opaque"]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(r.stdout.contains("under TF opaque"), "{}", r.stdout);
}

#[test]
fn a_lossy_conversion_names_the_flag_that_allows_it() {
    let d = tempfile::tempdir().unwrap();
    let raw = d.path().join("v.raw");
    let vals: Vec<u8> = (0..64u16).flat_map(|i| (i * 1000).to_le_bytes()).collect();
    std::fs::write(&raw, vals).unwrap();
    let out = d.path().join("o.nrrd");
    let r = vge(&[
        "convert",
        raw.to_str().unwrap(),
        out.to_str().unwrap(),
        "--type",
        "u8",
        "--raw-dims",
        "4,4,4",
        "--raw-type",
        "u16",
        "--raw-endian",
        "little",
    ]);
    assert_fails(&r, &["--rescale auto"]);
}

#[test]
fn info_rounds_for_people_and_says_mm() {
    let r = vge(&["info", engine().to_str().unwrap()]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let spacing = r.stdout.lines().find(|l| l.starts_with("spacing")).unwrap();
    assert!(spacing.ends_with(" mm"), "{spacing}");
}
