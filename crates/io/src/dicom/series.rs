//! The series: grouping files by SeriesInstanceUID and choosing one, then building its volume:
//! checking that its slices stack (one size and sample type), placing them (see
//! [`geometry`](super::geometry)), decoding the files used (pass 2, in parallel), copying their
//! frames into one volume, the modality rescale (see [`rescale`](super::rescale)), and the notes
//! and warnings the user should read. A region decodes only its slices' files (see
//! [`region`](super::region)).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::ops::Range;
use std::path::{Path, PathBuf};

use dicom_core::Tag;
use dicom_dictionary_std::tags;
use rayon::prelude::*;
use vge_volume::{Geometry, Volume, VoxelData};

use super::attributes::element;
use super::geometry::{common_orientation, direction, normal, pixel_spacing, place_slices};
use super::header::{FileInfo, Frame, Image};
use super::pixels::read_pixels;
use super::rescale::rescale;
use super::{PROGRESS_FILES, region, short};
use crate::error::{Error, ErrorKind, Location, Result};
use crate::payload::check_dims;
use crate::{Format, LoadOptions, Loaded, progress, volume_error};

/// A series: its SeriesInstanceUID (empty if none) and the indices of its files.
pub(super) type Series = (String, Vec<usize>);

/// One z slice: a frame of a file.
#[derive(Clone, Copy, Debug)]
pub(super) struct SliceRef {
    /// Index into the file infos.
    pub(super) file: usize,
    pub(super) frame: usize,
}

/// The files of the chosen series and all their frames, for the steps of [`build`].
pub(super) struct Stack<'a> {
    pub(super) infos: &'a [FileInfo],
    /// Indices into `infos` of the series' files.
    pub(super) members: &'a [usize],
    /// Every frame of every member, in member order.
    pub(super) slices: Vec<SliceRef>,
}

impl<'a> Stack<'a> {
    pub(super) fn new(infos: &'a [FileInfo], members: &'a [usize]) -> Stack<'a> {
        let image = |i: usize| infos[i].image.as_ref().expect("series members are images");
        let slices = members
            .iter()
            .flat_map(|&file| {
                (0..image(file).frames.len()).map(move |frame| SliceRef { file, frame })
            })
            .collect();
        Stack {
            infos,
            members,
            slices,
        }
    }

    /// The image of file `i`.
    pub(super) fn image(&self, i: usize) -> &'a Image {
        self.infos[i]
            .image
            .as_ref()
            .expect("series members are images")
    }

    /// The frame a slice is.
    pub(super) fn frame(&self, s: &SliceRef) -> &'a Frame {
        &self.image(s.file).frames[s.frame]
    }

    /// The first file of the series: the reference the others are compared with.
    pub(super) fn first(&self) -> &'a FileInfo {
        &self.infos[self.members[0]]
    }

    /// The first file's image.
    pub(super) fn reference(&self) -> &'a Image {
        self.image(self.members[0])
    }

    /// "IM0005", or "frame 3 of MF.dcm" for a frame of a multi-frame file.
    pub(super) fn label(&self, s: &SliceRef) -> String {
        if self.image(s.file).frames.len() > 1 {
            format!(
                "frame {} of {}",
                s.frame + 1,
                short(&self.infos[s.file].path)
            )
        } else {
            short(&self.infos[s.file].path)
        }
    }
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

/// A SeriesInstanceUID for messages (files without one form a series of their own).
pub(super) fn uid_label(uid: &str) -> &str {
    if uid.is_empty() {
        "(no SeriesInstanceUID)"
    } else {
        uid
    }
}

/// Series summary for notes: `1.2.3 (113 files, CT, "HEAD")`.
pub(super) fn series_label(uid: &str, members: &[usize], infos: &[FileInfo]) -> String {
    let first = &infos[members[0]];
    let mut s = format!(
        "{} ({} file{}",
        uid_label(uid),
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

/// The files with pixel data grouped by SeriesInstanceUID, in order of first appearance.
pub(super) fn group(infos: &[FileInfo]) -> Vec<Series> {
    let mut series: Vec<Series> = Vec::new();
    for (i, info) in infos.iter().enumerate() {
        if !info.has_pixels() {
            continue;
        }
        let uid = info.series_uid.clone().unwrap_or_default();
        match series.iter_mut().find(|(u, _)| *u == uid) {
            Some((_, v)) => v.push(i),
            None => series.push((uid, vec![i])),
        }
    }
    series
}

/// All series for messages: `1.2.3 (113 files, CT, "HEAD"); 1.2.4 (...)`.
fn listing(series: &[Series], infos: &[FileInfo]) -> String {
    series
        .iter()
        .map(|(u, m)| series_label(u, m, infos))
        .collect::<Vec<_>>()
        .join("; ")
}

/// The series to read: the one asked for with `--series`, else the largest readable one.
pub(super) fn choose(
    series: &[Series],
    infos: &[FileInfo],
    files: &[PathBuf],
    opts: &LoadOptions,
) -> Result<usize> {
    // Readable series first, then the most slices (an unreadable file counts as one).
    let rank = |members: &[usize]| -> (bool, usize) {
        let readable = members.iter().all(|&i| infos[i].unsupported.is_none());
        let slices = members
            .iter()
            .map(|&i| infos[i].image.as_ref().map_or(1, |im| im.frames.len()))
            .sum();
        (readable, slices)
    };
    match &opts.series {
        Some(want) => series
            .iter()
            .position(|(u, _)| u == want.trim())
            .ok_or_else(|| {
                Error::file(
                    ErrorKind::Header,
                    set_path(files),
                    format!(
                        "no series with SeriesInstanceUID '{want}'; the files hold {} series: {}",
                        series.len(),
                        listing(series, infos)
                    ),
                )
            }),
        None => {
            let mut best = 0;
            for (i, (_, m)) in series.iter().enumerate() {
                if rank(m) > rank(&series[best].1) {
                    best = i;
                }
            }
            Ok(best)
        }
    }
}

/// Notes when the files hold several series: which ones, which was read and why, and why the
/// others that cannot be read cannot.
pub(super) fn note_series(
    series: &[Series],
    chosen: usize,
    infos: &[FileInfo],
    opts: &LoadOptions,
    notes: &mut Vec<String>,
) {
    if series.len() <= 1 {
        return;
    }
    notes.push(format!(
        "the files hold {} series: {}; read {}{}",
        series.len(),
        listing(series, infos),
        uid_label(&series[chosen].0),
        if opts.series.is_some() {
            " as asked"
        } else {
            ", the largest readable one (choose another with --series UID)"
        }
    ));
    for (k, (uid, m)) in series.iter().enumerate() {
        if let Some(e) = m.iter().find_map(|&i| infos[i].unsupported.as_ref())
            && k != chosen
        {
            notes.push(format!("series {uid} cannot be read: {e}"));
        }
    }
}

/// Checks the series, orders its slices, decodes them and builds the volume.
pub(super) fn build(
    files: &[PathBuf],
    infos: &[FileInfo],
    members: &[usize],
    opts: &LoadOptions,
    mut notes: Vec<String>,
) -> Result<Loaded> {
    let stack = Stack::new(infos, members);
    let r = stack.reference();
    check_same_format(&stack)?;
    let mut warnings = Vec::new();
    let iop = common_orientation(&stack)?;
    let ps = pixel_spacing(&stack, &mut warnings)?;
    let n_dir = iop.map(|o| normal(&o));
    let placed = place_slices(&stack, n_dir, ps, &mut notes, &mut warnings)?;
    let direction = direction(iop, n_dir, &mut notes);
    let sorted: Vec<SliceRef> = placed.order.iter().map(|&k| stack.slices[k]).collect();

    let set = set_path(files);
    let whole = Geometry {
        dims: [r.cols, r.rows, sorted.len()],
        spacing: [ps[1], ps[0], placed.dz],
        origin: placed.origin,
        direction,
    };
    let (mut volume, slices, used, region) = match &opts.region {
        None => {
            let (volume, used) = read_whole(&stack, &sorted, whole, &set, opts, &mut warnings)?;
            (volume, &sorted[..], used, None)
        }
        Some(want) => {
            let b = region::read(&stack, &sorted, &whole, want, &set, opts, &mut warnings)?;
            notes.push(b.note);
            let slices = &sorted[b.at.lo[2]..b.at.lo[2] + b.volume.dims()[2]];
            (b.volume, slices, b.used, Some(b.at))
        }
    };
    describe(&mut volume, &stack, &sorted, warnings, &mut notes);
    note_files_read(&stack, slices, &used, &mut notes);
    Ok(Loaded {
        volume,
        format: Format::Dicom,
        files: used.iter().map(|&i| infos[i].path.clone()).collect(),
        notes,
        region,
        series: None,
    })
}

/// The whole series: every file decoded, its frames in slice order, rescaled; and the files used.
fn read_whole(
    stack: &Stack<'_>,
    sorted: &[SliceRef],
    whole: Geometry,
    set: &Path,
    opts: &LoadOptions,
    warnings: &mut Vec<String>,
) -> Result<(Volume, Vec<usize>)> {
    check_dims(
        set,
        Location::File,
        whole.dims.map(|d| d as u64),
        opts.max_voxels,
    )?;
    let used = files_used(sorted);
    let parts = decode(stack, &used, opts)?;
    let [nx, ny, _] = whole.dims;
    let data = assemble(&parts, sorted, (nx, ny), (0..nx, 0..ny));
    let volume = Volume::new(whole, data).map_err(|e| volume_error(set, Location::File, e))?;
    let volume = rescale(volume, stack, sorted, 0, None, set, warnings)?;
    Ok((volume, used))
}

/// Same image size and sample type everywhere: slices that differ cannot be stacked.
fn check_same_format(stack: &Stack<'_>) -> Result<()> {
    let r = stack.reference();
    for &i in &stack.members[1..] {
        let m = stack.image(i);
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
                    &stack.infos[i].path,
                    element(tag),
                    format!(
                        "is {got} here but {want} in {} of the same series; slices of different \
                         size or type cannot be stacked",
                        short(&stack.first().path)
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// The files the sorted slices come from, each once, in slice order.
pub(super) fn files_used(sorted: &[SliceRef]) -> Vec<usize> {
    let mut used: Vec<usize> = Vec::new();
    for s in sorted {
        if !used.contains(&s.file) {
            used.push(s.file);
        }
    }
    used
}

/// Pass 2: the stored values of the files used, in parallel; the first error in file order wins.
pub(super) fn decode(
    stack: &Stack<'_>,
    used: &[usize],
    opts: &LoadOptions,
) -> Result<BTreeMap<usize, VoxelData>> {
    let pb = progress::bar(
        used.len() as u64,
        "DICOM slices",
        opts.progress && used.len() > PROGRESS_FILES,
    );
    let decoded: Vec<Result<VoxelData>> = used
        .par_iter()
        .map(|&i| {
            let r = read_pixels(&stack.infos[i], stack.image(i));
            pb.inc(1);
            r
        })
        .collect();
    pb.finish_and_clear();
    let mut parts: BTreeMap<usize, VoxelData> = BTreeMap::new();
    for (&i, d) in used.iter().zip(decoded) {
        parts.insert(i, d?);
    }
    Ok(parts)
}

/// The volume's units, modality and warnings, and the notes on how values are to be read.
fn describe(
    volume: &mut Volume,
    stack: &Stack<'_>,
    sorted: &[SliceRef],
    mut warnings: Vec<String>,
    notes: &mut Vec<String>,
) {
    let r = stack.reference();
    let any_rescale = sorted.iter().any(|s| stack.frame(s).rescale.is_some());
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
    let modality = stack.first().modality.clone();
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
}

/// Notes on the files read: how files without meta information were read, and a summary of the
/// slices, files, series and transfer syntaxes.
fn note_files_read(
    stack: &Stack<'_>,
    sorted: &[SliceRef],
    used: &[usize],
    notes: &mut Vec<String>,
) {
    let infos = stack.infos;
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
    for &i in used {
        if !names.contains(&infos[i].syntax.name) {
            names.push(infos[i].syntax.name);
        }
    }
    let first = stack.first();
    notes.push(format!(
        "{} slice(s) from {} DICOM file(s) of series {}; transfer syntax {}",
        sorted.len(),
        used.len(),
        series_label(
            first.series_uid.as_deref().unwrap_or(""),
            stack.members,
            infos
        ),
        names.join(", ")
    ));
}

/// Copies the columns `xs` and rows `ys` of the frames (`cols` x `rows`) of `slices` from the
/// decoded files into one volume, in slice order.
pub(super) fn assemble(
    parts: &BTreeMap<usize, VoxelData>,
    slices: &[SliceRef],
    (cols, rows): (usize, usize),
    (xs, ys): (Range<usize>, Range<usize>),
) -> VoxelData {
    let frame_len = cols * rows;
    let total = slices.len() * xs.len() * ys.len();
    macro_rules! gather {
        ($variant:ident) => {{
            let mut out = Vec::with_capacity(total);
            for s in slices {
                if let Some(VoxelData::$variant(v)) = parts.get(&s.file) {
                    let frame = &v[s.frame * frame_len..(s.frame + 1) * frame_len];
                    if xs.len() == cols {
                        out.extend_from_slice(&frame[ys.start * cols..ys.end * cols]);
                    } else {
                        for y in ys.clone() {
                            out.extend_from_slice(&frame[y * cols + xs.start..y * cols + xs.end]);
                        }
                    }
                }
            }
            VoxelData::$variant(out)
        }};
    }
    // All parts share one type: BitsAllocated and PixelRepresentation were checked equal.
    match parts.get(&slices[0].file) {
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
