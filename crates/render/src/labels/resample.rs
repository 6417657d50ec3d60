//! A label volume made ready for a scan's grid: its values checked and numbered densely, and its
//! per-label occupancy, smoothed, sampled at every scan voxel (see the module doc of `labels`).

use std::collections::BTreeMap;

use rayon::prelude::*;
use vge_volume::{Geometry, Voxel, VoxelSlice};

use super::{LabelError, MAX_LABEL_VALUE, MAX_LABELS};
use crate::walk::RaySpace;

/// Label voxels per edge of the blocks whose emptiness lets the resampling skip them.
const BLOCK: usize = 8;

/// The label volume as dense indices (x fastest), the values of the indices (0 first), and
/// each index's voxel count.
#[allow(clippy::type_complexity)]
pub(super) fn dense(
    dims: [usize; 3],
    voxels: VoxelSlice<'_>,
) -> Result<(Vec<u8>, Vec<u32>, Vec<u64>), LabelError> {
    fn values<T: Voxel>(v: &[T], dims: [usize; 3]) -> Result<BTreeMap<u32, u64>, LabelError> {
        let bad = |i: usize, value: f64| LabelError::NotALabel {
            x: i % dims[0],
            y: (i / dims[0]) % dims[1],
            z: i / (dims[0] * dims[1]),
            value,
        };
        let mut found: BTreeMap<u32, u64> = BTreeMap::new();
        // Runs of one value are the common case: counted without a map lookup each.
        let mut run: Option<(u32, u64)> = None;
        for (i, x) in v.iter().enumerate() {
            let f = x.to_f64();
            let ok = f >= 0.0 && f <= MAX_LABEL_VALUE as f64 && f.fract() == 0.0;
            if !ok {
                return Err(bad(i, f));
            }
            let l = f as u32;
            match &mut run {
                Some((r, n)) if *r == l => *n += 1,
                _ => {
                    if let Some((r, n)) = run.take() {
                        *found.entry(r).or_default() += n;
                    }
                    if found.len() > MAX_LABELS + 1 {
                        return Err(LabelError::TooMany {
                            count: found.len() - found.contains_key(&0) as usize,
                        });
                    }
                    run = Some((l, 1));
                }
            }
        }
        if let Some((r, n)) = run {
            *found.entry(r).or_default() += n;
        }
        Ok(found)
    }
    let found = vge_volume::with_slice!(voxels, v => values(v, dims))?;
    let labels = found.keys().filter(|&&l| l != 0).count();
    if labels > MAX_LABELS {
        return Err(LabelError::TooMany { count: labels });
    }
    let mut vals = vec![0u32];
    let mut counts = vec![found.get(&0).copied().unwrap_or(0)];
    for (&l, &n) in found.iter().filter(|(l, _)| **l != 0) {
        vals.push(l);
        counts.push(n);
    }
    // Every value was checked above: each one is in the table (at most 2^24 entries, 16 MiB,
    // only as long as the largest value).
    let mut index = vec![0u8; *vals.last().unwrap_or(&0) as usize + 1];
    for (i, &l) in vals.iter().enumerate() {
        index[l as usize] = i as u8;
    }
    let dense = vge_volume::with_slice!(voxels, v => v
        .par_iter()
        .map(|x| index[x.to_f64() as usize])
        .collect());
    Ok((dense, vals, counts))
}

/// An error unless `g` is a valid geometry that `voxels` fill exactly (a label volume's or an
/// overlay's).
pub(super) fn check_fill(g: &Geometry, voxels: &VoxelSlice<'_>) -> Result<(), LabelError> {
    g.validate()
        .map_err(|e| LabelError::Geometry(e.to_string()))?;
    if voxels.len() != g.voxel_count().unwrap_or(usize::MAX) {
        return Err(LabelError::Geometry(format!(
            "{} voxels for dimensions {:?}",
            voxels.len(),
            g.dims
        )));
    }
    Ok(())
}

/// The world bounding box of a grid's voxel centres.
fn world_box(g: &Geometry) -> ([f64; 3], [f64; 3]) {
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for c in 0..8 {
        let ijk = [0, 1, 2].map(|a| {
            if c >> a & 1 == 1 {
                (g.dims[a].max(1) - 1) as f64
            } else {
                0.0
            }
        });
        let p = g.index_to_world(ijk);
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    (lo, hi)
}

/// An error unless the label volume's box (widened by half its voxel) meets the scan's.
pub(super) fn check_overlap(labels: &Geometry, scan: &Geometry) -> Result<(), LabelError> {
    let (llo, lhi) = world_box(labels);
    let (slo, shi) = world_box(scan);
    let pad = labels.spacing.iter().fold(0.0f64, |m, &s| m.max(s)) * 0.5;
    let meets = (0..3).all(|a| llo[a] - pad <= shi[a] && slo[a] <= lhi[a] + pad);
    if meets {
        Ok(())
    } else {
        Err(LabelError::NoOverlap {
            label_lo: llo,
            label_hi: lhi,
            scan_lo: slo,
            scan_hi: shi,
        })
    }
}

/// The weights of the four label voxels `b - 1 ..= b + 2` along one axis for a point at
/// fraction `f` past voxel `b`: the trilinear blend of voxels `b` and `b + 1`, each smoothed by
/// the binomial kernel (1, 2, 1) / 4.
fn weights(f: f64) -> [f64; 4] {
    let g = 1.0 - f;
    [0.25 * g, 0.5 * g + 0.25 * f, 0.25 * g + 0.5 * f, 0.25 * f]
}

/// Per scan voxel (stored dims `dims`, x fastest) the word `index << 8 | occupancy` of the
/// label with the highest smoothed occupancy there (0 where no label is near).
pub(super) fn onto(
    labels: &Geometry,
    dense: &[u8],
    count: usize,
    scan: &Geometry,
    dims: [usize; 3],
) -> Vec<u16> {
    let ld = labels.dims;
    // Which blocks of the label volume hold a label: most of a volume is far from every label.
    let bd = ld.map(|n| n.div_ceil(BLOCK));
    let mut occupied = vec![false; bd[0] * bd[1] * bd[2]];
    for (i, &l) in dense.iter().enumerate() {
        if l != 0 {
            let (x, y, z) = (i % ld[0], (i / ld[0]) % ld[1], i / (ld[0] * ld[1]));
            occupied[x / BLOCK + bd[0] * (y / BLOCK + bd[1] * (z / BLOCK))] = true;
        }
    }
    let space = RaySpace::new(labels);
    let to_label = |ijk: [usize; 3]| {
        // A one-voxel-thin scan axis is stored twice: both copies are voxel 0.
        let v = [0, 1, 2].map(|a| ijk[a].min(scan.dims[a].max(1) - 1) as f64);
        space.to_index(scan.index_to_world(v))
    };
    let mut words = vec![0u16; dims[0] * dims[1] * dims[2]];
    let plane = dims[0] * dims[1];
    words
        .par_chunks_mut(plane)
        .enumerate()
        .for_each(|(z, out)| {
            let mut acc = vec![0.0f64; count];
            for y in 0..dims[1] {
                for x in 0..dims[0] {
                    let q = to_label([x, y, z]);
                    out[x + dims[0] * y] = voxel_word(q, ld, dense, &occupied, bd, &mut acc);
                }
            }
        });
    words
}

/// The word of a scan voxel at label index-space point `q` (see [`onto`]); `acc` is scratch,
/// one entry per label index, left zeroed.
fn voxel_word(
    q: [f64; 3],
    ld: [usize; 3],
    dense: &[u8],
    occupied: &[bool],
    bd: [usize; 3],
    acc: &mut [f64],
) -> u16 {
    if q.iter().any(|c| !c.is_finite()) {
        return 0;
    }
    let b = q.map(|c| c.floor());
    // The 4 label voxels along each axis: b - 1 ..= b + 2, those inside the label volume.
    let lo = [0, 1, 2].map(|a| (b[a] - 1.0).max(0.0));
    let hi = [0, 1, 2].map(|a| (b[a] + 2.0).min((ld[a] - 1) as f64));
    if (0..3).any(|a| lo[a] > hi[a]) {
        return 0;
    }
    let (lo, hi) = (lo.map(|v| v as usize), hi.map(|v| v as usize));
    let near = (lo[2] / BLOCK..=hi[2] / BLOCK).any(|bz| {
        (lo[1] / BLOCK..=hi[1] / BLOCK).any(|by| {
            (lo[0] / BLOCK..=hi[0] / BLOCK).any(|bx| occupied[bx + bd[0] * (by + bd[1] * bz)])
        })
    });
    if !near {
        return 0;
    }
    let w = [0, 1, 2].map(|a| weights(q[a] - b[a]));
    let mut any = false;
    for z in lo[2]..=hi[2] {
        let wz = w[2][(z as f64 - b[2] + 1.0) as usize];
        for y in lo[1]..=hi[1] {
            let wy = wz * w[1][(y as f64 - b[1] + 1.0) as usize];
            let row = ld[0] * (y + ld[1] * z);
            for x in lo[0]..=hi[0] {
                let l = dense[row + x] as usize;
                if l != 0 {
                    acc[l] += wy * w[0][(x as f64 - b[0] + 1.0) as usize];
                    any = true;
                }
            }
        }
    }
    if !any {
        return 0;
    }
    // The largest occupancy (the lowest index among equals), and the scratch cleared.
    let (mut best, mut occ) = (0usize, 0.0f64);
    for (l, a) in acc.iter_mut().enumerate() {
        if *a > occ {
            (best, occ) = (l, *a);
        }
        *a = 0.0;
    }
    let byte = (occ * 255.0).round().clamp(0.0, 255.0) as u16;
    if byte == 0 {
        0
    } else {
        (best as u16) << 8 | byte
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_weights_are_a_partition_of_unity() {
        for f in [0.0, 0.25, 0.5, 0.9, 1.0] {
            let w = weights(f);
            assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12, "{f}: {w:?}");
        }
        assert_eq!(weights(0.0), [0.25, 0.5, 0.25, 0.0]);
    }

    #[test]
    fn values_are_checked_and_numbered() {
        let v: Vec<i16> = vec![0, 7, 7, 300, 0, 7, 0, 0];
        let (d, vals, counts) = dense([2, 2, 2], VoxelSlice::I16(&v)).unwrap();
        assert_eq!(vals, [0, 7, 300]);
        assert_eq!(counts, [4, 3, 1]);
        assert_eq!(d, [0, 1, 1, 2, 0, 1, 0, 0]);
        let e = dense([2, 2, 2], VoxelSlice::I16(&[0, 0, 0, -1, 0, 0, 0, 0])).unwrap_err();
        assert_eq!(
            e,
            LabelError::NotALabel {
                x: 1,
                y: 1,
                z: 0,
                value: -1.0
            }
        );
        let f = [0.0f32, 1.0, 2.5, 0.0];
        let e = dense([4, 1, 1], VoxelSlice::F32(&f)).unwrap_err();
        assert!(e.to_string().contains("(2, 0, 0) has the value 2.5"), "{e}");
        let many: Vec<u16> = (0..300).collect();
        let e = dense([300, 1, 1], VoxelSlice::U16(&many)).unwrap_err();
        assert!(matches!(e, LabelError::TooMany { .. }), "{e}");
        let huge = [0u32, 1 << 24];
        assert!(dense([2, 1, 1], VoxelSlice::U32(&huge)).is_err());
    }
}
