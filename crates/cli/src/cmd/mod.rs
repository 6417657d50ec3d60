//! One module per subcommand.

pub mod bench;
pub mod compare;
pub mod convert;
pub mod encode;
pub mod info;
pub mod paper;
pub mod render;
pub mod sim;
pub mod synth;
pub mod view;
