#![no_main]
//! Fuzzes the Vtk reader.

#[path = "common.rs"]
mod common;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    common::run(data, "x.vtk", Some(vge_io::Format::Vtk));
});
