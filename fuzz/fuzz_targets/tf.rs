// Transfer-function files (vge JSON, ParaView colour maps, scene files' TF part): parse or error,
// never panic; what parses validates and tabulates.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data)
        && let Ok(tf) = vge_transfer::TransferFunction::from_json(text, "fuzz.json")
    {
        assert!(tf.validate("fuzz.json").is_ok());
        for v in [-1e9, 0.0, 0.5, 100.0, 1e9] {
            let a = tf.opacity_at(v);
            assert!(a.is_finite(), "opacity {a} at {v}");
        }
    }
});
