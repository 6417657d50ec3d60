//! vge-io: volume files in and out.
//!
//! [`load`] reads a file or a folder into a [`vge_volume::Volume`], detecting the format by content
//! first and by extension second, and reports which reader it used ([`Format`]). Readers: NRRD
//! (attached/detached, raw/gzip/bzip2/ASCII, `%d` patterns and `LIST`), MetaImage (`.mha`/`.mhd`,
//! zlib), NIfTI-1 (`.nii`, `.nii.gz`), DICOM (series folders, single and multi-frame files), legacy VTK
//! structured points, TIFF (multi-page or a folder of slices), OME-Zarr (a `.ome.zarr` folder: 0.4
//! on Zarr v2 and 0.5 on Zarr v3, sharded or not, blosc/zstd/gzip; level 0 read, any level and only
//! a region's chunks through [`zarr::read_level`]), and headerless raw data (a file or a folder of
//! numbered slices) described by [`RawParams`]. [`save`] writes NRRD and MetaImage;
//! [`zarr::write_pyramid`] writes an OME-Zarr multiscale pyramid slab by slab (docs/big-data.md).
//!
//! Every error ([`Error`]) names the file and the header line or byte offset (and, for a file read
//! through another, such as a detached header's data file or a file of a DICOM series folder, that
//! one and the field that named it: [`Error::via`]), and no reader allocates more than the file can
//! justify: declared sizes are checked against the file and against [`LoadOptions::max_voxels`]
//! first.
//!
//! ```no_run
//! let loaded = vge_io::load("engine.nhdr".as_ref(), &vge_io::LoadOptions::default())?;
//! println!("{} read {:?}", loaded.format, loaded.volume.dims());
//! # Ok::<(), vge_io::Error>(())
//! ```
#![deny(missing_docs)]
#![forbid(unsafe_code)]

mod detect;
mod dicom;
mod error;
mod header;
mod labels;
mod memory;
mod metaimage;
mod nifti;
mod nrrd;
mod payload;
mod progress;
mod raw;
mod segments;
mod stream;
mod tiff;
mod vtk;
mod write;
pub mod zarr;

use std::fmt;
use std::path::{Path, PathBuf};

pub use error::{Error, ErrorKind, Location, Result};
pub use labels::{Label, LabelFormat, LabelTable, MAX_LABEL};
pub use memory::available_memory;
pub use segments::segment_table;
pub use stream::NrrdStream;
pub use write::{Existing, SaveFormat, save};

use vge_volume::{DType, Geometry, Volume};

/// The default `--max-voxels` guard: 2^31 voxels (2 GiB of u8, 8 GiB of f32), well above any scan
/// vge targets and far below what would exhaust memory by accident.
pub const DEFAULT_MAX_VOXELS: u64 = 1 << 31;

/// How to read headerless data: the `--raw-*` options.
#[derive(Clone, Debug, PartialEq)]
pub struct RawParams {
    /// Voxels along x, y, z. For a folder of slices, z is the number of slice files.
    pub dims: [u64; 3],
    /// Voxel type.
    pub dtype: DType,
    /// Byte order.
    pub big_endian: bool,
    /// Spacing (1, 1, 1 if not given).
    pub spacing: Option<[f64; 3]>,
    /// Bytes to skip at the start of the file (of every slice file, for a folder).
    pub offset: u64,
    /// `value = stored * slope + intercept`, applied after reading (raw CT stored as HU + 1024,
    /// say), as DICOM's RescaleSlope and RescaleIntercept.
    pub rescale: Option<vge_volume::Rescale>,
    /// The values' units (`HU` for Hounsfield units: the CT presets then apply).
    pub units: Option<String>,
}

/// Options for [`load`].
#[derive(Clone, Debug)]
pub struct LoadOptions {
    /// Read the path as headerless raw data with these parameters.
    pub raw: Option<RawParams>,
    /// Pick this DICOM SeriesInstanceUID instead of the largest series.
    pub series: Option<String>,
    /// Refuse volumes with more voxels than this.
    pub max_voxels: u64,
    /// Show progress bars on a terminal for slow loads (they are hidden when stderr is not one).
    pub progress: bool,
    /// Read only this box of the volume's voxels (a brick of a distributed render).
    pub region: Option<Region>,
    /// Of a file with a time axis (a 4-D NIfTI, a NRRD or OME-Zarr with a `time` axis), read
    /// this time point (0-based); `None` reads the first. A file without one refuses any but 0.
    pub time: Option<usize>,
    /// Of a file with a channel axis, read this channel (0-based); `None` reads the first when
    /// there is one.
    pub channel: Option<usize>,
    /// Of a multiscale image (OME-Zarr), read this level (0: the finest, the default); other
    /// formats have only level 0.
    pub level: Option<usize>,
}

/// The axes beyond x, y, z a file holds, and which point of them was read ([`Loaded::series`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Time points in the file (1 when it has no time axis).
    pub times: usize,
    /// The time point read.
    pub time: usize,
    /// The time between points, in `time_unit`, when the file says.
    pub time_step: Option<f64>,
    /// The unit of `time_step` (`s`, `ms`, ...), when the file says.
    pub time_unit: Option<String>,
    /// Channels in the file (1 when it has no channel axis).
    pub channels: usize,
    /// The channel read.
    pub channel: usize,
}

impl Series {
    /// A series of `times` time points, `time` of them read, one channel.
    pub fn of_times(times: usize, time: usize) -> Series {
        Series {
            times,
            time,
            time_step: None,
            time_unit: None,
            channels: 1,
            channel: 0,
        }
    }
}

/// A box of a volume's voxels, `lo..hi` per axis (exclusive; `hi` is cut to the volume).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Region {
    /// The first voxel.
    pub lo: [usize; 3],
    /// One past the last voxel.
    pub hi: [usize; 3],
}

/// Where a volume read with [`LoadOptions::region`] lies in the whole.
#[derive(Clone, Debug, PartialEq)]
pub struct RegionRead {
    /// The whole volume's geometry.
    pub whole: Geometry,
    /// The box's first voxel.
    pub lo: [usize; 3],
}

impl Default for LoadOptions {
    fn default() -> Self {
        LoadOptions {
            raw: None,
            series: None,
            max_voxels: DEFAULT_MAX_VOXELS,
            progress: true,
            region: None,
            time: None,
            channel: None,
            level: None,
        }
    }
}

/// The reader that produced a volume.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// NRRD, attached (`.nrrd`) or detached (`.nhdr`) header.
    Nrrd,
    /// MetaImage `.mha` or `.mhd`.
    MetaImage,
    /// NIfTI-1 `.nii` or `.nii.gz`.
    Nifti,
    /// A DICOM series (or a single, possibly multi-frame, file).
    Dicom,
    /// Legacy VTK `STRUCTURED_POINTS`.
    Vtk,
    /// A multi-page TIFF or a folder of 2D TIFFs.
    Tiff,
    /// Headerless raw data, one file.
    Raw,
    /// Headerless raw data, a folder of numbered slice files.
    RawSlices,
    /// An OME-Zarr image (0.4 on Zarr v2, 0.5 on Zarr v3): a folder, level 0 read.
    OmeZarr,
}

impl Format {
    /// Short lowercase name, as printed by `vge info` and in its JSON.
    pub fn name(self) -> &'static str {
        match self {
            Format::Nrrd => "nrrd",
            Format::MetaImage => "metaimage",
            Format::Nifti => "nifti",
            Format::Dicom => "dicom",
            Format::Vtk => "vtk",
            Format::Tiff => "tiff",
            Format::Raw => "raw",
            Format::RawSlices => "raw-slices",
            Format::OmeZarr => "ome-zarr",
        }
    }
}

impl Format {
    /// Whether [`LoadOptions::region`] reads only that box of a file of this format (one data
    /// file of binary voxels: the other voxels are sought past or decoded past, never held),
    /// rather than the whole volume cut. What an out-of-core render needs.
    pub fn reads_regions(self) -> bool {
        matches!(
            self,
            Format::Nrrd | Format::MetaImage | Format::Tiff | Format::Dicom | Format::OmeZarr
        )
    }
}

/// The reader [`load`] would use for the file `path`, from its first bytes or its extension
/// (raw data with [`LoadOptions::raw`]), without reading its voxels; `None` for a folder, whose
/// reader depends on what it holds (but an OME-Zarr folder), and for a file no reader
/// recognises.
pub fn format_of(path: &Path, opts: &LoadOptions) -> Result<Option<Format>> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if meta.is_dir() {
        return Ok((opts.raw.is_none() && zarr::is_ome_zarr(path)).then_some(Format::OmeZarr));
    }
    if opts.raw.is_some() {
        return Ok(Some(Format::Raw));
    }
    let head = detect::read_head(path)?;
    Ok(detect::sniff(path, &head))
}

impl fmt::Display for Format {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A volume and how it was read.
#[derive(Clone, Debug)]
pub struct Loaded {
    /// The volume.
    pub volume: Volume,
    /// The reader used.
    pub format: Format,
    /// The files the voxels came from, in the order used.
    pub files: Vec<PathBuf>,
    /// What the reader wants the user to know (series found, detection, ...).
    pub notes: Vec<String>,
    /// With [`LoadOptions::region`]: where the volume read lies in the whole.
    pub region: Option<RegionRead>,
    /// The file's time and channel axes, when it has either (`None`: one 3-D volume).
    pub series: Option<Series>,
}

/// Reads the volume at `path` (a file or a folder); with [`LoadOptions::region`], only that
/// box of it (see [`Loaded::region`]).
pub fn load(path: &Path, opts: &LoadOptions) -> Result<Loaded> {
    cut(path, opts, timed(path, opts, detect::load(path, opts)?)?)
}

/// What a volume is without its voxels: the whole grid, the voxel type and the values' units.
#[derive(Clone, Debug, PartialEq)]
pub struct Header {
    /// The whole volume's grid.
    pub geometry: vge_volume::Geometry,
    /// The voxel type.
    pub dtype: vge_volume::DType,
    /// The values' units (`HU`, ...), when the file says.
    pub units: Option<String>,
}

/// The [`Header`] of the volume at `path` (of the time point, channel and level `opts` pick),
/// by reading one voxel of it: cheap from a reader that reads regions
/// ([`Format::reads_regions`]), a whole read from the others.
pub fn probe(path: &Path, opts: &LoadOptions) -> Result<Header> {
    let one = LoadOptions {
        region: Some(Region {
            lo: [0; 3],
            hi: [1; 3],
        }),
        progress: false,
        ..opts.clone()
    };
    let head = load(path, &one)?;
    Ok(Header {
        geometry: head
            .region
            .as_ref()
            .map_or_else(|| head.volume.geometry().clone(), |r| r.whole.clone()),
        dtype: head.volume.dtype(),
        units: head.volume.meta.units.clone(),
    })
}

/// Reads `path` with the reader for `format`, skipping detection (raw formats need
/// [`LoadOptions::raw`]).
pub fn load_as(path: &Path, format: Format, opts: &LoadOptions) -> Result<Loaded> {
    cut(
        path,
        opts,
        timed(path, opts, detect::load_with(format, path, opts)?)?,
    )
}

/// A time point or channel other than the first asked of a file that has no such axis: an
/// error (the readers that know the axes check the point against them themselves).
fn timed(path: &Path, opts: &LoadOptions, l: Loaded) -> Result<Loaded> {
    if let Some(level) = opts.level.filter(|&k| k > 0 && l.format != Format::OmeZarr) {
        return Err(Error::file(
            ErrorKind::Header,
            path,
            format!(
                "level {level} was asked for, but a {} file has one level (multiscale pyramids are OME-Zarr: vge convert writes them)",
                l.format
            ),
        ));
    }
    let (times, channels) = l.series.as_ref().map_or((1, 1), |s| (s.times, s.channels));
    for (what, asked, n) in [
        ("time point", opts.time, times),
        ("channel", opts.channel, channels),
    ] {
        if let Some(i) = asked.filter(|&i| i >= n) {
            let has = if n == 1 {
                format!(
                    "it has no {what}s but the first (a {} file of one volume)",
                    l.format
                )
            } else {
                format!("it has {n} ({what}s 0..{})", n - 1)
            };
            return Err(Error::file(
                ErrorKind::Header,
                path,
                format!("{what} {i} was asked for, but {has}"),
            ));
        }
    }
    Ok(l)
}

/// The box `region` of the dims `dims`, cut to them; an error when it is empty there.
pub(crate) fn clamp_region(path: &Path, r: &Region, dims: [usize; 3]) -> Result<Region> {
    let hi = [0, 1, 2].map(|a| r.hi[a].min(dims[a]));
    if (0..3).any(|a| r.lo[a] >= hi[a]) {
        return Err(Error::file(
            ErrorKind::Header,
            path,
            format!(
                "the region {:?}..{:?} lies outside the volume's {}x{}x{} voxels",
                r.lo, r.hi, dims[0], dims[1], dims[2]
            ),
        ));
    }
    Ok(Region { lo: r.lo, hi })
}

/// A region asked of a reader that reads whole volumes: the whole volume, cut.
fn cut(path: &Path, opts: &LoadOptions, mut l: Loaded) -> Result<Loaded> {
    let Some(r) = &opts.region else {
        return Ok(l);
    };
    if l.region.is_some() {
        return Ok(l);
    }
    let whole = l.volume.geometry().clone();
    let r = clamp_region(path, r, whole.dims)?;
    // `Volume::region` keeps the metadata (units, rescale, warnings).
    l.volume = l
        .volume
        .region(r.lo, r.hi)
        .expect("a region within the volume");
    l.notes.push(format!(
        "the {} reader reads whole volumes: the region was cut from the whole",
        l.format
    ));
    l.region = Some(RegionRead { whole, lo: r.lo });
    Ok(l)
}

/// Converts a `vge_volume` error into an error about `path`.
pub(crate) fn volume_error(path: &Path, location: Location, e: vge_volume::Error) -> Error {
    Error::new(ErrorKind::Header, path, location, e.to_string())
}
