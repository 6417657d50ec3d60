#![no_main]
//! Fuzzes the Nrrd reader.

#[path = "common.rs"]
mod common;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    common::run(data, "x.nrrd", Some(vge_io::Format::Nrrd));
});
