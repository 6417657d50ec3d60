//! What a frame makes of a label map: each label's optics over the frame's step
//! ([`LabelOptics`]), the label sample at a point of a ray ([`LabelSampler`]) and the cells in
//! which a visible label may show (folded into the emptiness the walk leaps over, so leaping
//! stays lossless).
//!
//! The rule of one ray: at a sample inside a visible label, the label is a second medium in the
//! same place as the scan's: extinctions add (`σ = σ_scan + σ_label`), the opacities of the step
//! combine as `1 - (1 - α_scan)(1 - α_label)`, and the colour is the extinction-weighted mean of
//! the scan's shaded colour and the label's, shaded by the label surface's normal. An opaque
//! label (opacity 1) thus reads as a coloured surface inside a semi-transparent scan, in its
//! place in depth; a half-transparent one as tinted glass.

use super::overlay::OverlaySampler;
use super::{LabelMap, LabelStyle, cell_at, per_cell};
use crate::extinction::Classified;
use crate::shade::{ShadeFrame, ShadeRay};

/// The opacity an opaque label is given: its extinction stays finite (1 - 2^-20: a step of a
/// tenth of the unit distance is then 75 % opaque, a whole unit 99.9999 %).
const OPAQUE: f32 = 1.0 - 1.0 / (1 << 20) as f32;

/// Each label index's optics for one frame.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct LabelOptics {
    /// Per index: colour.
    rgb: Vec<[f32; 3]>,
    /// Per index: opacity of one step.
    alpha: Vec<f32>,
    /// Per index: extinction per world unit.
    sigma: Vec<f32>,
    /// Per index: shown (index 0, the background, never).
    pub visible: Vec<bool>,
    /// Occupancy gradients (per voxel step, 0..1) in the scan's value units, as shading wants.
    grad_scale: f32,
    /// The style they were made from.
    pub style: LabelStyle,
}

/// Per cell of the scan's grid (x fastest), 1 where a visible label or the overlay may show,
/// else 0; padded with zeros to a multiple of 4 bytes, so that the packet walk reads it as
/// aligned dwords.
#[derive(Clone, Debug, PartialEq, Default)]
pub(crate) struct LabelNear {
    /// The bytes.
    pub map: Vec<u8>,
    /// Cells along x, y, z.
    pub cells: [usize; 3],
}

impl LabelOptics {
    /// The optics of `map`'s labels under `style` for a frame of step `step` (world units), the
    /// opacities over `unit` (the TF's unit distance); `grad_scale` makes an occupancy gradient
    /// one in the scan's value units (its range).
    pub fn new(map: &LabelMap, style: &LabelStyle, step: f32, unit: f32, grad_scale: f32) -> Self {
        let looks: Vec<_> = map.values().iter().map(|&v| style.look(v)).collect();
        let sigma: Vec<f32> = looks
            .iter()
            .map(|l| -(1.0 - l.opacity.min(OPAQUE)).ln() / unit)
            .collect();
        LabelOptics {
            rgb: looks.iter().map(|l| l.rgb).collect(),
            alpha: sigma
                .iter()
                .map(|s| 1.0 - crate::extinction::exp_neg(s * step))
                .collect(),
            sigma,
            visible: looks.iter().map(|l| l.visible).collect(),
            grad_scale,
            style: style.clone(),
        }
    }

    /// True when no label is visible: the frame is the scan's alone.
    pub fn none_visible(&self) -> bool {
        !self.visible.iter().any(|&v| v)
    }

    /// Per cell of `map` (x fastest over its cells), whether a visible label may show in it:
    /// a corner's visible occupancy reaches one half (the trilinear blend never exceeds its
    /// largest corner).
    pub fn visible_cells(&self, map: &LabelMap) -> Vec<bool> {
        let shows = |w: u16| w & 0xff >= 127 && self.visible[(w >> 8) as usize];
        per_cell(map.dims, |corners| {
            corners.iter().any(|&i| shows(map.words[i]))
        })
    }
}

impl LabelNear {
    /// The map of `cells` (x fastest) from each cell's `shows`, OR-ed over the lists.
    pub fn of(cells: [usize; 3], shows: &[Vec<bool>]) -> LabelNear {
        let n = cells.iter().product::<usize>();
        let mut map = vec![0u8; n.next_multiple_of(4)];
        for list in shows {
            for (m, &v) in map.iter_mut().zip(list) {
                *m |= u8::from(v);
            }
        }
        LabelNear { map, cells }
    }
}

/// What a ray meets besides the scan: the frame's visible labels and its overlay, merged into
/// each sample overlay first, then labels.
#[derive(Clone, Copy)]
pub(crate) struct Extras<'a> {
    /// The visible labels.
    pub labels: Option<LabelSampler<'a>>,
    /// The overlay.
    pub overlay: Option<OverlaySampler<'a>>,
}

impl Extras<'_> {
    /// What is at scan index-space point `p` merged into the scan's sample `c`, the labels
    /// shaded under `light` (with the light map's transmittance and visibility there).
    #[inline]
    pub fn merge(
        &self,
        p: [f32; 3],
        c: Classified,
        light: Option<(&ShadeFrame, &ShadeRay, [f32; 2])>,
    ) -> Classified {
        let c = match &self.overlay {
            Some(o) => o.merge(p, c),
            None => c,
        };
        match &self.labels {
            Some(l) => l.merge(p, c, light),
            None => c,
        }
    }
}

/// Samples a label map under a frame's optics.
#[derive(Clone, Copy)]
pub(crate) struct LabelSampler<'a> {
    words: &'a [u16],
    dims: [usize; 3],
    max_cell: [f32; 3],
    optics: &'a LabelOptics,
}

impl<'a> LabelSampler<'a> {
    /// The sampler of `map` under `optics`.
    pub fn new(map: &'a LabelMap, optics: &'a LabelOptics) -> Self {
        LabelSampler {
            words: &map.words,
            dims: map.dims,
            max_cell: map.dims.map(|n| (n - 2) as f32),
            optics,
        }
    }

    /// At scan index-space point `p`: the visible occupancy (0..1), its gradient (per voxel
    /// step) and the label index of the largest occupancy (0 where none).
    #[inline]
    pub fn occupancy(&self, p: [f32; 3]) -> (f32, [f32; 3], usize) {
        let (base, f, offsets) = cell_at(p, self.dims, self.max_cell);
        let mut w = [0u16; 8];
        for (k, o) in offsets.iter().enumerate() {
            w[k] = self.words[base + o];
        }
        if w.iter().all(|&x| x == 0) {
            return (0.0, [0.0; 3], 0);
        }
        let mut v = [0f32; 8];
        for k in 0..8 {
            let l = (w[k] >> 8) as usize;
            if self.optics.visible[l] {
                v[k] = (w[k] & 0xff) as f32 * (1.0 / 255.0);
            }
        }
        let [fx, fy, fz] = f;
        let (gx, gy, gz) = (1.0 - fx, 1.0 - fy, 1.0 - fz);
        // The trilinear weight of each corner.
        let wt = [
            gx * gy * gz,
            fx * gy * gz,
            gx * fy * gz,
            fx * fy * gz,
            gx * gy * fz,
            fx * gy * fz,
            gx * fy * fz,
            fx * fy * fz,
        ];
        let total: f32 = (0..8).map(|k| wt[k] * v[k]).sum();
        let grad = [
            gy * gz * (v[1] - v[0])
                + fy * gz * (v[3] - v[2])
                + gy * fz * (v[5] - v[4])
                + fy * fz * (v[7] - v[6]),
            gx * gz * (v[2] - v[0])
                + fx * gz * (v[3] - v[1])
                + gx * fz * (v[6] - v[4])
                + fx * fz * (v[7] - v[5]),
            gx * gy * (v[4] - v[0])
                + fx * gy * (v[5] - v[1])
                + gx * fy * (v[6] - v[2])
                + fx * fy * (v[7] - v[3]),
        ];
        // The label of the largest blended occupancy among the corners' labels.
        let (mut best, mut most) = (0usize, 0.0f32);
        for k in 0..8 {
            let l = (w[k] >> 8) as usize;
            if v[k] <= 0.0 || l == best {
                continue;
            }
            let o: f32 = (0..8)
                .filter(|&j| (w[j] >> 8) as usize == l)
                .map(|j| wt[j] * v[j])
                .sum();
            if o > most || (o == most && l < best) {
                (best, most) = (l, o);
            }
        }
        (total, grad, best)
    }

    /// The label's optics at scan index-space point `p` merged into the scan's classified
    /// sample `c` (see the module doc), shaded under `light` (unshaded: `None`).
    #[inline]
    pub fn merge(
        &self,
        p: [f32; 3],
        c: Classified,
        light: Option<(&ShadeFrame, &ShadeRay, [f32; 2])>,
    ) -> Classified {
        let (o, g, l) = self.occupancy(p);
        if o < 0.5 || l == 0 {
            return c;
        }
        let op = self.optics;
        let rgb = match light {
            Some((frame, ray, lit)) => {
                // The gradient in the scan's value units, as the light's flat threshold wants.
                let g = g.map(|x| x * op.grad_scale);
                let (d, sp) = frame.light_in(ray, g, frame.magnitude(g), lit);
                op.rgb[l].map(|c| (c * d + sp).min(1.0))
            }
            None => op.rgb[l],
        };
        two_media(c, op.sigma[l], op.alpha[l], rgb)
    }
}

/// The rule of one ray: the sample `c` of the scan (and whatever was merged before) and a second
/// medium of extinction `sigma`, step opacity `alpha` and colour `rgb` in the same place:
/// extinctions add, opacities combine, colours weighted by extinction.
#[inline]
pub(crate) fn two_media(c: Classified, sigma: f32, alpha: f32, rgb: [f32; 3]) -> Classified {
    let (sc, ac) = if c.transparent {
        (0.0, 0.0)
    } else {
        (c.sigma, c.alpha)
    };
    let total = sc + sigma;
    let inv = 1.0 / total;
    Classified {
        alpha: 1.0 - (1.0 - ac) * (1.0 - alpha),
        sigma: total,
        rgb: [0, 1, 2].map(|i| (sc * c.rgb[i] + sigma * rgb[i]) * inv),
        transparent: false,
    }
}
