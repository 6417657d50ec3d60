//! Image error metrics: how far an image is from a reference.
//!
//! Object pixels are those where either image differs from the background colour by more than
//! half an 8-bit step in some channel: background pixels that both images agree on carry no
//! information about the object and would dilute the relative error.
//!
//! * `e_rel` (%) = Σ|a − b| / Σ|b − background| over object pixels and channels (the paper-style
//!   relative image error; b is the reference).
//! * `nrmse` = root mean square of a − b over object pixels and channels, on the 0..1 scale.
//! * `psnr` (dB) over the whole image and all channels, peak 1.
//! * `ssim`: Wang et al. 2004 on Rec. 709 luminance, Gaussian 11x11 window with σ = 1.5,
//!   K1 = 0.01, K2 = 0.03, L = 1, averaged over the positions where the window fits.
//! * `max_diff` and `p99_diff`: the largest and 99th-percentile per-pixel difference (largest
//!   channel) over object pixels, in 8-bit steps.

use crate::image::Image;

/// The metrics of an image against a reference.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Metrics {
    /// Relative error over object pixels, in percent.
    pub e_rel: f64,
    /// Root mean square error over object pixels (0..1 scale).
    pub nrmse: f64,
    /// Peak signal-to-noise ratio over the whole image, dB (infinite when identical).
    pub psnr: f64,
    /// Mean structural similarity of the luminance.
    pub ssim: f64,
    /// Largest per-pixel difference, 8-bit steps.
    pub max_diff: f64,
    /// 99th percentile of the per-pixel difference over object pixels, 8-bit steps.
    pub p99_diff: f64,
    /// Number of object pixels.
    pub object_pixels: usize,
}

/// Errors comparing images.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("images differ in size: {0}x{1} against {2}x{3}")]
pub struct SizeMismatch(pub usize, pub usize, pub usize, pub usize);

const HALF_STEP: f32 = 0.5 / 255.0;

fn object_mask(a: &Image, b: &Image, bg: [f32; 3]) -> Vec<bool> {
    a.rgb
        .iter()
        .zip(&b.rgb)
        .map(|(p, q)| {
            (0..3).any(|c| (p[c] - bg[c]).abs() > HALF_STEP || (q[c] - bg[c]).abs() > HALF_STEP)
        })
        .collect()
}

/// Compares `a` against the reference `b` rendered over `background`.
pub fn compare(a: &Image, b: &Image, background: [f32; 3]) -> Result<Metrics, SizeMismatch> {
    if a.width != b.width || a.height != b.height {
        return Err(SizeMismatch(a.width, a.height, b.width, b.height));
    }
    let mask = object_mask(a, b, background);
    let (mut num, mut den, mut sq, mut n) = (0.0f64, 0.0f64, 0.0f64, 0usize);
    let mut diffs = Vec::new();
    let mut mse_all = 0.0f64;
    for ((p, q), &m) in a.rgb.iter().zip(&b.rgb).zip(&mask) {
        let mut dmax = 0.0f32;
        for c in 0..3 {
            let d = (p[c] - q[c]) as f64;
            mse_all += d * d;
            if m {
                num += d.abs();
                den += (q[c] - background[c]).abs() as f64;
                sq += d * d;
                dmax = dmax.max(d.abs() as f32);
            }
        }
        if m {
            n += 1;
            diffs.push(dmax);
        }
    }
    diffs.sort_by(f32::total_cmp);
    let pct = |q: f64| {
        if diffs.is_empty() {
            0.0
        } else {
            diffs[((diffs.len() - 1) as f64 * q).round() as usize] as f64 * 255.0
        }
    };
    let total = (a.rgb.len() * 3).max(1) as f64;
    let mse = mse_all / total;
    Ok(Metrics {
        e_rel: if den > 0.0 {
            100.0 * num / den
        } else if num > 0.0 {
            f64::INFINITY
        } else {
            0.0
        },
        nrmse: if n > 0 {
            (sq / (3 * n) as f64).sqrt()
        } else {
            0.0
        },
        psnr: if mse > 0.0 {
            10.0 * (1.0 / mse).log10()
        } else {
            f64::INFINITY
        },
        ssim: ssim(&a.luminance(), &b.luminance(), a.width, a.height),
        max_diff: pct(1.0),
        p99_diff: pct(0.99),
        object_pixels: n,
    })
}

/// E_rel (%) of `a` against the reference `b` (over `background`) when the two are a sample
/// of a larger frame's pixels, with the estimate's standard error (%): the ratio estimator
/// R = Σd / Σo of the pixels' differences d = Σ|a − b| and reference signals o = Σ|b − background|
/// (object pixels as [`compare`] takes them, every other pixel 0 and 0), whose standard error
/// is sqrt(Σ(d − R o)² / (n (n − 1))) / ō (Cochran, *Sampling Techniques*, 6.9). `(0, 0)`
/// when no pixel differs; infinite when only `a` has an object.
pub fn e_rel_estimate(
    a: &Image,
    b: &Image,
    background: [f32; 3],
) -> Result<(f64, f64), SizeMismatch> {
    if a.width != b.width || a.height != b.height {
        return Err(SizeMismatch(a.width, a.height, b.width, b.height));
    }
    let mask = object_mask(a, b, background);
    let pixel = |p: &[f32; 3], q: &[f32; 3]| {
        let mut d = 0.0f64;
        let mut o = 0.0f64;
        for c in 0..3 {
            d += (p[c] - q[c]).abs() as f64;
            o += (q[c] - background[c]).abs() as f64;
        }
        (d, o)
    };
    let pairs: Vec<(f64, f64)> = a
        .rgb
        .iter()
        .zip(&b.rgb)
        .zip(&mask)
        .map(|((p, q), &m)| if m { pixel(p, q) } else { (0.0, 0.0) })
        .collect();
    let (num, den) = pairs
        .iter()
        .fold((0.0, 0.0), |(n, d), (x, y)| (n + x, d + y));
    if num == 0.0 {
        return Ok((0.0, 0.0));
    }
    if den == 0.0 {
        return Ok((f64::INFINITY, f64::INFINITY));
    }
    let n = pairs.len() as f64;
    let r = num / den;
    let ss: f64 = pairs.iter().map(|(d, o)| (d - r * o).powi(2)).sum();
    let se = if n > 1.0 {
        (ss / (n * (n - 1.0))).sqrt() / (den / n)
    } else {
        f64::INFINITY
    };
    Ok((100.0 * r, 100.0 * se))
}

/// The standard SSIM (Wang et al. 2004) of two images of `w` x `h` values in 0..1.
pub fn ssim(x: &[f32], y: &[f32], w: usize, h: usize) -> f64 {
    const R: usize = 5; // 11x11
    if w < 2 * R + 1 || h < 2 * R + 1 {
        // Too small for the window: fall back to one global window.
        return ssim_stats(x, y, &vec![1.0 / x.len().max(1) as f64; x.len()]);
    }
    let g: Vec<f64> = {
        let k: Vec<f64> = (0..=2 * R)
            .map(|i| (-((i as f64 - R as f64).powi(2)) / (2.0 * 1.5 * 1.5)).exp())
            .collect();
        let s: f64 = k.iter().sum();
        k.into_iter().map(|v| v / s).collect()
    };
    // Separable Gaussian filtering of x, y, x², y², xy ("valid" region only).
    let blur = |f: &dyn Fn(usize) -> f64| -> Vec<f64> {
        let (vw, vh) = (w - 2 * R, h - 2 * R);
        let mut rows = vec![0.0; vw * h];
        for yy in 0..h {
            for xx in 0..vw {
                let mut s = 0.0;
                for (i, gi) in g.iter().enumerate() {
                    s += gi * f(yy * w + xx + i);
                }
                rows[yy * vw + xx] = s;
            }
        }
        let mut out = vec![0.0; vw * vh];
        for yy in 0..vh {
            for xx in 0..vw {
                let mut s = 0.0;
                for (i, gi) in g.iter().enumerate() {
                    s += gi * rows[(yy + i) * vw + xx];
                }
                out[yy * vw + xx] = s;
            }
        }
        out
    };
    let mx = blur(&|i| x[i] as f64);
    let my = blur(&|i| y[i] as f64);
    let mxx = blur(&|i| (x[i] as f64).powi(2));
    let myy = blur(&|i| (y[i] as f64).powi(2));
    let mxy = blur(&|i| x[i] as f64 * y[i] as f64);
    let (c1, c2) = ((0.01f64).powi(2), (0.03f64).powi(2));
    let n = mx.len();
    let total: f64 = (0..n)
        .map(|i| {
            let (ux, uy) = (mx[i], my[i]);
            let (vx, vy, cxy) = (mxx[i] - ux * ux, myy[i] - uy * uy, mxy[i] - ux * uy);
            ((2.0 * ux * uy + c1) * (2.0 * cxy + c2)) / ((ux * ux + uy * uy + c1) * (vx + vy + c2))
        })
        .sum();
    total / n as f64
}

fn ssim_stats(x: &[f32], y: &[f32], wts: &[f64]) -> f64 {
    let (mut ux, mut uy) = (0.0, 0.0);
    for i in 0..x.len() {
        ux += wts[i] * x[i] as f64;
        uy += wts[i] * y[i] as f64;
    }
    let (mut vx, mut vy, mut cxy) = (0.0, 0.0, 0.0);
    for i in 0..x.len() {
        let (dx, dy) = (x[i] as f64 - ux, y[i] as f64 - uy);
        vx += wts[i] * dx * dx;
        vy += wts[i] * dy * dy;
        cxy += wts[i] * dx * dy;
    }
    let (c1, c2) = ((0.01f64).powi(2), (0.03f64).powi(2));
    ((2.0 * ux * uy + c1) * (2.0 * cxy + c2)) / ((ux * ux + uy * uy + c1) * (vx + vy + c2))
}

/// A heatmap of the per-pixel difference (largest channel): black for none, through blue, red and
/// yellow to white at `scale` (8-bit steps; `None` uses the largest difference).
pub fn heatmap(a: &Image, b: &Image, scale: Option<f64>) -> Result<Image, SizeMismatch> {
    if a.width != b.width || a.height != b.height {
        return Err(SizeMismatch(a.width, a.height, b.width, b.height));
    }
    let d: Vec<f32> = a
        .rgb
        .iter()
        .zip(&b.rgb)
        .map(|(p, q)| (0..3).map(|c| (p[c] - q[c]).abs()).fold(0.0, f32::max) * 255.0)
        .collect();
    let top = scale
        .unwrap_or_else(|| d.iter().cloned().fold(0.0, f32::max) as f64)
        .max(1e-9) as f32;
    let stops: [[f32; 3]; 5] = [
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [1.0, 1.0, 1.0],
    ];
    let rgb = d
        .iter()
        .map(|&v| {
            let t = (v / top).clamp(0.0, 1.0) * 4.0;
            let i = (t as usize).min(3);
            let f = t - i as f32;
            [0, 1, 2].map(|c| stops[i][c] + (stops[i + 1][c] - stops[i][c]) * f)
        })
        .collect();
    Ok(Image {
        width: a.width,
        height: a.height,
        rgb,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn img(w: usize, h: usize, f: impl Fn(usize, usize) -> f32) -> Image {
        let mut im = Image::new(w, h, [0.0; 3]);
        for y in 0..h {
            for x in 0..w {
                let v = f(x, y);
                im.rgb[y * w + x] = [v, v, v];
            }
        }
        im
    }

    #[test]
    fn identical_images() {
        let a = img(32, 32, |x, y| ((x * y) % 7) as f32 / 7.0);
        let m = compare(&a, &a, [0.0; 3]).unwrap();
        assert_eq!(m.e_rel, 0.0);
        assert_eq!(m.psnr, f64::INFINITY);
        assert!((m.ssim - 1.0).abs() < 1e-12);
        assert_eq!(m.max_diff, 0.0);
    }

    #[test]
    fn relative_error_counts_object_pixels_only() {
        // Reference: a 10x10 square of 0.5 in a black 40x40 image; test: 0.55 there.
        let b = img(40, 40, |x, y| if x < 10 && y < 10 { 0.5 } else { 0.0 });
        let a = img(40, 40, |x, y| if x < 10 && y < 10 { 0.55 } else { 0.0 });
        let m = compare(&a, &b, [0.0; 3]).unwrap();
        assert!((m.e_rel - 10.0).abs() < 1e-4, "{}", m.e_rel);
        assert_eq!(m.object_pixels, 100);
        assert!((m.max_diff - 0.05 * 255.0).abs() < 1e-3);
        assert!((m.nrmse - 0.05).abs() < 1e-6);
        assert!(compare(&a, &img(4, 4, |_, _| 0.0), [0.0; 3]).is_err());
    }

    #[test]
    fn ssim_drops_with_noise_and_matches_a_known_value() {
        let a = img(64, 64, |x, y| (((x / 8) + (y / 8)) % 2) as f32);
        let b = img(64, 64, |x, y| (((x / 8) + (y / 8)) % 2) as f32 * 0.5 + 0.25);
        let s = ssim(&a.luminance(), &b.luminance(), 64, 64);
        assert!(s < 0.99 && s > 0.0, "{s}");
        // Constant images: SSIM depends on the means only.
        let c = img(16, 16, |_, _| 0.5);
        let d = img(16, 16, |_, _| 0.25);
        let want = (2.0 * 0.5 * 0.25 + 1e-4) / (0.25 + 0.0625 + 1e-4);
        assert!((ssim(&c.luminance(), &d.luminance(), 16, 16) - want).abs() < 1e-6);
    }

    #[test]
    fn the_estimate_of_a_whole_frame_is_its_e_rel() {
        let bg = [0.0; 3];
        let mut b = Image::new(20, 10, bg);
        let mut a = Image::new(20, 10, bg);
        for (i, (p, q)) in a.rgb.iter_mut().zip(b.rgb.iter_mut()).enumerate() {
            let v = (i % 7) as f32 / 10.0;
            *q = [v, v * 0.5, 0.2];
            *p = [v * 1.1, v * 0.5, 0.2 + (i % 3) as f32 * 0.01];
        }
        let m = compare(&a, &b, bg).unwrap();
        let (e, se) = e_rel_estimate(&a, &b, bg).unwrap();
        assert!((e - m.e_rel).abs() < 1e-9, "{e} against {}", m.e_rel);
        assert!(se > 0.0 && se < e, "{se}");
        assert_eq!(e_rel_estimate(&b, &b, bg).unwrap(), (0.0, 0.0));
        let empty = Image::new(20, 10, bg);
        assert!(e_rel_estimate(&b, &empty, bg).unwrap().0.is_infinite());
    }
}
