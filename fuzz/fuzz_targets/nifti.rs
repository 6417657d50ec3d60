#![no_main]
//! Fuzzes the Nifti reader.

#[path = "common.rs"]
mod common;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    common::run(data, "x.nii", Some(vge_io::Format::Nifti));
});
