#![no_main]
//! Fuzzes the Dicom reader.

#[path = "common.rs"]
mod common;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    common::run(data, "x.dcm", Some(vge_io::Format::Dicom));
});
