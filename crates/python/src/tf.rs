//! `vge._vge.TransferFunction`: vge's piecewise-linear colour and opacity over the values.

use pyo3::prelude::*;
use vge_transfer::TransferFunction;

use crate::error::value_error;
use crate::volume::PyVolume;

/// A transfer function and where it came from (see the Python class `vge.TransferFunction`).
#[pyclass(name = "TransferFunction", module = "vge._vge", frozen)]
pub struct PyTf {
    pub(crate) tf: TransferFunction,
    pub(crate) name: String,
}

#[pymethods]
impl PyTf {
    /// A TF from vge's or ParaView's JSON text; `source` names it in errors.
    #[staticmethod]
    fn from_json(text: &str, source: &str) -> PyResult<PyTf> {
        let tf = TransferFunction::from_json(text, source).map_err(value_error)?;
        Ok(PyTf {
            tf,
            name: source.to_string(),
        })
    }

    /// A preset fitted to the volume's values (`ct-bone`, `mri`, ...).
    #[staticmethod]
    fn preset(py: Python<'_>, name: &str, volume: &PyVolume) -> PyResult<PyTf> {
        let stats = volume.stats(py)?;
        let tf = vge_transfer::preset(name, &stats).map_err(value_error)?;
        Ok(PyTf {
            tf,
            name: name.to_string(),
        })
    }

    /// The automatic choice for the volume, as the command line makes it without `--preset`.
    #[staticmethod]
    fn auto(py: Python<'_>, volume: &PyVolume) -> PyResult<PyTf> {
        let stats = volume.stats(py)?;
        Ok(PyTf {
            tf: vge_transfer::auto(&stats),
            name: format!("{} (auto)", vge_transfer::auto_name(&stats)),
        })
    }

    /// Why the preset does not suit the volume, if it does not (CT presets on data not in HU).
    #[staticmethod]
    fn preset_mismatch(py: Python<'_>, name: &str, volume: &PyVolume) -> PyResult<Option<String>> {
        let stats = volume.stats(py)?;
        Ok(
            vge_transfer::preset_mismatch(&name.to_ascii_lowercase(), &stats)
                .map(|w| crate::error::python_words(&w)),
        )
    }

    /// Every preset's name.
    #[staticmethod]
    fn presets() -> Vec<&'static str> {
        vge_transfer::PRESETS.to_vec()
    }

    /// The TF as vge's JSON text.
    fn to_json(&self) -> String {
        self.tf.to_json().to_string()
    }

    /// Where it came from.
    #[getter]
    fn name(&self) -> &str {
        &self.name
    }

    /// Opacity per unit distance at value `v`.
    fn opacity_at(&self, v: f64) -> f64 {
        self.tf.opacity_at(v)
    }

    /// Colour at value `v`.
    fn color_at(&self, v: f64) -> [f64; 3] {
        self.tf.color_at(v)
    }
}
