//! Where the slices of a series are: sorted by ImagePositionPatient projected on the slice normal,
//! the gaps between them, duplicates, and the warning for irregular gaps. Pure logic over
//! positions, so the invariants (order follows the normal, not the input; a missing slice is an
//! irregular gap, rounding noise is not) are tested here without files.

use std::fmt::Write as _;

/// Positions closer than this along the normal (mm) are duplicates.
const DUPLICATE_MM: f64 = 1e-3;

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

pub(super) fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The slice normal: row direction x column direction.
pub(super) fn normal(iop: &[f64; 6]) -> [f64; 3] {
    cross([iop[0], iop[1], iop[2]], [iop[3], iop[4], iop[5]])
}

/// Indices of `positions` sorted by their projection on `normal` (ties keep input order), and
/// the sorted projections.
pub(super) fn sort_by_projection(
    positions: &[[f64; 3]],
    normal: [f64; 3],
) -> (Vec<usize>, Vec<f64>) {
    let d: Vec<f64> = positions.iter().map(|p| dot(*p, normal)).collect();
    let mut order: Vec<usize> = (0..positions.len()).collect();
    order.sort_by(|&a, &b| d[a].total_cmp(&d[b]));
    let sorted = order.iter().map(|&i| d[i]).collect();
    (order, sorted)
}

/// The first pair of (sorted) projections that coincide, as indices into the sorted list.
pub(super) fn duplicate(sorted: &[f64]) -> Option<(usize, usize)> {
    sorted
        .windows(2)
        .position(|w| (w[1] - w[0]).abs() < DUPLICATE_MM)
        .map(|i| (i, i + 1))
}

/// Gaps between sorted slice projections and how regular they are.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct SliceSpacing {
    /// The median gap: the spacing used.
    pub(super) median: f64,
    pub(super) gaps: Vec<f64>,
    /// Indices of gaps that differ from the median by more than max(1 %, 0.01 mm).
    pub(super) irregular: Vec<usize>,
}

/// The gaps between sorted projections, their median and which ones are irregular.
pub(super) fn slice_spacing(sorted: &[f64]) -> SliceSpacing {
    let gaps: Vec<f64> = sorted.windows(2).map(|w| w[1] - w[0]).collect();
    let mut s = gaps.clone();
    s.sort_by(f64::total_cmp);
    let m = s.len();
    let median = if m == 0 {
        0.0
    } else if m % 2 == 1 {
        s[m / 2]
    } else {
        (s[m / 2 - 1] + s[m / 2]) / 2.0
    };
    // (1e-9: rounding of the subtraction must not tip a gap over the limit.)
    let tol = (0.01 * median).max(0.01) + 1e-9;
    let irregular = gaps
        .iter()
        .enumerate()
        .filter(|(_, g)| (*g - median).abs() > tol)
        .map(|(i, _)| i)
        .collect();
    SliceSpacing {
        median,
        gaps,
        irregular,
    }
}

/// The warning for irregular gaps: which gaps, where, and what spacing was used.
pub(super) fn irregular_warning(sorted: &[f64], s: &SliceSpacing) -> String {
    let mut w = format!(
        "irregular slice spacing: {} of the {} gaps between slice positions along the slice normal \
         differ from the median gap of {:.3} mm:",
        s.irregular.len(),
        s.gaps.len(),
        s.median
    );
    for &i in s.irregular.iter().take(8) {
        let _ = write!(
            w,
            " {:.3} mm between slices {} and {} (at {:.2} and {:.2} mm);",
            s.gaps[i],
            i,
            i + 1,
            sorted[i],
            sorted[i + 1]
        );
    }
    if s.irregular.len() > 8 {
        let _ = write!(w, " and {} more;", s.irregular.len() - 8);
    }
    if sorted.len() <= 16 {
        let list: Vec<String> = sorted.iter().map(|d| format!("{d:.2}")).collect();
        let _ = write!(w, " positions {} mm;", list.join(", "));
    }
    let _ = write!(
        w,
        " the volume uses a uniform spacing of {:.3} mm (the median), so distances across the \
         irregular gaps are wrong",
        s.median
    );
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sorts_by_projected_position_not_input_order() {
        // Axial: z decides, whatever the x/y jitter.
        let pos = [[0.0, 0.0, 4.0], [5.0, 1.0, -2.0], [0.0, 0.0, 1.0]];
        let (order, sorted) = sort_by_projection(&pos, [0.0, 0.0, 1.0]);
        assert_eq!(order, [1, 2, 0]);
        assert_eq!(sorted, [-2.0, 1.0, 4.0]);
        // Oblique: rows along x, columns along (0, cos, -sin) -> normal (0, sin, cos).
        let a = 30f64.to_radians();
        let iop = [1.0, 0.0, 0.0, 0.0, a.cos(), -a.sin()];
        let n = normal(&iop);
        assert!((n[1] - a.sin()).abs() < 1e-12 && (n[2] - a.cos()).abs() < 1e-12);
        let at = |t: f64| [3.0, t * n[1], t * n[2]];
        let pos = [at(2.5), at(-1.0), at(0.0), at(7.0)];
        let (order, sorted) = sort_by_projection(&pos, n);
        assert_eq!(order, [1, 2, 0, 3]);
        assert!((sorted[3] - 7.0).abs() < 1e-9);
        // Reversed normal reverses the order.
        let (order, _) = sort_by_projection(&pos, [-n[0], -n[1], -n[2]]);
        assert_eq!(order, [3, 0, 2, 1]);
    }

    #[test]
    fn irregular_spacing_is_detected_and_named() {
        let sorted = [-99.48, 103.02, 104.27, 105.52];
        let s = slice_spacing(&sorted);
        assert!((s.median - 1.25).abs() < 1e-9);
        assert_eq!(s.irregular, [0]);
        let w = irregular_warning(&sorted, &s);
        assert!(w.contains("202.500 mm"), "{w}");
        assert!(w.contains("-99.48") && w.contains("103.02"), "{w}");
        assert!(w.contains("uniform spacing of 1.250 mm"), "{w}");
        // Rounding noise far below 1 % is regular; a missing slice is not.
        let noisy = [0.0, 2.0004, 3.9998, 6.0003, 8.0];
        assert!(slice_spacing(&noisy).irregular.is_empty());
        let missing = [0.0, 2.0, 4.0, 8.0, 10.0];
        assert_eq!(slice_spacing(&missing).irregular, [2]);
        // 0.01 mm absolute tolerance for thin slices written with 2 decimals.
        let thin = [0.0, 0.5, 1.01, 1.5];
        assert!(slice_spacing(&thin).irregular.is_empty());
        assert_eq!(duplicate(&[0.0, 1.0, 1.0, 2.0]), Some((1, 2)));
        assert_eq!(duplicate(&[0.0, 1.0, 2.0]), None);
    }
}
