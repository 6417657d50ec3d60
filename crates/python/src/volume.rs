//! `vge._vge.Volume`: a volume read from a file, or a numpy array's voxels borrowed in place.

use std::path::PathBuf;

use numpy::{PyArray1, PyArray3, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use vge_volume::{Geometry, Volume, VoxelData, VoxelSlice};

use crate::error::{io_error, value_error};

/// Where a volume's voxels are.
pub enum Source {
    /// Read from a file by vge's readers.
    Loaded {
        /// The volume.
        volume: Box<Volume>,
        /// The reader used.
        format: vge_io::Format,
        /// The files the voxels came from.
        files: Vec<PathBuf>,
        /// The reader's notes.
        notes: Vec<String>,
        /// The path the user gave.
        path: String,
        /// The file's time points (1 without a time axis).
        times: usize,
    },
    /// A C-contiguous 3-D numpy array, z slowest (`[z][y][x]`), read in place: never copied.
    Array {
        /// The array (kept alive while the volume is).
        array: Py<PyUntypedArray>,
        /// Its placement; dims are the array's shape reversed.
        geometry: Geometry,
        /// Units of the values, as the caller says (`HU` for CT in Hounsfield units).
        units: Option<String>,
    },
}

/// A volume: geometry and voxels (see the Python class `vge.Volume`).
#[pyclass(name = "Volume", module = "vge._vge", frozen)]
pub struct PyVolume {
    pub(crate) src: Source,
}

/// Runs `f` on the voxels of a C-contiguous `[z][y][x]` array of one of the eight types.
fn array_voxels<R>(
    a: &Bound<'_, PyUntypedArray>,
    f: impl FnOnce(VoxelSlice<'_>) -> R,
) -> PyResult<R> {
    macro_rules! try_type {
        ($t:ty, $v:ident) => {
            if let Ok(typed) = a.cast::<PyArray3<$t>>() {
                let ro = typed.readonly();
                let s = ro
                    .as_slice()
                    .map_err(|_| value_error("the array is not C-contiguous"))?;
                return Ok(f(VoxelSlice::$v(s)));
            }
        };
    }
    try_type!(u8, U8);
    try_type!(i8, I8);
    try_type!(u16, U16);
    try_type!(i16, I16);
    try_type!(u32, U32);
    try_type!(i32, I32);
    try_type!(f32, F32);
    try_type!(f64, F64);
    Err(PyTypeError::new_err(format!(
        "vge reads 3-D arrays of uint8, int8, uint16, int16, uint32, int32, float32 or float64, not {}-D {}",
        a.ndim(),
        a.dtype()
    )))
}

impl PyVolume {
    /// The volume's geometry.
    pub fn geometry(&self) -> &Geometry {
        match &self.src {
            Source::Loaded { volume, .. } => volume.geometry(),
            Source::Array { geometry, .. } => geometry,
        }
    }

    /// Runs `f` on the voxels (x fastest), holding the GIL: nothing in Python can change an
    /// array's voxels while they are read.
    pub fn with_voxels<R>(
        &self,
        py: Python<'_>,
        f: impl FnOnce(VoxelSlice<'_>) -> R,
    ) -> PyResult<R> {
        match &self.src {
            Source::Loaded { volume, .. } => Ok(f(volume.data().as_slice())),
            Source::Array { array, .. } => array_voxels(array.bind(py), f),
        }
    }

    /// The path the volume was read from (`None` for an array).
    pub fn path(&self) -> Option<&str> {
        match &self.src {
            Source::Loaded { path, .. } => Some(path),
            Source::Array { .. } => None,
        }
    }

    /// The reader's name (`numpy` for an array).
    pub fn format_name(&self) -> &'static str {
        match &self.src {
            Source::Loaded { format, .. } => format.name(),
            Source::Array { .. } => "numpy",
        }
    }

    /// Units of the values, when the file says (`HU`).
    pub fn units(&self) -> Option<String> {
        match &self.src {
            Source::Loaded { volume, .. } => volume.meta.units.clone(),
            Source::Array { units, .. } => units.clone(),
        }
    }

    /// Statistics the presets and the automatic TF read: range, 256-bin histogram, units.
    pub fn stats(&self, py: Python<'_>) -> PyResult<vge_transfer::VolumeStats> {
        let (range, histogram) = self.with_voxels(py, |v| {
            let (range, _) = v.value_range();
            (range, v.histogram_over(range, 256))
        })?;
        Ok(vge_transfer::VolumeStats {
            range,
            histogram,
            units: self.units(),
        })
    }
}

/// A geometry from Python's numbers, checked.
fn geometry(
    dims: [usize; 3],
    spacing: [f64; 3],
    origin: [f64; 3],
    direction: Option<[[f64; 3]; 3]>,
) -> PyResult<Geometry> {
    let mut g = Geometry::new(dims, spacing);
    g.origin = origin;
    if let Some(d) = direction {
        g.direction = d;
    }
    g.validate().map_err(value_error)?;
    Ok(g)
}

#[pymethods]
impl PyVolume {
    /// A volume over a C-contiguous 3-D array indexed `[z][y][x]`, read in place.
    #[new]
    #[pyo3(signature = (array, spacing, origin, units=None, direction=None))]
    fn new(
        array: &Bound<'_, PyUntypedArray>,
        spacing: [f64; 3],
        origin: [f64; 3],
        units: Option<String>,
        direction: Option<[[f64; 3]; 3]>,
    ) -> PyResult<Self> {
        if array.ndim() != 3 {
            return Err(value_error(format!(
                "a volume is a 3-D array; this one has {} dimension{} (shape {:?})",
                array.ndim(),
                if array.ndim() == 1 { "" } else { "s" },
                array.shape()
            )));
        }
        let s = array.shape();
        if s.contains(&0) {
            return Err(value_error(format!("the array is empty (shape {s:?})")));
        }
        let dims = [s[2], s[1], s[0]];
        let g = geometry(dims, spacing, origin, direction)?;
        // The type and layout are checked now, not at the first render.
        array_voxels(array, |_| ())?;
        Ok(PyVolume {
            src: Source::Array {
                array: array.clone().unbind(),
                geometry: g,
                units,
            },
        })
    }

    /// Time points in the file the volume was read from (1 without a time axis, and for an
    /// array).
    #[getter]
    fn times(&self) -> usize {
        match &self.src {
            Source::Loaded { times, .. } => *times,
            _ => 1,
        }
    }

    /// Voxels along x, y, z.
    #[getter]
    fn dims(&self) -> [usize; 3] {
        self.geometry().dims
    }

    /// Voxel spacing along x, y, z.
    #[getter]
    fn spacing(&self) -> [f64; 3] {
        self.geometry().spacing
    }

    /// World position of the first voxel.
    #[getter]
    fn origin(&self) -> [f64; 3] {
        self.geometry().origin
    }

    /// Direction cosines, row-major: column i is the world direction of the index axis i (as
    /// ITK's and SimpleITK's direction matrix).
    #[getter]
    fn direction(&self) -> [[f64; 3]; 3] {
        self.geometry().direction
    }

    /// The voxel type's name (`u8`, `i16`, `f32`, ...).
    #[getter]
    fn dtype(&self, py: Python<'_>) -> PyResult<&'static str> {
        self.with_voxels(py, |v| v.dtype().name())
    }

    /// Smallest and largest finite value, and the count of NaN or infinite voxels.
    fn value_range(&self, py: Python<'_>) -> PyResult<((f64, f64), usize)> {
        self.with_voxels(py, |v| v.value_range())
    }

    /// Counts of `bins` equal bins over `lo..=hi` (values outside in the end bins).
    fn histogram<'py>(
        &self,
        py: Python<'py>,
        bins: usize,
        lo: f64,
        hi: f64,
    ) -> PyResult<Bound<'py, PyArray1<u64>>> {
        if bins == 0 || bins > 1 << 24 {
            return Err(value_error(format!(
                "bins must be 1..={}, not {bins}",
                1 << 24
            )));
        }
        let h = self.with_voxels(py, |v| v.histogram_over((lo, hi), bins))?;
        Ok(PyArray1::from_vec(py, h.counts))
    }

    /// The voxels as a `[z][y][x]` array: the array itself for an array's volume, a new
    /// array (one copy) for a file's.
    fn to_numpy<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v = match &self.src {
            Source::Array { array, .. } => return Ok(array.bind(py).clone().into_any()),
            Source::Loaded { volume, .. } => volume,
        };
        let [nx, ny, nz] = v.dims();
        macro_rules! arr {
            ($d:expr) => {
                PyArray1::from_slice(py, $d)
                    .reshape([nz, ny, nx])?
                    .into_any()
            };
        }
        Ok(match v.data() {
            VoxelData::U8(d) => arr!(d),
            VoxelData::I8(d) => arr!(d),
            VoxelData::U16(d) => arr!(d),
            VoxelData::I16(d) => arr!(d),
            VoxelData::U32(d) => arr!(d),
            VoxelData::I32(d) => arr!(d),
            VoxelData::F32(d) => arr!(d),
            VoxelData::F64(d) => arr!(d),
        })
    }

    /// What `vge info --json` prints of the volume, as a dict.
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let g = self.geometry();
        let ((lo, hi), _) = self.with_voxels(py, |v| v.value_range())?;
        let (dtype, voxels, bytes, hist) = self.with_voxels(py, |v| {
            let h = v.histogram_over((lo, hi), 64);
            (v.dtype(), v.len(), v.len() * v.dtype().size(), h)
        })?;
        let d = PyDict::new(py);
        d.set_item("format", self.format_name())?;
        d.set_item("dims", g.dims)?;
        d.set_item("spacing", g.spacing)?;
        d.set_item("origin", g.origin)?;
        d.set_item("direction", g.direction)?;
        d.set_item("dtype", dtype.name())?;
        d.set_item("range", [lo, hi])?;
        d.set_item("units", self.units())?;
        d.set_item("voxels", voxels)?;
        d.set_item("bytes", bytes)?;
        d.set_item("renderer_bytes", vge_render::memory_estimate(g.dims, dtype))?;
        let h = PyDict::new(py);
        h.set_item("min", hist.min)?;
        h.set_item("max", hist.max)?;
        h.set_item("counts", hist.counts)?;
        d.set_item("histogram", h)?;
        match &self.src {
            Source::Loaded {
                volume,
                files,
                notes,
                path,
                ..
            } => {
                d.set_item("path", path)?;
                d.set_item("files", files.len())?;
                d.set_item("modality", volume.meta.modality.clone())?;
                let rescale = volume.meta.rescale.map(|r| {
                    let r2 = PyDict::new(py);
                    r2.set_item("slope", r.slope)
                        .and(r2.set_item("intercept", r.intercept))
                        .map(|_| r2)
                });
                d.set_item("rescale", rescale.transpose()?)?;
                d.set_item("notes", notes.clone())?;
                d.set_item("warnings", volume.meta.warnings.clone())?;
            }
            Source::Array { .. } => {
                d.set_item("path", py.None())?;
                d.set_item("files", 0)?;
                d.set_item("modality", py.None())?;
                d.set_item("rescale", py.None())?;
                d.set_item("notes", Vec::<String>::new())?;
                d.set_item("warnings", Vec::<String>::new())?;
            }
        }
        Ok(d)
    }
}

/// Reads a volume file (or a DICOM/TIFF folder) with vge's readers.
#[pyfunction]
#[pyo3(signature = (path, raw=None, series=None, max_voxels=None, time=None, channel=None, level=None))]
// Each of Python's keyword arguments is a parameter of the pyo3 function.
#[allow(clippy::too_many_arguments)]
pub fn read(
    py: Python<'_>,
    path: PathBuf,
    raw: Option<RawArgs>,
    series: Option<String>,
    max_voxels: Option<u64>,
    time: Option<usize>,
    channel: Option<usize>,
    level: Option<usize>,
) -> PyResult<PyVolume> {
    let options = vge_io::LoadOptions {
        raw: raw.map(|r| r.0),
        series,
        max_voxels: max_voxels.unwrap_or(vge_io::DEFAULT_MAX_VOXELS),
        progress: false,
        region: None,
        time,
        channel,
        level,
    };
    let loaded = py
        .detach(|| vge_io::load(&path, &options))
        .map_err(io_error)?;
    Ok(PyVolume {
        src: Source::Loaded {
            volume: Box::new(loaded.volume),
            format: loaded.format,
            files: loaded.files,
            notes: loaded.notes,
            path: path.display().to_string(),
            times: loaded.series.map_or(1, |s| s.times),
        },
    })
}

/// Headerless raw data's parameters, from a dict: `dims`, `dtype`, `endian` ("little" or
/// "big"; needed for multi-byte types), `spacing`, `offset`, `rescale` (slope, intercept),
/// `units`.
pub struct RawArgs(vge_io::RawParams);

impl<'a, 'py> FromPyObject<'a, 'py> for RawArgs {
    type Error = PyErr;

    fn extract(ob: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let d = ob.cast::<PyDict>().map_err(|_| {
            PyTypeError::new_err(
                "raw options are a dict: dims, dtype, endian, spacing, offset, rescale, units",
            )
        })?;
        for k in d.keys() {
            let k: String = k.extract()?;
            if ![
                "dims", "dtype", "endian", "spacing", "offset", "rescale", "units",
            ]
            .contains(&k.as_str())
            {
                return Err(value_error(format!(
                    "raw option '{k}' is not one of dims, dtype, endian, spacing, offset, rescale, units"
                )));
            }
        }
        let get = |k: &str| d.get_item(k);
        let dims: [u64; 3] = get("dims")?
            .ok_or_else(|| value_error("raw data needs dims=(x, y, z)"))?
            .extract()?;
        if dims.contains(&0) {
            return Err(value_error("raw dims must be at least 1"));
        }
        let dtype: String = get("dtype")?
            .ok_or_else(|| value_error("raw data needs dtype (u8, i16, f32, ...)"))?
            .extract()?;
        let dtype: vge_volume::DType = dtype.parse().map_err(value_error)?;
        let endian: Option<String> = get("endian")?.map(|e| e.extract()).transpose()?;
        let big_endian = match endian.as_deref() {
            Some("little") => false,
            Some("big") => true,
            Some(e) => {
                return Err(value_error(format!(
                    "raw endian must be 'little' or 'big', not '{e}'"
                )));
            }
            None if dtype.size() == 1 => false,
            None => {
                return Err(value_error(format!(
                    "raw endian ('little' or 'big') is required for {dtype} data"
                )));
            }
        };
        let spacing: Option<[f64; 3]> = get("spacing")?.map(|e| e.extract()).transpose()?;
        if spacing.is_some_and(|s| s.iter().any(|v| !(v.is_finite() && *v > 0.0))) {
            return Err(value_error("raw spacing must be positive and finite"));
        }
        let offset: u64 = get("offset")?
            .map(|e| e.extract())
            .transpose()?
            .unwrap_or(0);
        let rescale: Option<(f64, f64)> = get("rescale")?.map(|e| e.extract()).transpose()?;
        let rescale = match rescale {
            Some((slope, intercept))
                if slope.is_finite() && slope != 0.0 && intercept.is_finite() =>
            {
                Some(vge_volume::Rescale { slope, intercept })
            }
            Some(_) => {
                return Err(value_error(
                    "raw rescale is a finite non-zero slope and a finite intercept",
                ));
            }
            None => None,
        };
        let units: Option<String> = get("units")?.map(|e| e.extract()).transpose()?;
        Ok(RawArgs(vge_io::RawParams {
            dims,
            dtype,
            big_endian,
            spacing,
            offset,
            rescale,
            units,
        }))
    }
}
