//! Images: RGB float pixels, written as 8-bit PNG (tagged sRGB), float PFM, and animated PNG.
//!
//! Transfer-function colours are display colours (as in VTK and ParaView): compositing happens on
//! them directly and the PNG stores the result without a further gamma curve. The PFM holds the
//! same values unquantised.

use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

/// An RGB image, rows top to bottom.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Pixels, row-major from the top-left.
    pub rgb: Vec<[f32; 3]>,
}

/// Errors reading or writing images.
#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    /// The operating system refused.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is not a valid image of a kind vge reads.
    #[error("{path}: {msg}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        msg: String,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> ImageError + '_ {
    move |source| ImageError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn format(path: &Path, msg: impl Into<String>) -> ImageError {
    ImageError::Format {
        path: path.to_path_buf(),
        msg: msg.into(),
    }
}

/// Quantises one channel to 8 bits.
#[inline]
pub fn to_u8(v: f32) -> u8 {
    (v.clamp(0.0, 1.0) * 255.0).round() as u8
}

impl Image {
    /// A `width` x `height` image filled with `c`.
    pub fn new(width: usize, height: usize, c: [f32; 3]) -> Image {
        Image {
            width,
            height,
            rgb: vec![c; width * height],
        }
    }

    /// 8-bit RGB bytes, rows top to bottom.
    pub fn to_rgb8(&self) -> Vec<u8> {
        self.rgb.iter().flat_map(|p| p.map(to_u8)).collect()
    }

    /// Writes an 8-bit PNG tagged sRGB.
    pub fn write_png(&self, path: &Path) -> Result<(), ImageError> {
        let data = self.to_rgb8();
        write_png_bytes(path, self.width, self.height, &data)
    }

    /// Writes a little-endian RGB PFM (rows stored bottom to top, as the format requires).
    pub fn write_pfm(&self, path: &Path) -> Result<(), ImageError> {
        let mut out = Vec::with_capacity(self.rgb.len() * 12 + 32);
        out.extend_from_slice(format!("PF\n{} {}\n-1.0\n", self.width, self.height).as_bytes());
        for y in (0..self.height).rev() {
            for p in &self.rgb[y * self.width..(y + 1) * self.width] {
                for c in p {
                    out.extend_from_slice(&c.to_le_bytes());
                }
            }
        }
        write_file(path, &out)
    }

    /// Reads a PNG (8 or 16 bit, grey or RGB, with or without alpha; alpha is dropped) or a PFM
    /// (colour `PF` or grey `Pf`, either byte order).
    pub fn read(path: &Path) -> Result<Image, ImageError> {
        let mut head = [0u8; 8];
        let mut f = vge_volume::open_regular(path).map_err(io(path))?;
        let n = f.read(&mut head).map_err(io(path))?;
        if n >= 2 && (&head[..2] == b"PF" || &head[..2] == b"Pf") {
            read_pfm(path)
        } else if n == 8 && head == *b"\x89PNG\r\n\x1a\n" {
            read_png(path)
        } else {
            Err(format(path, "not a PNG or PFM image"))
        }
    }

    /// Rec. 709 luminance of each pixel.
    pub fn luminance(&self) -> Vec<f32> {
        self.rgb
            .iter()
            .map(|p| 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2])
            .collect()
    }
}

/// Whether vge may write an image at `path`: nothing is there, or an image it could have written
/// (a PNG or PFM that decodes). Anything else is a user's file and is never replaced.
pub fn may_replace(path: &Path) -> bool {
    !path.exists() || Image::read(path).is_ok()
}

/// Writes `bytes` to `path` through a temporary file and a rename.
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<(), ImageError> {
    vge_accel::cache::write_atomic(path, bytes).map_err(io(path))
}

fn write_png_bytes(path: &Path, w: usize, h: usize, rgb: &[u8]) -> Result<(), ImageError> {
    let mut buf = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut buf, w as u32, h as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
        let mut wr = enc
            .write_header()
            .map_err(|e| format(path, e.to_string()))?;
        wr.write_image_data(rgb)
            .map_err(|e| format(path, e.to_string()))?;
    }
    write_file(path, &buf)
}

/// Writes frames as one animated PNG that loops forever, `delay_ms` per frame.
pub fn write_apng(path: &Path, frames: &[Image], delay_ms: u16) -> Result<(), ImageError> {
    let Some(first) = frames.first() else {
        return Err(format(path, "no frames to write"));
    };
    let mut buf = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut buf, first.width as u32, first.height as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
        enc.set_animated(frames.len() as u32, 0)
            .map_err(|e| format(path, e.to_string()))?;
        enc.set_frame_delay(delay_ms, 1000)
            .map_err(|e| format(path, e.to_string()))?;
        let mut wr = enc
            .write_header()
            .map_err(|e| format(path, e.to_string()))?;
        for f in frames {
            wr.write_image_data(&f.to_rgb8())
                .map_err(|e| format(path, e.to_string()))?;
        }
        wr.finish().map_err(|e| format(path, e.to_string()))?;
    }
    write_file(path, &buf)
}

fn read_png(path: &Path) -> Result<Image, ImageError> {
    let f = vge_volume::open_regular(path).map_err(io(path))?;
    let mut dec = png::Decoder::new(BufReader::new(f));
    dec.set_transformations(png::Transformations::EXPAND);
    let mut r = dec.read_info().map_err(|e| format(path, e.to_string()))?;
    let (w, h) = (r.info().width as usize, r.info().height as usize);
    if w.saturating_mul(h) > 1 << 28 {
        return Err(format(path, format!("{w}x{h} is too large")));
    }
    let mut buf = vec![
        0;
        r.output_buffer_size()
            .ok_or_else(|| format(path, "image too large"))?
    ];
    let info = r
        .next_frame(&mut buf)
        .map_err(|e| format(path, e.to_string()))?;
    let (ct, depth) = (info.color_type, info.bit_depth);
    let ch = match ct {
        png::ColorType::Grayscale => 1,
        png::ColorType::GrayscaleAlpha => 2,
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        png::ColorType::Indexed => return Err(format(path, "indexed PNG was not expanded")),
    };
    let bytes = if depth == png::BitDepth::Sixteen {
        2
    } else {
        1
    };
    let max = if bytes == 2 { 65535.0 } else { 255.0 };
    let at = |i: usize| -> f32 {
        if bytes == 2 {
            u16::from_be_bytes([buf[2 * i], buf[2 * i + 1]]) as f32 / max
        } else {
            buf[i] as f32 / max
        }
    };
    let rgb = (0..w * h)
        .map(|p| {
            let b = p * ch;
            if ch < 3 {
                let g = at(b);
                [g, g, g]
            } else {
                [at(b), at(b + 1), at(b + 2)]
            }
        })
        .collect();
    Ok(Image {
        width: w,
        height: h,
        rgb,
    })
}

fn read_pfm(path: &Path) -> Result<Image, ImageError> {
    let f = vge_volume::open_regular(path).map_err(io(path))?;
    let len = f.metadata().map_err(io(path))?.len();
    let mut r = BufReader::new(f);
    let mut header = Vec::new();
    // Three whitespace-separated tokens after the magic: width, height, scale.
    let mut tokens = Vec::new();
    let mut cur = Vec::new();
    let mut byte = [0u8; 1];
    while tokens.len() < 4 {
        if header.len() > 256 || r.read(&mut byte).map_err(io(path))? == 0 {
            return Err(format(path, "PFM header is truncated"));
        }
        header.push(byte[0]);
        if byte[0].is_ascii_whitespace() {
            if !cur.is_empty() {
                tokens.push(String::from_utf8_lossy(&cur).into_owned());
                cur.clear();
            }
        } else {
            cur.push(byte[0]);
        }
    }
    let ch = if tokens[0] == "PF" { 3 } else { 1 };
    let w: usize = tokens[1]
        .parse()
        .map_err(|_| format(path, "bad PFM width"))?;
    let h: usize = tokens[2]
        .parse()
        .map_err(|_| format(path, "bad PFM height"))?;
    let scale: f32 = tokens[3]
        .parse()
        .map_err(|_| format(path, "bad PFM scale"))?;
    let need = (w as u64) * (h as u64) * ch as u64 * 4;
    if need > len.saturating_sub(header.len() as u64) {
        return Err(format(
            path,
            format!("{w}x{h} PFM needs {need} bytes of pixels; the file is shorter"),
        ));
    }
    let mut data = vec![0u8; need as usize];
    r.read_exact(&mut data).map_err(io(path))?;
    let le = scale < 0.0;
    let val = |i: usize| {
        let b = [
            data[4 * i],
            data[4 * i + 1],
            data[4 * i + 2],
            data[4 * i + 3],
        ];
        if le {
            f32::from_le_bytes(b)
        } else {
            f32::from_be_bytes(b)
        }
    };
    let mut rgb = vec![[0f32; 3]; w * h];
    for y in 0..h {
        let row = h - 1 - y; // stored bottom to top
        for x in 0..w {
            let i = (y * w + x) * ch;
            rgb[row * w + x] = if ch == 3 {
                [val(i), val(i + 1), val(i + 2)]
            } else {
                [val(i); 3]
            };
        }
    }
    Ok(Image {
        width: w,
        height: h,
        rgb,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Image {
        let mut im = Image::new(3, 2, [0.0; 3]);
        for (i, p) in im.rgb.iter_mut().enumerate() {
            *p = [i as f32 / 5.0, 0.5, 1.0 - i as f32 / 5.0];
        }
        im
    }

    #[test]
    fn pfm_and_png_round_trip() {
        let d = tempfile_dir();
        let im = sample();
        let pfm = d.join("a.pfm");
        im.write_pfm(&pfm).unwrap();
        assert_eq!(Image::read(&pfm).unwrap(), im);
        let png = d.join("a.png");
        im.write_png(&png).unwrap();
        let back = Image::read(&png).unwrap();
        assert_eq!(back.to_rgb8(), im.to_rgb8());
        let apng = d.join("t.png");
        write_apng(&apng, &[im.clone(), im.clone()], 100).unwrap();
        assert_eq!(Image::read(&apng).unwrap().to_rgb8(), im.to_rgb8());
        std::fs::write(d.join("x.pfm"), b"PF\n100 100\n-1.0\n").unwrap();
        assert!(Image::read(&d.join("x.pfm")).is_err());
        let _ = std::fs::remove_dir_all(d);
    }

    fn tempfile_dir() -> PathBuf {
        let d = std::env::temp_dir().join(format!("vge-image-test-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }
}
