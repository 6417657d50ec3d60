//! Reading a box of a volume ([`LoadOptions::region`]): the voxels of the box, placed where they
//! lie, equal to the whole volume read and cut, for NRRD (attached and detached, raw and gzip),
//! MetaImage (raw and zlib), TIFF (a multi-page file, a folder of slices) and DICOM series (the
//! real CThead and an irregular series; only the box's slices decoded) read by themselves, and
//! for the readers that cut the whole.

mod common;

use std::fs;
use std::path::{Path, PathBuf};

use vge_io::{ErrorKind, LoadOptions, Loaded, NrrdStream, Region};
use vge_volume::{DType, Geometry, Volume, VoxelData};

/// A 37x23x11 16-bit volume whose voxels say where they are.
fn volume() -> Volume {
    let dims = [37, 23, 11];
    let data: Vec<u16> = (0..dims[0] * dims[1] * dims[2])
        .map(|i| (i * 7 % 65521) as u16)
        .collect();
    let mut g = Geometry::new(dims, [0.5, 0.7, 1.3]);
    g.origin = [10.0, -4.0, 2.5];
    Volume::new(g, VoxelData::U16(data)).unwrap()
}

fn opts(region: Option<Region>) -> LoadOptions {
    LoadOptions {
        progress: false,
        region,
        ..LoadOptions::default()
    }
}

fn check(path: &Path, streamed: bool) {
    let whole = vge_io::load(path, &opts(None)).unwrap().volume;
    for (lo, hi) in [
        ([0, 0, 0], [37, 23, 11]),
        ([3, 5, 2], [20, 23, 9]),
        ([36, 0, 10], [99, 99, 99]),
        ([0, 22, 0], [1, 23, 1]),
    ] {
        let l = vge_io::load(path, &opts(Some(Region { lo, hi }))).unwrap();
        let r = l.region.as_ref().expect("where the region lies");
        assert_eq!(r.lo, lo);
        assert_eq!(&r.whole, whole.geometry());
        let hi = [0, 1, 2].map(|a| hi[a].min(whole.dims()[a]));
        let want = whole.region(lo, hi).unwrap();
        assert_eq!(
            l.volume.data(),
            want.data(),
            "{}: {lo:?}..{hi:?}",
            path.display()
        );
        assert_eq!(l.volume.geometry(), want.geometry());
        let cut = l.notes.iter().any(|n| n.contains("reads whole volumes"));
        assert_eq!(cut, !streamed, "{}: {:?}", path.display(), l.notes);
    }
    let outside = Region {
        lo: [0, 0, 11],
        hi: [5, 5, 12],
    };
    let e = vge_io::load(path, &opts(Some(outside)))
        .unwrap_err()
        .to_string();
    assert!(e.contains("outside the volume"), "{e}");
}

#[test]
fn regions_equal_the_whole_volume_cut() {
    let dir = tempfile::tempdir().unwrap();
    let v = volume();
    for (name, gzip) in [
        ("a.nrrd", false),
        ("b.nrrd", true),
        ("c.nhdr", false),
        ("d.nhdr", true),
    ] {
        let p = dir.path().join(name);
        let mut s = NrrdStream::create(
            &p,
            v.geometry(),
            v.dtype(),
            None,
            gzip,
            vge_io::Existing::Refuse,
        )
        .unwrap();
        s.write(&v.data().to_le_bytes()).unwrap();
        s.finish().unwrap();
        check(&p, true);
    }
    for name in ["e.mha", "f.mhd", "g.nhdr"] {
        let p = dir.path().join(name);
        vge_io::save(&v, &p, vge_io::Existing::Refuse).unwrap();
        check(&p, true);
    }
    // TIFF: a multi-page file and a folder of slices decode only the region's pages.
    let slices: Vec<Vec<u16>> = match v.data() {
        VoxelData::U16(d) => d.chunks(37 * 23).map(<[u16]>::to_vec).collect(),
        _ => unreachable!(),
    };
    let encode = |pages: &[Vec<u16>]| {
        let mut buf = std::io::Cursor::new(Vec::new());
        {
            let mut enc = tiff::encoder::TiffEncoder::new(&mut buf).unwrap();
            for p in pages {
                enc.write_image::<tiff::encoder::colortype::Gray16>(37, 23, p)
                    .unwrap();
            }
        }
        buf.into_inner()
    };
    let p = dir.path().join("stack.tif");
    std::fs::write(&p, encode(&slices)).unwrap();
    check(&p, true);
    let folder = dir.path().join("slices");
    std::fs::create_dir(&folder).unwrap();
    for (i, sl) in slices.iter().enumerate() {
        std::fs::write(
            folder.join(format!("s{i:03}.tif")),
            encode(std::slice::from_ref(sl)),
        )
        .unwrap();
    }
    check(&folder, true);
    // A reader without region reads: VTK.
    let p = dir.path().join("h.vtk");
    let mut text =
        String::from("# vtk DataFile Version 3.0\nv\nBINARY\nDATASET STRUCTURED_POINTS\n");
    text += "DIMENSIONS 37 23 11\nSPACING 0.5 0.7 1.3\nORIGIN 10 -4 2.5\nPOINT_DATA 9361\n";
    text += "SCALARS v unsigned_short 1\nLOOKUP_TABLE default\n";
    let mut bytes = text.into_bytes();
    if let VoxelData::U16(d) = v.data() {
        for x in d {
            bytes.extend_from_slice(&x.to_be_bytes());
        }
    }
    std::fs::write(&p, bytes).unwrap();
    check(&p, false);
}

// DICOM series: every file's header is read, only the box's slices' pixel data decoded.

/// Loads the box `lo..hi` of the DICOM series at `path` and checks it against the whole series
/// read and cut: voxels, placement, type and metadata (units, rescale, modality, warnings).
fn check_dicom(path: &Path, whole: &Volume, lo: [usize; 3], hi: [usize; 3]) -> Loaded {
    let l = vge_io::load(path, &opts(Some(Region { lo, hi }))).unwrap();
    let at = format!("{}: {lo:?}..{hi:?}", path.display());
    let r = l.region.as_ref().expect("where the region lies");
    assert_eq!(r.lo, lo, "{at}");
    assert_eq!(&r.whole, whole.geometry(), "{at}");
    let hi = [0, 1, 2].map(|a| hi[a].min(whole.dims()[a]));
    let want = whole.region(lo, hi).unwrap();
    assert_eq!(l.volume.dtype(), want.dtype(), "{at}");
    assert_eq!(l.volume.geometry(), want.geometry(), "{at}");
    assert_eq!(l.volume.meta, want.meta, "{at}");
    assert!(l.volume.data() == want.data(), "{at}: the voxels differ");
    assert!(l.volume == want, "{at}");
    assert!(
        !l.notes.iter().any(|n| n.contains("reads whole volumes")),
        "{at}: {:?}",
        l.notes
    );
    l
}

#[test]
fn dicom_series_regions_equal_the_whole_series_cut() {
    let Some(root) = common::datasets() else {
        return;
    };
    let path = root.join("cthead-dicom");
    let whole = vge_io::load(&path, &opts(None)).unwrap().volume;
    assert_eq!((whole.dims(), whole.dtype()), ([256, 256, 113], DType::I16));
    for (lo, hi) in [
        // Every face of the volume.
        ([0, 0, 0], [256, 256, 113]),
        // The first and the last quarter of the slices, with the first and the last slice.
        ([0, 0, 0], [256, 256, 28]),
        ([0, 0, 85], [256, 256, 113]),
        // One slice, one column of it.
        ([100, 37, 56], [101, 200, 57]),
        ([0, 255, 0], [1, 256, 1]),
        ([13, 7, 30], [250, 256, 70]),
        ([200, 200, 110], [9999, 9999, 9999]),
    ] {
        let l = check_dicom(&path, &whole, lo, hi);
        let n = hi[2].min(113) - lo[2];
        assert_eq!(l.files.len(), n, "one file per slice of the box");
        assert!(
            l.notes
                .iter()
                .any(|s| s.contains(&format!("the region's {n} of 113 slices were decoded"))),
            "{:?}",
            l.notes
        );
    }
    // Four slices at irregular positions (a warning naming the gaps), i16 stored.
    let path = root.join("dicom-samples/series-ct2-irregular");
    let whole = vge_io::load(&path, &opts(None)).unwrap().volume;
    assert_eq!(whole.dims(), [16, 16, 4]);
    assert_eq!(whole.meta.warnings.len(), 1);
    for (lo, hi) in [
        ([0, 0, 0], [16, 16, 4]),
        ([0, 0, 0], [16, 16, 1]),
        ([3, 2, 3], [16, 16, 4]),
        ([1, 1, 1], [15, 9, 3]),
        ([15, 15, 0], [99, 99, 99]),
    ] {
        check_dicom(&path, &whole, lo, hi);
    }
    let e = vge_io::load(
        &path,
        &opts(Some(Region {
            lo: [0, 0, 4],
            hi: [16, 16, 5],
        })),
    )
    .unwrap_err();
    assert!(e.to_string().contains("outside the volume"), "{e}");
    // Single files in many encodings (big endian, implicit VR, no meta information, padding,
    // RLE, JPEG, JPEG 2000, 1-bit frames): the header read and the pixel data agree with the
    // whole file's.
    let mut read = 0;
    for f in fs::read_dir(root.join("dicom-samples/single")).unwrap() {
        let path = f.unwrap().path();
        let Ok(whole) = vge_io::load(&path, &opts(None)) else {
            continue;
        };
        let [nx, ny, nz] = whole.volume.dims();
        check_dicom(&path, &whole.volume, [0; 3], [nx, ny, nz]);
        check_dicom(&path, &whole.volume, [nx / 3, ny / 2, 0], [nx, ny - 1, nz]);
        read += 1;
    }
    assert!(read >= 10, "{read} samples read");
}

/// Copies cthead-dicom into `dir`; returns the copies, in name order.
fn copy_cthead(root: &Path, dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = fs::read_dir(root.join("cthead-dicom"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "dcm"))
        .collect();
    files.sort();
    files
        .iter()
        .map(|f| {
            let to = dir.join(f.file_name().unwrap());
            fs::copy(f, &to).unwrap();
            to
        })
        .collect()
}

/// Replaces the value of the one explicit VR little endian element `(group,elem) vr` of `file`
/// with `value`, of the same length.
fn patch(file: &Path, (group, elem): (u16, u16), vr: &[u8; 2], value: &[u8]) {
    let mut b = fs::read(file).unwrap();
    let mut head = Vec::new();
    head.extend_from_slice(&group.to_le_bytes());
    head.extend_from_slice(&elem.to_le_bytes());
    head.extend_from_slice(vr);
    head.extend_from_slice(&(value.len() as u16).to_le_bytes());
    let at: Vec<usize> = (0..b.len() - head.len())
        .filter(|&i| b[i..i + head.len()] == head[..])
        .collect();
    assert_eq!(at.len(), 1, "{}: ({group:04X},{elem:04X})", file.display());
    let v = at[0] + head.len();
    b[v..v + value.len()].copy_from_slice(value);
    fs::write(file, b).unwrap();
}

#[test]
fn a_dicom_region_decodes_only_its_slices_pixel_data() {
    let Some(root) = common::datasets() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    // cthead's values (0..3272) in 12 of their 16 bits: the headers then bound the HU to
    // -1024..3071, which i16 holds, and a box with air in it is i16 too, so the type is settled
    // without any other slice's values.
    let files = copy_cthead(&root, dir.path());
    for f in &files {
        patch(f, (0x0028, 0x0101), b"US", &12u16.to_le_bytes());
        patch(f, (0x0028, 0x0102), b"US", &11u16.to_le_bytes());
    }
    let intact = vge_io::load(dir.path(), &opts(None)).unwrap();
    let whole = intact.volume;
    assert_eq!(whole.dtype(), DType::I16);
    let quarter = ([0, 0, 0], [256, 256, 28]);
    let l = check_dicom(dir.path(), &whole, quarter.0, quarter.1);
    assert!(
        !l.notes.iter().any(|n| n.contains("range only")),
        "{:?}",
        l.notes
    );
    // The last slice's pixel data cut short: the whole series no longer reads, the box without
    // that slice still does, and gives the same voxels; a box with it fails on it.
    let last = &intact.files[112];
    let len = fs::metadata(last).unwrap().len();
    fs::OpenOptions::new()
        .write(true)
        .open(last)
        .unwrap()
        .set_len(len - 50_000)
        .unwrap();
    let e = vge_io::load(dir.path(), &opts(None)).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Truncated, "{e}");
    assert!(
        e.to_string()
            .contains(&*last.file_name().unwrap().to_string_lossy()),
        "{e}"
    );
    check_dicom(dir.path(), &whole, quarter.0, quarter.1);
    check_dicom(dir.path(), &whole, [5, 6, 100], [200, 250, 112]);
    let e = vge_io::load(
        dir.path(),
        &opts(Some(Region {
            lo: [0, 0, 100],
            hi: [256, 256, 113],
        })),
    )
    .unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Truncated, "{e}");
}

#[test]
fn a_dicom_region_takes_the_type_the_values_of_every_slice_give() {
    let Some(root) = common::datasets() else {
        return;
    };
    // cthead as it is, BitsStored 16 with intercept -1024: the headers allow HU up to 64511,
    // so the type depends on the values of every slice, and the slices outside the box are
    // decoded for their range.
    let dir = tempfile::tempdir().unwrap();
    copy_cthead(&root, dir.path());
    let intact = vge_io::load(dir.path(), &opts(None)).unwrap();
    assert_eq!(intact.volume.dtype(), DType::I16);
    let l = check_dicom(dir.path(), &intact.volume, [0, 0, 0], [256, 256, 28]);
    assert!(
        l.notes
            .iter()
            .any(|n| n.contains("the 85 other file(s) were decoded for their range only")),
        "{:?}",
        l.notes
    );
    // One stored 65535 in the last slice (its last voxel: the pixel data ends the file) makes
    // the whole series i32, and so the box without that slice.
    let last = &intact.files[112];
    let mut b = fs::read(last).unwrap();
    let n = b.len();
    b[n - 2..].copy_from_slice(&[0xFF, 0xFF]);
    fs::write(last, b).unwrap();
    let whole = vge_io::load(dir.path(), &opts(None)).unwrap().volume;
    assert_eq!(whole.dtype(), DType::I32);
    assert_eq!(whole.range().1, 64511.0);
    let l = check_dicom(dir.path(), &whole, [0, 0, 0], [256, 256, 28]);
    assert_eq!(l.volume.dtype(), DType::I32);
}

#[test]
fn dicom_slices_with_their_own_rescale_give_the_same_f32_in_a_region() {
    let Some(root) = common::datasets() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let files = copy_cthead(&root, dir.path());
    patch(&files[7], (0x0028, 0x1052), b"DS", b"-1000.0 ");
    let whole = vge_io::load(dir.path(), &opts(None)).unwrap().volume;
    assert_eq!(whole.dtype(), DType::F32);
    assert_eq!(whole.meta.rescale, None);
    assert!(whole.meta.warnings[0].contains("different RescaleSlope/RescaleIntercept"));
    for (lo, hi) in [
        ([0, 0, 0], [256, 256, 113]),
        ([0, 0, 0], [256, 256, 28]),
        ([10, 20, 60], [256, 200, 113]),
    ] {
        check_dicom(dir.path(), &whole, lo, hi);
    }
}

/// The synthetic images' size: 40 KB per slice, so that a header read takes a file's first bytes.
const COLS: usize = 160;
const ROWS: usize = 128;

/// Writes a 16-bit CT image of `COLS` x `ROWS` x `frames` (the values `pixels`) with `extra` elements
/// (`0xGGGGEEEE` tag, value: US for BitsStored and HighBit, else DS).
fn write_dicom(path: &Path, pixels: &[u16], frames: usize, extra: Vec<(u32, &str)>) {
    use dicom_core::{DataElement, PrimitiveValue, Tag, VR};
    use dicom_dictionary_std::tags;
    use dicom_object::{FileMetaTableBuilder, InMemDicomObject};
    let bytes: Vec<u8> = pixels.iter().flat_map(|v| v.to_le_bytes()).collect();
    let us = |tag: Tag, v: u16| DataElement::new(tag, VR::US, PrimitiveValue::from(v));
    let text = |tag: Tag, vr: VR, v: &str| DataElement::new(tag, vr, PrimitiveValue::from(v));
    let mut obj = InMemDicomObject::from_element_iter([
        text(tags::SOP_CLASS_UID, VR::UI, "1.2.840.10008.5.1.4.1.1.2"),
        text(tags::SOP_INSTANCE_UID, VR::UI, "2.25.5"),
        text(tags::MODALITY, VR::CS, "CT"),
        text(tags::SERIES_INSTANCE_UID, VR::UI, "2.25.77"),
        text(tags::IMAGE_ORIENTATION_PATIENT, VR::DS, "1\\0\\0\\0\\1\\0"),
        text(tags::PIXEL_SPACING, VR::DS, "0.5\\0.75"),
        text(tags::NUMBER_OF_FRAMES, VR::IS, &frames.to_string()),
        us(tags::SAMPLES_PER_PIXEL, 1),
        text(tags::PHOTOMETRIC_INTERPRETATION, VR::CS, "MONOCHROME2"),
        us(tags::ROWS, ROWS as u16),
        us(tags::COLUMNS, COLS as u16),
        us(tags::BITS_ALLOCATED, 16),
        us(tags::BITS_STORED, 16),
        us(tags::HIGH_BIT, 15),
        us(tags::PIXEL_REPRESENTATION, 0),
        DataElement::new(tags::PIXEL_DATA, VR::OW, PrimitiveValue::from(bytes)),
    ]);
    for (tag, v) in extra {
        let tag = Tag((tag >> 16) as u16, tag as u16);
        if tag == tags::BITS_STORED || tag == tags::HIGH_BIT {
            obj.put(us(tag, v.parse().unwrap()));
        } else {
            obj.put(text(tag, VR::DS, v));
        }
    }
    obj.with_meta(FileMetaTableBuilder::new().transfer_syntax("1.2.840.10008.1.2.1"))
        .unwrap()
        .write_to_file(path)
        .unwrap();
}

#[test]
fn synthetic_dicom_regions_equal_the_whole_cut() {
    // Six slices written out of position order, each voxel saying where it is, with and without
    // a rescale and with 16 or 12 stored bits; then the same six as frames of one file.
    let value = |z: usize, i: usize| (1000 + 100 * z + i % 97) as u16;
    let boxes = [
        ([0, 0, 0], [COLS, ROWS, 6]),
        ([0, 0, 0], [COLS, ROWS, 1]),
        ([1, 2, 5], [40, ROWS, 6]),
        ([COLS - 1, 0, 2], [COLS, 9, 4]),
    ];
    let ct = [(0x0028_1052, "-1024"), (0x0028_1053, "1")];
    for (name, extra) in [
        ("identity", vec![]),
        ("ct16", ct.to_vec()),
        (
            "ct12",
            [&ct[..], &[(0x0028_0101, "12"), (0x0028_0102, "11")]].concat(),
        ),
        ("per-slice", vec![(0x0028_1053, "0.5")]),
    ] {
        let dir = tempfile::tempdir().unwrap();
        for (k, z) in [3usize, 0, 5, 1, 4, 2].iter().enumerate() {
            let pixels: Vec<u16> = (0..COLS * ROWS).map(|i| value(*z, i)).collect();
            let mut e = extra.clone();
            let pos = format!("-3\\7\\{}", 2.5 * *z as f64);
            e.push((0x0020_0032, &pos));
            // Slice 4 has its own slope.
            if name == "per-slice" && *z == 4 {
                e.push((0x0028_1053, "0.25"));
            }
            write_dicom(&dir.path().join(format!("f{k}.dcm")), &pixels, 1, e);
        }
        let whole = vge_io::load(dir.path(), &opts(None)).unwrap().volume;
        assert_eq!(whole.dims(), [COLS, ROWS, 6], "{name}");
        assert_eq!(whole.get(2, 1, 3), {
            let v = value(3, 2 + COLS) as f64;
            match name {
                "identity" => v,
                "per-slice" => v * 0.5,
                _ => v - 1024.0,
            }
        });
        for (lo, hi) in boxes {
            check_dicom(dir.path(), &whole, lo, hi);
        }
        // The last slice (f2.dcm) cut short: a box without it reads unless the type needs its
        // values (BitsStored 16 and an intercept).
        let last = dir.path().join("f2.dcm");
        let len = fs::metadata(&last).unwrap().len();
        fs::OpenOptions::new()
            .write(true)
            .open(&last)
            .unwrap()
            .set_len(len - 10_000)
            .unwrap();
        assert!(vge_io::load(dir.path(), &opts(None)).is_err(), "{name}");
        let first = Region {
            lo: [0; 3],
            hi: [COLS, ROWS, 5],
        };
        if name == "ct16" {
            let e = vge_io::load(dir.path(), &opts(Some(first))).unwrap_err();
            assert_eq!(e.kind(), ErrorKind::Truncated, "{e}");
        } else {
            check_dicom(dir.path(), &whole, first.lo, first.hi);
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("frames.dcm");
    let pixels: Vec<u16> = (0..6)
        .flat_map(|z| (0..COLS * ROWS).map(move |i| value(z, i)))
        .collect();
    let mut e = ct.to_vec();
    e.push((0x0020_0032, "0\\0\\0"));
    e.push((0x0018_0088, "2.5"));
    write_dicom(&p, &pixels, 6, e);
    let whole = vge_io::load(&p, &opts(None)).unwrap().volume;
    assert_eq!(whole.dims(), [COLS, ROWS, 6]);
    for (lo, hi) in boxes {
        check_dicom(&p, &whole, lo, hi);
    }
}
