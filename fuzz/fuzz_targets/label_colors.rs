// Label colour tables (ITK-SNAP label descriptions, Slicer colour tables, vge's JSON): parse or
// error, never panic; what parses holds labels in range with colours and opacity in 0..1.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data)
        && let Ok((table, _)) = vge_io::LabelTable::parse(text, std::path::Path::new("fuzz.txt"))
    {
        for (v, l) in &table.labels {
            assert!(*v <= vge_io::MAX_LABEL);
            assert!(l.rgb.iter().all(|c| (0.0..=1.0).contains(c)), "{l:?}");
            assert!((0.0..=1.0).contains(&l.opacity), "{l:?}");
        }
    }
});
