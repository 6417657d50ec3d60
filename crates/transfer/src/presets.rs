//! Presets: CT presets as point lists in Hounsfield units, an MR default, and data-relative
//! presets (`opaque`, `semi`, `transparent`) placed from the histogram for unlabelled data.

use vge_volume::Histogram;

use crate::{Error, TransferFunction};

/// What a preset needs to know about the volume.
#[derive(Clone, Debug)]
pub struct VolumeStats {
    /// Smallest and largest value (physical units).
    pub range: (f64, f64),
    /// A histogram over the range (256 bins is plenty).
    pub histogram: Histogram,
    /// Physical units, `Some("HU")` for CT in Hounsfield units.
    pub units: Option<String>,
}

impl VolumeStats {
    /// The statistics of `vol`: its range, a 256-bin histogram and its units.
    pub fn of(vol: &vge_volume::Volume) -> VolumeStats {
        VolumeStats {
            range: vol.range(),
            histogram: vol.histogram(256),
            units: vol.meta.units.clone(),
        }
    }
}

/// Every preset name, as `--preset` accepts them.
pub const PRESETS: &[&str] = &[
    "ct-bone",
    "ct-soft-tissue",
    "ct-muscle",
    "ct-lung",
    "mr-default",
    "opaque",
    "semi",
    "soft",
    "transparent",
];

/// The preset a mistyped name most likely meant: one that contains it (`bone` for `ct-bone`),
/// else the closest by edit distance when within a third of the name's length.
fn nearest_preset(name: &str) -> Option<&'static str> {
    if name.len() >= 3
        && let Some(p) = PRESETS.iter().find(|p| p.contains(name))
    {
        return Some(p);
    }
    let (d, p) = PRESETS.iter().map(|p| (edit_distance(name, p), *p)).min()?;
    (d * 3 <= name.len().max(3)).then_some(p)
}

/// Levenshtein distance over bytes (the names are ASCII).
fn edit_distance(a: &str, b: &str) -> usize {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, &ca) in a.iter().enumerate() {
        let mut diag = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let next = (diag + (ca != cb) as usize)
                .min(row[j] + 1)
                .min(row[j + 1] + 1);
            diag = row[j + 1];
            row[j + 1] = next;
        }
    }
    row[b.len()]
}

/// Why preset `name` may not fit data with these statistics, in one line naming the volume's
/// units and range; `None` when it fits. The CT presets are in Hounsfield units; `mr-default`
/// is not for CT.
pub fn preset_mismatch(name: &str, stats: &VolumeStats) -> Option<String> {
    let (lo, hi) = stats.range;
    let units = stats.units.as_deref();
    let what = match units {
        Some(u) => format!("values in {u}, {lo} .. {hi}"),
        None => format!("values without units, {lo} .. {hi}"),
    };
    if name.starts_with("ct-") && units != Some("HU") {
        let hint = if lo >= 0.0 && hi > 1500.0 {
            " (raw CT stored as HU + 1024? read it with --raw-rescale 1,-1024 --units HU)"
        } else {
            ""
        };
        return Some(format!(
            "--preset {name} is in Hounsfield units, but this volume has {what}{hint}"
        ));
    }
    if name == "mr-default" && units == Some("HU") {
        return Some(format!(
            "--preset mr-default is for MRI, but this volume is CT ({what}); try ct-bone or ct-soft-tissue"
        ));
    }
    None
}

fn tf(opacity: &[[f64; 2]], color: &[[f64; 4]]) -> TransferFunction {
    TransferFunction {
        opacity: opacity.to_vec(),
        color: color.to_vec(),
        unit_distance: 1.0,
        gradient_opacity: None,
    }
}

/// Otsu's threshold on the histogram: the value that best separates background from object.
pub fn otsu(h: &Histogram) -> f64 {
    let total: f64 = h.counts.iter().map(|&c| c as f64).sum();
    if total == 0.0 || h.max <= h.min {
        return h.min;
    }
    let sum_all: f64 = h
        .counts
        .iter()
        .enumerate()
        .map(|(i, &c)| i as f64 * c as f64)
        .sum();
    // Where several thresholds separate equally well (an empty gap between the classes), take
    // the middle of them rather than the edge of the background.
    let (mut w0, mut sum0, mut best, mut first, mut last) = (0.0, 0.0, -1.0, 0usize, 0usize);
    for (t, &c) in h.counts.iter().enumerate() {
        w0 += c as f64;
        sum0 += t as f64 * c as f64;
        let w1 = total - w0;
        if w0 == 0.0 || w1 == 0.0 {
            continue;
        }
        let m0 = sum0 / w0;
        let m1 = (sum_all - sum0) / w1;
        let between = w0 * w1 * (m0 - m1) * (m0 - m1);
        if between > best * (1.0 + 1e-12) {
            best = between;
            (first, last) = (t, t);
        } else if between >= best * (1.0 - 1e-12) {
            last = t;
        }
    }
    h.min + ((first + last) as f64 / 2.0 + 1.0) * h.bin_width()
}

/// The value below which `q` (0..1) of the voxels above `from` lie.
fn quantile_above(h: &Histogram, from: f64, q: f64) -> f64 {
    let w = h.bin_width();
    let first = (((from - h.min) / w).floor().max(0.0) as usize).min(h.counts.len() - 1);
    let total: u64 = h.counts[first..].iter().sum();
    let mut acc = 0u64;
    for (i, &c) in h.counts.iter().enumerate().skip(first) {
        acc += c;
        if total > 0 && acc as f64 >= q * total as f64 {
            return h.min + (i + 1) as f64 * w;
        }
    }
    h.max
}

/// The presets in Hounsfield units: fixed tables, the same for every CT.
fn hounsfield(name: &str) -> Option<TransferFunction> {
    let bone = [0.95, 0.9, 0.8];
    Some(match name {
        // Hounsfield units: air -1000, fat -100, water 0, soft tissue 20..80, bone 300..2000.
        "ct-bone" => tf(
            &[
                [-1024.0, 0.0],
                [150.0, 0.0],
                [300.0, 0.4],
                [700.0, 0.85],
                [3071.0, 0.9],
            ],
            &[
                [150.0, 0.75, 0.35, 0.3],
                [400.0, 0.95, 0.85, 0.65],
                [1000.0, 1.0, 1.0, 0.95],
            ],
        ),
        "ct-soft-tissue" => tf(
            &[
                [-1024.0, 0.0],
                [-500.0, 0.0],
                [-150.0, 0.02],
                [40.0, 0.05],
                [150.0, 0.1],
                [300.0, 0.5],
                [1000.0, 0.8],
                [3071.0, 0.8],
            ],
            &[
                [-500.0, 0.55, 0.35, 0.25],
                [-100.0, 0.9, 0.75, 0.55],
                [40.0, 0.85, 0.4, 0.35],
                [300.0, bone[0], bone[1], bone[2]],
                [1000.0, 1.0, 1.0, 1.0],
            ],
        ),
        "ct-muscle" => tf(
            &[
                [-1024.0, 0.0],
                [-50.0, 0.0],
                [40.0, 0.15],
                [100.0, 0.3],
                [300.0, 0.6],
                [3071.0, 0.8],
            ],
            &[
                [0.0, 0.6, 0.15, 0.1],
                [100.0, 0.85, 0.3, 0.25],
                [300.0, bone[0], bone[1], bone[2]],
            ],
        ),
        "ct-lung" => tf(
            &[
                [-1024.0, 0.0],
                [-950.0, 0.0],
                [-850.0, 0.03],
                [-600.0, 0.08],
                [-450.0, 0.0],
                [3071.0, 0.0],
            ],
            &[
                [-950.0, 0.55, 0.65, 0.9],
                [-700.0, 0.9, 0.6, 0.6],
                [-450.0, 1.0, 0.85, 0.8],
            ],
        ),
        _ => return None,
    })
}

/// The preset called `name` for a volume with `stats`.
pub fn preset(name: &str, stats: &VolumeStats) -> Result<TransferFunction, Error> {
    // Any case: `CT-Bone` is `ct-bone`.
    let lower = name.to_ascii_lowercase();
    let name = lower.as_str();
    if let Some(tf) = hounsfield(name) {
        return Ok(tf);
    }
    let (lo, hi) = stats.range;
    let span = (hi - lo).max(1e-9);
    Ok(match name {
        "mr-default" => {
            let bg = otsu(&stats.histogram);
            tf(
                &[
                    [lo, 0.0],
                    [bg, 0.0],
                    [bg + 0.2 * (hi - bg), 0.05],
                    [bg + 0.5 * (hi - bg), 0.15],
                    [hi, 0.3],
                ],
                &[
                    [bg, 0.6, 0.35, 0.3],
                    [bg + 0.4 * (hi - bg), 0.9, 0.75, 0.65],
                    [hi, 1.0, 1.0, 1.0],
                ],
            )
        }
        "opaque" => {
            // Near-binary: opaque above the upper part of the object's values.
            let bg = otsu(&stats.histogram);
            let t = quantile_above(&stats.histogram, bg, 0.5).clamp(lo, hi);
            let w = 0.02 * span;
            tf(
                &[
                    [lo, 0.0],
                    [t, 0.0],
                    [(t + w).min(hi.max(t + w)), 1.0],
                    [hi.max(t + w), 1.0],
                ],
                &[[lo, 0.85, 0.8, 0.75], [hi, 1.0, 1.0, 1.0]],
            )
        }
        "semi" => {
            let bg = otsu(&stats.histogram);
            let mid = quantile_above(&stats.histogram, bg, 0.5).max(bg);
            tf(
                &[[lo, 0.0], [bg, 0.0], [mid, 0.03], [hi, 0.3]],
                &[
                    [bg, 0.3, 0.4, 0.8],
                    [mid, 0.6, 0.7, 0.9],
                    [0.5 * (mid + hi), 0.95, 0.85, 0.6],
                    [hi, 1.0, 1.0, 1.0],
                ],
            )
        }
        "soft" => {
            // Semi-opaque and warm: the object's middle values faint, its upper tenth nearly
            // opaque, so that a first picture shows surfaces with depth (semi's fog is for
            // looking inside).
            let bg = otsu(&stats.histogram);
            let mid = quantile_above(&stats.histogram, bg, 0.5).max(bg);
            let top = quantile_above(&stats.histogram, bg, 0.9).max(mid);
            tf(
                &[[lo, 0.0], [bg, 0.0], [mid, 0.12], [top, 0.5], [hi, 0.8]],
                &[
                    [bg, 0.65, 0.5, 0.4],
                    [mid, 0.9, 0.75, 0.6],
                    [top, 1.0, 0.92, 0.82],
                    [hi, 1.0, 1.0, 1.0],
                ],
            )
        }
        "transparent" => {
            let bg = otsu(&stats.histogram);
            tf(
                &[[lo, 0.0], [bg, 0.0], [hi, 0.05]],
                &[[bg, 0.5, 0.6, 0.9], [hi, 1.0, 1.0, 1.0]],
            )
        }
        _ => {
            let known = match nearest_preset(name) {
                Some(n) => format!("did you mean {n}? known: {}", PRESETS.join(", ")),
                None => format!("known: {}", PRESETS.join(", ")),
            };
            return Err(Error::UnknownPreset {
                name: name.to_string(),
                known,
            });
        }
    })
}

/// The transfer function used when none is given: `ct-bone` for CT in Hounsfield units,
/// otherwise `soft` placed from the histogram (surfaces with depth: `semi` is a murky first
/// picture of most scans).
pub fn auto(stats: &VolumeStats) -> TransferFunction {
    preset(auto_name(stats), stats).expect("built-in preset")
}

/// The name of the preset [`auto`] takes for data with these statistics.
pub fn auto_name(stats: &VolumeStats) -> &'static str {
    if stats.units.as_deref() == Some("HU") {
        "ct-bone"
    } else {
        "soft"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn preset_names_take_any_case_and_typos_get_a_suggestion() {
        let s = stats();
        assert_eq!(
            preset("CT-Bone", &s).unwrap(),
            preset("ct-bone", &s).unwrap()
        );
        let msg = |n: &str| preset(n, &s).unwrap_err().to_string();
        assert!(
            msg("bone").contains("did you mean ct-bone?"),
            "{}",
            msg("bone")
        );
        assert!(
            msg("semii").contains("did you mean semi?"),
            "{}",
            msg("semii")
        );
        assert!(msg("ct-lugn").contains("did you mean ct-lung?"));
        assert!(
            !msg("xyzzy-plugh").contains("did you mean"),
            "{}",
            msg("xyzzy-plugh")
        );
        assert!(msg("xyzzy-plugh").contains("known: ct-bone"));
    }

    fn stats() -> VolumeStats {
        // A background peak at 0..20 and an object around 150.
        let mut counts = vec![0u64; 256];
        for c in counts.iter_mut().take(20) {
            *c = 10_000;
        }
        for c in counts.iter_mut().skip(140).take(20) {
            *c = 1_000;
        }
        VolumeStats {
            range: (0.0, 255.0),
            histogram: Histogram {
                min: 0.0,
                max: 255.0,
                counts,
            },
            units: None,
        }
    }

    #[test]
    fn every_preset_is_valid() {
        for p in PRESETS {
            preset(p, &stats()).unwrap().validate(p).unwrap();
        }
        assert!(
            preset("ct-nope", &stats())
                .unwrap_err()
                .to_string()
                .contains("ct-bone")
        );
    }

    #[test]
    fn data_relative_presets_hide_the_background() {
        let s = stats();
        let t = otsu(&s.histogram);
        assert!(t > 20.0 && t < 140.0, "otsu {t}");
        for p in ["opaque", "semi", "transparent"] {
            let tf = preset(p, &s).unwrap();
            assert_eq!(tf.opacity_at(10.0), 0.0, "{p}");
            assert!(tf.opacity_at(250.0) > 0.0, "{p}");
        }
        assert!(preset("transparent", &s).unwrap().opacity_at(255.0) <= 0.05);
    }
}
