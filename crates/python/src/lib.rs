//! The native half of the Python package `vge` (`vge._vge`): volumes read by vge's readers or
//! borrowed from numpy arrays, transfer functions, and the renderer. The Python half
//! (`crates/python/python/vge`) gives it its documented API; see docs/python.md.
//!
//! Built with maturin (`pip install ./crates/python`); the tests are Python's
//! (`crates/python/tests`, pytest).

#![forbid(unsafe_code)]

mod error;
mod image;
mod labels;
mod options;
mod render;
mod tf;
mod volume;

use pyo3::prelude::*;

/// vge's native module.
#[pymodule]
fn _vge(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<volume::PyVolume>()?;
    m.add_class::<tf::PyTf>()?;
    m.add_class::<render::PyRenderer>()?;
    m.add_function(wrap_pyfunction!(volume::read, m)?)?;
    m.add_function(wrap_pyfunction!(image::save_image, m)?)?;
    m.add_function(wrap_pyfunction!(image::read_image, m)?)?;
    m.add_function(wrap_pyfunction!(image::encode_png, m)?)?;
    m.add_function(wrap_pyfunction!(render::check_background, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
