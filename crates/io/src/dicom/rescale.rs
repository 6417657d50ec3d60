//! The modality rescale of a series: one RescaleSlope/RescaleIntercept for all slices, applied by
//! [`Volume::rescaled`], which picks the voxel type from the range of the stored values (u16 CT
//! whose values reach 3272 becomes i16 HU), else each slice its own into f32.
//!
//! A region read holds only its box's slices, yet must come out as the whole series would, cut:
//! in the same voxel type, with the same refusals. Both depend on the range `W` of the stored
//! values of every slice. The region knows two bounds of it: `W` holds the range `B` of the
//! box's own values, and lies within the range `H` that BitsStored and PixelRepresentation allow
//! every file (decoding masks each value to its BitsStored). The choice is monotone in the range:
//! `Volume::rescaled` takes the first type of a fixed order (u8, i8, u16, i16, u32, i32, then
//! f64; or f32, then f64) whose range holds the rescaled values, so a range that holds another
//! never takes an earlier type; and a range rescaled to finite values, or within f32's, holds
//! only ranges that are too. So when `B` and `H` take the same type, `W`, between them, takes it
//! as well, and no other slice's pixel data is needed ([`settled`]). When they differ, `W` itself
//! is found, by decoding the other slices for their range ([`Outside::range`]): cthead is such a
//! series (u16 with BitsStored 16 and intercept -1024: `H` takes i32, its values i16), and no
//! header can tell, since one stored value of 65535 in a slice outside the box would make the
//! whole series i32. The box is then rescaled as if its values spanned `W` ([`rescaled_over`]).

use std::path::Path;

use dicom_dictionary_std::tags;
use vge_volume::{DType, Geometry, Rescale, Volume, Voxel, VoxelData, with_voxels};

use super::attributes::element;
use super::series::{SliceRef, Stack};
use crate::error::Location;
use crate::volume_error;

/// What a region read knows of the stored values of the slices outside its box.
pub(super) struct Outside<'a> {
    /// The range the headers allow the stored values of every slice (`H`).
    pub(super) bound: (f64, f64),
    /// The range of the stored values of every slice (`W`), found by decoding the slices the box
    /// does not hold.
    pub(super) range: &'a dyn Fn() -> crate::Result<(f64, f64)>,
}

/// The range the headers allow the stored values of `slices`: BitsStored bits, signed or not
/// (0 and 1 for 1-bit data), over every file.
pub(super) fn stored_bound(stack: &Stack<'_>, slices: &[SliceRef]) -> (f64, f64) {
    slices
        .iter()
        .map(|s| {
            let img = stack.image(s.file);
            let bits = img.bits_stored as i32;
            if img.bits_allocated == 1 {
                (0.0, 1.0)
            } else if img.signed {
                (-(2f64.powi(bits - 1)), 2f64.powi(bits - 1) - 1.0)
            } else {
                (0.0, 2f64.powi(bits) - 1.0)
            }
        })
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (a, b)| {
            (lo.min(a), hi.max(b))
        })
}

/// The modality rescale of `volume`, the stored values of the slices `sorted[z0..]` (all of them
/// for a whole read; a region read says what it knows of the others in `outside`): one rescale
/// for all slices, else each slice its own into f32 (with a warning).
pub(super) fn rescale(
    volume: Volume,
    stack: &Stack<'_>,
    sorted: &[SliceRef],
    z0: usize,
    outside: Option<&Outside<'_>>,
    set: &Path,
    warnings: &mut Vec<String>,
) -> crate::Result<Volume> {
    let rescales: Vec<Rescale> = sorted
        .iter()
        .map(|s| stack.frame(s).rescale.unwrap_or(Rescale::IDENTITY))
        .collect();
    let own = volume.range();
    if rescales.iter().all(|x| *x == rescales[0]) {
        let r = rescales[0];
        if r.is_identity() {
            return Ok(volume);
        }
        let whole = match outside {
            None => own,
            Some(o) if settled(volume.dtype(), r, own, o.bound) => own,
            Some(o) => (o.range)()?,
        };
        return rescaled_over(volume, r, whole).map_err(|e| {
            volume_error(
                &stack.infos[sorted[0].file].path,
                element(tags::RESCALE_SLOPE),
                e,
            )
        });
    }
    let (lo, hi) = rescales
        .iter()
        .fold((rescales[0], rescales[0]), |(lo, hi), x| {
            (
                if x.slope < lo.slope { *x } else { lo },
                if x.slope > hi.slope { *x } else { hi },
            )
        });
    // Each slice goes to f32: a rescale that takes the stored range past f32's is refused, not
    // turned into infinities.
    let past_f32 = |range: (f64, f64)| {
        rescales.iter().position(|r| {
            let (a, b) = r.range_of(range);
            let f32_max = f32::MAX as f64;
            !(a.abs() <= f32_max && b.abs() <= f32_max)
        })
    };
    let refused = match outside {
        None => past_f32(own).map(|i| (i, own)),
        Some(o) if past_f32(o.bound).is_none() => None,
        Some(o) => {
            let whole = (o.range)()?;
            past_f32(whole).map(|i| (i, whole))
        }
    };
    if let Some((i, (vlo, vhi))) = refused {
        return Err(volume_error(
            &stack.infos[sorted[i].file].path,
            element(tags::RESCALE_SLOPE),
            vge_volume::Error::Rescale(format!(
                "slope {:?} and intercept {:?} take the stored values {vlo}..{vhi} past the largest f32",
                rescales[i].slope, rescales[i].intercept
            )),
        ));
    }
    let [nx, ny, nz] = volume.dims();
    let data = per_slice_rescale(volume.data(), nx * ny, &rescales[z0..z0 + nz]);
    let geometry = volume.geometry().clone();
    let volume = Volume::new(geometry, data).map_err(|e| volume_error(set, Location::File, e))?;
    warnings.push(format!(
        "the slices have different RescaleSlope/RescaleIntercept (e.g. {} / {} and {} / {}); \
         each slice was rescaled by its own values into f32",
        lo.slope, lo.intercept, hi.slope, hi.intercept
    ));
    Ok(volume)
}

/// True when the stored values' own range `own` and the headers' `bound` take the same voxel
/// type under `r` (so every range between them does; see the module's comment).
fn settled(src: DType, r: Rescale, own: (f64, f64), bound: (f64, f64)) -> bool {
    let pick = |range| chosen(src, r, range).ok();
    pick(own).is_some() && pick(own) == pick(bound)
}

/// The voxel type `Volume::rescaled` picks for stored values of type `src` over `range`: the
/// choice itself, made on two voxels holding the range's ends.
fn chosen(src: DType, r: Rescale, (lo, hi): (f64, f64)) -> Result<DType, vge_volume::Error> {
    let ends = VoxelData::F64(vec![lo, hi]).map_to(src, |v| v);
    Volume::new(Geometry::new([2, 1, 1], [1.0; 3]), ends)?
        .rescaled(r)
        .map(|v| v.dtype())
}

/// `volume.rescaled(r)` as if its stored values ranged over `whole`, which holds their range:
/// the type (and the refusal) a volume of those values would get. The two ends ride along through
/// `Volume::rescaled` and are dropped after, so the choice and every value are its own.
fn rescaled_over(
    volume: Volume,
    r: Rescale,
    whole: (f64, f64),
) -> Result<Volume, vge_volume::Error> {
    // Where the box's own range takes the same type, its own rescale is the one.
    let own = chosen(volume.dtype(), r, volume.range()).ok();
    if whole == volume.range() || own.is_some() && own == chosen(volume.dtype(), r, whole).ok() {
        return volume.rescaled(r);
    }
    let geometry = volume.geometry().clone();
    let meta = volume.meta.clone();
    let mut data = volume.into_data();
    let n = data.len();
    with_voxels!(&mut data, v => {
        v.push(Voxel::from_f64(whole.0));
        v.push(Voxel::from_f64(whole.1));
    });
    let padded = Volume::new(Geometry::new([n + 2, 1, 1], [1.0; 3]), data)?.rescaled(r)?;
    let rescale = padded.meta.rescale;
    let mut data = padded.into_data();
    with_voxels!(&mut data, v => v.truncate(n));
    let mut v = Volume::new(geometry, data)?;
    v.meta = meta;
    v.meta.rescale = rescale;
    Ok(v)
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

#[cfg(test)]
mod tests {
    use super::*;

    fn stored(data: VoxelData) -> Volume {
        let n = data.len();
        Volume::new(Geometry::new([n, 1, 1], [1.0; 3]), data).unwrap()
    }

    #[test]
    fn the_choice_is_made_on_the_range_s_ends() {
        let ct = Rescale {
            slope: 1.0,
            intercept: -1024.0,
        };
        assert_eq!(chosen(DType::U16, ct, (0.0, 3272.0)).unwrap(), DType::I16);
        assert_eq!(chosen(DType::U16, ct, (0.0, 65535.0)).unwrap(), DType::I32);
        assert_eq!(chosen(DType::U16, ct, (1024.0, 1100.0)).unwrap(), DType::U8);
        let half = Rescale {
            slope: 0.5,
            intercept: 0.0,
        };
        assert_eq!(chosen(DType::I16, half, (-5.0, 5.0)).unwrap(), DType::F32);
        let huge = Rescale {
            slope: 1e308,
            intercept: 0.0,
        };
        assert!(chosen(DType::U16, huge, (0.0, 65535.0)).is_err());
        assert!(chosen(DType::U16, huge, (0.0, 1.0)).is_ok());
    }

    #[test]
    fn settled_only_when_the_box_and_the_headers_agree() {
        let ct = Rescale {
            slope: 1.0,
            intercept: -1024.0,
        };
        // BitsStored 12 with air in the box: i16 either way.
        assert!(settled(DType::U16, ct, (0.0, 2000.0), (0.0, 4095.0)));
        // BitsStored 16: the headers allow i32, the box takes i16.
        assert!(!settled(DType::U16, ct, (0.0, 2000.0), (0.0, 65535.0)));
        // A box without air takes u8, the headers i16.
        assert!(!settled(DType::U16, ct, (1024.0, 1100.0), (0.0, 4095.0)));
    }

    #[test]
    fn a_part_rescaled_over_the_whole_range_is_the_whole_rescaled_and_cut() {
        let ct = Rescale {
            slope: 1.0,
            intercept: -1024.0,
        };
        let whole = stored(VoxelData::U16(vec![1030, 1100, 0, 40000, 1024]));
        let want = whole.clone().rescaled(ct).unwrap();
        assert_eq!(want.dtype(), DType::I32);
        let part = stored(VoxelData::U16(vec![1030, 1100]));
        let got = rescaled_over(part.clone(), ct, whole.range()).unwrap();
        assert_eq!(got.data(), &VoxelData::I32(vec![6, 76]));
        assert_eq!(got.meta.rescale, Some(ct));
        assert_eq!(got.range(), (6.0, 76.0));
        // By its own range alone the part would be u8.
        assert_eq!(part.rescaled(ct).unwrap().dtype(), DType::U8);
        // A fractional slope past f32: f64 for the whole, so for the part, from the stored values.
        let big = Rescale {
            slope: 1.5e36,
            intercept: 0.25,
        };
        let whole = stored(VoxelData::U16(vec![1, 3, 60000]));
        let want = whole.clone().rescaled(big).unwrap();
        assert_eq!(want.dtype(), DType::F64);
        let got = rescaled_over(stored(VoxelData::U16(vec![1, 3])), big, whole.range()).unwrap();
        assert_eq!(
            got.data(),
            &VoxelData::F64(vec![1.5e36 + 0.25, 3.0 * 1.5e36 + 0.25])
        );
        // A refusal names the whole range, as the whole volume's would.
        let e = rescaled_over(
            stored(VoxelData::U16(vec![1])),
            Rescale {
                slope: 1e308,
                intercept: 0.0,
            },
            (0.0, 65535.0),
        )
        .unwrap_err();
        assert!(e.to_string().contains("0..65535"), "{e}");
    }

    #[test]
    fn the_header_bound_follows_bits_stored() {
        use crate::dicom::header::{FileInfo, Image};
        let bound = |bits_allocated: u16, bits_stored: u16, signed: bool| {
            let image = Image {
                rows: 1,
                cols: 1,
                bits_allocated,
                bits_stored,
                high_bit: bits_stored - 1,
                signed,
                photometric: "MONOCHROME2".into(),
                frames: vec![crate::dicom::header::Frame {
                    pos: None,
                    iop: None,
                    rescale: None,
                }],
                ipp: None,
                pixel_spacing: None,
                imager_spacing: None,
                thickness: None,
                between: None,
                rescale_type: None,
                dose_units: None,
                modality_lut: false,
            };
            let infos = [FileInfo {
                path: "x.dcm".into(),
                syntax: crate::dicom::syntax::syntax("1.2.840.10008.1.2.1").unwrap(),
                sop_class: None,
                modality: None,
                series_uid: None,
                series_desc: None,
                instance: None,
                image: Some(image),
                unsupported: None,
                headless_note: None,
            }];
            let members = [0];
            let stack = Stack::new(&infos, &members);
            stored_bound(&stack, &stack.slices)
        };
        assert_eq!(bound(16, 12, false), (0.0, 4095.0));
        assert_eq!(bound(16, 16, true), (-32768.0, 32767.0));
        assert_eq!(bound(8, 8, false), (0.0, 255.0));
        assert_eq!(bound(1, 1, false), (0.0, 1.0));
        assert_eq!(bound(32, 32, true), (-2147483648.0, 2147483647.0));
    }
}
