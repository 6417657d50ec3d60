// `vge sim --config` TOML files: parse or error, never panic; what parses is valid.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data)
        && let Ok(c) = vge_sim::Config::from_toml(text, "fuzz.toml")
    {
        assert!(c.validate().is_ok());
    }
});
