//! The cube of a sample, lane by lane: each lane's cell and fraction, the 2x2x2 cube's words
//! gathered (x neighbours as pairs), unpacked and blended, as `SampleGrid::sample` does.

use super::super::PacketFrame;
use super::super::isa::Isa;
use super::{Lanes, lerp};
use crate::grid::{APRON, BRICK, BRICK_SHIFT, BRICK_WORDS, Format};

/// Each lane's lattice point `k` (`IndexRay::point`), its cell and fraction
/// (`SampleGrid::locate`), and `Bricked::base_and_cell`: the cube's first word, the brick and
/// the cell within the brick.
#[inline(always)]
#[allow(clippy::type_complexity)]
pub(super) fn locate<S: Isa>(
    x: S,
    f: &PacketFrame<'_>,
    r: &Lanes<S>,
    k: S::I,
    maxc: &[S::F; 3],
) -> (S::I, [S::F; 3], S::I, [S::I; 3]) {
    locate_at(x, f, r, x.to_f(k), maxc)
}

/// [`locate`] at lattice coordinate `kf` (`IndexRay::t_at`: between lattice points when
/// fractional).
#[inline(always)]
#[allow(clippy::type_complexity)]
pub(super) fn locate_at<S: Isa>(
    x: S,
    f: &PacketFrame<'_>,
    r: &Lanes<S>,
    kf: S::F,
    maxc: &[S::F; 3],
) -> (S::I, [S::F; 3], S::I, [S::I; 3]) {
    let (zero, one) = (x.splat(0.0), x.splat(1.0));
    let t = x.add(r.offset, x.mul(kf, r.step));
    let mut c = [x.splat_i(0); 3];
    let mut fr = [zero; 3];
    for ax in 0..3 {
        let p = x.sub(x.add(r.o[ax], x.mul(t, r.d[ax])), r.shift[ax]);
        let v = x.min(x.max(p, zero), maxc[ax]);
        c[ax] = x.trunc_i(v);
        let d = x.sub(p, x.to_f(c[ax]));
        fr[ax] = x.min(x.max(d, zero), one);
    }
    let low = x.splat_i(BRICK as i32 - 1);
    let b3 = [
        x.shr::<BRICK_SHIFT>(c[0]),
        x.shr::<BRICK_SHIFT>(c[1]),
        x.shr::<BRICK_SHIFT>(c[2]),
    ];
    let l3 = [x.and_i(c[0], low), x.and_i(c[1], low), x.and_i(c[2], low)];
    let bx = x.splat_i(f.bricks[0] as i32);
    let by = x.splat_i(f.bricks[1] as i32);
    let b = x.add_i(b3[0], x.mul_i(bx, x.add_i(b3[1], x.mul_i(by, b3[2]))));
    let apron = x.splat_i(APRON as i32);
    let word = x.add_i(
        x.mul_i(b, x.splat_i(BRICK_WORDS as i32)),
        x.add_i(l3[0], x.mul_i(apron, x.add_i(l3[1], x.mul_i(apron, l3[2])))),
    );
    (word, fr, b, l3)
}

/// The cube's corner offsets from its first word (Bricked: x, y, z neighbours at 1, APRON,
/// APRON²).
pub(in crate::packet) const CORNERS: [i32; 8] = {
    let (sy, sz) = (APRON as i32, (APRON * APRON) as i32);
    [0, 1, sy, sy + 1, sz, sz + 1, sz + sy, sz + sy + 1]
};

/// Checks that every sampling lane's cube lies inside the grid's words (its first word below
/// `PacketFrame::cube_limit`): the gathers rest on it.
#[inline(always)]
pub(super) fn check_cube<S: Isa>(x: S, f: &PacketFrame<'_>, word: S::I, sample: S::M) {
    assert!(
        x.bits(x.and(sample, x.ge_i(word, x.splat_i(f.cube_limit)))) == 0,
        "cube outside the grid"
    );
}

/// The trilinear value and gradient (`SampleGrid::sample_base`) of each sampling lane's cube at
/// fraction `fr`: each x pair of corners is read and interpolated along x at once, the y pairs
/// of a z plane along y, then the planes along z (the scalar order of operations, with few
/// vectors live at a time).
#[inline(always)]
pub(super) fn sample_cube<S: Isa>(
    x: S,
    f: &PacketFrame<'_>,
    word: S::I,
    fr: [S::F; 3],
    sample: S::M,
) -> [S::F; 4] {
    check_cube(x, f, word, sample);
    let p0 = z_plane(x, f, word, 0, fr, sample);
    let p1 = z_plane(x, f, word, 1, fr, sample);
    let mut out = p0;
    for c in 0..4 {
        out[c] = lerp(x, p0[c], p1[c], fr[2]);
    }
    if f.format.scaled() {
        // Gradient units to sample units, after the interpolation as `SampleGrid::sample_base`.
        let unit = x.splat(f.unit);
        for g in &mut out[1..] {
            *g = x.mul(*g, unit);
        }
    }
    out
}

/// The trilinear value alone (lane 0 of `SampleGrid::sample_base`) at fraction `fr`.
#[inline(always)]
pub(super) fn sample_value<S: Isa>(
    x: S,
    f: &PacketFrame<'_>,
    word: S::I,
    fr: [S::F; 3],
    sample: S::M,
) -> S::F {
    check_cube(x, f, word, sample);
    let base = f.words.as_ptr();
    let mut q = [x.splat(0.0); 8];
    for (q, &o) in q.iter_mut().zip(&CORNERS) {
        let idx = x.add_i(word, x.splat_i(o));
        *q = match f.format {
            Format::I8 => {
                // SAFETY: idx <= word + CORNERS[7] < word_count on the masked lanes
                // (`check_cube`), and each word is one dword of `words`.
                let w = unsafe { x.gather_i(base, idx, sample) };
                x.to_f(x.sar::<24>(x.shl::<24>(w)))
            }
            _ => {
                // SAFETY: as above; a Packed16 word is 5 bytes, the value its first two: the
                // dword at byte 5 * idx ends at 5 * idx + 3, inside the word idx.
                let w = unsafe { x.gather_b(base, x.add_i(x.shl::<2>(idx), idx), sample) };
                x.to_f(x.sar::<16>(x.shl::<16>(w)))
            }
        };
    }
    let x00 = lerp(x, q[0], q[1], fr[0]);
    let x10 = lerp(x, q[2], q[3], fr[0]);
    let x01 = lerp(x, q[4], q[5], fr[0]);
    let x11 = lerp(x, q[6], q[7], fr[0]);
    lerp(x, lerp(x, x00, x10, fr[1]), lerp(x, x01, x11, fr[1]), fr[2])
}

/// The cube's z plane `z` (0 or 1) interpolated along x and y at fractions `fr`.
#[inline(always)]
pub(super) fn z_plane<S: Isa>(
    x: S,
    f: &PacketFrame<'_>,
    word: S::I,
    z: usize,
    fr: [S::F; 3],
    sample: S::M,
) -> [S::F; 4] {
    let row0 = x_pair(x, f, word, CORNERS[4 * z], fr[0], sample);
    let row1 = x_pair(x, f, word, CORNERS[4 * z + 2], fr[0], sample);
    let mut p = row0;
    for c in 0..4 {
        p[c] = lerp(x, row0[c], row1[c], fr[1]);
    }
    p
}

/// Byte `c` of each lane's dword, sign-extended (the same value as i8 -> i32 -> f32).
#[inline(always)]
pub(super) fn byte<S: Isa>(x: S, w: S::I, c: usize) -> S::F {
    match c {
        0 => x.to_f(x.sar::<24>(x.shl::<24>(w))),
        1 => x.to_f(x.sar::<24>(x.shl::<16>(w))),
        2 => x.to_f(x.sar::<24>(x.shl::<8>(w))),
        _ => x.to_f(x.sar::<24>(w)),
    }
}

/// The x pair of corners at `offset` from each lane's first word, interpolated along x at
/// fraction `fx`: value, g0, g1, g2 (a Packed16 gradient in gradient units). The words are read
/// as qwords: an 8-bit word's x neighbour is the next dword, so one qword holds both corners; a
/// Packed16 pair (10 bytes) is a qword and a dword. Half the loads of dword gathers.
#[inline(always)]
pub(super) fn x_pair<S: Isa>(
    x: S,
    f: &PacketFrame<'_>,
    word: S::I,
    offset: i32,
    fx: S::F,
    mask: S::M,
) -> [S::F; 4] {
    let base = f.words.as_ptr();
    let idx = x.add_i(word, x.splat_i(offset));
    if f.format == Format::I8 {
        // SAFETY: `check_cube` asserted that word + CORNERS[7] < word_count on the masked lanes;
        // the qword at 4 * idx ends with the word idx + 1 <= word + CORNERS[7], inside `words`.
        let (a, b) = unsafe { x.gather_q::<4>(base, idx, mask) };
        let mut out = [x.splat(0.0); 4];
        for (c, o) in out.iter_mut().enumerate() {
            *o = lerp(x, byte(x, a, c), byte(x, b, c), fx);
        }
        out
    } else {
        let at = x.add_i(x.shl::<2>(idx), idx);
        // SAFETY: `check_cube` asserted word + CORNERS[7] < word_count on the masked lanes, so
        // the pair idx, idx + 1 (bytes 5 * idx .. 5 * idx + 10) lies inside `words`; the qword
        // reads bytes 0-7 of it and the dword bytes 6-9.
        let (lo, hi) = unsafe { x.gather_q::<1>(base, at, mask) };
        // SAFETY: as above: bytes 5 * idx + 6 ..= 5 * idx + 9 are the pair's last four.
        let tail = unsafe { x.gather_b(base, x.add_i(at, x.splat_i(6)), mask) };
        // lo = bytes 0-3 (value 0, gradient 0's low 16 bits), hi = bytes 4-7 (gradient 0's
        // high byte, value 1, gradient 1's low byte), tail = bytes 6-9 (gradient 1 in 8-31).
        let g0 = decode_gradient(x, x.add_i(x.shr::<16>(lo), x.shr::<8>(x.shl::<24>(hi))));
        let g1 = decode_gradient(x, x.shr::<8>(tail));
        let v0 = x.to_f(x.sar::<16>(x.shl::<16>(lo)));
        let v1 = x.to_f(x.sar::<16>(x.shl::<8>(hi)));
        [
            lerp(x, v0, v1, fx),
            lerp(x, g0[0], g1[0], fx),
            lerp(x, g0[1], g1[1], fx),
            lerp(x, g0[2], g1[2], fx),
        ]
    }
}

/// `grid::word::decode_gradient_i` on each lane: three 7-bit mantissas times 2^e, as integers (each
/// mantissa moved to the top 7 bits, the fields below it cleared, then shifted down
/// arithmetically by 25 - e), exact.
#[inline(always)]
pub(super) fn decode_gradient<S: Isa>(x: S, g: S::I) -> [S::F; 3] {
    // g's bits 24-31 are 0, so g >> 21 is e.
    let n = x.sub_i(x.splat_i(25), x.shr::<21>(g));
    let top = x.splat_i(0xFE00_0000_u32 as i32);
    [
        x.to_f(x.sar_by(x.shl::<25>(g), n)),
        x.to_f(x.sar_by(x.and_i(x.shl::<18>(g), top), n)),
        x.to_f(x.sar_by(x.and_i(x.shl::<11>(g), top), n)),
    ]
}
