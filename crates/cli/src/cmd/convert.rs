//! `vge convert`: any readable volume to NRRD, MetaImage or an OME-Zarr pyramid (streamed
//! slab by slab from a file read by region, so a volume larger than memory converts).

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
    /// The file to write: .nrrd (gzip, attached), .nhdr (+ .raw.gz), .mha (zlib), .mhd (+ .raw),
    /// or a folder ending in .zarr (an OME-Zarr pyramid: .ome.zarr by convention).
    pub output: PathBuf,
    /// OME-Zarr: the version written, 0.5 (Zarr v3) or 0.4 (Zarr v2, what older readers take).
    #[arg(long, value_name = "0.4|0.5", default_value = "0.5", value_parser = ["0.4", "0.5"], help_heading = "OME-Zarr")]
    pub zarr_version: String,
    /// OME-Zarr: voxels per chunk side.
    #[arg(long, value_name = "N", default_value_t = 64, value_parser = clap::value_parser!(u32).range(1..=4096), help_heading = "OME-Zarr")]
    pub chunk: u32,
    /// OME-Zarr: levels to write [default: halve until the smallest side fits a chunk, at
    /// least 3 levels].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=32), help_heading = "OME-Zarr")]
    pub levels: Option<u32>,
    /// OME-Zarr 0.5: voxels per shard side (a multiple of --chunk): fewer, larger files.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=65536), help_heading = "OME-Zarr")]
    pub shard: Option<u32>,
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

/// Whether `p` names an OME-Zarr folder to write (`.zarr`, `.ome.zarr`).
fn is_zarr(p: &std::path::Path) -> bool {
    p.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("zarr"))
}

/// Runs `vge convert`.
pub fn run(a: Args) -> Result<()> {
    if is_zarr(&a.output) {
        return to_zarr(&a);
    }
    if vge_io::SaveFormat::from_path(&a.output).is_none() {
        bail!(
            "{}: vge writes .nrrd, .nhdr, .mha and .mhd files and .zarr folders; choose one of these extensions",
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

/// `vge convert X out.ome.zarr`: a pyramid, streamed from a file read by region, else from the
/// volume in memory.
fn to_zarr(a: &Args) -> Result<()> {
    use vge_io::zarr::{FileSlabs, Slabs, VolumeSlabs, WriteOptions, ZarrVersion, write_pyramid};
    if a.dtype.is_some() {
        bail!("--type converts to NRRD or MetaImage; an OME-Zarr pyramid keeps the input's type");
    }
    let opts = WriteOptions {
        version: if a.zarr_version == "0.4" {
            ZarrVersion::V04
        } else {
            ZarrVersion::V05
        },
        chunk: a.chunk as usize,
        levels: a.levels.map(|n| n as usize),
        shard: a.shard.map(|n| n as usize),
        ..WriteOptions::default()
    };
    let load = a.load.options()?;
    let existing = crate::output::existing(a.force);
    let streamed = vge_io::format_of(&a.input, &load)?.is_some_and(vge_io::Format::reads_regions);
    let t = std::time::Instant::now();
    let pyramid = if streamed {
        let mut src = FileSlabs::open(&a.input, &load)?;
        let [x, y, z] = src.geometry().dims;
        eprintln!("streaming {x}x{y}x{z} {} slab by slab", src.dtype());
        write_pyramid(&mut src, &a.output, &opts, existing)?
    } else {
        let loaded = input::load(Some(&a.input), &a.load)?;
        write_pyramid(
            &mut VolumeSlabs::new(&loaded.volume),
            &a.output,
            &opts,
            existing,
        )?
    };
    let dims: Vec<String> = pyramid
        .levels
        .iter()
        .map(|l| format!("{}x{}x{}", l.dims[0], l.dims[1], l.dims[2]))
        .collect();
    eprintln!(
        "wrote {} (OME-Zarr {}, {} levels: {}) in {:.1} s",
        a.output.display(),
        pyramid.version,
        pyramid.levels.len(),
        dims.join(", "),
        t.elapsed().as_secs_f64()
    );
    Ok(())
}
