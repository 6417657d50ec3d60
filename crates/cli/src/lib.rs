//! The file formats the `vge` binary reads that belong to no library crate: the peers' scene
//! files ([`scene::Scene`]). A library target so that the fuzzers (`fuzz/`) reach the same code
//! the binary runs; everything else of the binary stays in `main.rs`'s private modules.

#![forbid(unsafe_code)]

pub mod scene;
