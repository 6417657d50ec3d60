//! The automatic window of a projection (MIP, MinIP, average): the values shown black and white
//! when the user gives none, chosen from the histogram of the voxels that are not background,
//! as quantiles with given tails (the 0.5 and 99.5 percentiles for an average; a MIP keeps its
//! bright end, a MinIP its dark end: see `Mode::window_tails` in vge-render).

use vge_volume::Histogram;

/// Histogram bins the automatic window is chosen from (a thousandth of the value range): the
/// CLI's and the viewer's.
pub const AUTO_WINDOW_BINS: usize = 1024;

/// The usual share of the foreground voxels left below the window's low end and above its high
/// end.
pub const WINDOW_TAIL: f64 = 0.005;

/// `[lo, hi]` in the volume's units: the `tails[0]` and 1 − `tails[1]` quantiles of the
/// histogram without its lowest bin (the background: air, padding, empty space), linearly
/// interpolated within a bin. When nothing is left (or the quantiles meet), the whole range;
/// when the range is a single value, one unit around it. Always finite with `lo < hi` for a
/// finite histogram.
pub fn auto_window(h: &Histogram, tails: [f64; 2]) -> [f64; 2] {
    let whole = if h.max > h.min {
        [h.min, h.max]
    } else {
        [h.min - 0.5, h.min + 0.5]
    };
    let fg = h.counts.get(1..).unwrap_or(&[]);
    let total: u64 = fg.iter().sum();
    if total == 0 {
        return whole;
    }
    let w = h.bin_width();
    // The value below which a share q of the foreground lies.
    let quantile = |q: f64| {
        let want = q * total as f64;
        let mut below = 0.0;
        for (i, &c) in fg.iter().enumerate() {
            let c = c as f64;
            if below + c >= want && c > 0.0 {
                let f = ((want - below) / c).clamp(0.0, 1.0);
                return h.min + w * (i as f64 + 1.0 + f);
            }
            below += c;
        }
        h.max
    };
    let (lo, hi) = (quantile(tails[0]), quantile(1.0 - tails[1]));
    if lo.is_finite() && hi.is_finite() && lo < hi {
        [lo, hi]
    } else {
        whole
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hist(min: f64, max: f64, counts: Vec<u64>) -> Histogram {
        Histogram { min, max, counts }
    }

    fn auto_window_t(h: &Histogram) -> [f64; 2] {
        auto_window(h, [WINDOW_TAIL; 2])
    }

    #[test]
    fn the_window_leaves_half_a_percent_of_the_foreground_on_each_side() {
        // 0..100 in 100 bins: a big background bin, then 10 voxels in each other bin.
        let mut c = vec![10u64; 100];
        c[0] = 1_000_000;
        let [lo, hi] = auto_window_t(&hist(0.0, 100.0, c));
        // 990 foreground voxels from 1 to 100: 0.5 % of them is 4.95 voxels into bin 1.
        assert!((lo - 1.495).abs() < 1e-9, "{lo}");
        assert!((hi - 99.505).abs() < 1e-9, "{hi}");
    }

    #[test]
    fn degenerate_histograms_give_a_usable_window() {
        // Only background: the whole range.
        assert_eq!(auto_window_t(&hist(-5.0, 5.0, vec![7, 0, 0])), [-5.0, 5.0]);
        // One value.
        assert_eq!(auto_window_t(&hist(3.0, 3.0, vec![9])), [2.5, 3.5]);
        // A single foreground bin: still lo < hi inside it.
        let [lo, hi] = auto_window_t(&hist(0.0, 4.0, vec![1, 0, 50, 0]));
        assert!(2.0 <= lo && lo < hi && hi <= 3.0, "{lo} {hi}");
    }
}
