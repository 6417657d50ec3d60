#![no_main]
//! Fuzzes the Tiff reader.

#[path = "common.rs"]
mod common;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    common::run(data, "x.tif", Some(vge_io::Format::Tiff));
});
