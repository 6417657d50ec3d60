//! `vge convert`: any readable volume to NRRD or MetaImage.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::builder::{PossibleValuesParser, TypedValueParser};
use vge_volume::DType;

use crate::input::{self, LoadArgs};

/// Arguments of `vge convert`.
#[derive(clap::Args)]
pub struct Args {
    /// The volume to read (file or folder).
    pub input: PathBuf,
    /// The file to write: .nrrd (gzip, attached), .nhdr (+ .raw.gz), .mha (zlib) or .mhd (+ .raw).
    pub output: PathBuf,
    /// Store voxels as this type (default: keep the input's type).
    #[arg(long = "type", value_name = "u8|u16|f32", value_parser = dtypes())]
    pub dtype: Option<DType>,
    /// `auto` maps the value range linearly onto the full range of --type; `none` (the default)
    /// refuses values the new type cannot hold exactly.
    #[arg(long, value_name = "auto|none", value_enum, default_value_t = Rescale::None)]
    pub rescale: Rescale,
    /// Replace output files that exist already.
    #[arg(long)]
    pub force: bool,
    #[command(flatten)]
    pub load: LoadArgs,
}

/// `--rescale`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rescale {
    // No `///` on the values: clap would list them in `--help` instead of `[possible values]`.
    Auto,
    None,
}

/// The voxel types vge writes, parsed into [`DType`].
fn dtypes() -> impl TypedValueParser<Value = DType> {
    PossibleValuesParser::new(["u8", "u16", "f32"]).map(|s| match s.parse::<DType>() {
        Ok(t) => t,
        Err(_) => unreachable!("'{s}' is a voxel type's name"),
    })
}

/// Runs `vge convert`.
pub fn run(a: Args) -> Result<()> {
    if vge_io::SaveFormat::from_path(&a.output).is_none() {
        bail!(
            "{}: vge writes .nrrd, .nhdr, .mha and .mhd files; choose one of these extensions",
            a.output.display()
        );
    }
    if a.rescale == Rescale::Auto && a.dtype.is_none() {
        bail!("--rescale auto needs --type to know the range to map onto");
    }
    let loaded = input::load(Some(&a.input), &a.load)?;
    let mut volume = loaded.volume;
    if let Some(t) = a.dtype {
        volume = volume
            .converted(t, a.rescale == Rescale::Auto)
            .map_err(|e| anyhow::anyhow!("{}: cannot convert to {t}: {e}", a.input.display()))?;
    }
    let written = vge_io::save(&volume, &a.output, crate::output::existing(a.force))?;
    for f in &written {
        eprintln!("wrote {}", f.display());
    }
    for w in &volume.meta.warnings {
        eprintln!("warning: {w}");
    }
    Ok(())
}
