//! Time series written by the reference writers (nibabel's 4-D NIfTI, pynrrd's NRRD with a
//! time axis; scripts/make-time-fixtures.py): every time point reads as the same voxels, on the
//! same grid, as that point saved alone.

mod common;

use std::path::{Path, PathBuf};

use vge_io::{Format, LoadOptions, load};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/time")
        .join(name)
}

fn at(time: Option<usize>) -> LoadOptions {
    LoadOptions {
        time,
        ..common::opts()
    }
}

#[test]
fn every_time_point_is_the_point_saved_alone() {
    for (file, format) in [
        ("ball4d.nii.gz", Format::Nifti),
        ("ball4d.nrrd", Format::Nrrd),
    ] {
        for t in 0..3 {
            let l = load(&fixture(file), &at(Some(t))).unwrap();
            assert_eq!(l.format, format);
            let alone = load(&fixture(&format!("ball_t{t}.nrrd")), &at(None))
                .unwrap()
                .volume;
            let v = &l.volume;
            assert_eq!(v.dims(), [20, 16, 12], "{file}");
            for (a, b) in v.spacing().iter().zip(alone.spacing()) {
                assert!((a - b).abs() < 1e-6, "{file}: {:?}", v.spacing());
            }
            assert_eq!(v.data(), alone.data(), "{file} time point {t}");
            let s = l.series.as_ref().expect("a time axis");
            assert_eq!((s.times, s.time, s.channels), (3, t, 1), "{file}");
        }
        // The first point by default; a fourth is refused by name.
        let first = load(&fixture(file), &at(None)).unwrap();
        assert_eq!(first.series.as_ref().unwrap().time, 0);
        let e = load(&fixture(file), &at(Some(3))).unwrap_err();
        assert!(e.message().contains("time point 3"), "{file}: {e}");
    }
    // nibabel wrote the time step with its unit.
    let s = load(&fixture("ball4d.nii.gz"), &at(None))
        .unwrap()
        .series
        .unwrap();
    assert_eq!(
        (s.time_step, s.time_unit.as_deref()),
        (Some(2.5), Some("s"))
    );
}

#[test]
fn a_nrrd_time_point_region_is_the_cut_of_that_point() {
    let region = vge_io::Region {
        lo: [3, 2, 1],
        hi: [15, 11, 9],
    };
    let dir = tempfile::tempdir().unwrap();
    // Raw (not gzip) data, so the region is read by itself: the 4-D file re-encoded.
    let text = std::fs::read(fixture("ball4d.nrrd")).unwrap();
    let split = text.windows(2).position(|w| w == b"\n\n").unwrap() + 2;
    let header = String::from_utf8(text[..split].to_vec())
        .unwrap()
        .replace("encoding: gzip", "encoding: raw");
    let mut voxels = Vec::new();
    use std::io::Read;
    flate2::read::GzDecoder::new(&text[split..])
        .read_to_end(&mut voxels)
        .unwrap();
    let raw = dir.path().join("raw4d.nrrd");
    std::fs::write(&raw, [header.as_bytes(), &voxels].concat()).unwrap();
    for t in 0..3 {
        let whole = load(&fixture(&format!("ball_t{t}.nrrd")), &at(None))
            .unwrap()
            .volume;
        let cut = whole.region(region.lo, region.hi).unwrap();
        let l = load(
            &raw,
            &LoadOptions {
                region: Some(region),
                ..at(Some(t))
            },
        )
        .unwrap();
        assert!(l.region.is_some());
        assert_eq!(l.volume.data(), cut.data(), "time point {t}");
    }
}

#[test]
fn lying_time_axes_are_named_errors() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, header: &str, data: &[u8]| {
        let p = dir.path().join(name);
        std::fs::write(&p, [header.as_bytes(), data].concat()).unwrap();
        p
    };
    let head = |sizes: &str, extra: &str| {
        format!("NRRD0004\ntype: uint8\ndimension: 4\nsizes: {sizes}\nencoding: raw\n{extra}\n")
    };
    // Two of three time points in the file: point 1 reads, point 2 is truncated.
    let p = write("short.nrrd", &head("2 2 2 3", ""), &[7u8; 16]);
    assert_eq!(
        load(&p, &at(Some(1)))
            .unwrap()
            .volume
            .data()
            .as_slice()
            .len(),
        8
    );
    let e = load(&p, &at(Some(2))).unwrap_err();
    assert_eq!(e.kind(), vge_io::ErrorKind::Truncated, "{e}");
    // Absurd time axes: no panic, no allocation, a named error.
    for sizes in [
        "2 2 2 18446744073709551615",
        "4096 4096 4096 4503599627370496",
    ] {
        let p = write("huge.nrrd", &head(sizes, ""), &[0u8; 8]);
        for t in [None, Some(5), Some(usize::MAX)] {
            assert!(load(&p, &at(t)).is_err(), "{sizes} at {t:?}");
        }
    }
    // A point a file of ASCII numbers or of several files per point cannot give is refused.
    let p = write(
        "ascii.nrrd",
        &head("1 1 2 2", "").replace("raw", "ascii"),
        b"1 2 3 4",
    );
    let e = load(&p, &at(Some(1))).unwrap_err();
    assert!(e.message().contains("ASCII"), "{e}");
}
