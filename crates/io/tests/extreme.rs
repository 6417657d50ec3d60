//! Hostile headers: integer fields near the limits of their types (0, ±1, i32/i64/u32/u64 MIN and
//! MAX, MAX - 1, 2^31, 2^32, 2^63, random) must give `Ok` or a clean `Err`, quickly: never a
//! panic, a wrap-around, an endless loop or a huge allocation. `max_voxels` is kept small so that
//! a header that passes every check still reads a small volume.

use std::path::Path;

use proptest::prelude::*;
use vge_io::{Format, LoadOptions, RawParams, load_as};
use vge_volume::DType;

/// Small enough that nothing a test header declares can allocate much.
const MAX_VOXELS: u64 = 4096;

fn opts() -> LoadOptions {
    LoadOptions {
        progress: false,
        max_voxels: MAX_VOXELS,
        ..Default::default()
    }
}

/// An integer near a limit (or a small or random one), wide enough for u64 and i64 alike.
fn extreme() -> impl Strategy<Value = i128> {
    let limits: Vec<i128> = vec![
        0,
        1,
        -1,
        2,
        i128::from(i32::MIN),
        i128::from(i32::MAX),
        i128::from(i32::MAX) - 1,
        i128::from(u32::MAX),
        i128::from(u32::MAX) - 1,
        i128::from(i64::MIN),
        i128::from(i64::MIN) + 1,
        i128::from(i64::MAX),
        i128::from(i64::MAX) - 1,
        i128::from(u64::MAX),
        i128::from(u64::MAX) - 1,
        1 << 31,
        1 << 32,
        1 << 63,
        (1 << 63) + 1,
        -(1 << 63) - 1,
    ];
    prop_oneof![
        4 => proptest::sample::select(limits),
        2 => 0i128..8,
        1 => any::<i64>().prop_map(i128::from),
        1 => any::<u64>().prop_map(i128::from),
    ]
}

/// Mostly a plausible value from `range`, else one near a limit: so that a case gets past the
/// first check often enough to reach the later ones.
fn mostly(range: std::ops::Range<i128>) -> impl Strategy<Value = i128> {
    prop_oneof![3 => range, 1 => extreme()]
}

/// Mostly `plausible`, else a value near the limits of `T`.
fn mostly_of<T: Clone + std::fmt::Debug + 'static>(
    plausible: T,
    limits: Vec<T>,
) -> impl Strategy<Value = T> {
    prop_oneof![3 => Just(plausible), 1 => proptest::sample::select(limits)]
}

/// A u64 near a limit (or a small or random one).
fn extreme_u64() -> impl Strategy<Value = u64> {
    prop_oneof![
        4 => proptest::sample::select(vec![
            0u64,
            1,
            2,
            u64::from(u32::MAX),
            u64::from(u32::MAX) - 1,
            1 << 31,
            1 << 32,
            1 << 63,
            i64::MAX as u64,
            u64::MAX,
            u64::MAX - 1,
        ]),
        2 => 0u64..8,
        1 => any::<u64>(),
    ]
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// Loads `path` as `format`; any outcome but a panic is fine, and an error must name the file.
fn check(path: &Path, format: Format, opts: &LoadOptions) -> Result<(), TestCaseError> {
    let t = std::time::Instant::now();
    if let Err(e) = load_as(path, format, opts) {
        let msg = e.to_string();
        prop_assert!(!msg.is_empty());
        prop_assert!(
            e.path().starts_with(path.parent().unwrap()),
            "the error names {}: {msg}",
            e.path().display()
        );
    }
    prop_assert!(t.elapsed().as_secs() < 5, "took {:?}", t.elapsed());
    Ok(())
}

const NRRD_TYPES: [&str; 4] = ["uint8", "int16", "float", "double"];
const NRRD_ENCODINGS: [&str; 3] = ["raw", "gzip", "ascii"];

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 192,
        // Integration tests have no lib.rs for proptest to put a regressions file beside.
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn nrrd(
        dimension in proptest::option::weighted(0.3, extreme()),
        sizes in proptest::collection::vec(mostly(1..5), 1..5),
        byte_skip in mostly(-1..3),
        line_skip in mostly(0..2),
        pattern in proptest::option::of((mostly(0..3), mostly(0..4), mostly(-2..3))),
        t in 0usize..4,
        enc in 0usize..3,
        attached in any::<bool>(),
    ) {
        let d = tempfile::tempdir().unwrap();
        // Mostly as many sizes as dimensions, so the checks after that one are reached.
        let dimension = dimension.unwrap_or(sizes.len() as i128);
        let sizes: Vec<String> = sizes.iter().map(i128::to_string).collect();
        let mut h = format!(
            "NRRD0004\ntype: {}\ndimension: {dimension}\nsizes: {}\nencoding: {}\n\
             endian: little\nbyte skip: {byte_skip}\nline skip: {line_skip}\n",
            NRRD_TYPES[t],
            sizes.join(" "),
            NRRD_ENCODINGS[enc],
        );
        match (pattern, attached) {
            (Some((min, max, step)), _) => {
                h.push_str(&format!("data file: s%03d.raw {min} {max} {step}\n"));
                for i in 0..4 {
                    write(d.path(), &format!("s{i:03}.raw"), &[1u8; 64]);
                }
            }
            (None, false) => {
                h.push_str("data file: d.raw\n");
                write(d.path(), "d.raw", &[1u8; 256]);
            }
            (None, true) => h.push('\n'),
        }
        let mut b = h.into_bytes();
        if attached && pattern.is_none() {
            b.extend([1u8; 256]);
        }
        let p = write(d.path(), "x.nrrd", &b);
        check(&p, Format::Nrrd, &opts())?;
    }

    #[test]
    fn metaimage(
        ndims in proptest::option::weighted(0.3, extreme()),
        sizes in proptest::collection::vec(mostly(1..5), 1..5),
        header_size in proptest::option::of(mostly(-1..3)),
        pattern in proptest::option::of((mostly(0..3), mostly(0..4), mostly(-2..3))),
        compressed in any::<bool>(),
        binary in any::<bool>(),
    ) {
        let d = tempfile::tempdir().unwrap();
        let ndims = ndims.unwrap_or(sizes.len() as i128);
        let sizes: Vec<String> = sizes.iter().map(i128::to_string).collect();
        let mut h = format!(
            "ObjectType = Image\nNDims = {ndims}\nDimSize = {}\nElementType = MET_SHORT\n\
             BinaryData = {binary}\nCompressedData = {compressed}\n",
            sizes.join(" "),
        );
        if let Some(s) = header_size {
            h.push_str(&format!("HeaderSize = {s}\n"));
        }
        match pattern {
            Some((min, max, step)) => {
                h.push_str(&format!("ElementDataFile = s%d.raw {min} {max} {step}\n"));
                for i in 0..4 {
                    write(d.path(), &format!("s{i}.raw"), &[1u8; 64]);
                }
            }
            None => h.push_str("ElementDataFile = LOCAL\n"),
        }
        let mut b = h.into_bytes();
        b.extend([1u8; 256]);
        let p = write(d.path(), "x.mha", &b);
        check(&p, Format::MetaImage, &opts())?;
    }

    #[test]
    fn vtk(
        dims in proptest::collection::vec(mostly(1..5), 3),
        point_data in proptest::option::weighted(0.3, extreme()),
        components in proptest::option::of(mostly(1..2)),
        binary in any::<bool>(),
    ) {
        let d = tempfile::tempdir().unwrap();
        let comps = components.map_or(String::new(), |c| format!(" {c}"));
        // Mostly the count DIMENSIONS implies, so the checks after that one are reached.
        let point_data =
            point_data.unwrap_or_else(|| dims.iter().fold(1, |a: i128, &d| a.saturating_mul(d)));
        let mut b = format!(
            "# vtk DataFile Version 3.0\nt\n{}\nDATASET STRUCTURED_POINTS\nDIMENSIONS {} {} {}\n\
             SPACING 1 1 1\nORIGIN 0 0 0\nPOINT_DATA {point_data}\nSCALARS s short{comps}\n\
             LOOKUP_TABLE default\n",
            if binary { "BINARY" } else { "ASCII" },
            dims[0], dims[1], dims[2],
        )
        .into_bytes();
        if binary {
            b.extend([0u8; 256]);
        } else {
            b.extend("1 ".repeat(128).into_bytes());
        }
        let p = write(d.path(), "x.vtk", &b);
        check(&p, Format::Vtk, &opts())?;
    }

    #[test]
    fn nifti(
        dim0 in prop_oneof![3 => 1i16..5, 1 => any::<i16>()],
        dim in proptest::collection::vec(
            prop_oneof![
                6 => 1i16..5,
                2 => proptest::sample::select(vec![0i16, -1, i16::MIN, i16::MAX, i16::MAX - 1]),
                1 => any::<i16>(),
            ],
            7,
        ),
        datatype in prop_oneof![
            3 => proptest::sample::select(vec![2i16, 4, 8, 16, 64, 256, 512, 768]),
            1 => proptest::sample::select(vec![0i16, 1, -1, 1024, i16::MAX, i16::MIN]),
        ],
        bitpix in mostly_of(16i16, vec![0, -1, i16::MIN, i16::MAX]),
        vox_offset in prop_oneof![
            6 => mostly_of(352.0f32, vec![
                0.0f32, 353.0, 360.0, -1.0, -352.0, 2147483648.0, 4294967296.0,
                9.223372e18, 1.8446744e19, 1e15, 999_999_999_999_999.0, f32::MAX, f32::MIN,
                f32::INFINITY, f32::NEG_INFINITY, f32::NAN, f32::MIN_POSITIVE,
            ]),
            1 => any::<f32>(),
        ],
        pixdim in proptest::collection::vec(
            mostly_of(1.0f32, vec![0.0, -1.0, f32::MAX, f32::MIN_POSITIVE, f32::NAN, f32::INFINITY]),
            8,
        ),
        big in any::<bool>(),
        gz in any::<bool>(),
    ) {
        let d = tempfile::tempdir().unwrap();
        let mut b = vec![0u8; 352];
        let i16b = |v: i16| if big { v.to_be_bytes() } else { v.to_le_bytes() };
        let f32b = |v: f32| if big { v.to_be_bytes() } else { v.to_le_bytes() };
        b[0..4].copy_from_slice(&if big { 348i32.to_be_bytes() } else { 348i32.to_le_bytes() });
        for (i, v) in std::iter::once(&dim0).chain(&dim).enumerate() {
            b[40 + 2 * i..42 + 2 * i].copy_from_slice(&i16b(*v));
        }
        b[70..72].copy_from_slice(&i16b(datatype));
        b[72..74].copy_from_slice(&i16b(bitpix));
        for (i, v) in pixdim.iter().enumerate() {
            b[76 + 4 * i..80 + 4 * i].copy_from_slice(&f32b(*v));
        }
        b[108..112].copy_from_slice(&f32b(vox_offset));
        b[112..116].copy_from_slice(&f32b(1.0));
        b[344..348].copy_from_slice(b"n+1\0");
        b.extend([1u8; 512]);
        let b = if gz {
            use std::io::Write;
            let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
            e.write_all(&b).unwrap();
            e.finish().unwrap()
        } else {
            b
        };
        let p = write(d.path(), if gz { "x.nii.gz" } else { "x.nii" }, &b);
        check(&p, Format::Nifti, &opts())?;
    }

    #[test]
    fn raw(
        dims in proptest::collection::vec(prop_oneof![3 => 1u64..5, 1 => extreme_u64()], 3),
        offset in prop_oneof![3 => 0u64..64, 1 => extreme_u64()],
        dtype in proptest::sample::select(vec![DType::U8, DType::I16, DType::F32, DType::F64]),
        big_endian in any::<bool>(),
        slices in any::<bool>(),
    ) {
        let d = tempfile::tempdir().unwrap();
        let params = RawParams {
            dims: [dims[0], dims[1], dims[2]],
            dtype,
            big_endian,
            spacing: None,
            offset,
            rescale: None,
            units: None,
        };
        let opts = LoadOptions { raw: Some(params), ..opts() };
        if slices {
            let dir = d.path().join("slices");
            std::fs::create_dir(&dir).unwrap();
            for i in 1..=3 {
                write(&dir, &format!("s.{i}"), &[1u8; 64]);
            }
            let t = std::time::Instant::now();
            let _ = load_as(&dir, Format::RawSlices, &opts);
            prop_assert!(t.elapsed().as_secs() < 5);
        } else {
            let p = write(d.path(), "x.raw", &[1u8; 256]);
            check(&p, Format::Raw, &opts)?;
        }
    }
}

/// A raw offset near u64::MAX: an error naming `--raw-offset`, whether or not offset + size wraps.
#[test]
fn raw_offset_near_the_limit_names_the_option() {
    let d = tempfile::tempdir().unwrap();
    let p = write(d.path(), "x.raw", &[1u8; 64]);
    for offset in [u64::MAX, u64::MAX - 4, u64::MAX - 1000, 1 << 63, 65] {
        let opts = LoadOptions {
            raw: Some(RawParams {
                dims: [2, 2, 2],
                dtype: DType::U8,
                big_endian: false,
                spacing: None,
                offset,
                rescale: None,
                units: None,
            }),
            ..opts()
        };
        let e = load_as(&p, Format::Raw, &opts).unwrap_err();
        assert!(e.to_string().contains("--raw-offset"), "{offset}: {e}");
        assert_eq!(e.path(), p);
    }
}
