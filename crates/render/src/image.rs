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
    /// The pixels' channels as bit patterns, row by row: two images are the same bytes when
    /// these are equal (`-0.0` and `0.0`, or two NaNs, are not confused as `==` would).
    pub fn bits(&self) -> Vec<u32> {
        self.rgb.iter().flatten().map(|v| v.to_bits()).collect()
    }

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
    /// (colour `PF` or grey `Pf`, either byte order) of at most `max_pixels` pixels. The size is
    /// checked from the header, before anything is allocated or decoded.
    pub fn read(path: &Path, max_pixels: u64) -> Result<Image, ImageError> {
        match sniff(path).map_err(io(path))? {
            Some(Sniffed::Pfm) => read_pfm(path, max_pixels),
            Some(Sniffed::Png) => read_png(path, max_pixels),
            None => Err(format(path, "not a PNG or PFM image")),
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

/// The most pixels an image read by vge may have unless the caller says otherwise (8192 x 8192:
/// about 0.8 GB as float RGB).
pub const DEFAULT_MAX_PIXELS: u64 = 1 << 26;

/// Bytes a rendered pixel holds until its frame is written: float RGB and the 8-bit copy.
const BYTES_PER_PIXEL: u64 = 15;

/// Checks that `frames` images of `width` x `height` pixels, held at once (a turntable keeps its
/// frames for the animated PNG), fit in `max_pixels`; the message gives the memory they would
/// take. Flags, scene files and sessions all pass through it before anything is allocated.
pub fn check_pixel_budget(
    width: usize,
    height: usize,
    frames: usize,
    max_pixels: u64,
) -> Result<(), String> {
    let n = (width as u64)
        .checked_mul(height as u64)
        .and_then(|p| p.checked_mul(frames.max(1) as u64));
    match n {
        Some(n) if n <= max_pixels => Ok(()),
        _ => {
            let n = n.map_or("too many".to_string(), |n| n.to_string());
            let gb =
                width as f64 * height as f64 * frames.max(1) as f64 * BYTES_PER_PIXEL as f64 / 1e9;
            Err(format!(
                "{width}x{height} pixels x {} frame{} is {n} pixels (about {gb:.1} GB), more than the limit of {max_pixels} (raise it with --max-pixels)",
                frames.max(1),
                if frames > 1 { "s" } else { "" }
            ))
        }
    }
}

/// The image kinds vge reads, told apart by their first bytes.
enum Sniffed {
    Png,
    Pfm,
}

/// The kind of image `path` holds, from its first 8 bytes (never more); `None` if it is neither.
fn sniff(path: &Path) -> std::io::Result<Option<Sniffed>> {
    let mut f = vge_volume::open_regular(path)?;
    let mut head = [0u8; 8];
    let mut n = 0;
    while n < head.len() {
        match f.read(&mut head[n..])? {
            0 => break,
            k => n += k,
        }
    }
    Ok(if n == 8 && head == *b"\x89PNG\r\n\x1a\n" {
        Some(Sniffed::Png)
    } else if n >= 3 && matches!(&head[..2], b"PF" | b"Pf") && head[2].is_ascii_whitespace() {
        Some(Sniffed::Pfm)
    } else {
        None
    })
}

/// Whether vge may write an image at `path`: nothing is there, or a regular file that starts
/// like a PNG or PFM (an image vge could have written; its first bytes are read, nothing is
/// decoded). Anything else (a user's file, a folder, a FIFO, a device) is never replaced.
pub fn may_replace(path: &Path) -> bool {
    match std::fs::symlink_metadata(path) {
        Err(e) => e.kind() == std::io::ErrorKind::NotFound,
        Ok(_) => matches!(sniff(path), Ok(Some(_))),
    }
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

/// Refuses a `w` x `h` image of more than `max_pixels` pixels, naming the budget's flag.
fn check_pixels(path: &Path, w: u64, h: u64, max_pixels: u64) -> Result<(), ImageError> {
    if w == 0 || h == 0 {
        return Err(format(
            path,
            format!("the image is {w}x{h}: it has no pixels"),
        ));
    }
    match w.checked_mul(h) {
        Some(n) if n <= max_pixels => Ok(()),
        _ => Err(format(
            path,
            format!(
                "the header says {w}x{h} pixels, more than the limit of {max_pixels} \
                 (raise it with --max-pixels if the image is real)"
            ),
        )),
    }
}

fn read_png(path: &Path, max_pixels: u64) -> Result<Image, ImageError> {
    let f = vge_volume::open_regular(path).map_err(io(path))?;
    // The decoder's own allocation limit, as a second guard behind the pixel check: 16-bit RGBA
    // is 8 bytes a pixel.
    let limits = png::Limits {
        bytes: usize::try_from(max_pixels.saturating_mul(8).saturating_add(1 << 20))
            .unwrap_or(usize::MAX),
    };
    let mut dec = png::Decoder::new_with_limits(BufReader::new(f), limits);
    dec.set_transformations(png::Transformations::EXPAND);
    let mut r = dec.read_info().map_err(|e| format(path, e.to_string()))?;
    let (w, h) = (r.info().width, r.info().height);
    check_pixels(path, w.into(), h.into(), max_pixels)?;
    let (w, h) = (w as usize, h as usize);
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

fn read_pfm(path: &Path, max_pixels: u64) -> Result<Image, ImageError> {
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
    let dim = |t: &str, what: &str| {
        t.parse::<u64>()
            .map_err(|_| format(path, format!("PFM {what} '{t}' is not a whole number")))
    };
    let (w, h) = (dim(&tokens[1], "width")?, dim(&tokens[2], "height")?);
    let scale: f32 = tokens[3]
        .parse()
        .ok()
        .filter(|s: &f32| s.is_finite() && *s != 0.0)
        .ok_or_else(|| {
            format(
                path,
                format!("PFM scale '{}' is not a non-zero number", tokens[3]),
            )
        })?;
    check_pixels(path, w, h, max_pixels)?;
    // Within the pixel budget, which fits in memory, so none of this overflows.
    let need = w * h * ch as u64 * 4;
    let (w, h) = (w as usize, h as usize);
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
    if let Some(i) = rgb.iter().position(|p| p.iter().any(|v| !v.is_finite())) {
        return Err(format(
            path,
            format!(
                "pixel ({}, {}) (from the top left) is not a finite number",
                i % w,
                i / w
            ),
        ));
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
        let d = tempfile_dir("round-trip");
        let im = sample();
        let pfm = d.join("a.pfm");
        im.write_pfm(&pfm).unwrap();
        assert_eq!(Image::read(&pfm, DEFAULT_MAX_PIXELS).unwrap(), im);
        let png = d.join("a.png");
        im.write_png(&png).unwrap();
        let back = Image::read(&png, DEFAULT_MAX_PIXELS).unwrap();
        assert_eq!(back.to_rgb8(), im.to_rgb8());
        let apng = d.join("t.png");
        write_apng(&apng, &[im.clone(), im.clone()], 100).unwrap();
        assert_eq!(
            Image::read(&apng, DEFAULT_MAX_PIXELS).unwrap().to_rgb8(),
            im.to_rgb8()
        );
        std::fs::write(d.join("x.pfm"), b"PF\n100 100\n-1.0\n").unwrap();
        assert!(Image::read(&d.join("x.pfm"), DEFAULT_MAX_PIXELS).is_err());
        let _ = std::fs::remove_dir_all(d);
    }

    #[test]
    fn sizes_are_checked_against_the_budget_before_reading() {
        let d = tempfile_dir("budget");
        let err = |name: &str, bytes: &[u8], max: u64| {
            let p = d.join(name);
            std::fs::write(&p, bytes).unwrap();
            Image::read(&p, max).unwrap_err().to_string()
        };
        // 2^32 x 2^32 x 12 bytes wraps to 0 in 64 bits.
        let e = err(
            "wrap.pfm",
            b"PF\n4294967296 4294967296\n-1.0\n",
            DEFAULT_MAX_PIXELS,
        );
        assert!(
            e.contains("4294967296x4294967296") && e.contains("--max-pixels"),
            "{e}"
        );
        let e = err("neg.pfm", b"PF\n-3 2\n-1.0\n", DEFAULT_MAX_PIXELS);
        assert!(e.contains("width '-3'"), "{e}");
        let e = err("zero.pfm", b"Pf\n0 2\n-1.0\n", DEFAULT_MAX_PIXELS);
        assert!(e.contains("no pixels"), "{e}");
        let e = err("scale.pfm", b"Pf\n1 1\nnan\n\0\0\0\0", DEFAULT_MAX_PIXELS);
        assert!(e.contains("scale 'nan'"), "{e}");
        let mut inf = b"Pf\n2 1\n-1.0\n".to_vec();
        inf.extend(1.0f32.to_le_bytes());
        inf.extend(f32::INFINITY.to_le_bytes());
        let e = err("inf.pfm", &inf, DEFAULT_MAX_PIXELS);
        assert!(e.contains("pixel (1, 0)"), "{e}");
        // A small PNG over a small budget: refused from its header.
        let p = d.join("big.png");
        Image::new(64, 64, [0.5; 3]).write_png(&p).unwrap();
        let e = Image::read(&p, 64 * 63).unwrap_err().to_string();
        assert!(e.contains("64x64") && e.contains("4032"), "{e}");
        assert!(Image::read(&p, 64 * 64).is_ok());
        let _ = std::fs::remove_dir_all(d);
    }

    #[test]
    fn the_pixel_budget_counts_every_frame_held() {
        assert_eq!(
            check_pixel_budget(8192, 8192, 1, DEFAULT_MAX_PIXELS),
            Ok(())
        );
        let e = check_pixel_budget(16384, 16384, 1, DEFAULT_MAX_PIXELS).unwrap_err();
        assert!(
            e.contains("268435456 pixels") && e.contains("4.0 GB"),
            "{e}"
        );
        assert!(check_pixel_budget(512, 512, 257, 512 * 512 * 256).is_err());
        assert!(check_pixel_budget(usize::MAX, usize::MAX, usize::MAX, u64::MAX).is_err());
    }

    #[test]
    fn may_replace_sniffs_and_refuses_what_is_not_an_image() {
        let d = tempfile_dir("sniff");
        assert!(may_replace(&d.join("absent.png")));
        // A header that would not decode still starts like an image vge writes.
        std::fs::write(d.join("huge.pfm"), b"PF\n4294967296 4294967296\n-1.0\n").unwrap();
        assert!(may_replace(&d.join("huge.pfm")));
        std::fs::write(d.join("notes.png"), b"my notes").unwrap();
        assert!(!may_replace(&d.join("notes.png")));
        std::fs::write(d.join("PFizer.pfm"), b"PFizer results").unwrap();
        assert!(!may_replace(&d.join("PFizer.pfm")));
        assert!(!may_replace(&d));
        #[cfg(unix)]
        {
            let fifo = d.join("fifo.png");
            let ok = std::process::Command::new("mkfifo")
                .arg(&fifo)
                .status()
                .is_ok_and(|s| s.success());
            if ok {
                assert!(!may_replace(&fifo));
            }
            std::os::unix::fs::symlink(&d, d.join("dirlink.png")).unwrap();
            assert!(!may_replace(&d.join("dirlink.png")));
        }
        let _ = std::fs::remove_dir_all(d);
    }

    /// A folder of this test's own (tests run in parallel and each removes its folder).
    fn tempfile_dir(test: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("vge-image-test-{}-{test}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }
}
