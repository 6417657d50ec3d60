//! A frame's labels and overlay on the packet walk: the lanes of a sample round whose point lies
//! in a cell a visible label or the overlay may show in (a byte map per cell, gathered) are
//! merged one by one by the scalar code itself (`Extras::merge`, fed the lane's point, its scan
//! optics and its shading vectors), so a lane's optics are the scalar walk's bit for bit. Most
//! lanes of a frame are nowhere near a label: they cost the gather.

use super::{Isa, Lanes, PacketFrame};
use crate::classify::Classified;
use crate::shade::ShadeRay;

/// The lanes a label changed and their extinction (the sum of the scan's and the label's).
pub(super) struct Merged<S: Isa> {
    pub lanes: S::M,
    pub sigma: S::F,
}

/// Merges the labels at lattice coordinates `kf` into the optics (`alpha`, `rgb`) of the lanes
/// of `sample`: `visible` says where the scan's table shows, `bin` and `factor` give the scan's
/// extinction there (`Classifier::classify`).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn merge<S: Isa>(
    x: S,
    f: &PacketFrame<'_>,
    r: &Lanes<S>,
    kf: S::F,
    sample: S::M,
    (visible, bin, factor): (S::M, S::I, Option<S::F>),
    lit: Option<[S::F; 2]>,
    alpha: &mut S::F,
    rgb: &mut [S::F; 3],
) -> Option<Merged<S>> {
    let (extras, near) = f.labels.as_ref()?;
    // The point, as `IndexRay::position(t_at(kf))` and the kernel's `locate_at`.
    let t = x.add(r.offset, x.mul(kf, r.step));
    let zero = x.splat(0.0);
    let mut p = [zero; 3];
    let mut c = [x.splat_i(0); 3];
    for ax in 0..3 {
        p[ax] = x.sub(x.add(r.o[ax], x.mul(t, r.d[ax])), r.shift[ax]);
        c[ax] = x.trunc_i(x.min(x.max(p[ax], zero), x.splat(f.max_cell[ax])));
    }
    // The linear cell index: cells < 2^31 (PacketFrame::new checks the count).
    let [nx, ny] = [
        x.splat_i(near.cells[0] as i32),
        x.splat_i(near.cells[1] as i32),
    ];
    let cell = x.add_i(c[0], x.mul_i(nx, x.add_i(c[1], x.mul_i(ny, c[2]))));
    // SAFETY: every lane's cell is within the grid's cells (the clamp above, to max_cell =
    // cells - 1 per axis), below the map's length, a multiple of 4 (LabelNear::new).
    let b = unsafe { super::cell_byte(x, &near.map, cell, sample) };
    let todo = x.and(sample, x.gt_i(b, x.splat_i(0)));
    let bits = x.bits(todo);
    if bits == 0 {
        return None;
    }
    let (ps, a, cs) = (
        [x.store(p[0]), x.store(p[1]), x.store(p[2])],
        x.store(*alpha),
        [x.store(rgb[0]), x.store(rgb[1]), x.store(rgb[2])],
    );
    let (l, h) = (r.l.map(|v| x.store(v)), r.h.map(|v| x.store(v)));
    let (vis, bins) = (x.bits(visible), x.store_i(bin));
    let factors = factor.map(|v| x.store(v));
    let lits = lit.map(|[a, b]| [x.store(a), x.store(b)]);
    let (mut a2, mut c2, mut s2) = (a, cs, [0f32; 16]);
    let mut changed = 0u32;
    for i in (0..S::LANES).filter(|i| bits >> i & 1 == 1) {
        let shown = vis >> i & 1 == 1;
        // The scan's sample as `Classifier::classify_scan` leaves it.
        let mut sigma = f.sigma[bins[i] as usize];
        if let Some(k) = &factors {
            sigma *= k[i];
        }
        if !shown || a[i] <= 0.0 {
            sigma = 0.0;
        }
        let scan = Classified {
            alpha: a[i],
            sigma,
            rgb: [cs[0][i], cs[1][i], cs[2][i]],
            transparent: !shown,
        };
        let ray = ShadeRay::of_lanes([l[0][i], l[1][i], l[2][i]], [h[0][i], h[1][i], h[2][i]]);
        let lit = lits.map_or([1.0, 1.0], |l| [l[0][i], l[1][i]]);
        let light = f.shading.then_some((f.shade, &ray, lit));
        let m = extras.merge([ps[0][i], ps[1][i], ps[2][i]], scan, light);
        if m != scan {
            changed |= 1 << i;
            a2[i] = m.alpha;
            for (c, v) in c2.iter_mut().zip(m.rgb) {
                c[i] = v;
            }
            s2[i] = m.sigma;
        }
    }
    if changed == 0 {
        return None;
    }
    let lanes = x.mask(changed);
    *alpha = x.blend(lanes, *alpha, x.load(&a2));
    for ch in 0..3 {
        rgb[ch] = x.blend(lanes, rgb[ch], x.load(&c2[ch]));
    }
    Some(Merged {
        lanes,
        sigma: x.load(&s2),
    })
}
