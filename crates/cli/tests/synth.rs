//! `vge synth`: each field writes a volume that reads back with its size, type and range; the
//! bytes are the same for the same arguments whatever the thread count, and differ by seed; it
//! never replaces a file without --force, and bad arguments are refused.

mod common;
use common::*;

use std::path::Path;

fn synth(dir: &Path, name: &str, args: &[&str]) -> (Run, std::path::PathBuf) {
    let out = dir.join(name);
    let mut a: Vec<String> = args.iter().map(|s| s.to_string()).collect();
    a.insert(2, out.display().to_string());
    (vge(&a), out)
}

fn load(p: &Path) -> vge_volume::Volume {
    let o = vge_io::LoadOptions {
        progress: false,
        ..Default::default()
    };
    vge_io::load(p, &o).unwrap().volume
}

#[test]
fn every_field_writes_a_volume_that_reads_back() {
    let d = tempfile::tempdir().unwrap();
    for (kind, file, dtype, extra) in [
        ("marschner-lobb", "ml.nrrd", "u8", &[][..]),
        ("phantom", "ph.nhdr", "i16", &[][..]),
        (
            "phantom",
            "ph16.nrrd",
            "u16",
            &["--type", "u16", "--gzip"][..],
        ),
        (
            "turbulence",
            "tu.nhdr",
            "f32",
            &["--type", "f32", "--gzip"][..],
        ),
    ] {
        let mut args = vec![kind, "--size", "20,16,12", "--spacing", "0.5,0.5,2"];
        args.extend(extra);
        args.insert(0, "synth");
        let out = d.path().join(file);
        let mut a: Vec<String> = args.iter().map(|s| s.to_string()).collect();
        a.insert(2, out.display().to_string());
        let r = vge(&a);
        assert_eq!(r.code, 0, "{kind}: {}", r.stderr);
        let v = load(&out);
        assert_eq!(v.dims(), [20, 16, 12], "{kind}");
        assert_eq!(v.dtype().to_string(), dtype, "{kind}");
        assert_eq!(v.geometry().spacing, [0.5, 0.5, 2.0], "{kind}");
        let (lo, hi) = v.range();
        assert!(hi > lo, "{kind}: a flat volume {lo}..{hi}");
        if kind == "phantom" && dtype == "i16" {
            // Air and bone are both there, in HU.
            assert!(lo <= -900.0 && hi >= 500.0, "{lo}..{hi}");
        }
    }
}

#[test]
fn the_bytes_depend_on_the_arguments_only() {
    let d = tempfile::tempdir().unwrap();
    let run = |name: &str, threads: &str, seed: &str| {
        let out = d.path().join(name);
        let r = vge(&[
            "--threads",
            threads,
            "synth",
            "phantom",
            out.to_str().unwrap(),
            "--size",
            "24",
            "--seed",
            seed,
        ]);
        assert_eq!(r.code, 0, "{}", r.stderr);
        std::fs::read(d.path().join(name.replace(".nhdr", ".raw"))).unwrap()
    };
    let a = run("a.nhdr", "1", "7");
    assert_eq!(a.len(), 24 * 24 * 24 * 2);
    assert_eq!(a, run("b.nhdr", "2", "7"), "thread count changed the bytes");
    assert_ne!(a, run("c.nhdr", "2", "8"), "the seed changed nothing");
}

#[test]
fn existing_files_are_kept_and_bad_arguments_refused() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("mine.nrrd");
    std::fs::write(&p, b"precious").unwrap();
    let (r, _) = synth(
        d.path(),
        "mine.nrrd",
        &["synth", "turbulence", "--size", "8"],
    );
    assert_fails(&r, &["mine.nrrd", "exists already"]);
    assert_eq!(std::fs::read(&p).unwrap(), b"precious");
    let (r, _) = synth(
        d.path(),
        "mine.nrrd",
        &["synth", "turbulence", "--size", "8", "--force"],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(load(&p).dims(), [8, 8, 8]);
    let (r, _) = synth(d.path(), "x.png", &["synth", "turbulence", "--size", "8"]);
    assert_fails(&r, &["x.png", ".nrrd"]);
    for bad in [
        &["--size", "0"][..],
        &["--size", "4,4"],
        &["--spacing", "1,0,1"],
    ] {
        let mut a = vec!["synth", "phantom"];
        a.extend(bad);
        let (r, _) = synth(d.path(), "y.nrrd", &a);
        assert_eq!(r.code, 2, "{bad:?}: {}", r.stderr);
        assert!(!d.path().join("y.nrrd").exists());
    }
    // Nothing left behind by the refusals.
    let names: Vec<_> = std::fs::read_dir(d.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 1, "{names:?}");
}
