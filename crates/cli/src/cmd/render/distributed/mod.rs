//! `vge render --distributed`: one brick of the volume per MPI rank, composited sort-last.
//! The compositing schedule (`schedule.rs`) is plain Rust over an `Exchange`, tested with
//! threads in every build; the MPI world (`mpi.rs`) and the run (`run.rs`) come with the
//! `mpi` feature.

#[cfg(feature = "mpi")]
mod mpi;
#[cfg(feature = "mpi")]
mod run;
pub mod schedule;

#[cfg(feature = "mpi")]
pub use run::{Reported, run};
