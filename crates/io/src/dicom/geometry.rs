//! Where the slices of a series go: one orientation and one pixel spacing for all, sorted by
//! ImagePositionPatient projected on the slice normal (else by InstanceNumber), the gaps between
//! them, duplicates, and the warnings for irregular gaps and sheared stacks. The pure logic over
//! positions comes first, so its invariants (order follows the normal, not the input; a missing
//! slice is an irregular gap, rounding noise is not) are tested here without files.

use std::fmt::Write as _;

use dicom_dictionary_std::tags;

use super::attributes::element;
use super::series::Stack;
use super::short;
use crate::error::{Error, ErrorKind, Result};

/// Tolerance on orientation cosines and pixel spacing when comparing slices.
const GEOMETRY_TOLERANCE: f64 = 1e-4;
/// Positions closer than this along the normal (mm) are duplicates.
const DUPLICATE_MM: f64 = 1e-3;

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The slice normal: row direction x column direction.
pub(super) fn normal(iop: &[f64; 6]) -> [f64; 3] {
    cross([iop[0], iop[1], iop[2]], [iop[3], iop[4], iop[5]])
}

/// Indices of `positions` sorted by their projection on `normal` (ties keep input order), and
/// the sorted projections.
fn sort_by_projection(positions: &[[f64; 3]], normal: [f64; 3]) -> (Vec<usize>, Vec<f64>) {
    let d: Vec<f64> = positions.iter().map(|p| dot(*p, normal)).collect();
    let mut order: Vec<usize> = (0..positions.len()).collect();
    order.sort_by(|&a, &b| d[a].total_cmp(&d[b]));
    let sorted = order.iter().map(|&i| d[i]).collect();
    (order, sorted)
}

/// The first pair of (sorted) projections that coincide, as indices into the sorted list.
fn duplicate(sorted: &[f64]) -> Option<(usize, usize)> {
    sorted
        .windows(2)
        .position(|w| (w[1] - w[0]).abs() < DUPLICATE_MM)
        .map(|i| (i, i + 1))
}

/// Gaps between sorted slice projections and how regular they are.
#[derive(Clone, Debug, PartialEq)]
struct SliceSpacing {
    /// The median gap: the spacing used.
    median: f64,
    gaps: Vec<f64>,
    /// Indices of gaps that differ from the median by more than max(1 %, 0.01 mm).
    irregular: Vec<usize>,
}

/// The gaps between sorted projections, their median and which ones are irregular.
fn slice_spacing(sorted: &[f64]) -> SliceSpacing {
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
fn irregular_warning(sorted: &[f64], s: &SliceSpacing) -> String {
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

/// Where the slices go: their order (indices into [`Stack::slices`]), the spacing between them
/// and the position of the first.
pub(super) struct Placement {
    pub(super) order: Vec<usize>,
    pub(super) dz: f64,
    pub(super) origin: [f64; 3],
}

/// The one orientation of all slices (`None` if no slice has one); slices that differ cannot be
/// stacked.
pub(super) fn common_orientation(stack: &Stack<'_>) -> Result<Option<[f64; 6]>> {
    let iop = stack.slices.iter().find_map(|s| stack.frame(s).iop);
    if let Some(o) = iop {
        for s in &stack.slices {
            if let Some(x) = stack.frame(s).iop
                && x.iter()
                    .zip(o.iter())
                    .any(|(a, b)| (a - b).abs() > GEOMETRY_TOLERANCE)
            {
                return Err(Error::new(
                    ErrorKind::Header,
                    &stack.infos[s.file].path,
                    element(tags::IMAGE_ORIENTATION_PATIENT),
                    format!(
                        "{x:?} differs from {o:?} elsewhere in the series (frame {}); slices of \
                         different orientation cannot be stacked",
                        s.frame + 1
                    ),
                ));
            }
        }
    }
    Ok(iop)
}

/// The one pixel spacing (rows, columns) of all files: PixelSpacing, else ImagerPixelSpacing
/// (with a warning), else 1 x 1 mm (with a warning).
pub(super) fn pixel_spacing(stack: &Stack<'_>, warnings: &mut Vec<String>) -> Result<[f64; 2]> {
    let spacing_of = |i: usize| {
        let m = stack.image(i);
        m.pixel_spacing.or(m.imager_spacing)
    };
    let ps = spacing_of(stack.members[0]);
    for &i in stack.members {
        if let (Some(a), Some(b)) = (spacing_of(i), ps)
            && ((a[0] - b[0]).abs() > GEOMETRY_TOLERANCE * b[0]
                || (a[1] - b[1]).abs() > GEOMETRY_TOLERANCE * b[1])
        {
            return Err(Error::new(
                ErrorKind::Header,
                &stack.infos[i].path,
                element(tags::PIXEL_SPACING),
                format!(
                    "{}\\{} differs from {}\\{} in {}",
                    a[0],
                    a[1],
                    b[0],
                    b[1],
                    short(&stack.first().path)
                ),
            ));
        }
    }
    let r = stack.reference();
    Ok(match (r.pixel_spacing, r.imager_spacing) {
        (Some(p), _) => p,
        (None, Some(p)) => {
            warnings.push(format!(
                "no PixelSpacing: ImagerPixelSpacing {}\\{} mm used (measured at the detector, not \
                 corrected for magnification)",
                p[0], p[1]
            ));
            p
        }
        (None, None) => {
            warnings.push("no PixelSpacing: 1 x 1 mm pixels assumed".to_string());
            [1.0, 1.0]
        }
    })
}

/// Orders the slices along the normal `n_dir` when every slice has a position, else by
/// InstanceNumber; a single slice is as thick as SliceThickness says.
pub(super) fn place_slices(
    stack: &Stack<'_>,
    n_dir: Option<[f64; 3]>,
    ps: [f64; 2],
    notes: &mut Vec<String>,
    warnings: &mut Vec<String>,
) -> Result<Placement> {
    let positions: Option<Vec<[f64; 3]>> =
        stack.slices.iter().map(|s| stack.frame(s).pos).collect();
    let mut placed = match (&positions, n_dir) {
        (Some(pos), Some(nv)) if stack.slices.len() > 1 => {
            place_by_position(stack, pos, nv, ps, warnings)?
        }
        _ => place_by_instance(stack, positions.is_none(), notes, warnings),
    };
    if stack.slices.len() == 1 {
        let r = stack.reference();
        placed.dz = r.thickness.or(r.between).unwrap_or(1.0);
    }
    Ok(placed)
}

/// Sorts by position projected on the normal: duplicates are an error; irregular gaps and
/// in-plane drift are warnings; the spacing is the median gap.
fn place_by_position(
    stack: &Stack<'_>,
    pos: &[[f64; 3]],
    nv: [f64; 3],
    ps: [f64; 2],
    warnings: &mut Vec<String>,
) -> Result<Placement> {
    let slices = &stack.slices;
    let (order, sorted) = sort_by_projection(pos, nv);
    if let Some((a, b)) = duplicate(&sorted) {
        let (sa, sb) = (&slices[order[a]], &slices[order[b]]);
        return Err(Error::new(
            ErrorKind::Header,
            &stack.infos[sb.file].path,
            element(tags::IMAGE_POSITION_PATIENT),
            format!(
                "{} is at the same position along the slice normal ({:.3} mm) as {}; \
                 duplicate slices (or a series of several phases or echoes) cannot be stacked",
                stack.label(sb),
                sorted[b],
                stack.label(sa)
            ),
        ));
    }
    let sp = slice_spacing(&sorted);
    if !sp.irregular.is_empty() {
        warnings.push(irregular_warning(&sorted, &sp));
    }
    // In-plane drift of the positions (gantry tilt): the box would be sheared.
    let (p0, p1) = (pos[order[0]], pos[order[order.len() - 1]]);
    let d = [p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]];
    let along = dot(d, nv);
    let drift = [
        d[0] - along * nv[0],
        d[1] - along * nv[1],
        d[2] - along * nv[2],
    ];
    let drift = dot(drift, drift).sqrt();
    if drift > 0.5 * ps[0].min(ps[1]) {
        warnings.push(format!(
            "the slice positions shift by {drift:.2} mm within the slice plane across the \
             stack (gantry tilt or a sheared acquisition); the volume is built as an \
             unsheared box, so it is distorted by that much"
        ));
    }
    let origin = pos[order[0]];
    Ok(Placement {
        order,
        dz: sp.median,
        origin,
    })
}

/// Without positions (or without an orientation): files by InstanceNumber (then name), frames in
/// file order, spaced by SpacingBetweenSlices or SliceThickness (else 1 mm, with a warning).
fn place_by_instance(
    stack: &Stack<'_>,
    no_positions: bool,
    notes: &mut Vec<String>,
    warnings: &mut Vec<String>,
) -> Placement {
    let slices = &stack.slices;
    let mut order: Vec<usize> = (0..slices.len()).collect();
    if slices.len() > 1 {
        order.sort_by_key(|&k| {
            let s = &slices[k];
            (
                stack.infos[s.file].instance.unwrap_or(i64::MAX),
                s.file,
                s.frame,
            )
        });
        notes.push(if no_positions {
            if stack.members.len() > 1 {
                "some slices have no ImagePositionPatient: slices ordered by InstanceNumber"
                    .to_string()
            } else {
                "the frames have no positions of their own: frames taken in file order".to_string()
            }
        } else {
            "no ImageOrientationPatient: slices ordered by InstanceNumber".to_string()
        });
    }
    let r = stack.reference();
    let dz = match r.between.or(r.thickness) {
        Some(d) => d,
        None if slices.len() > 1 => {
            warnings.push(
                "no slice positions, SpacingBetweenSlices or SliceThickness: 1 mm slice \
                 spacing assumed"
                    .to_string(),
            );
            1.0
        }
        None => 1.0,
    };
    let s0 = &slices[order[0]];
    let origin = stack
        .frame(s0)
        .pos
        .or(stack.image(s0.file).ipp)
        .unwrap_or([0.0; 3]);
    Placement { order, dz, origin }
}

/// The volume's axes: rows, columns and the normal; axis-aligned (with a note) without an
/// orientation.
pub(super) fn direction(
    iop: Option<[f64; 6]>,
    n_dir: Option<[f64; 3]>,
    notes: &mut Vec<String>,
) -> [[f64; 3]; 3] {
    match (iop, n_dir) {
        (Some(o), Some(nv)) => [
            [o[0], o[3], nv[0]],
            [o[1], o[4], nv[1]],
            [o[2], o[5], nv[2]],
        ],
        _ => {
            notes.push("no ImageOrientationPatient: axis-aligned orientation assumed".to_string());
            vge_volume::IDENTITY
        }
    }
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
