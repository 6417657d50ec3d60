//! Images between vge and numpy: frames as arrays, arrays written as PNG (one or animated),
//! PFM or TIFF, read back, and encoded as PNG bytes in memory for the notebook widget.

use std::path::{Path, PathBuf};

use numpy::{PyArray1, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyBytes;
use vge_render::Image;

use crate::error::{image_error, value_error};

/// An image as an (H, W, 4) array: 8-bit with alpha 255, or float with alpha 1.
pub fn to_array<'py>(py: Python<'py>, im: &Image, float: bool) -> PyResult<Bound<'py, PyAny>> {
    let (w, h) = (im.width, im.height);
    Ok(if float {
        let v: Vec<f32> = im
            .rgb
            .iter()
            .flat_map(|p| [p[0], p[1], p[2], 1.0])
            .collect();
        PyArray1::from_vec(py, v).reshape([h, w, 4])?.into_any()
    } else {
        let mut v = vec![255u8; w * h * 4];
        for (o, p) in v.chunks_exact_mut(4).zip(&im.rgb) {
            o[..3].copy_from_slice(&p.map(vge_render::to_u8));
        }
        PyArray1::from_vec(py, v).reshape([h, w, 4])?.into_any()
    })
}

/// An (H, W, 3 or 4) uint8 or float32 array as an image (alpha is not stored: vge's images
/// are opaque; uint8 values v are v / 255).
fn image_of(a: &Bound<'_, PyAny>) -> PyResult<Image> {
    const WHAT: &str = "an image is an (H, W, 3) or (H, W, 4) uint8 or float32 array";
    let shape = |dims: &[usize]| -> PyResult<(usize, usize)> {
        match *dims {
            [h, w, 3 | 4] if h > 0 && w > 0 => Ok((h, w)),
            _ => Err(value_error(format!("{WHAT}, not shape {dims:?}"))),
        }
    };
    /// The image of a typed array, each channel through `linear`.
    fn of<T: numpy::Element + Copy>(
        a: &Bound<'_, numpy::PyArray3<T>>,
        (h, w): (usize, usize),
        linear: impl Fn(T) -> f32,
    ) -> Image {
        let ro = a.readonly();
        let v = ro.as_array();
        let mut im = Image::new(w, h, [0.0; 3]);
        for (i, p) in im.rgb.iter_mut().enumerate() {
            let (y, x) = (i / w, i % w);
            *p = [0, 1, 2].map(|k| linear(v[[y, x, k]]));
        }
        im
    }
    if let Ok(a) = a.cast::<numpy::PyArray3<u8>>() {
        return Ok(of(a, shape(a.shape())?, |c| f32::from(c) / 255.0));
    }
    if let Ok(a) = a.cast::<numpy::PyArray3<f32>>() {
        return Ok(of(a, shape(a.shape())?, |c| c));
    }
    Err(value_error(WHAT))
}

/// The extension of `path`, lower case.
fn extension(path: &Path) -> Option<String> {
    path.extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
}

/// Refuses a folder, and a file that is not an image vge could have written.
fn check_target(path: &Path) -> PyResult<()> {
    if path.is_dir() {
        return Err(pyo3::exceptions::PyIsADirectoryError::new_err(format!(
            "{}: is a folder",
            path.display()
        )));
    }
    // A TIFF is told by its first four bytes (the file is not read further).
    let tiff_ok = || {
        let mut head = [0u8; 4];
        std::fs::File::open(path)
            .and_then(|mut f| std::io::Read::read_exact(&mut f, &mut head))
            .is_ok_and(|()| head == *b"II*\0" || head == *b"MM\0*")
    };
    if !vge_render::may_replace(path) && !tiff_ok() {
        return Err(pyo3::exceptions::PyFileExistsError::new_err(format!(
            "{}: exists and is not a PNG, PFM or TIFF image; vge will not overwrite it",
            path.display()
        )));
    }
    Ok(())
}

/// Writes images by `path`'s extension: `.png` (several images: an animated PNG, `delay_ms`
/// apart), `.pfm` (float RGB) or `.tif`/`.tiff` (8-bit RGB of a uint8 image, 32-bit float RGB
/// of a float one), refusing to replace a file that is not an image vge could have written.
#[pyfunction]
#[pyo3(signature = (path, images, delay_ms=100))]
pub fn save_image(path: PathBuf, images: Vec<Bound<'_, PyAny>>, delay_ms: u16) -> PyResult<()> {
    check_target(&path)?;
    let ext = extension(&path);
    let float = images
        .first()
        .is_some_and(|a| a.cast::<numpy::PyArray3<f32>>().is_ok());
    let frames = images.iter().map(image_of).collect::<PyResult<Vec<_>>>()?;
    let one = match frames.as_slice() {
        [] => return Err(value_error("no image to save")),
        [one] => one,
        many => {
            if ext.as_deref() != Some("png") {
                return Err(value_error(format!(
                    "{}: several frames are saved as an animated PNG; name the file .png",
                    path.display()
                )));
            }
            if many
                .iter()
                .any(|f| (f.width, f.height) != (many[0].width, many[0].height))
            {
                return Err(value_error("an animation's frames must all be one size"));
            }
            return vge_render::write_apng(&path, many, delay_ms).map_err(image_error);
        }
    };
    match ext.as_deref() {
        Some("png") => one.write_png(&path).map_err(image_error),
        Some("pfm") => one.write_pfm(&path).map_err(image_error),
        Some("tif" | "tiff") => write_tiff(&path, one, float),
        _ => Err(value_error(format!(
            "{}: vge writes .png, .pfm, .tif and .npy images; name the file so",
            path.display()
        ))),
    }
}

/// An uncompressed RGB TIFF: 8 bits a channel, or 32-bit floats (`float`).
fn write_tiff(path: &Path, im: &Image, float: bool) -> PyResult<()> {
    use tiff::encoder::{TiffEncoder, colortype};
    let mut buf = std::io::Cursor::new(Vec::new());
    let (w, h) = (im.width as u32, im.height as u32);
    let written = {
        let mut enc = TiffEncoder::new(&mut buf).map_err(|e| value_error(e.to_string()))?;
        if float {
            let data: Vec<f32> = im.rgb.iter().flatten().copied().collect();
            enc.write_image::<colortype::RGB32Float>(w, h, &data)
        } else {
            enc.write_image::<colortype::RGB8>(w, h, &im.to_rgb8())
        }
    };
    written.map_err(|e| value_error(format!("{}: {e}", path.display())))?;
    vge_render::write_file(path, buf.get_ref()).map_err(image_error)
}

/// Reads a PNG or PFM image as an (H, W, 4) array (uint8, or float32 for a PFM).
#[pyfunction]
pub fn read_image<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyAny>> {
    let im = Image::read(&path, vge_render::DEFAULT_MAX_PIXELS).map_err(image_error)?;
    to_array(py, &im, extension(&path).as_deref() == Some("pfm"))
}

/// An (H, W, 4) or (H, W, 3) uint8 array as the bytes of an RGB PNG, compressed fast (the
/// notebook widget's frames; alpha is dropped, the pixels are kept exactly).
#[pyfunction]
pub fn encode_png<'py>(py: Python<'py>, image: Bound<'py, PyAny>) -> PyResult<Bound<'py, PyBytes>> {
    let a = image
        .cast::<numpy::PyArray3<u8>>()
        .map_err(|_| value_error("an image is an (H, W, 3) or (H, W, 4) uint8 array"))?;
    let ro = a.readonly();
    let v = ro.as_array();
    let (h, w, c) = v.dim();
    if !(c == 3 || c == 4) || h == 0 || w == 0 {
        return Err(value_error(format!(
            "an image is an (H, W, 3) or (H, W, 4) uint8 array, not shape ({h}, {w}, {c})"
        )));
    }
    let mut rgb = Vec::with_capacity(h * w * 3);
    for p in v.rows() {
        rgb.extend_from_slice(&[p[0], p[1], p[2]]);
    }
    let bytes = py.detach(|| -> Result<Vec<u8>, png::EncodingError> {
        let mut buf = Vec::with_capacity(rgb.len() / 2);
        {
            let mut enc = png::Encoder::new(&mut buf, w as u32, h as u32);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            enc.set_compression(png::Compression::Fast);
            let mut wr = enc.write_header()?;
            wr.write_image_data(&rgb)?;
            wr.finish()?;
        }
        Ok(buf)
    });
    let bytes = bytes.map_err(|e| value_error(format!("PNG: {e}")))?;
    Ok(PyBytes::new(py, &bytes))
}
