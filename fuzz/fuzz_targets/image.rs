// `vge compare`'s inputs: PNG and PFM files. Any bytes must decode or give an error, within the
// pixel budget (2^20 here), never panic, hang or allocate past it.
#![no_main]
use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;

static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();

fuzz_target!(|data: &[u8]| {
    let dir = DIR.get_or_init(|| tempfile::tempdir().expect("temp dir"));
    let path = dir.path().join("fuzz.img");
    std::fs::write(&path, data).expect("writing the input");
    if let Ok(im) = vge_render::Image::read(&path, 1 << 20) {
        assert!(im.width * im.height <= 1 << 20);
        assert_eq!(im.rgb.len(), im.width * im.height);
    }
    // The overwrite guard reads the first bytes only; it must agree with the decoder on what
    // could be an image.
    let _ = vge_render::may_replace(&path);
});
