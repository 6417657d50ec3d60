#![no_main]
//! Fuzzes format detection and whatever reader it picks.

#[path = "common.rs"]
mod common;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    common::run(data, "input", None);
});
