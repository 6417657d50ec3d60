//! The DICOM reader against real files: the CThead series, pydicom's sample files in many
//! encodings, an irregular series, broken files, and folders put together from them.

mod common;

use std::fs;
use std::path::{Path, PathBuf};

use vge_io::{ErrorKind, Format, Loaded, Location, RawParams};
use vge_volume::{DType, VoxelData};

fn load(p: &Path) -> vge_io::Result<Loaded> {
    vge_io::load(p, &common::opts())
}

fn single(root: &Path, name: &str) -> PathBuf {
    root.join("dicom-samples/single").join(name)
}

/// Copies `n` files of cthead-dicom (in name order, which is not slice order) into `dir`.
fn copy_cthead(root: &Path, dir: &Path, n: usize) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = fs::read_dir(root.join("cthead-dicom"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "dcm"))
        .collect();
    files.sort();
    files
        .iter()
        .take(n)
        .map(|f| {
            let to = dir.join(f.file_name().unwrap());
            fs::copy(f, &to).unwrap();
            to
        })
        .collect()
}

fn assert_names_file(e: &vge_io::Error, name: &str) {
    assert_eq!(e.path().file_name().unwrap(), name, "{e}");
    assert!(e.to_string().contains(name), "{e}");
}

#[test]
fn cthead_dicom_is_the_raw_cthead_in_hounsfield_units() {
    let Some(root) = common::datasets() else {
        return;
    };
    let dicom = load(&root.join("cthead-dicom")).unwrap();
    assert_eq!(dicom.format, Format::Dicom);
    let v = &dicom.volume;
    assert_eq!(v.dims(), [256, 256, 113]);
    assert_eq!(v.spacing(), [1.0, 1.0, 2.0]);
    assert_eq!(v.dtype(), DType::I16);
    assert_eq!(v.range(), (-1024.0, 2248.0));
    assert_eq!(v.meta.units.as_deref(), Some("HU"));
    assert_eq!(v.meta.modality.as_deref(), Some("CT"));
    let r = v.meta.rescale.expect("the rescale is recorded");
    assert_eq!((r.slope, r.intercept), (1.0, -1024.0));
    assert!(v.meta.warnings.is_empty(), "{:?}", v.meta.warnings);
    assert_eq!(v.geometry().direction, vge_volume::IDENTITY);
    assert_eq!(v.geometry().origin[2], 0.0);
    assert_eq!(dicom.files.len(), 113);

    let raw_opts = vge_io::LoadOptions {
        raw: Some(RawParams {
            dims: [256, 256, 113],
            dtype: DType::U16,
            big_endian: true,
            spacing: Some([1.0, 1.0, 2.0]),
            offset: 0,
            rescale: None,
            units: None,
        }),
        ..common::opts()
    };
    let raw = vge_io::load(&root.join("cthead"), &raw_opts).unwrap();
    let (VoxelData::I16(hu), VoxelData::U16(stored)) = (v.data(), raw.volume.data()) else {
        panic!("unexpected types {} and {}", v.dtype(), raw.volume.dtype());
    };
    assert_eq!(hu.len(), stored.len());
    // Slice k by ascending position is CThead.(113-k): CThead.1, the crown, lies highest (superior
    // is +z in the patient frame). The random file names say nothing about order.
    let slice = 256 * 256;
    let first_bad = hu
        .chunks_exact(slice)
        .enumerate()
        .find_map(|(k, dicom_slice)| {
            let raw_slice = &stored[(112 - k) * slice..][..slice];
            let at = dicom_slice
                .iter()
                .zip(raw_slice)
                .position(|(&h, &s)| h as i32 != s as i32 - 1024)?;
            Some((k, at))
        });
    assert_eq!(first_bad, None, "first differing (slice, voxel in slice)");
}

/// What each file of dicom-samples/single must give.
enum Expect {
    Loads([usize; 3]),
    /// `ErrorKind::Unsupported` with these words in the message.
    Unsupported(&'static [&'static str]),
}

#[test]
fn every_single_sample_loads_or_is_unsupported_by_name() {
    let Some(root) = common::datasets() else {
        return;
    };
    use Expect::*;
    const JPEG12: &[&str] = &[
        "JPEG Extended (Process 2 & 4)",
        "1.2.840.10008.1.2.4.51",
        "12-bit lossy JPEG",
    ];
    let table: &[(&str, Expect)] = &[
        ("CT_small.dcm", Loads([128, 128, 1])),
        ("no_meta.dcm", Loads([128, 128, 1])),
        ("MR_small.dcm", Loads([64, 64, 1])),
        ("MR_small_implicit.dcm", Loads([64, 64, 1])),
        ("MR_small_bigendian.dcm", Loads([64, 64, 1])),
        ("MR_small_expb.dcm", Loads([64, 64, 1])),
        ("MR_small_padded.dcm", Loads([64, 64, 1])),
        ("MR_small_RLE.dcm", Loads([64, 64, 1])),
        ("MR_small_jp2klossless.dcm", Loads([64, 64, 1])),
        ("liver_1frame.dcm", Loads([512, 512, 1])),
        // RGB ultrasound: colour is refused, whatever the syntax.
        (
            "ExplVR_BigEnd.dcm",
            Unsupported(&["colour", "SamplesPerPixel 3"]),
        ),
        // 12-bit lossy JPEG: jpeg-decoder does 8-bit lossy only.
        ("JPEG-lossy.dcm", Unsupported(JPEG12)),
        ("JPGExtended.dcm", Unsupported(JPEG12)),
        // No pure-Rust JPEG-LS decoder.
        (
            "MR_small_jpeg_ls_lossless.dcm",
            Unsupported(&[
                "JPEG-LS Lossless Image Compression",
                "1.2.840.10008.1.2.4.80",
            ]),
        ),
    ];
    let mut names: Vec<String> = fs::read_dir(root.join("dicom-samples/single"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    for name in &names {
        let Some((_, expect)) = table.iter().find(|(n, _)| n == name) else {
            panic!("{name} is in dicom-samples/single but not in this test's table");
        };
        let got = load(&single(&root, name));
        match (expect, got) {
            (Loads(dims), Ok(l)) => {
                assert_eq!(l.format, Format::Dicom, "{name}");
                assert_eq!(l.volume.dims(), *dims, "{name}");
            }
            (Unsupported(words), Err(e)) => {
                assert_eq!(e.kind(), ErrorKind::Unsupported, "{name}: {e}");
                assert_names_file(&e, name);
                for w in *words {
                    assert!(e.message().contains(w), "{name}: '{w}' missing from: {e}");
                }
            }
            (Loads(_), Err(e)) => panic!("{name} should load: {e}"),
            (Unsupported(_), Ok(_)) => panic!("{name} should be unsupported but loaded"),
        }
    }
    assert_eq!(
        names.len(),
        table.len(),
        "files of the table missing from the folder"
    );
}

#[test]
fn every_encoding_of_a_sample_decodes_to_the_same_values() {
    let Some(root) = common::datasets() else {
        return;
    };
    let mr = load(&single(&root, "MR_small.dcm")).unwrap().volume;
    assert_eq!(mr.dtype(), DType::I16);
    assert_eq!(mr.range(), (127.0, 2145.0));
    assert_eq!(mr.spacing(), [0.3125, 0.3125, 0.8]);
    assert_eq!(mr.geometry().origin, [-83.9063, -91.2, 6.6406]);
    assert_eq!(mr.meta.modality.as_deref(), Some("MR"));
    assert_eq!(mr.meta.units, None);
    for name in [
        "MR_small_implicit.dcm",
        "MR_small_bigendian.dcm",
        "MR_small_expb.dcm",
        "MR_small_padded.dcm",
        "MR_small_RLE.dcm",
        "MR_small_jp2klossless.dcm",
    ] {
        let v = load(&single(&root, name)).unwrap().volume;
        assert_eq!(v.geometry(), mr.geometry(), "{name}");
        assert!(
            v.data() == mr.data(),
            "{name}: voxels differ from MR_small.dcm"
        );
    }
    let ct = load(&single(&root, "CT_small.dcm")).unwrap();
    let no_meta = load(&single(&root, "no_meta.dcm")).unwrap();
    assert!(
        no_meta.volume == ct.volume,
        "no_meta.dcm differs from CT_small.dcm"
    );
    assert!(
        no_meta
            .notes
            .iter()
            .any(|n| n.contains("no file meta information")),
        "{:?}",
        no_meta.notes
    );
    assert_eq!(ct.volume.meta.units.as_deref(), Some("HU"));
    assert_eq!(ct.volume.dtype(), DType::I16);

    // Without the .dcm extension, the headless file is still found by its content.
    let dir = tempfile::tempdir().unwrap();
    let plain = dir.path().join("image");
    fs::copy(single(&root, "no_meta.dcm"), &plain).unwrap();
    assert!(load(&plain).unwrap().volume == ct.volume);
}

#[test]
fn a_segmentation_reads_its_geometry_from_functional_groups() {
    let Some(root) = common::datasets() else {
        return;
    };
    let v = load(&single(&root, "liver_1frame.dcm")).unwrap().volume;
    assert_eq!(v.meta.modality.as_deref(), Some("SEG"));
    // 1-bit segments become 0/1 bytes.
    assert_eq!(v.dtype(), DType::U8);
    assert_eq!(v.range(), (0.0, 1.0));
    // Position and spacing only exist in the per-frame/shared functional groups.
    assert_eq!(v.geometry().origin, [-235.2, -226.8, -128.69]);
    assert_eq!(&v.spacing()[..2], &[0.810547, 0.810547]);
}

#[test]
fn an_irregular_series_loads_with_a_warning_naming_the_gaps() {
    let Some(root) = common::datasets() else {
        return;
    };
    let l = load(&root.join("dicom-samples/series-ct2-irregular")).unwrap();
    let v = &l.volume;
    assert_eq!(v.dims(), [16, 16, 4]);
    assert_eq!(v.spacing()[2], 1.25);
    assert!((v.geometry().origin[2] - -99.48).abs() < 1e-4);
    assert_eq!(v.meta.warnings.len(), 1, "{:?}", v.meta.warnings);
    let w = &v.meta.warnings[0];
    for part in [
        "irregular slice spacing",
        "202.500 mm",
        "-99.48",
        "103.02",
        "104.27",
        "105.52",
        "uniform spacing of 1.250 mm",
    ] {
        assert!(w.contains(part), "'{part}' missing from: {w}");
    }
    // The files in position order.
    let names: Vec<_> = l
        .files
        .iter()
        .map(|f| f.file_name().unwrap().to_str().unwrap())
        .collect();
    assert_eq!(names.len(), 4);
}

#[test]
fn broken_samples_give_clear_errors() {
    let Some(root) = common::datasets() else {
        return;
    };
    let bad = root.join("dicom-samples/bad");

    let e = load(&bad.join("MR_truncated.dcm")).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Truncated, "{e}");
    assert_names_file(&e, "MR_truncated.dcm");
    assert!(matches!(e.location(), Location::Byte(_)), "{e}");
    assert!(
        e.message().contains("(7FE0,0010) PixelData") && e.message().contains("truncated"),
        "{e}"
    );

    let e = load(&bad.join("badVR.dcm")).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Header, "{e}");
    assert_names_file(&e, "badVR.dcm");
    assert_eq!(
        e.location(),
        &Location::Element("(0028,0008) NumberOfFrames".into())
    );
    assert!(e.message().contains("'1A'"), "{e}");

    let e = load(&bad.join("rtplan_truncated.dcm")).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Truncated, "{e}");
    assert_names_file(&e, "rtplan_truncated.dcm");
    assert!(
        e.message().contains("RT Plan Storage") && e.message().contains("not an image"),
        "{e}"
    );

    // The folder as a whole fails too, naming the first broken file.
    let e = load(&bad).unwrap_err();
    assert_names_file(&e, "MR_truncated.dcm");
}

#[test]
fn an_unknown_series_uid_is_an_error_listing_the_series() {
    let Some(root) = common::datasets() else {
        return;
    };
    let opts = vge_io::LoadOptions {
        series: Some("1.2.3.4.5.6".into()),
        ..common::opts()
    };
    let dir = root.join("dicom-samples/series-ct2-irregular");
    let e = vge_io::load(&dir, &opts).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Header);
    assert!(e.message().contains("'1.2.3.4.5.6'"), "{e}");
    assert!(
        e.message()
            .contains("1.3.6.1.4.1.5962.1.1.0.0.0.1196530851.28319.0.2 (4 files, CT"),
        "{e}"
    );
}

#[test]
fn the_largest_series_is_taken_unless_one_is_asked_for() {
    let Some(root) = common::datasets() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    copy_cthead(&root, dir.path(), 6);
    for f in fs::read_dir(root.join("dicom-samples/series-ct2-irregular")).unwrap() {
        let f = f.unwrap().path();
        fs::copy(&f, dir.path().join(f.file_name().unwrap())).unwrap();
    }
    let l = load(dir.path()).unwrap();
    assert_eq!(l.volume.dims(), [256, 256, 6]);
    let ct2 = "1.3.6.1.4.1.5962.1.1.0.0.0.1196530851.28319.0.2";
    let note = l
        .notes
        .iter()
        .find(|n| n.contains("2 series"))
        .expect("a note on the series");
    assert!(
        note.contains(ct2) && note.contains("(6 files, CT, \"CThead (UNC) as DICOM\")"),
        "{note}"
    );
    assert!(note.contains("the largest"), "{note}");

    let opts = vge_io::LoadOptions {
        series: Some(ct2.into()),
        ..common::opts()
    };
    let l = vge_io::load(dir.path(), &opts).unwrap();
    assert_eq!(l.volume.dims(), [16, 16, 4]);
    assert_eq!(l.volume.meta.warnings.len(), 1);
}

#[test]
fn an_unreadable_series_beside_a_good_one_is_skipped_with_a_note() {
    let Some(root) = common::datasets() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    copy_cthead(&root, dir.path(), 3);
    // A colour image and a JPEG-LS image: valid DICOM in other series that vge cannot read.
    for name in ["ExplVR_BigEnd.dcm", "MR_small_jpeg_ls_lossless.dcm"] {
        fs::copy(single(&root, name), dir.path().join(name)).unwrap();
    }
    let l = load(dir.path()).unwrap();
    assert_eq!(l.volume.dims(), [256, 256, 3]);
    let skipped: Vec<&String> = l
        .notes
        .iter()
        .filter(|n| n.contains("cannot be read"))
        .collect();
    assert_eq!(skipped.len(), 2, "{:?}", l.notes);
    assert!(skipped.iter().any(|n| n.contains("colour")), "{skipped:?}");
    assert!(
        skipped.iter().any(|n| n.contains("JPEG-LS Lossless")),
        "{skipped:?}"
    );

    // Asking for the unreadable series gives its error.
    let mr = "1.3.6.1.4.1.5962.1.3.4.1.20040826185059.5457";
    let opts = vge_io::LoadOptions {
        series: Some(mr.into()),
        ..common::opts()
    };
    let e = vge_io::load(dir.path(), &opts).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Unsupported, "{e}");
    assert_names_file(&e, "MR_small_jpeg_ls_lossless.dcm");
}

#[test]
fn a_truncated_slice_among_good_ones_is_named() {
    let Some(root) = common::datasets() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let copied = copy_cthead(&root, dir.path(), 20);
    let bytes = fs::read(&copied[7]).unwrap();
    fs::write(
        dir.path().join("ZZ_broken.dcm"),
        &bytes[..bytes.len() - 1000],
    )
    .unwrap();
    let e = load(dir.path()).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Truncated, "{e}");
    assert_names_file(&e, "ZZ_broken.dcm");
    // Without it, the same folder loads.
    fs::remove_file(dir.path().join("ZZ_broken.dcm")).unwrap();
    assert_eq!(load(dir.path()).unwrap().volume.dims(), [256, 256, 20]);
}

#[test]
fn duplicate_positions_and_mixed_sizes_are_errors_naming_the_file() {
    let Some(root) = common::datasets() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let copied = copy_cthead(&root, dir.path(), 5);
    fs::copy(&copied[2], dir.path().join("copy_of_a_slice.dcm")).unwrap();
    let e = load(dir.path()).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Header, "{e}");
    assert!(e.message().contains("same position"), "{e}");
    let names = [
        copied[2].file_name().unwrap().to_str().unwrap(),
        "copy_of_a_slice.dcm",
    ];
    assert!(names.iter().all(|n| e.to_string().contains(n)), "{e}");
    fs::remove_file(dir.path().join("copy_of_a_slice.dcm")).unwrap();

    // Rows 256 -> 128 in one slice (explicit VR LE: tag, "US", length 2, value).
    let mut bytes = fs::read(&copied[3]).unwrap();
    let rows = [0x28, 0x00, 0x10, 0x00, b'U', b'S', 2, 0, 0x00, 0x01];
    let at = bytes
        .windows(rows.len())
        .position(|w| w == rows)
        .expect("Rows element");
    bytes[at + 8..at + 10].copy_from_slice(&128u16.to_le_bytes());
    fs::write(&copied[3], &bytes).unwrap();
    let e = load(dir.path()).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Header, "{e}");
    assert_eq!(e.path(), copied[3]);
    assert_eq!(e.location(), &Location::Element("(0028,0010) Rows".into()));
}

#[test]
fn an_error_in_a_file_of_the_series_read_names_the_folder_and_the_series() {
    let Some(root) = common::datasets() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let copied = copy_cthead(&root, dir.path(), 4);
    let uid = load(dir.path())
        .unwrap()
        .notes
        .iter()
        .find_map(|n| {
            let rest = n.split_once("of series ")?.1;
            Some(rest.split_once(' ')?.0.to_string())
        })
        .expect("the summary note names the series");
    // Columns 256 -> 128 in one slice: it no longer stacks with the others.
    let mut bytes = fs::read(&copied[2]).unwrap();
    let cols = [0x28, 0x00, 0x11, 0x00, b'U', b'S', 2, 0, 0x00, 0x01];
    let at = bytes
        .windows(cols.len())
        .position(|w| w == cols)
        .expect("Columns element");
    bytes[at + 8..at + 10].copy_from_slice(&128u16.to_le_bytes());
    fs::write(&copied[2], &bytes).unwrap();
    let e = load(dir.path()).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Header, "{e}");
    assert_eq!(e.path(), copied[2]);
    let field = format!("series {uid}, file");
    assert_eq!(e.referrer(), Some((dir.path(), field.as_str())), "{e}");
    let lead = format!(
        "{}: {field} {}: ",
        dir.path().display(),
        copied[2].display()
    );
    assert!(e.to_string().starts_with(&lead), "{e}");

    // So does the error of an unreadable series asked for; read on its own, the file is named once.
    let dir = tempfile::tempdir().unwrap();
    copy_cthead(&root, dir.path(), 2);
    let name = "MR_small_jpeg_ls_lossless.dcm";
    let mr_file = dir.path().join(name);
    fs::copy(single(&root, name), &mr_file).unwrap();
    let mr = "1.3.6.1.4.1.5962.1.3.4.1.20040826185059.5457";
    let opts = vge_io::LoadOptions {
        series: Some(mr.into()),
        ..common::opts()
    };
    let e = vge_io::load(dir.path(), &opts).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Unsupported, "{e}");
    let field = format!("series {mr}, file");
    assert_eq!(e.referrer(), Some((dir.path(), field.as_str())), "{e}");
    let e = load(&mr_file).unwrap_err();
    assert_eq!(e.referrer(), None, "{e}");
    assert!(
        e.to_string()
            .starts_with(&format!("{}: ", mr_file.display())),
        "{e}"
    );
}

#[test]
fn the_voxel_guard_applies_before_decoding() {
    let Some(root) = common::datasets() else {
        return;
    };
    let opts = vge_io::LoadOptions {
        max_voxels: 1_000_000,
        ..common::opts()
    };
    let e = vge_io::load(&root.join("cthead-dicom"), &opts).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::TooLarge, "{e}");
}

// Tests on the small files in tests/data/dicom: they run without the shared datasets.

#[test]
fn repo_samples_load_and_rle_matches_uncompressed() {
    let mr = load(&common::repo_data("dicom/MR_small.dcm")).unwrap();
    assert_eq!(mr.volume.dims(), [64, 64, 1]);
    assert_eq!(mr.volume.dtype(), DType::I16);
    assert_eq!(mr.volume.range(), (127.0, 2145.0));
    let rle = load(&common::repo_data("dicom/MR_small_RLE.dcm")).unwrap();
    assert!(rle.volume == mr.volume);
    assert!(
        rle.notes.iter().any(|n| n.contains("RLE Lossless")),
        "{:?}",
        rle.notes
    );
}

#[test]
fn damaged_copies_of_a_repo_sample_fail_cleanly() {
    let bytes = fs::read(common::repo_data("dicom/MR_small.dcm")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("damaged.dcm");
    // Cut at many places: every cut is an error naming the file, never a panic.
    for cut in (140..bytes.len()).step_by(97) {
        fs::write(&p, &bytes[..cut]).unwrap();
        let e = load(&p).unwrap_err();
        assert_names_file(&e, "damaged.dcm");
        assert!(
            matches!(
                e.kind(),
                ErrorKind::Truncated | ErrorKind::Format | ErrorKind::Header
            ),
            "cut at {cut}: {e}"
        );
    }
    // A lying pixel data length: refused before anything of that size is allocated.
    let px = [0xE0, 0x7F, 0x10, 0x00, b'O', b'W', 0, 0];
    let at = bytes
        .windows(px.len())
        .rposition(|w| w == px)
        .expect("PixelData element");
    let mut lying = bytes.clone();
    lying[at + 8..at + 12].copy_from_slice(&0xFFFF_FFF0u32.to_le_bytes());
    fs::write(&p, &lying).unwrap();
    let e = load(&p).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Truncated, "{e}");
    assert_eq!(e.location(), &Location::Byte(at as u64));
    // Random bytes in the middle of the header: an error or a load, never a panic.
    let mut x: u32 = 7;
    for _ in 0..40 {
        let mut junk = bytes.clone();
        for _ in 0..8 {
            x = x.wrapping_mul(1_103_515_245).wrapping_add(12345);
            let i = 132 + (x as usize >> 8) % (at - 132);
            junk[i] = (x >> 24) as u8;
        }
        fs::write(&p, &junk).unwrap();
        if let Err(e) = load(&p) {
            assert_names_file(&e, "damaged.dcm");
        }
    }
}

// Synthetic files written with dicom-rs: cases the samples do not cover (multi-frame, per-frame
// functional groups, differing rescales, masked signed samples, missing positions). They run
// without the shared datasets.

mod synth {
    use std::path::Path;

    use dicom_core::value::{DataSetSequence, Value};
    use dicom_core::{DataElement, PrimitiveValue, Tag, VR};
    use dicom_dictionary_std::tags;
    use dicom_object::mem::InMemElement;
    use dicom_object::{FileMetaTableBuilder, InMemDicomObject};

    pub fn el(tag: Tag, vr: VR, v: impl Into<Value<InMemDicomObject, Vec<u8>>>) -> InMemElement {
        DataElement::new(tag, vr, v)
    }

    pub fn seq(tag: Tag, items: Vec<Vec<InMemElement>>) -> InMemElement {
        let items: Vec<InMemDicomObject> = items
            .into_iter()
            .map(InMemDicomObject::from_element_iter)
            .collect();
        DataElement::new(tag, VR::SQ, DataSetSequence::from(items))
    }

    /// A monochrome image: `rows` x `cols` x frames of 16-bit samples, plus `extra` elements.
    pub fn image(
        rows: u16,
        cols: u16,
        pixels: &[u16],
        extra: Vec<InMemElement>,
    ) -> Vec<InMemElement> {
        let bytes: Vec<u8> = pixels.iter().flat_map(|v| v.to_le_bytes()).collect();
        let mut e = vec![
            el(tags::SOP_CLASS_UID, VR::UI, "1.2.840.10008.5.1.4.1.1.2"),
            el(tags::MODALITY, VR::CS, "CT"),
            el(tags::SERIES_INSTANCE_UID, VR::UI, "2.25.77"),
            el(tags::SAMPLES_PER_PIXEL, VR::US, PrimitiveValue::from(1u16)),
            el(tags::PHOTOMETRIC_INTERPRETATION, VR::CS, "MONOCHROME2"),
            el(tags::ROWS, VR::US, PrimitiveValue::from(rows)),
            el(tags::COLUMNS, VR::US, PrimitiveValue::from(cols)),
            el(tags::BITS_ALLOCATED, VR::US, PrimitiveValue::from(16u16)),
            el(tags::BITS_STORED, VR::US, PrimitiveValue::from(16u16)),
            el(tags::HIGH_BIT, VR::US, PrimitiveValue::from(15u16)),
            el(
                tags::PIXEL_REPRESENTATION,
                VR::US,
                PrimitiveValue::from(0u16),
            ),
            el(tags::PIXEL_DATA, VR::OW, PrimitiveValue::from(bytes)),
        ];
        e.extend(extra);
        e
    }

    /// Writes `elements` (later ones replace earlier ones with the same tag) as a DICOM file.
    pub fn write(path: &Path, instance: &str, elements: Vec<InMemElement>, ts: &str) {
        let mut obj = InMemDicomObject::from_element_iter(elements);
        obj.put(el(tags::SOP_INSTANCE_UID, VR::UI, instance));
        obj.with_meta(FileMetaTableBuilder::new().transfer_syntax(ts))
            .unwrap()
            .write_to_file(path)
            .unwrap();
    }

    pub const EXPLICIT_LE: &str = "1.2.840.10008.1.2.1";
    pub const IMPLICIT_LE: &str = "1.2.840.10008.1.2";
}

#[test]
fn enhanced_multi_frame_frames_are_sorted_by_their_functional_group_positions() {
    use dicom_core::VR;
    use dicom_dictionary_std::tags;
    use synth::*;
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("enhanced.dcm");
    // 3 frames of 2 x 3, frame f holding 100 f + i, stored at z = 6, 0, 3.
    let pixels: Vec<u16> = (0..3)
        .flat_map(|f| (0..6).map(move |i| 100 * f + i))
        .collect();
    let per_frame = [6, 0, 3]
        .iter()
        .map(|z| {
            vec![seq(
                tags::PLANE_POSITION_SEQUENCE,
                vec![vec![el(
                    tags::IMAGE_POSITION_PATIENT,
                    VR::DS,
                    format!("10\\20\\{z}"),
                )]],
            )]
        })
        .collect();
    let shared = vec![vec![
        seq(
            tags::PIXEL_MEASURES_SEQUENCE,
            vec![vec![
                el(tags::PIXEL_SPACING, VR::DS, "0.5\\0.7"),
                el(tags::SLICE_THICKNESS, VR::DS, "3"),
            ]],
        ),
        seq(
            tags::PLANE_ORIENTATION_SEQUENCE,
            vec![vec![el(
                tags::IMAGE_ORIENTATION_PATIENT,
                VR::DS,
                "1\\0\\0\\0\\1\\0",
            )]],
        ),
        seq(
            tags::PIXEL_VALUE_TRANSFORMATION_SEQUENCE,
            vec![vec![
                el(tags::RESCALE_INTERCEPT, VR::DS, "-1024"),
                el(tags::RESCALE_SLOPE, VR::DS, "1"),
            ]],
        ),
    ]];
    let extra = vec![
        el(tags::SOP_CLASS_UID, VR::UI, "1.2.840.10008.5.1.4.1.1.2.1"),
        el(tags::NUMBER_OF_FRAMES, VR::IS, "3"),
        seq(tags::SHARED_FUNCTIONAL_GROUPS_SEQUENCE, shared),
        seq(tags::PER_FRAME_FUNCTIONAL_GROUPS_SEQUENCE, per_frame),
    ];
    write(&p, "2.25.1", image(2, 3, &pixels, extra), EXPLICIT_LE);
    let v = load(&p).unwrap().volume;
    assert_eq!(v.dims(), [3, 2, 3]);
    // PixelSpacing is row\column: x spacing is the second value.
    assert_eq!(v.spacing(), [0.7, 0.5, 3.0]);
    assert_eq!(v.geometry().origin, [10.0, 20.0, 0.0]);
    assert_eq!(v.meta.units.as_deref(), Some("HU"));
    let want: Vec<i16> = [1, 2, 0]
        .iter()
        .flat_map(|f| (0..6).map(move |i| (100 * f + i) as i16 - 1024))
        .collect();
    assert_eq!(v.data(), &VoxelData::I16(want));
}

#[test]
fn frames_without_positions_keep_file_order_with_the_declared_spacing() {
    use dicom_core::VR;
    use dicom_dictionary_std::tags;
    use synth::*;
    let dir = tempfile::tempdir().unwrap();
    let pixels: Vec<u16> = (0..4).flat_map(|f| [f, f, f, f]).collect();
    let base = |extra: Vec<_>| {
        let mut e = vec![
            el(tags::NUMBER_OF_FRAMES, VR::IS, "4"),
            el(tags::IMAGE_POSITION_PATIENT, VR::DS, "0\\0\\0"),
            el(tags::IMAGE_ORIENTATION_PATIENT, VR::DS, "1\\0\\0\\0\\1\\0"),
            el(tags::PIXEL_SPACING, VR::DS, "1\\1"),
        ];
        e.extend(extra);
        image(2, 2, &pixels, e)
    };
    let p = dir.path().join("legacy.dcm");
    write(
        &p,
        "2.25.2",
        base(vec![el(tags::SPACING_BETWEEN_SLICES, VR::DS, "2.5")]),
        EXPLICIT_LE,
    );
    let l = load(&p).unwrap();
    assert_eq!(l.volume.dims(), [2, 2, 4]);
    assert_eq!(l.volume.spacing()[2], 2.5);
    assert!(
        l.volume.meta.warnings.is_empty(),
        "{:?}",
        l.volume.meta.warnings
    );
    assert!(
        l.notes.iter().any(|n| n.contains("file order")),
        "{:?}",
        l.notes
    );
    assert_eq!(l.volume.get(0, 0, 3), 3.0);

    write(&p, "2.25.2", base(vec![]), EXPLICIT_LE);
    let v = load(&p).unwrap().volume;
    assert_eq!(v.spacing()[2], 1.0);
    assert!(
        v.meta
            .warnings
            .iter()
            .any(|w| w.contains("1 mm slice spacing assumed")),
        "{:?}",
        v.meta.warnings
    );
}

#[test]
fn slices_with_different_rescales_are_each_rescaled_into_f32() {
    use dicom_core::VR;
    use dicom_dictionary_std::tags;
    use synth::*;
    let dir = tempfile::tempdir().unwrap();
    for (i, (z, slope)) in [(1, "2"), (0, "1")].iter().enumerate() {
        let extra = vec![
            el(tags::IMAGE_POSITION_PATIENT, VR::DS, format!("0\\0\\{z}")),
            el(tags::IMAGE_ORIENTATION_PATIENT, VR::DS, "1\\0\\0\\0\\1\\0"),
            el(tags::RESCALE_SLOPE, VR::DS, *slope),
            el(tags::RESCALE_INTERCEPT, VR::DS, "-10"),
        ];
        let p = dir.path().join(format!("s{i}.dcm"));
        write(
            &p,
            &format!("2.25.3.{i}"),
            image(1, 2, &[5, 7], extra),
            EXPLICIT_LE,
        );
    }
    let v = load(dir.path()).unwrap().volume;
    // z = 0 (slope 1) first, then z = 1 (slope 2).
    assert_eq!(v.data(), &VoxelData::F32(vec![-5.0, -3.0, 0.0, 4.0]));
    assert_eq!(v.meta.rescale, None);
    assert!(
        v.meta
            .warnings
            .iter()
            .any(|w| w.contains("different RescaleSlope")),
        "{:?}",
        v.meta.warnings
    );
}

/// A RescaleSlope that takes the values past the largest number is refused naming the file and
/// the element, for one rescale (any type) and for per-slice rescales (f32), never read as
/// infinities.
#[test]
fn rescales_past_the_largest_number_are_refused() {
    use dicom_core::VR;
    use dicom_dictionary_std::tags;
    use synth::*;
    for slopes in [["1e308", "1e308"], ["1", "1e38"]] {
        let dir = tempfile::tempdir().unwrap();
        for (i, slope) in slopes.iter().enumerate() {
            let extra = vec![
                el(tags::IMAGE_POSITION_PATIENT, VR::DS, format!("0\\0\\{i}")),
                el(tags::IMAGE_ORIENTATION_PATIENT, VR::DS, "1\\0\\0\\0\\1\\0"),
                el(tags::RESCALE_SLOPE, VR::DS, *slope),
                el(tags::RESCALE_INTERCEPT, VR::DS, "0"),
            ];
            let p = dir.path().join(format!("s{i}.dcm"));
            write(
                &p,
                &format!("2.25.4.{i}"),
                image(1, 2, &[5, 7], extra),
                EXPLICIT_LE,
            );
        }
        let e = load(dir.path()).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains(".dcm") && msg.contains("(0028,1053)") && msg.contains("past the largest"),
            "{slopes:?}: {msg}"
        );
    }
}

#[test]
fn stored_bits_are_masked_and_signed_values_sign_extended() {
    use dicom_core::{PrimitiveValue, VR};
    use dicom_dictionary_std::tags;
    use synth::*;
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("12bit.dcm");
    let extra = vec![
        el(tags::BITS_STORED, VR::US, PrimitiveValue::from(12u16)),
        el(tags::HIGH_BIT, VR::US, PrimitiveValue::from(11u16)),
        el(
            tags::PIXEL_REPRESENTATION,
            VR::US,
            PrimitiveValue::from(1u16),
        ),
    ];
    // Junk (overlay bits) above bit 11.
    write(
        &p,
        "2.25.4",
        image(1, 4, &[0xF800, 0x17FF, 0xA001, 0x0FFF], extra),
        IMPLICIT_LE,
    );
    let v = load(&p).unwrap().volume;
    assert_eq!(v.data(), &VoxelData::I16(vec![-2048, 2047, 1, -1]));
}

#[test]
fn slices_without_positions_fall_back_to_instance_number_with_a_note() {
    use dicom_core::VR;
    use dicom_dictionary_std::tags;
    use synth::*;
    let dir = tempfile::tempdir().unwrap();
    // File names in the opposite order of InstanceNumber.
    for (name, instance, value) in [("a.dcm", "3", 30), ("b.dcm", "2", 20), ("c.dcm", "1", 10)] {
        let extra = vec![
            el(tags::INSTANCE_NUMBER, VR::IS, instance),
            el(tags::SLICE_THICKNESS, VR::DS, "4"),
        ];
        write(
            &dir.path().join(name),
            &format!("2.25.5.{instance}"),
            image(1, 1, &[value], extra),
            EXPLICIT_LE,
        );
    }
    let l = load(dir.path()).unwrap();
    assert_eq!(l.volume.data(), &VoxelData::U16(vec![10, 20, 30]));
    assert_eq!(l.volume.spacing()[2], 4.0);
    assert!(
        l.notes.iter().any(|n| n.contains("InstanceNumber")),
        "{:?}",
        l.notes
    );
}

#[test]
fn random_damage_never_reaches_a_decoder_panic() {
    // Damage anywhere in the files, compressed pixel data included. Errors are expected; a
    // panic inside dicom-rs would be caught and reported as "(it panicked)": that must not happen
    // either, since the checks before decoding are meant to keep bad streams away from it.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("m.dcm");
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut rnd = || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    for name in ["dicom/MR_small_RLE.dcm", "dicom/MR_small.dcm"] {
        let original = fs::read(common::repo_data(name)).unwrap();
        for _ in 0..400 {
            let mut b = original.clone();
            for _ in 0..1 + rnd() % 6 {
                let i = (rnd() as usize) % b.len();
                b[i] = rnd() as u8;
            }
            if rnd() % 5 == 0 {
                let cut = (rnd() as usize) % b.len();
                b.truncate(cut);
            }
            fs::write(&p, &b).unwrap();
            if let Err(e) = load(&p) {
                assert!(!e.message().contains("panicked"), "{e}");
                assert_names_file(&e, "m.dcm");
            }
        }
    }
}
