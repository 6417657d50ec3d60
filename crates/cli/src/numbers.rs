//! How reports state numbers: the median of repeated timings, a value to a few significant
//! digits.

/// Median of a non-empty list.
pub(crate) fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n % 2 == 1 {
        s[n / 2]
    } else {
        (s[n / 2 - 1] + s[n / 2]) / 2.0
    }
}

/// `v` to at most `sig` significant digits (and at most 12 decimals), without trailing zeros;
/// magnitudes below 1e-9 are 0.
pub(crate) fn significant(v: f64, sig: i32) -> String {
    if !v.is_finite() {
        return v.to_string();
    }
    if v.abs() < 1e-9 {
        return "0".into();
    }
    let digits = (sig - 1 - v.abs().log10().floor() as i32).clamp(0, 12) as usize;
    let s = format!("{v:.digits$}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    };
    if s == "-0" { "0".into() } else { s }
}
