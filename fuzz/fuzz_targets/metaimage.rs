#![no_main]
//! Fuzzes the MetaImage reader.

#[path = "common.rs"]
mod common;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    common::run(data, "x.mha", Some(vge_io::Format::MetaImage));
});
