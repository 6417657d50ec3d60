//! The light map on the packet walk (`LightMap::at`, lane by lane, in the same IEEE order):
//! each lane's cell and fractions from its point, and the cell's eight voxels' two bytes in four
//! dword gathers (a dword at a voxel holds its bytes and its x neighbour's).

use super::{Isa, Lanes, lerp};

/// A frame's light map as the packet walk reads it.
pub(in crate::packet) struct LightLanes<'a> {
    /// The map's bytes: per voxel (x fastest) transmittance, then ambient visibility.
    pub bytes: &'a [u8],
    /// Voxels along x, and in an xy slice.
    pub nx: i32,
    pub nxy: i32,
    /// The map's largest cell per axis.
    pub max_cell: [f32; 3],
    /// The map's point of a grid point: `(p - offset) * scale` (`LightMap::scale_offset`).
    pub scale: f32,
    pub offset: f32,
}

/// The (transmittance, ambient visibility) of each lane of `m` at lattice coordinate `kf`.
#[inline(always)]
pub(super) fn lit<S: Isa>(x: S, l: &LightLanes<'_>, r: &Lanes<S>, kf: S::F, m: S::M) -> [S::F; 2] {
    // The point, as `IndexRay::position(t_at(kf))`.
    let t = x.add(r.offset, x.mul(kf, r.step));
    let (zero, one) = (x.splat(0.0), x.splat(1.0));
    let mut c = [x.splat_i(0); 3];
    let mut fr = [zero; 3];
    let (scale, offset) = (x.splat(l.scale), x.splat(l.offset));
    for ax in 0..3 {
        let p = x.sub(x.add(r.o[ax], x.mul(t, r.d[ax])), r.shift[ax]);
        let p = x.mul(x.sub(p, offset), scale);
        c[ax] = x.trunc_i(x.min(x.max(p, zero), x.splat(l.max_cell[ax])));
        fr[ax] = x.min(x.max(x.sub(p, x.to_f(c[ax])), zero), one);
    }
    let (nx, nxy) = (x.splat_i(l.nx), x.splat_i(l.nxy));
    let base = x.add_i(c[0], x.add_i(x.mul_i(nx, c[1]), x.mul_i(nxy, c[2])));
    let off = x.shl::<1>(base);
    let (dy, dz) = (x.shl::<1>(nx), x.shl::<1>(nxy));
    let p = l.bytes.as_ptr();
    // SAFETY: every lane's cell is at most max_cell = dims - 2 per axis (the clamp above), so
    // the dword at byte 2 (base + nx y' + nxy z') (y', z' in 0..=1) covers voxels up to
    // base + nx + nxy + 1 <= the last voxel: inside the map (LightLanes is made of a whole map,
    // PacketFrame::with_light).
    let d = unsafe {
        [
            x.gather_b(p, off, m),
            x.gather_b(p, x.add_i(off, dy), m),
            x.gather_b(p, x.add_i(off, dz), m),
            x.gather_b(p, x.add_i(off, x.add_i(dy, dz)), m),
        ]
    };
    // No closures or `array::map` here: a closure does not take the walk's target features,
    // and one left out of line turns every intrinsic in it into a call.
    let ff = x.splat_i(0xFF);
    let mut out = [zero; 2];
    for (ch, o) in out.iter_mut().enumerate() {
        let mut xs = [zero; 4];
        for (v, &dw) in xs.iter_mut().zip(&d) {
            let dw = if ch == 0 { dw } else { x.shr::<8>(dw) };
            let b0 = x.to_f(x.and_i(dw, ff));
            let b1 = x.to_f(x.and_i(x.shr::<16>(dw), ff));
            *v = lerp(x, b0, b1, fr[0]);
        }
        let y0 = lerp(x, xs[0], xs[1], fr[1]);
        let y1 = lerp(x, xs[2], xs[3], fr[1]);
        *o = x.mul(lerp(x, y0, y1, fr[2]), x.splat(1.0 / 255.0));
    }
    out
}
