//! A cell's potential: the most opacity a sample inside it can have under the transfer function,
//! which lets refinement see what lies between two samples ([`Potential`]).
//!
//! The refinement criterion compares an interval's two ends; a thin shell (a headrest seen edge
//! on, a vessel wall) that lies between them, with both ends outside it, is missed, and its edges
//! come out dotted. A trilinear sample stays between the lowest and highest of its cell's 8
//! corners, so the largest opacity over the cell's range of table bins bounds every sample in it:
//! where that bound exceeds what the ends show by more than the tolerance (as the eye sees it,
//! refine.rs), the interval is refined too. The map holds per cell the bound at unit distance,
//! rounded up to 1/255 (0 exactly where the cell is empty), so it depends on the transfer
//! function only; a frame turns a code into the opacity of its own step by a table of 256.

use vge_transfer::{Lut, TransferFunction};

/// The refinement's potential map: per cell in the grid's cell order, the code of the largest
/// unit-distance opacity of its bins (one bin of margin each side, as the emptiness test), and
/// the opacity of one step for each code.
#[derive(Clone, Debug)]
pub(crate) struct Potential {
    pub cells: Vec<u8>,
    pub alpha: Box<[f32; 256]>,
}

impl Potential {
    /// `cells` (grid cell order) with the table of code opacities for steps of `step` under
    /// `tf`.
    pub fn new(cells: Vec<u8>, tf: &TransferFunction, step: f64) -> Potential {
        Potential {
            cells,
            alpha: Box::new(alphas(step / tf.unit_distance)),
        }
    }

    /// The same map for steps of `step`.
    pub fn restep(&self, tf: &TransferFunction, step: f64) -> Potential {
        Potential::new(self.cells.clone(), tf, step)
    }
}

/// The opacity of one step `ell` unit distances long for each code: a code `q` stands for a
/// unit-distance opacity of at most `q / 255`, `1 - (1 - q/255)^ell`.
fn alphas(ell: f64) -> [f32; 256] {
    std::array::from_fn(|q| {
        let a = q as f64 / 255.0;
        (1.0 - (1.0 - a).powf(ell)) as f32
    })
}

/// The code of each bin's unit-distance opacity (rounded up: a visible bin is at least 1), and
/// their maxima over every run of bins whose length is a power of two (a sparse table: any
/// range's maximum is that of two overlapping runs).
pub(crate) struct Peaks {
    /// `levels[j][i]`: the largest code of bins `i..i + 2^j`.
    levels: Vec<Vec<u8>>,
}

impl Peaks {
    /// The codes of `unit_lut`, a table at unit distance (its opacities are the TF's own).
    pub fn new(unit_lut: &Lut) -> Peaks {
        let codes: Vec<u8> = unit_lut
            .rgba
            .iter()
            .map(|e| (e[3] as f64 * 255.0).ceil().clamp(0.0, 255.0) as u8)
            .collect();
        let mut levels = vec![codes];
        let mut run = 1;
        while run * 2 <= levels[0].len() {
            let prev = &levels[levels.len() - 1];
            let next = (0..prev.len() - run)
                .map(|i| prev[i].max(prev[i + run]))
                .collect();
            levels.push(next);
            run *= 2;
        }
        Peaks { levels }
    }

    /// The largest code of bins `lo..=hi` widened by one bin each side (the emptiness test's
    /// margin), clamped to the table.
    #[inline]
    pub fn of(&self, lo: usize, hi: usize) -> u8 {
        let last = self.levels[0].len() - 1;
        let (lo, hi) = (lo.saturating_sub(1).min(last), (hi + 1).min(last));
        let (lo, hi) = (lo.min(hi), lo.max(hi));
        let n = hi - lo + 1;
        let j = (usize::BITS - 1 - n.leading_zeros()) as usize;
        let l = &self.levels[j];
        l[lo].max(l[hi + 1 - (1 << j)])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vge_transfer::Domain;

    /// The sparse table's maximum of every range equals the maximum found by looking at every
    /// bin, margins included.
    #[test]
    fn peaks_are_the_range_maxima() {
        let tf = TransferFunction {
            opacity: vec![
                [0.0, 0.0],
                [20.0, 0.0],
                [21.0, 0.7],
                [22.0, 0.0],
                [80.0, 0.3],
                [99.0, 0.01],
            ],
            color: vec![[0.0, 1.0, 1.0, 1.0]],
            unit_distance: 2.0,
            gradient_opacity: None,
        };
        let domain = Domain::new(0.0, 99.0, vge_transfer::Values::Integers, 1.0, 0.0);
        let lut = Lut::new(&tf, domain, tf.unit_distance);
        let p = Peaks::new(&lut);
        let codes = &p.levels[0];
        assert!(
            codes
                .iter()
                .zip(&lut.rgba)
                .all(|(&c, e)| (c > 0) == (e[3] > 0.0))
        );
        for lo in 0..codes.len() {
            for hi in lo..codes.len() {
                let (a, b) = (lo.saturating_sub(1), (hi + 1).min(codes.len() - 1));
                let want = *codes[a..=b].iter().max().unwrap();
                assert_eq!(p.of(lo, hi), want, "{lo}..={hi}");
            }
        }
    }

    /// A code's opacity bounds the opacity of every bin it was made from, at any step.
    #[test]
    fn code_opacities_bound_the_bins() {
        for step in [0.25, 0.5, 1.0, 2.0] {
            let a = alphas(step);
            assert_eq!(a[0], 0.0);
            assert!(a.windows(2).all(|w| w[0] <= w[1]));
            for q in 1..=255u32 {
                let unit = (q as f64 - 0.5) / 255.0;
                let at_step = 1.0 - (1.0 - unit).powf(step);
                assert!(a[q as usize] as f64 >= at_step - 1e-7, "{step} {q}");
            }
        }
    }
}
