//! vge-transfer: transfer functions.
//!
//! A [`TransferFunction`] maps the scalar (in the volume's units, HU for CT) to colour and to an
//! opacity per unit length (`unit_distance`, like VTK's ScalarOpacityUnitDistance), optionally
//! modulated by gradient magnitude. [`Lut`] tabulates it over a [`Domain`] at the data's
//! resolution, corrected for the actual step ([`correct_opacity`]), with an exact emptiness test
//! for value ranges. [`preset`] gives the named presets, [`auto`] the default.
//!
//! ```
//! use vge_transfer::{Domain, Lut, TransferFunction, Values};
//!
//! let tf = TransferFunction::from_json(
//!     r#"{"opacity": [[0, 0], [100, 0.5]], "color": [[0, 1, 0.5, 0]], "unit_distance": 1.0}"#,
//!     "inline",
//! ).unwrap();
//! let half_step = Lut::new(&tf, Domain::new(0.0, 255.0, Values::Integers, 1.0, 0.0), 0.5);
//! let a = half_step.lookup(100.0)[3] as f64;
//! assert!((1.0 - (1.0 - a) * (1.0 - a) - 0.5).abs() < 1e-6); // two half steps = one unit
//! ```
#![deny(missing_docs)]

mod lut;
mod presets;
mod tf;

pub use lut::{Domain, Lut, MAX_BINS, Values, correct_opacity};
pub use presets::{PRESETS, VolumeStats, auto, auto_name, otsu, preset, preset_mismatch};
pub use tf::TransferFunction;

/// Errors reading or choosing a transfer function.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// The file is not valid JSON.
    #[error("{file}: line {line}, column {column}: not valid JSON: {msg}")]
    Json {
        /// The file.
        file: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// The parser's message.
        msg: String,
    },
    /// A field is missing or has a bad value.
    #[error("{file}: {path}: {msg}")]
    Invalid {
        /// The file.
        file: String,
        /// Where in the JSON, e.g. `opacity[3][1]`.
        path: String,
        /// What is wrong.
        msg: String,
    },
    /// No preset has this name.
    #[error("unknown preset '{name}' ({known})")]
    UnknownPreset {
        /// The name asked for.
        name: String,
        /// The known names.
        known: String,
    },
}
