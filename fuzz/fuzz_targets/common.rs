// Shared by every target: write the input to a file in a private temp folder, read it with one
// reader. Any panic, hang or giant allocation is a bug; errors are the expected outcome.
use std::sync::OnceLock;

use vge_io::{Format, LoadOptions};

static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();

pub fn run(data: &[u8], name: &str, format: Option<Format>) {
    let dir = DIR.get_or_init(|| tempfile::tempdir().expect("temp dir"));
    let path = dir.path().join(name);
    std::fs::write(&path, data).expect("writing the input");
    // A small guard keeps each run fast; the size checks are what is under test.
    let opts = LoadOptions {
        max_voxels: 1 << 22,
        progress: false,
        ..LoadOptions::default()
    };
    let load = |opts: &LoadOptions| match format {
        Some(f) => vge_io::load_as(&path, f, opts),
        None => vge_io::load(&path, opts),
    };
    let _ = load(&opts);
    // And a later time point (and channel), picked by the input's last byte: the readers with
    // a time axis seek or decode past the points before it.
    if let Some(&b) = data.last() {
        let _ = load(&LoadOptions {
            time: Some((b & 7) as usize),
            channel: Some((b >> 6) as usize),
            ..opts
        });
    }
}
