//! A projection's automatic window ([`crate::Window::Auto`]): the quantiles of the frame's own
//! projected values, as ImageJ's auto-contrast takes them from a projection's histogram. The
//! voxels' histogram does not do for a projection: nearly every ray of a MIP through a head
//! crosses the skull, so its projected values sit at the top of the voxels' range.

use crate::settings::PROJECTED_TAIL;

/// The narrowest automatic window, as a share of the volume's value range: narrower, a
/// projection of nearly one value (a head's MinIP is the air around it) would show its noise at
/// full contrast.
pub const MIN_WINDOW_SHARE: f64 = 0.05;

/// `[lo, hi]`: the [`PROJECTED_TAIL`] and 1 − [`PROJECTED_TAIL`] quantiles of `values` (each
/// between its two order statistics, linearly), reordering `values`; at least
/// [`MIN_WINDOW_SHARE`] of `range` wide (one unit when `range` is a single value), widened
/// towards the middle of `range` from its end nearer the values. `None` without a value; NaNs
/// and infinities are not values.
pub(crate) fn quantile_window(values: &mut Vec<f64>, range: (f64, f64)) -> Option<[f64; 2]> {
    values.retain(|v| v.is_finite());
    if values.is_empty() {
        return None;
    }
    let (lo, hi) = (
        quantile(values, PROJECTED_TAIL),
        quantile(values, 1.0 - PROJECTED_TAIL),
    );
    let span = range.1 - range.0;
    let least = if span.is_finite() && span > 0.0 {
        span * MIN_WINDOW_SHARE
    } else {
        1.0
    };
    if hi - lo >= least {
        return Some([lo, hi]);
    }
    let middle = range.0 + span / 2.0;
    Some(if (lo + hi) / 2.0 <= middle {
        [lo, lo + least]
    } else {
        [hi - least, hi]
    })
}

/// The `q` quantile of the non-empty, finite `values` (reordered): at rank `q (n - 1)`, linear
/// between the order statistics either side.
fn quantile(values: &mut [f64], q: f64) -> f64 {
    let rank = q.clamp(0.0, 1.0) * (values.len() - 1) as f64;
    let i = rank.floor() as usize;
    let (_, &mut a, above) = values.select_nth_unstable_by(i, f64::total_cmp);
    let f = rank - i as f64;
    match above.iter().copied().min_by(f64::total_cmp) {
        Some(b) if f > 0.0 => a + (b - a) * f,
        _ => a,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RANGE: (f64, f64) = (0.0, 1000.0);

    #[test]
    fn the_window_leaves_half_a_percent_on_each_side() {
        // 0, 1, ..., 1000: the 0.5 and 99.5 percentiles are 5 and 995.
        let mut v: Vec<f64> = (0..=1000).rev().map(f64::from).collect();
        assert_eq!(quantile_window(&mut v, RANGE), Some([5.0, 995.0]));
        // Between order statistics, linearly: 0..=100 has its 0.5 percentile at 0.5.
        let mut v: Vec<f64> = (0..=100).map(f64::from).collect();
        let [lo, hi] = quantile_window(&mut v, RANGE).unwrap();
        assert!(
            (lo - 0.5).abs() < 1e-12 && (hi - 99.5).abs() < 1e-12,
            "{lo} {hi}"
        );
    }

    #[test]
    fn a_window_of_nearly_one_value_is_widened_towards_the_middle() {
        // Values at the low end (a MinIP of air) keep their low end; at the top, their top.
        let mut low: Vec<f64> = (0..100).map(|i| f64::from(i) / 10.0).collect();
        let [lo, hi] = quantile_window(&mut low, RANGE).unwrap();
        assert!(
            (lo - 0.0495).abs() < 1e-9 && (hi - 50.0495).abs() < 1e-9,
            "{lo} {hi}"
        );
        let mut high: Vec<f64> = (0..100).map(|i| 990.0 + f64::from(i) / 10.0).collect();
        let [lo, hi] = quantile_window(&mut high, RANGE).unwrap();
        assert!((hi - lo - 50.0).abs() < 1e-9 && hi > 999.0, "{lo} {hi}");
        // A single value: one unit of a single-valued range, or the share of the range.
        assert_eq!(
            quantile_window(&mut vec![3.0; 7], (3.0, 3.0)),
            Some([3.0, 4.0])
        );
        assert_eq!(quantile_window(&mut vec![3.0; 7], RANGE), Some([3.0, 53.0]));
    }

    #[test]
    fn degenerate_values_give_a_usable_window_or_none() {
        assert_eq!(quantile_window(&mut vec![], RANGE), None);
        assert_eq!(quantile_window(&mut vec![f64::NAN], RANGE), None);
        assert_eq!(
            quantile_window(&mut vec![3.0, f64::NAN, f64::INFINITY], RANGE),
            Some([3.0, 53.0])
        );
        // A single outlier in a thousand values stays outside the window.
        let mut v: Vec<f64> = (0..999).map(|i| 400.0 + f64::from(i) / 10.0).collect();
        v.push(1e9);
        let [lo, hi] = quantile_window(&mut v, RANGE).unwrap();
        assert!(lo > 400.0 && hi < 500.0, "{lo} {hi}");
    }
}
