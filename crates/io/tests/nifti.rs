//! NIfTI-1 reader: the real ITK file, files written here in every supported flavour, and bad input.

mod common;

use std::io::Write;
use std::path::{Path, PathBuf};

use vge_io::{ErrorKind, Format, LoadOptions, load};
use vge_volume::{DType, VoxelData};

fn kmeans() -> Option<PathBuf> {
    Some(common::datasets()?.join("itk-kmeans-t1/KmeansTest_T1UCharRaw.nii.gz"))
}

/// Header fields for a synthetic file.
#[derive(Clone)]
struct Hdr {
    big: bool,
    magic: &'static [u8; 4],
    dim: [i16; 8],
    datatype: i16,
    bitpix: i16,
    pixdim: [f32; 8],
    vox_offset: f32,
    scl: (f32, f32),
    xyzt_units: u8,
    qform_code: i16,
    sform_code: i16,
    quatern: [f32; 3],
    qoffset: [f32; 3],
    srow: [[f32; 4]; 3],
}

impl Hdr {
    fn new(dims: [i16; 3], datatype: i16, bitpix: i16) -> Hdr {
        Hdr {
            big: false,
            magic: b"n+1\0",
            dim: [3, dims[0], dims[1], dims[2], 1, 1, 1, 1],
            datatype,
            bitpix,
            pixdim: [1.0, 1.5, 2.0, 2.5, 1.0, 1.0, 1.0, 1.0],
            vox_offset: 352.0,
            scl: (0.0, 0.0),
            xyzt_units: 2,
            qform_code: 0,
            sform_code: 0,
            quatern: [0.0; 3],
            qoffset: [0.0; 3],
            srow: [[0.0; 4]; 3],
        }
    }

    fn bytes(&self) -> Vec<u8> {
        let mut b = vec![0u8; 352];
        let big = self.big;
        let i16b = |v: i16| {
            if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            }
        };
        let f32b = |v: f32| {
            if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            }
        };
        let i32b = if big {
            348i32.to_be_bytes()
        } else {
            348i32.to_le_bytes()
        };
        b[0..4].copy_from_slice(&i32b);
        for (i, d) in self.dim.iter().enumerate() {
            b[40 + 2 * i..42 + 2 * i].copy_from_slice(&i16b(*d));
        }
        b[70..72].copy_from_slice(&i16b(self.datatype));
        b[72..74].copy_from_slice(&i16b(self.bitpix));
        for (i, v) in self.pixdim.iter().enumerate() {
            b[76 + 4 * i..80 + 4 * i].copy_from_slice(&f32b(*v));
        }
        b[108..112].copy_from_slice(&f32b(self.vox_offset));
        b[112..116].copy_from_slice(&f32b(self.scl.0));
        b[116..120].copy_from_slice(&f32b(self.scl.1));
        b[123] = self.xyzt_units;
        b[148..148 + 11].copy_from_slice(b"vge testing");
        b[252..254].copy_from_slice(&i16b(self.qform_code));
        b[254..256].copy_from_slice(&i16b(self.sform_code));
        for i in 0..3 {
            b[256 + 4 * i..260 + 4 * i].copy_from_slice(&f32b(self.quatern[i]));
            b[268 + 4 * i..272 + 4 * i].copy_from_slice(&f32b(self.qoffset[i]));
            for c in 0..4 {
                let o = 280 + 16 * i + 4 * c;
                b[o..o + 4].copy_from_slice(&f32b(self.srow[i][c]));
            }
        }
        b[344..348].copy_from_slice(self.magic);
        b
    }
}

fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// Asserts a clean error of `kind` whose text names the file.
fn expect_err(path: &Path, opts: &LoadOptions, kind: ErrorKind) -> vge_io::Error {
    let e = load(path, opts).expect_err("should fail");
    assert_eq!(e.kind(), kind, "{e}");
    let name = path.file_name().unwrap().to_string_lossy().into_owned();
    assert!(e.to_string().contains(&name), "{e} does not name {name}");
    e
}

#[test]
fn kmeans_t1_loads() {
    let Some(p) = kmeans() else { return };
    let l = load(&p, &common::opts()).unwrap();
    assert_eq!(l.format, Format::Nifti);
    let v = &l.volume;
    assert_eq!(v.dims(), [128, 128, 62]);
    assert_eq!(v.dtype(), DType::I16);
    assert_eq!(v.spacing(), [2.0, 2.0, 3.0]);
    assert_eq!(v.range(), (0.0, 255.0));
    assert_eq!(l.files, vec![p.clone()]);

    // Voxels against the gzip payload decoded independently (352-byte header, i16 LE).
    let mut raw = Vec::new();
    std::io::Read::read_to_end(
        &mut flate2::read::MultiGzDecoder::new(std::fs::File::open(&p).unwrap()),
        &mut raw,
    )
    .unwrap();
    assert_eq!(raw.len(), 352 + 128 * 128 * 62 * 2);
    let want = VoxelData::from_bytes(DType::I16, &raw[352..], vge_volume::Endian::Little);
    assert!(v.data() == &want, "voxels differ");
    let mean: f64 = (0..want.len()).map(|i| want.get_f64(i)).sum::<f64>() / want.len() as f64;
    assert!(
        (mean - 19.23).abs() < 0.01,
        "mean {mean} (SOURCE.md: 19.23)"
    );
    let nonzero =
        (0..want.len()).filter(|&i| want.get_f64(i) != 0.0).count() as f64 / want.len() as f64;
    assert!((nonzero - 0.2448).abs() < 0.001);
    // sform_code 1, srow_x (-2 0 0 0), srow_y (0 0 3 -254), srow_z (0 2 0 0) in RAS; LPS negates
    // the x and y rows.
    assert_eq!(v.geometry().origin, [0.0, 254.0, 0.0]);
    assert_eq!(
        v.geometry().direction,
        [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]
    );
    assert!(l.notes[0].contains("sform"), "{:?}", l.notes);
}

#[test]
fn kmeans_uncompressed_and_big_endian_copies_load_equal() {
    let Some(p) = kmeans() else { return };
    let reference = load(&p, &common::opts()).unwrap().volume;
    let mut raw = Vec::new();
    std::io::Read::read_to_end(
        &mut flate2::read::MultiGzDecoder::new(std::fs::File::open(&p).unwrap()),
        &mut raw,
    )
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let nii = write(dir.path(), "k.nii", &raw);
    let plain = load(&nii, &common::opts()).unwrap();
    assert_eq!(plain.format, Format::Nifti);
    assert!(plain.volume == reference, "uncompressed copy differs");

    // Swap every header field and voxel to big-endian using the fields we know.
    let mut h = Hdr::new([128, 128, 62], 4, 16);
    h.pixdim = [1.0, 2.0, 2.0, 3.0, 1.0, 1.0, 1.0, 1.0];
    h.big = true;
    let mut be = h.bytes();
    be.extend(raw[352..].chunks(2).flat_map(|c| [c[1], c[0]]));
    let bep = write(dir.path(), "k_be.nii.gz", &gzip(&be));
    let big = load(&bep, &common::opts()).unwrap();
    assert!(big.volume.data() == reference.data(), "voxels differ");
    assert_eq!(big.volume.spacing(), [2.0, 2.0, 3.0]);
    assert!(big.notes[0].contains("big-endian"), "{:?}", big.notes);

    // A cut copy of the real file fails cleanly.
    let gz = std::fs::read(&p).unwrap();
    for cut in [gz.len() / 2, 200, 10] {
        let t = write(dir.path(), "cut.nii.gz", &gz[..cut]);
        let e = expect_err(&t, &common::opts(), ErrorKind::Truncated);
        assert_eq!(e.location(), &vge_io::Location::Byte(0), "{cut}: {e}");
    }
    let t = write(dir.path(), "cut.nii", &raw[..raw.len() - 1]);
    let e = expect_err(&t, &common::opts(), ErrorKind::Truncated);
    assert!(e.message().contains("declares"), "{e}");
}

fn load_as_nifti(p: &Path) -> vge_io::Result<vge_io::Loaded> {
    vge_io::load_as(p, Format::Nifti, &common::opts())
}

#[test]
fn every_datatype_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    let cases: Vec<(i16, i16, VoxelData)> = vec![
        (2, 8, VoxelData::U8((0..24).map(|i| i * 10).collect())),
        (256, 8, VoxelData::I8((0..24).map(|i| i * 5 - 60).collect())),
        (
            4,
            16,
            VoxelData::I16((0..24).map(|i| i * 1000 - 12000).collect()),
        ),
        (512, 16, VoxelData::U16((0..24).map(|i| i * 2700).collect())),
        (
            8,
            32,
            VoxelData::I32((0..24).map(|i| i * 90_000_000 - 1_000_000_000).collect()),
        ),
        (
            768,
            32,
            VoxelData::U32((0..24).map(|i| i * 170_000_000).collect()),
        ),
        (
            16,
            32,
            VoxelData::F32((0..24).map(|i| i as f32 * 0.25 - 3.0).collect()),
        ),
        (
            64,
            64,
            VoxelData::F64((0..24).map(|i| i as f64 * 1e-3 - 1e9).collect()),
        ),
    ];
    for (code, bitpix, data) in cases {
        for big in [false, true] {
            let mut h = Hdr::new([4, 3, 2], code, bitpix);
            h.big = big;
            let mut b = h.bytes();
            let le = data.to_le_bytes();
            let size = data.dtype().size();
            if big {
                b.extend(
                    le.chunks(size)
                        .flat_map(|c| c.iter().rev().copied().collect::<Vec<_>>()),
                );
            } else {
                b.extend(&le);
            }
            let p = write(dir.path(), &format!("t{code}{big}.nii"), &b);
            let l = load(&p, &common::opts()).unwrap();
            assert!(l.volume.data() == &data, "datatype {code} big {big}");
            assert_eq!(l.volume.dims(), [4, 3, 2]);
            assert_eq!(l.volume.spacing(), [1.5, 2.0, 2.5]);
        }
    }
}

#[test]
fn scaling_orientation_and_units() {
    let dir = tempfile::tempdir().unwrap();
    let data: Vec<i16> = (0..24).collect();
    let payload: Vec<u8> = data.iter().flat_map(|v| v.to_le_bytes()).collect();

    // Integer slope/intercept keep an integer type; a fractional one gives f32.
    let mut h = Hdr::new([4, 3, 2], 4, 16);
    h.scl = (2.0, -10.0);
    let p = write(dir.path(), "s.nii", &[h.bytes(), payload.clone()].concat());
    let v = load(&p, &common::opts()).unwrap().volume;
    assert_eq!(v.range(), (-10.0, 36.0));
    assert_eq!(v.get(1, 0, 0), -8.0);
    assert!(v.meta.rescale.is_some());
    h.scl = (0.5, 0.25);
    let p = write(dir.path(), "s.nii", &[h.bytes(), payload.clone()].concat());
    let v = load(&p, &common::opts()).unwrap().volume;
    assert_eq!(v.dtype(), DType::F32);
    assert_eq!(v.get(3, 0, 0), 1.75);
    // Slope 0 and (1, 0) mean "no scaling".
    for scl in [(0.0, 100.0), (1.0, 0.0)] {
        h.scl = scl;
        let p = write(dir.path(), "s.nii", &[h.bytes(), payload.clone()].concat());
        let v = load(&p, &common::opts()).unwrap().volume;
        assert_eq!(v.dtype(), DType::I16);
        assert_eq!(v.meta.rescale, None);
    }

    // sform (RAS) -> LPS: x and y rows negated.
    let mut h = Hdr::new([4, 3, 2], 4, 16);
    h.sform_code = 1;
    h.srow = [
        [-1.5, 0.0, 0.0, 90.0],
        [0.0, 2.0, 0.0, -100.0],
        [0.0, 0.0, 2.5, -50.0],
    ];
    let p = write(dir.path(), "o.nii", &[h.bytes(), payload.clone()].concat());
    let l = load(&p, &common::opts()).unwrap();
    let g = l.volume.geometry();
    assert_eq!(g.origin, [-90.0, 100.0, -50.0]);
    assert_eq!(
        g.direction,
        [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]]
    );
    assert!(
        l.volume.meta.warnings.is_empty(),
        "{:?}",
        l.volume.meta.warnings
    );
    // World position of voxel (1, 1, 1): RAS (88.5, -98, -47.5) -> LPS (-88.5, 98, -47.5).
    assert_eq!(g.index_to_world([1.0, 1.0, 1.0]), [-88.5, 98.0, -47.5]);

    // A degenerate sform with no qform: identity and a warning.
    h.srow = [[0.0; 4]; 3];
    let p = write(dir.path(), "o.nii", &[h.bytes(), payload.clone()].concat());
    let l = load(&p, &common::opts()).unwrap();
    assert_eq!(l.volume.geometry().direction, vge_volume::IDENTITY);
    assert!(!l.volume.meta.warnings.is_empty());

    // Metres are converted to mm.
    let mut h = Hdr::new([4, 3, 2], 4, 16);
    h.xyzt_units = 1;
    h.pixdim[1..4].copy_from_slice(&[0.001, 0.002, 0.004]);
    let p = write(dir.path(), "m.nii", &[h.bytes(), payload.clone()].concat());
    let s = load(&p, &common::opts()).unwrap().volume.spacing();
    for (a, b) in s.iter().zip([1.0, 2.0, 4.0]) {
        assert!((a - b).abs() < 1e-6, "{s:?}");
    }

    // 4-D: the first time point by default, any other by `time`, with the series given; the
    // time step with its unit (xyzt_units 8 + 2: seconds, mm).
    let mut h = Hdr::new([4, 3, 2], 4, 16);
    h.dim[0] = 4;
    h.dim[4] = 2;
    h.pixdim[4] = 2.5;
    h.xyzt_units = 10;
    let second: Vec<u8> = data.iter().flat_map(|v| (v + 100).to_le_bytes()).collect();
    let p = write(
        dir.path(),
        "4d.nii",
        &[h.bytes(), payload.clone(), second].concat(),
    );
    let l = load(&p, &common::opts()).unwrap();
    assert_eq!(l.volume.range(), (0.0, 23.0));
    let series = l.series.expect("a time axis");
    assert_eq!((series.times, series.time, series.channels), (2, 0, 1));
    assert_eq!(
        (series.time_step, series.time_unit.as_deref()),
        (Some(2.5), Some("s"))
    );
    let at = |t| vge_io::LoadOptions {
        time: Some(t),
        ..common::opts()
    };
    assert_eq!(load(&p, &at(1)).unwrap().volume.range(), (100.0, 123.0));
    let e = load(&p, &at(2)).unwrap_err();
    assert!(
        e.message().contains("time point 2") && e.message().contains("dim[4] = 2"),
        "{e}"
    );
    // A 3-D file has no time point 1.
    let p3 = dir.path().join("m.nii");
    let e = load(&p3, &at(1)).unwrap_err();
    assert!(
        e.message().contains("time point 1") && e.message().contains("0..0"),
        "{e}"
    );
}

#[test]
fn header_image_pair() {
    let dir = tempfile::tempdir().unwrap();
    let data: Vec<u8> = (0..24).collect();
    let mut h = Hdr::new([4, 3, 2], 2, 8);
    h.magic = b"ni1\0";
    h.vox_offset = 0.0;
    let hdr = write(dir.path(), "pair.hdr", &h.bytes()[..348]);
    let img = write(dir.path(), "pair.img", &data);
    let l = load(&hdr, &common::opts()).unwrap();
    assert_eq!(l.format, Format::Nifti);
    assert!(
        l.volume.data() == &VoxelData::U8(data.clone()),
        "voxels differ"
    );
    assert_eq!(l.files, vec![hdr.clone(), img.clone()]);
    // Compressed image file.
    std::fs::remove_file(&img).unwrap();
    write(dir.path(), "pair.img.gz", &gzip(&data));
    assert_eq!(
        load(&hdr, &common::opts()).unwrap().volume.data(),
        &VoxelData::U8(data)
    );
    // Missing image file.
    std::fs::remove_file(dir.path().join("pair.img.gz")).unwrap();
    let e = expect_err(&hdr, &common::opts(), ErrorKind::Io);
    assert!(e.message().contains("pair.img"));
}

#[test]
fn an_error_in_the_image_file_of_a_pair_names_the_header() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = Hdr::new([4, 3, 2], 2, 8);
    h.magic = b"ni1\0";
    h.vox_offset = 0.0;
    let hdr = write(dir.path(), "pair.hdr", &h.bytes()[..348]);
    let img = write(dir.path(), "pair.img", &[0u8; 10]);
    let e = expect_err(&hdr, &common::opts(), ErrorKind::Truncated);
    assert_eq!(e.path(), img, "{e}");
    assert_eq!(e.referrer(), Some((hdr.as_path(), "image file")), "{e}");
    let lead = format!("{}: image file {}: byte 0: ", hdr.display(), img.display());
    assert!(e.to_string().starts_with(&lead), "{e}");
    // A single file is named once.
    let mut h = Hdr::new([4, 3, 2], 2, 8);
    h.vox_offset = 352.0;
    let nii = write(
        dir.path(),
        "short.nii",
        &[h.bytes(), vec![0u8; 10]].concat(),
    );
    let e = expect_err(&nii, &common::opts(), ErrorKind::Truncated);
    assert_eq!(e.referrer(), None, "{e}");
}

#[test]
fn bad_headers_fail_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let opts = common::opts();
    let payload = vec![0u8; 48];

    // Absurd dims: refused before allocating.
    let h = Hdr::new([32767, 32767, 32767], 4, 16);
    let p = write(
        dir.path(),
        "huge.nii",
        &[h.bytes(), payload.clone()].concat(),
    );
    let e = expect_err(&p, &opts, ErrorKind::TooLarge);
    assert_eq!(e.location(), &vge_io::Location::Byte(40));
    // The same lie in a gzip file.
    let p = write(
        dir.path(),
        "huge.nii.gz",
        &gzip(&[h.bytes(), payload.clone()].concat()),
    );
    expect_err(&p, &opts, ErrorKind::TooLarge);
    // More data declared than the file holds (within max_voxels).
    let h = Hdr::new([300, 300, 300], 4, 16);
    let p = write(
        dir.path(),
        "lies.nii",
        &[h.bytes(), payload.clone()].concat(),
    );
    expect_err(&p, &opts, ErrorKind::Truncated);
    let p = write(
        dir.path(),
        "lies.nii.gz",
        &gzip(&[h.bytes(), payload.clone()].concat()),
    );
    expect_err(&p, &opts, ErrorKind::Truncated);
    let small = LoadOptions {
        max_voxels: 1000,
        ..common::opts()
    };
    let p = write(
        dir.path(),
        "lim.nii",
        &[h.bytes(), payload.clone()].concat(),
    );
    expect_err(&p, &small, ErrorKind::TooLarge);

    // Zero, negative and NaN spacing name the field.
    for (i, bad) in [(1usize, 0.0f32), (2, -1.0), (3, f32::NAN)] {
        let mut h = Hdr::new([4, 3, 2], 4, 16);
        h.pixdim[i] = bad;
        let p = write(dir.path(), "sp.nii", &[h.bytes(), payload.clone()].concat());
        let e = expect_err(&p, &opts, ErrorKind::Header);
        assert!(e.message().contains(&format!("pixdim[{i}]")), "{e}");
    }
    // Negative and zero dims.
    let mut h = Hdr::new([4, 3, 2], 4, 16);
    h.dim[1] = -5;
    let p = write(dir.path(), "d.nii", &[h.bytes(), payload.clone()].concat());
    let e = expect_err(&p, &opts, ErrorKind::Header);
    assert!(e.message().contains("dim[1] = -5"), "{e}");
    h.dim[1] = 4;
    h.dim[0] = 0;
    let p = write(dir.path(), "d.nii", &[h.bytes(), payload.clone()].concat());
    let e = expect_err(&p, &opts, ErrorKind::Header);
    assert!(e.message().contains("dim[0] = 0"), "{e}");
    // Unknown and unsupported datatypes name the code.
    for code in [128i16, 1024, 32, 3] {
        let h = Hdr::new([4, 3, 2], code, 16);
        let p = write(dir.path(), "ty.nii", &[h.bytes(), payload.clone()].concat());
        let e = expect_err(&p, &opts, ErrorKind::Unsupported);
        assert!(e.message().contains(&format!("datatype = {code}")), "{e}");
    }
    // vox_offset past the end of the file.
    let mut h = Hdr::new([4, 3, 2], 4, 16);
    h.vox_offset = 1e6;
    let p = write(
        dir.path(),
        "off.nii",
        &[h.bytes(), payload.clone()].concat(),
    );
    expect_err(&p, &opts, ErrorKind::Truncated);
    // A header cut short, and a corrupt gzip stream.
    let h = Hdr::new([4, 3, 2], 4, 16);
    let p = write(dir.path(), "short.nii", &h.bytes()[..200]);
    expect_err(&p, &opts, ErrorKind::Truncated);
    let mut gz = gzip(&[h.bytes(), payload.clone()].concat());
    let n = gz.len();
    for b in &mut gz[12..n - 8] {
        *b ^= 0x5a;
    }
    let p = write(dir.path(), "corrupt.nii.gz", &gz);
    let e = load_as_nifti(&p).expect_err("corrupt gzip");
    assert!(
        matches!(e.kind(), ErrorKind::Format | ErrorKind::Truncated),
        "{e}"
    );
}

#[test]
fn random_bytes_are_not_nifti() {
    let dir = tempfile::tempdir().unwrap();
    // A small deterministic xorshift stream.
    let mut x = 0x2545_f491_4f6c_dd1du64;
    for round in 0..50 {
        let len = 100 + round * 37;
        let bytes: Vec<u8> = (0..len)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                x as u8
            })
            .collect();
        let p = write(dir.path(), "rand.nii", &bytes);
        let e = load_as_nifti(&p).expect_err("random bytes");
        assert!(
            matches!(e.kind(), ErrorKind::Format | ErrorKind::Truncated),
            "{e}"
        );
        assert!(e.to_string().contains("rand.nii"));
        // Random bytes behind a valid magic and sizeof_hdr must still fail or load, never panic.
        let mut b = bytes.clone();
        b.resize(len.max(400), 7);
        b[0..4].copy_from_slice(&348i32.to_le_bytes());
        b[344..348].copy_from_slice(b"n+1\0");
        let p = write(dir.path(), "rand2.nii", &b);
        if let Err(e) = load(&p, &common::opts()) {
            assert!(e.to_string().contains("rand2.nii"));
        }
    }
}
