//! A box of a series ([`LoadOptions::region`]), a brick of a distributed render: every file's
//! header is read, since the order, spacing and rescale of all the slices place the box (a header
//! read, of a file's first bytes up to its pixel data where they suffice), but only the files of
//! the box's slices are decoded, their frames cut to the box's x and y. The result is the whole
//! series read and cut, voxel for voxel: the voxel type after the rescale is the whole series'
//! (see [`rescale`](super::rescale)), settled by the headers and the box's own values where they
//! agree, else by the values of every slice, the others decoded for their range only.

use std::cell::Cell;
use std::fmt::Write as _;
use std::path::Path;

use rayon::prelude::*;
use vge_volume::{Geometry, Volume, Voxel, VoxelData, with_voxels};

use super::PROGRESS_FILES;
use super::pixels::read_pixels;
use super::rescale::{Outside, rescale, stored_bound};
use super::series::{SliceRef, Stack, assemble, decode, files_used};
use crate::error::{Location, Result};
use crate::payload::check_dims;
use crate::{LoadOptions, Region, RegionRead, clamp_region, progress, volume_error};

/// A box read from a series.
pub(super) struct BoxRead {
    /// The box's voxels, placed where they lie.
    pub(super) volume: Volume,
    /// The files decoded for them, in slice order.
    pub(super) used: Vec<usize>,
    /// Where the box lies in the whole.
    pub(super) at: RegionRead,
    /// What was decoded, for the notes.
    pub(super) note: String,
}

/// The smallest and largest of two ranges.
fn union(a: (f64, f64), b: (f64, f64)) -> (f64, f64) {
    (a.0.min(b.0), a.1.max(b.1))
}

/// Reads the box `want` (cut to the volume) of the series whose slices, in order, are `sorted`
/// and whose whole volume is placed as `whole`.
pub(super) fn read(
    stack: &Stack<'_>,
    sorted: &[SliceRef],
    whole: &Geometry,
    want: &Region,
    set: &Path,
    opts: &LoadOptions,
    warnings: &mut Vec<String>,
) -> Result<BoxRead> {
    let r = clamp_region(set, want, whole.dims)?;
    let n = [0, 1, 2].map(|a| r.hi[a] - r.lo[a]);
    check_dims(set, Location::File, n.map(|d| d as u64), opts.max_voxels)?;
    let slices = &sorted[r.lo[2]..r.hi[2]];
    let used = files_used(slices);
    let parts = decode(stack, &used, opts)?;
    // Every frame of a file decoded counts toward the series' range, should the type need it.
    let decoded = parts
        .values()
        .map(stored_range)
        .fold((f64::INFINITY, f64::NEG_INFINITY), union);
    let [nx, ny, _] = whole.dims;
    let data = assemble(
        &parts,
        slices,
        (nx, ny),
        (r.lo[0]..r.hi[0], r.lo[1]..r.hi[1]),
    );
    drop(parts);
    // Placed as `Volume::region` places a box of the whole.
    let mut g = whole.clone();
    g.dims = n;
    g.origin = whole.index_to_world(r.lo.map(|x| x as f64));
    let volume = Volume::new(g, data).map_err(|e| volume_error(set, Location::File, e))?;

    let mut in_box = vec![false; stack.infos.len()];
    for &i in &used {
        in_box[i] = true;
    }
    let others: Vec<usize> = files_used(sorted)
        .into_iter()
        .filter(|&i| !in_box[i])
        .collect();
    let ranged = Cell::new(false);
    let range = || {
        ranged.set(true);
        Ok(ranges(stack, &others, opts)?
            .into_iter()
            .fold(decoded, union))
    };
    let outside = Outside {
        bound: stored_bound(stack, sorted),
        range: &range,
    };
    let volume = rescale(
        volume,
        stack,
        sorted,
        r.lo[2],
        Some(&outside),
        set,
        warnings,
    )?;

    let mut note = format!(
        "the region's {} of {} slices were decoded, from {} file(s)",
        n[2],
        sorted.len(),
        used.len()
    );
    if ranged.get() && !others.is_empty() {
        let _ = write!(
            note,
            "; the voxel type after the rescale depends on the values of every slice, which \
             BitsStored {} leaves open, so the {} other file(s) were decoded for their range \
             only",
            stack.reference().bits_stored,
            others.len()
        );
    }
    Ok(BoxRead {
        volume,
        used,
        at: RegionRead {
            whole: whole.clone(),
            lo: r.lo,
        },
        note,
    })
}

/// The range of the stored values of each of `files`, decoded in parallel and not kept; the first
/// error in file order wins.
fn ranges(stack: &Stack<'_>, files: &[usize], opts: &LoadOptions) -> Result<Vec<(f64, f64)>> {
    let pb = progress::bar(
        files.len() as u64,
        "DICOM value ranges",
        opts.progress && files.len() > PROGRESS_FILES,
    );
    let found: Vec<Result<(f64, f64)>> = files
        .par_iter()
        .map(|&i| {
            let r = read_pixels(&stack.infos[i], stack.image(i)).map(|d| stored_range(&d));
            pb.inc(1);
            r
        })
        .collect();
    pb.finish_and_clear();
    found.into_iter().collect()
}

/// The smallest and largest of stored values (integers: decoding gives no other kind), compared
/// in their own type.
fn stored_range(d: &VoxelData) -> (f64, f64) {
    fn go<T: Voxel>(v: &[T]) -> (f64, f64) {
        let Some(&first) = v.first() else {
            return (f64::INFINITY, f64::NEG_INFINITY);
        };
        let (lo, hi) = v.iter().fold((first, first), |(lo, hi), &x| {
            (if x < lo { x } else { lo }, if x > hi { x } else { hi })
        });
        (lo.to_f64(), hi.to_f64())
    }
    with_voxels!(d, v => go(v))
}
