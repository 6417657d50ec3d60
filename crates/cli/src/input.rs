//! The loader options every command shares, and the embedded default volume.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use vge_io::{LoadOptions, Loaded, RawParams};
use vge_volume::DType;

/// The engine block CT (volvis.org, General Electric), embedded so that vge works with no files.
const ENGINE_NHDR: &[u8] = include_bytes!("../../../data/engine/engine.nhdr");
const ENGINE_RAW_GZ: &[u8] = include_bytes!("../../../data/engine/engine.raw.gz");

/// `--raw-endian`: the byte order of headerless data.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Endian {
    // No `///` on the values: clap would list them in `--help` instead of `[possible values]`.
    Little,
    Big,
}

/// How to read the input volume.
#[derive(Args, Clone, Debug, Default)]
pub struct LoadArgs {
    /// Headerless data: voxels along x, y, z (for a folder of slice files, z = number of files).
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_dims, help_heading = "Raw data")]
    pub raw_dims: Option<[u64; 3]>,
    /// Headerless data: voxel type.
    #[arg(long, value_name = "TYPE", value_parser = parse_dtype, help_heading = "Raw data")]
    pub raw_type: Option<DType>,
    /// Headerless data: byte order.
    #[arg(long, value_name = "little|big", value_enum, help_heading = "Raw data")]
    pub raw_endian: Option<Endian>,
    /// Headerless data: spacing (default 1,1,1).
    #[arg(long, value_name = "SX,SY,SZ", value_parser = parse_spacing, help_heading = "Raw data")]
    pub raw_spacing: Option<[f64; 3]>,
    /// Headerless data: bytes to skip at the start of the file (of every slice file).
    #[arg(
        long,
        value_name = "BYTES",
        default_value_t = 0,
        help_heading = "Raw data"
    )]
    pub raw_offset: u64,
    /// Headerless data: value = stored * SLOPE + INTERCEPT (raw CT stored as HU + 1024:
    /// 1,-1024).
    #[arg(long, value_name = "SLOPE,INTERCEPT", value_parser = parse_rescale, allow_hyphen_values = true, help_heading = "Raw data")]
    pub raw_rescale: Option<vge_volume::Rescale>,
    /// Headerless data: the values' units (HU for Hounsfield units: the CT presets then apply
    /// and the automatic transfer function is ct-bone).
    #[arg(long, value_name = "UNITS", help_heading = "Raw data")]
    pub units: Option<String>,
    /// DICOM: read this SeriesInstanceUID (default: the series with the most files).
    #[arg(long, value_name = "UID", help_heading = "Input")]
    pub series: Option<String>,
    /// Refuse volumes with more voxels than this (a guard against absurd headers).
    #[arg(long, value_name = "N", default_value_t = vge_io::DEFAULT_MAX_VOXELS, help_heading = "Input")]
    pub max_voxels: u64,
    /// Of a file with a time axis (4-D NIfTI, NRRD or OME-Zarr), read this time point
    /// (0-based; default the first). `vge info` lists them.
    #[arg(long, value_name = "T", help_heading = "Input")]
    pub time: Option<usize>,
    /// Of a file with a channel axis, read this channel (0-based; default the first).
    #[arg(long, value_name = "C", help_heading = "Input")]
    pub channel: Option<usize>,
    /// Of an OME-Zarr pyramid, read this level (0, the default, is the finest; `vge info`
    /// lists them).
    #[arg(long, value_name = "L", help_heading = "Input")]
    pub pyramid_level: Option<usize>,
}

/// Three comma-separated `what`s.
pub(crate) fn parse_list<T: std::str::FromStr>(s: &str, what: &str) -> Result<[T; 3], String> {
    let v: Vec<&str> = s.split(',').map(str::trim).collect();
    if v.len() != 3 {
        return Err(format!(
            "expected three comma-separated {what}, like 256,256,113"
        ));
    }
    let p = |x: &str| {
        x.parse::<T>()
            .map_err(|_| format!("'{x}' is not a valid {what}"))
    };
    Ok([p(v[0])?, p(v[1])?, p(v[2])?])
}

fn parse_dims(s: &str) -> Result<[u64; 3], String> {
    let d = parse_list::<u64>(s, "sizes")?;
    if d.contains(&0) {
        return Err("sizes must be at least 1".into());
    }
    Ok(d)
}

/// Three positive, finite spacings X,Y,Z.
pub(crate) fn parse_spacing(s: &str) -> Result<[f64; 3], String> {
    let d = parse_list::<f64>(s, "spacings")?;
    if d.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
        return Err("spacings must be positive and finite".into());
    }
    Ok(d)
}

fn parse_rescale(s: &str) -> Result<vge_volume::Rescale, String> {
    let v: Vec<&str> = s.split(',').map(str::trim).collect();
    let p = |x: &str| x.parse::<f64>().ok().filter(|v| v.is_finite());
    match v[..] {
        [a, b] => match (p(a), p(b)) {
            (Some(slope), Some(intercept)) if slope != 0.0 => {
                Ok(vge_volume::Rescale { slope, intercept })
            }
            _ => {
                Err("expected a finite non-zero SLOPE and a finite INTERCEPT, like 1,-1024".into())
            }
        },
        _ => Err("expected SLOPE,INTERCEPT, like 1,-1024".into()),
    }
}

fn parse_dtype(s: &str) -> Result<DType, String> {
    s.parse::<DType>().map_err(|e| e.to_string())
}

impl LoadArgs {
    /// The library options these arguments describe.
    pub fn options(&self) -> Result<LoadOptions> {
        let raw = match (self.raw_dims, self.raw_type, &self.raw_endian) {
            (None, None, None) => {
                if self.raw_spacing.is_some()
                    || self.raw_offset != 0
                    || self.raw_rescale.is_some()
                    || self.units.is_some()
                {
                    bail!(
                        "--raw-spacing, --raw-offset, --raw-rescale and --units need --raw-dims, \
                         --raw-type and --raw-endian (other formats carry their own)"
                    );
                }
                None
            }
            (Some(dims), Some(dtype), endian) => {
                let big_endian = match endian {
                    Some(e) => *e == Endian::Big,
                    None if dtype.size() == 1 => false,
                    None => bail!("--raw-endian little|big is required for {dtype} raw data"),
                };
                Some(RawParams {
                    dims,
                    dtype,
                    big_endian,
                    spacing: self.raw_spacing,
                    offset: self.raw_offset,
                    rescale: self.raw_rescale,
                    units: self.units.clone(),
                })
            }
            _ => bail!(
                "raw data needs both --raw-dims and --raw-type (and --raw-endian for multi-byte types)"
            ),
        };
        Ok(LoadOptions {
            raw,
            series: self.series.clone(),
            max_voxels: self.max_voxels,
            progress: true,
            region: None,
            time: self.time,
            channel: self.channel,
            level: self.pyramid_level,
        })
    }
}

/// The embedded engine's header: the copy in the source tree when it is there, otherwise the
/// embedded bytes unpacked once into the user's cache folder.
pub fn default_volume_path() -> Result<PathBuf> {
    let in_tree = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/engine/engine.nhdr");
    if in_tree.is_file() {
        return Ok(in_tree.canonicalize().unwrap_or(in_tree));
    }
    let base = std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
        .unwrap_or_else(std::env::temp_dir);
    let dir = base.join("vge").join("engine");
    let nhdr = dir.join("engine.nhdr");
    let raw = dir.join("engine.raw.gz");
    let fresh = |p: &Path, bytes: &[u8]| std::fs::read(p).is_ok_and(|b| b == bytes);
    if !(fresh(&nhdr, ENGINE_NHDR) && fresh(&raw, ENGINE_RAW_GZ)) {
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        for (p, bytes) in [(&raw, ENGINE_RAW_GZ), (&nhdr, ENGINE_NHDR)] {
            let tmp = p.with_extension("tmp");
            std::fs::write(&tmp, bytes).with_context(|| format!("writing {}", tmp.display()))?;
            std::fs::rename(&tmp, p).with_context(|| format!("writing {}", p.display()))?;
        }
    }
    Ok(nhdr)
}

/// Loads `path`, or the embedded engine when it is `None`.
pub fn load(path: Option<&Path>, args: &LoadArgs) -> Result<Loaded> {
    let opts = args.options()?;
    let path = match path {
        Some(p) => p.to_path_buf(),
        None => default_volume_path()?,
    };
    Ok(vge_io::load(&path, &opts)?)
}
