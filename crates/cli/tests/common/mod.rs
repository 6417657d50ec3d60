//! Helpers for the CLI tests: run the `vge` binary, find the shared datasets.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// The result of one `vge` run.
pub struct Run {
    pub code: i32,
    pub stdout: String,
    pub stderr: String,
}

/// Runs `vge` with `args`.
pub fn vge<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Run {
    let out = Command::new(env!("CARGO_BIN_EXE_vge"))
        .args(args)
        .output()
        .expect("running vge");
    Run {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// Asserts a clean failure: exit status 1, the message contains every `needle`, no panic.
pub fn assert_fails(r: &Run, needles: &[&str]) {
    assert_eq!(r.code, 1, "exit status; stderr: {}", r.stderr);
    assert!(!r.stderr.contains("panicked"), "panicked: {}", r.stderr);
    assert!(r.stderr.starts_with("error: "), "stderr: {}", r.stderr);
    for n in needles {
        assert!(r.stderr.contains(n), "stderr lacks '{n}': {}", r.stderr);
    }
}

/// `../shared/datasets` beside the checkout; `None` (skip) locally when missing, a failure under CI.
pub fn datasets() -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/datasets");
    if p.is_dir() {
        Some(p.canonicalize().unwrap())
    } else if std::env::var_os("CI").is_some() {
        panic!(
            "CI is set but the shared datasets folder {} is missing",
            p.display()
        );
    } else {
        eprintln!("skipping: {} is missing", p.display());
        None
    }
}

/// The embedded engine inside the repository.
pub fn engine() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/engine/engine.nhdr")
}

/// The embedded engine as an OME-Zarr pyramid in `dir` (`vge convert --chunk 32`: 256x256x128,
/// 128x128x64, 64x64x32, 32x32x16).
pub fn engine_pyramid(dir: &Path) -> PathBuf {
    let zarr = dir.join("engine.ome.zarr");
    let r = vge(&[
        "convert".as_ref(),
        engine().as_os_str(),
        zarr.as_os_str(),
        "--chunk".as_ref(),
        "32".as_ref(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    zarr
}

/// Writes `bytes` to `dir/name`.
pub fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}
