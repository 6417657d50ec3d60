//! A brick's image before the background: per pixel what its rays gathered ([`Part`]: the
//! premultiplied colour and opacity of compositing and the iso-surface, the extreme of a
//! projection, the f64 sum and count of an average), the operator that composites two of them
//! front to back ([`merge`]), and the picture of the composited whole ([`Renderer::finish`]).

use crate::blend::Projection;
use crate::settings::Mode;

/// What the rays of one pixel gathered in one brick, four floats:
/// - compositing and the iso-surface: premultiplied `[r, g, b, opacity]`;
/// - MIP and MinIP: `[extreme, samples, 0, 0]`;
/// - average: `[sum, sum - (sum as f32), samples, 0]` (the f64 sum as two floats).
pub type Part = [f32; 4];

/// A part no ray put anything into, for `mode`.
pub fn empty_part(mode: Mode) -> Part {
    match mode {
        Mode::Mip => [f32::NEG_INFINITY, 0.0, 0.0, 0.0],
        Mode::Minip => [f32::INFINITY, 0.0, 0.0, 0.0],
        _ => [0.0; 4],
    }
}

/// The part of a projection's rays.
pub(crate) fn projection_part(mode: Mode, p: &Projection) -> Part {
    let (max, min, sum, n) = p.parts();
    match mode {
        Mode::Mip => [max, n as f32, 0.0, 0.0],
        Mode::Minip => [min, n as f32, 0.0, 0.0],
        _ => {
            let hi = sum as f32;
            [hi, (sum - hi as f64) as f32, n as f32, 0.0]
        }
    }
}

/// The projection a part holds.
pub(crate) fn projection_of(mode: Mode, p: &Part) -> Projection {
    match mode {
        Mode::Mip => Projection::of(p[0], f32::INFINITY, 0.0, p[1] as u32),
        Mode::Minip => Projection::of(f32::NEG_INFINITY, p[0], 0.0, p[1] as u32),
        _ => Projection::of(0.0, 0.0, p[0] as f64 + p[1] as f64, p[2] as u32),
    }
}

/// Composites `back` behind `front` (in place) for `mode`: front-to-back over for compositing
/// and the iso-surface, and, as the single walk would, nothing once the front reached the
/// termination opacity `ert` (the front brick's ray stopped there); the maximum, the minimum,
/// or the sums for the projections (which are order-free).
#[inline]
pub fn merge(mode: Mode, ert: f32, front: &mut Part, back: &Part) {
    match mode {
        Mode::Mip => {
            if back[1] > 0.0 {
                front[0] = front[0].max(back[0]);
                front[1] += back[1];
            }
        }
        Mode::Minip => {
            if back[1] > 0.0 {
                front[0] = front[0].min(back[0]);
                front[1] += back[1];
            }
        }
        Mode::Average => {
            let sum = (front[0] as f64 + front[1] as f64) + (back[0] as f64 + back[1] as f64);
            let hi = sum as f32;
            *front = [hi, (sum - hi as f64) as f32, front[2] + back[2], 0.0];
        }
        Mode::Composite | Mode::Iso(_) => {
            let a = front[3];
            if a >= ert {
                return;
            }
            let t = 1.0 - a;
            for i in 0..3 {
                front[i] += t * back[i];
            }
            front[3] = a + t * back[3];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn over_is_associative_within_rounding_and_respects_termination() {
        let a: Part = [0.2, 0.1, 0.0, 0.3];
        let b: Part = [0.1, 0.3, 0.2, 0.5];
        let c: Part = [0.4, 0.0, 0.1, 0.6];
        let (mut ab, mut bc) = (a, b);
        merge(Mode::Composite, 1.0, &mut ab, &b);
        merge(Mode::Composite, 1.0, &mut ab, &c);
        merge(Mode::Composite, 1.0, &mut bc, &c);
        let mut abc = a;
        merge(Mode::Composite, 1.0, &mut abc, &bc);
        for i in 0..4 {
            assert!((ab[i] - abc[i]).abs() < 1e-6);
        }
        let mut opaque: Part = [0.5, 0.5, 0.5, 0.99];
        merge(Mode::Composite, 0.98, &mut opaque, &c);
        assert_eq!(opaque, [0.5, 0.5, 0.5, 0.99]);
    }

    #[test]
    fn projections_merge_their_extremes_and_sums() {
        let mut m = empty_part(Mode::Mip);
        merge(Mode::Mip, 1.0, &mut m, &[3.0, 2.0, 0.0, 0.0]);
        merge(Mode::Mip, 1.0, &mut m, &empty_part(Mode::Mip));
        merge(Mode::Mip, 1.0, &mut m, &[1.0, 5.0, 0.0, 0.0]);
        assert_eq!(m[..2], [3.0, 7.0]);
        let sum = 1.0e8f64 + 0.123;
        let hi = sum as f32;
        let mut a = [hi, (sum - hi as f64) as f32, 1.0, 0.0];
        merge(Mode::Average, 1.0, &mut a, &[1.0, 0.0, 1.0, 0.0]);
        let got = a[0] as f64 + a[1] as f64;
        assert!((got - (sum + 1.0)).abs() < 1e-6, "{got}");
        assert_eq!(a[2], 2.0);
    }
}
