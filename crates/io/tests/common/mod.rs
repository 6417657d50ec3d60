//! Shared helpers for vge-io's integration tests.
#![allow(dead_code)]

use std::path::PathBuf;

/// `../shared/datasets` beside the checkout. When it is missing, tests that need it skip, except
/// under CI (the `CI` environment variable is set), where a missing folder is a failure.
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

/// Files inside the repository (small test data under `tests/data`).
pub fn repo_data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// Default load options without progress bars.
pub fn opts() -> vge_io::LoadOptions {
    vge_io::LoadOptions {
        progress: false,
        ..Default::default()
    }
}
