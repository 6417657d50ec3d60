// The peers' scene files (`vge render --scene`): any text must parse or give an error, never
// panic; what parses has cameras that make a picture and settings within their ranges.
#![no_main]
use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;

static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();

fuzz_target!(|data: &[u8]| {
    let dir = DIR.get_or_init(|| tempfile::tempdir().expect("temp dir"));
    let path = dir.path().join("scene.json");
    std::fs::write(&path, data).expect("writing the input");
    if let Ok(s) = vge_cli::scene::Scene::read(&path) {
        assert!(!s.cameras.is_empty());
        for c in &s.cameras {
            c.validate().expect("a parsed scene's cameras are valid");
        }
        assert!((1..=16384).contains(&s.width) && (1..=16384).contains(&s.height));
        // Loading names a volume that is not there (or refuses the source): an error.
        let _ = s.load_volume(1 << 16);
    }
});
