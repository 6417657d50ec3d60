//! The series: checking that its slices stack (one size, sample type, orientation and pixel
//! spacing), ordering them, decoding the files used (pass 2, in parallel), copying their frames
//! into one volume, and the modality rescale (one for all slices, else each slice its own into
//! f32), with the notes and warnings the user should read.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use dicom_core::Tag;
use dicom_dictionary_std::tags;
use rayon::prelude::*;
use vge_volume::{Geometry, Rescale, Volume, Voxel, VoxelData, with_voxels};

use super::attributes::element;
use super::geometry::{
    dot, duplicate, irregular_warning, normal, slice_spacing, sort_by_projection,
};
use super::header::FileInfo;
use super::pixels::read_pixels;
use super::{PROGRESS_FILES, short};
use crate::error::{Error, ErrorKind, Location, Result};
use crate::payload::check_dims;
use crate::{Format, LoadOptions, Loaded, progress, volume_error};

/// Tolerance on orientation cosines and pixel spacing when comparing slices.
const GEOMETRY_TOLERANCE: f64 = 1e-4;

/// One z slice: a frame of a file.
#[derive(Clone, Copy, Debug)]
struct SliceRef {
    /// Index into the file infos.
    file: usize,
    frame: usize,
}

/// The path to name in errors about the set of files.
pub(super) fn set_path(files: &[PathBuf]) -> PathBuf {
    if files.len() == 1 {
        files[0].clone()
    } else {
        files[0]
            .parent()
            .map_or_else(|| files[0].clone(), Path::to_path_buf)
    }
}

/// Series summary for notes: `1.2.3 (113 files, CT, "HEAD")`.
pub(super) fn series_label(uid: &str, members: &[usize], infos: &[FileInfo]) -> String {
    let first = &infos[members[0]];
    let mut s = format!(
        "{} ({} file{}",
        if uid.is_empty() {
            "(no SeriesInstanceUID)"
        } else {
            uid
        },
        members.len(),
        if members.len() == 1 { "" } else { "s" }
    );
    if let Some(m) = &first.modality {
        let _ = write!(s, ", {m}");
    }
    if let Some(d) = &first.series_desc {
        let _ = write!(s, ", \"{d}\"");
    }
    s.push(')');
    s
}

/// Checks the series, orders its slices, decodes them and builds the volume.
pub(super) fn build(
    files: &[PathBuf],
    infos: &[FileInfo],
    members: &[usize],
    opts: &LoadOptions,
    mut notes: Vec<String>,
) -> Result<Loaded> {
    let img = |i: usize| infos[i].image.as_ref().expect("series members are images");
    let first = &infos[members[0]];
    let r = img(members[0]);

    // Same image size and sample type everywhere.
    for &i in &members[1..] {
        let m = img(i);
        let checks: [(Tag, i64, i64); 4] = [
            (tags::ROWS, m.rows as i64, r.rows as i64),
            (tags::COLUMNS, m.cols as i64, r.cols as i64),
            (
                tags::BITS_ALLOCATED,
                m.bits_allocated as i64,
                r.bits_allocated as i64,
            ),
            (tags::PIXEL_REPRESENTATION, m.signed as i64, r.signed as i64),
        ];
        for (tag, got, want) in checks {
            if got != want {
                return Err(Error::new(
                    ErrorKind::Header,
                    &infos[i].path,
                    element(tag),
                    format!(
                        "is {got} here but {want} in {} of the same series; slices of different \
                         size or type cannot be stacked",
                        short(&first.path)
                    ),
                ));
            }
        }
    }

    let slices: Vec<SliceRef> = members
        .iter()
        .flat_map(|&file| (0..img(file).frames.len()).map(move |frame| SliceRef { file, frame }))
        .collect();
    let frame_of = |s: &SliceRef| &img(s.file).frames[s.frame];
    let mut warnings = Vec::new();

    // Orientation: one for all slices.
    let iop = slices.iter().find_map(|s| frame_of(s).iop);
    if let Some(o) = iop {
        for s in &slices {
            if let Some(x) = frame_of(s).iop
                && x.iter()
                    .zip(o.iter())
                    .any(|(a, b)| (a - b).abs() > GEOMETRY_TOLERANCE)
            {
                return Err(Error::new(
                    ErrorKind::Header,
                    &infos[s.file].path,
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

    // Pixel spacing: one for all files.
    let spacing_of = |i: usize| img(i).pixel_spacing.or(img(i).imager_spacing);
    let ps = spacing_of(members[0]);
    for &i in members {
        if let (Some(a), Some(b)) = (spacing_of(i), ps)
            && ((a[0] - b[0]).abs() > GEOMETRY_TOLERANCE * b[0]
                || (a[1] - b[1]).abs() > GEOMETRY_TOLERANCE * b[1])
        {
            return Err(Error::new(
                ErrorKind::Header,
                &infos[i].path,
                element(tags::PIXEL_SPACING),
                format!(
                    "{}\\{} differs from {}\\{} in {}",
                    a[0],
                    a[1],
                    b[0],
                    b[1],
                    short(&first.path)
                ),
            ));
        }
    }
    let ps = match (r.pixel_spacing, r.imager_spacing) {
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
    };

    // Order along the normal.
    let n_dir = iop.map(|o| normal(&o));
    let positions: Option<Vec<[f64; 3]>> = slices.iter().map(|s| frame_of(s).pos).collect();
    let slice_label = |s: &SliceRef| {
        if img(s.file).frames.len() > 1 {
            format!("frame {} of {}", s.frame + 1, short(&infos[s.file].path))
        } else {
            short(&infos[s.file].path)
        }
    };
    let (order, dz, origin) = match (&positions, n_dir) {
        (Some(pos), Some(nv)) if slices.len() > 1 => {
            let (order, sorted) = sort_by_projection(pos, nv);
            if let Some((a, b)) = duplicate(&sorted) {
                let (sa, sb) = (&slices[order[a]], &slices[order[b]]);
                return Err(Error::new(
                    ErrorKind::Header,
                    &infos[sb.file].path,
                    element(tags::IMAGE_POSITION_PATIENT),
                    format!(
                        "{} is at the same position along the slice normal ({:.3} mm) as {}; \
                         duplicate slices (or a series of several phases or echoes) cannot be stacked",
                        slice_label(sb),
                        sorted[b],
                        slice_label(sa)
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
            (order, sp.median, origin)
        }
        _ => {
            let mut order: Vec<usize> = (0..slices.len()).collect();
            if slices.len() > 1 {
                // Files by InstanceNumber (then name), frames in file order.
                order.sort_by_key(|&k| {
                    let s = &slices[k];
                    (infos[s.file].instance.unwrap_or(i64::MAX), s.file, s.frame)
                });
                notes.push(if positions.is_none() {
                    if members.len() > 1 {
                        "some slices have no ImagePositionPatient: slices ordered by InstanceNumber"
                            .to_string()
                    } else {
                        "the frames have no positions of their own: frames taken in file order"
                            .to_string()
                    }
                } else {
                    "no ImageOrientationPatient: slices ordered by InstanceNumber".to_string()
                });
            }
            let dz = r.between.or(r.thickness);
            let dz = match dz {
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
            let origin = frame_of(s0).pos.or(img(s0.file).ipp).unwrap_or([0.0; 3]);
            (order, dz, origin)
        }
    };
    let dz = if slices.len() == 1 {
        r.thickness.or(r.between).unwrap_or(1.0)
    } else {
        dz
    };
    let direction = match (iop, n_dir) {
        (Some(o), Some(nv)) => [
            [o[0], o[3], nv[0]],
            [o[1], o[4], nv[1]],
            [o[2], o[5], nv[2]],
        ],
        _ => {
            notes.push("no ImageOrientationPatient: axis-aligned orientation assumed".to_string());
            vge_volume::IDENTITY
        }
    };
    let sorted: Vec<SliceRef> = order.iter().map(|&k| slices[k]).collect();

    let set = set_path(files);
    let dims = [r.cols as u64, r.rows as u64, sorted.len() as u64];
    let total = check_dims(&set, Location::File, dims, opts.max_voxels)?;

    // Pass 2: pixels of the files used, in parallel.
    let mut used: Vec<usize> = Vec::new();
    for s in &sorted {
        if !used.contains(&s.file) {
            used.push(s.file);
        }
    }
    let pb = progress::bar(
        used.len() as u64,
        "DICOM slices",
        opts.progress && used.len() > PROGRESS_FILES,
    );
    let decoded: Vec<Result<VoxelData>> = used
        .par_iter()
        .map(|&i| {
            let r = read_pixels(&infos[i], img(i));
            pb.inc(1);
            r
        })
        .collect();
    pb.finish_and_clear();
    let mut parts: BTreeMap<usize, VoxelData> = BTreeMap::new();
    for (&i, d) in used.iter().zip(decoded) {
        parts.insert(i, d?);
    }
    let frame_len = r.rows * r.cols;
    let data = assemble(&parts, &sorted, frame_len, total);

    let geometry = Geometry {
        dims: [r.cols, r.rows, sorted.len()],
        spacing: [ps[1], ps[0], dz],
        origin,
        direction,
    };
    let mut volume =
        Volume::new(geometry, data).map_err(|e| volume_error(&set, Location::File, e))?;

    // Rescale: one for all slices, else each slice its own into f32.
    let rescales: Vec<Rescale> = sorted
        .iter()
        .map(|s| frame_of(s).rescale.unwrap_or(Rescale::IDENTITY))
        .collect();
    let any_rescale = sorted.iter().any(|s| frame_of(s).rescale.is_some());
    if rescales.iter().all(|x| *x == rescales[0]) {
        if !rescales[0].is_identity() {
            volume = volume.rescaled(rescales[0]).map_err(|e| {
                volume_error(&infos[sorted[0].file].path, element(tags::RESCALE_SLOPE), e)
            })?;
        }
    } else {
        let (lo, hi) = rescales
            .iter()
            .fold((rescales[0], rescales[0]), |(lo, hi), x| {
                (
                    if x.slope < lo.slope { *x } else { lo },
                    if x.slope > hi.slope { *x } else { hi },
                )
            });
        let data = per_slice_rescale(volume.data(), frame_len, &rescales);
        let geometry = volume.geometry().clone();
        volume = Volume::new(geometry, data).map_err(|e| volume_error(&set, Location::File, e))?;
        warnings.push(format!(
            "the slices have different RescaleSlope/RescaleIntercept (e.g. {} / {} and {} / {}); \
             each slice was rescaled by its own values into f32",
            lo.slope, lo.intercept, hi.slope, hi.intercept
        ));
    }
    if r.modality_lut && !any_rescale {
        warnings.push(
            "a Modality LUT Sequence (0028,3000) is present but not applied: values are stored values"
                .to_string(),
        );
    }
    if r.photometric == "MONOCHROME1" {
        notes.push(
            "MONOCHROME1: viewers show higher values darker; the values are kept as stored"
                .to_string(),
        );
    }
    let modality = first.modality.clone();
    volume.meta.units = if let Some(t) = &r.rescale_type {
        Some(t.clone())
    } else if modality.as_deref() == Some("CT") {
        Some("HU".to_string())
    } else if r.dose_units.as_deref() == Some("GY") {
        Some("Gy".to_string())
    } else {
        None
    };
    volume.meta.modality = modality;
    volume.meta.warnings.extend(warnings);

    let headless: Vec<&String> = used
        .iter()
        .filter_map(|&i| infos[i].headless_note.as_ref())
        .collect();
    if let Some(n) = headless.first() {
        notes.push(if headless.len() > 1 {
            format!("{n} (and {} more such files)", headless.len() - 1)
        } else {
            n.to_string()
        });
    }
    let mut names: Vec<&str> = Vec::new();
    for &i in &used {
        if !names.contains(&infos[i].syntax.name) {
            names.push(infos[i].syntax.name);
        }
    }
    notes.push(format!(
        "{} slice(s) from {} DICOM file(s) of series {}; transfer syntax {}",
        sorted.len(),
        used.len(),
        series_label(first.series_uid.as_deref().unwrap_or(""), members, infos),
        names.join(", ")
    ));
    Ok(Loaded {
        volume,
        format: Format::Dicom,
        files: used.iter().map(|&i| infos[i].path.clone()).collect(),
        notes,
    })
}

/// Copies the frames of the decoded files into one volume in slice order.
fn assemble(
    parts: &BTreeMap<usize, VoxelData>,
    sorted: &[SliceRef],
    frame_len: usize,
    total: usize,
) -> VoxelData {
    macro_rules! gather {
        ($variant:ident) => {{
            let mut out = Vec::with_capacity(total);
            for s in sorted {
                if let Some(VoxelData::$variant(v)) = parts.get(&s.file) {
                    out.extend_from_slice(&v[s.frame * frame_len..(s.frame + 1) * frame_len]);
                }
            }
            VoxelData::$variant(out)
        }};
    }
    // All parts share one type: BitsAllocated and PixelRepresentation were checked equal.
    match parts.get(&sorted[0].file) {
        Some(VoxelData::U8(_)) | None => gather!(U8),
        Some(VoxelData::I8(_)) => gather!(I8),
        Some(VoxelData::U16(_)) => gather!(U16),
        Some(VoxelData::I16(_)) => gather!(I16),
        Some(VoxelData::U32(_)) => gather!(U32),
        Some(VoxelData::I32(_)) => gather!(I32),
        Some(VoxelData::F32(_)) => gather!(F32),
        Some(VoxelData::F64(_)) => gather!(F64),
    }
}

/// Rescales each slice by its own slope and intercept into f32.
fn per_slice_rescale(data: &VoxelData, frame_len: usize, rescales: &[Rescale]) -> VoxelData {
    fn go<T: Voxel>(v: &[T], frame_len: usize, rs: &[Rescale]) -> Vec<f32> {
        v.chunks(frame_len)
            .zip(rs)
            .flat_map(|(c, r)| {
                c.iter()
                    .map(move |x| (x.to_f64() * r.slope + r.intercept) as f32)
            })
            .collect()
    }
    VoxelData::F32(with_voxels!(data, v => go(v, frame_len, rescales)))
}
