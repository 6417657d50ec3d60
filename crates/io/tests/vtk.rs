//! Legacy VTK reader: the real ironProt file, ASCII and binary copies of real volumes, bad input.

mod common;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use vge_io::{ErrorKind, Format, LoadOptions, Location, load};
use vge_volume::{DType, VoxelData};

fn ironprot() -> Option<PathBuf> {
    Some(common::datasets()?.join("vtk-ironprot/ironProt.vtk"))
}

/// Slices `first..first + n` of the vtk-headsq CT head (64x64 u16 little-endian each).
fn headsq(first: usize, n: usize) -> Option<Vec<u16>> {
    let dir = common::datasets()?.join("vtk-headsq");
    let mut v = Vec::new();
    for i in first..first + n {
        let b = std::fs::read(dir.join(format!("quarter.{i}"))).unwrap();
        assert_eq!(b.len(), 8192);
        v.extend(b.chunks(2).map(|c| u16::from_le_bytes([c[0], c[1]])));
    }
    Some(v)
}

fn header(binary: bool, dims: [usize; 3], spacing_line: &str, ty: &str) -> String {
    format!(
        "# vtk DataFile Version 3.0\nvge test\n{}\nDATASET STRUCTURED_POINTS\nDIMENSIONS {} {} {}\n\
         {spacing_line}\nORIGIN 0 0 0\nPOINT_DATA {}\nSCALARS values {ty} 1\nLOOKUP_TABLE default\n",
        if binary { "BINARY" } else { "ASCII" },
        dims[0],
        dims[1],
        dims[2],
        dims[0] * dims[1] * dims[2]
    )
}

fn ascii_body(values: impl Iterator<Item = f64>) -> String {
    let mut s = String::new();
    for (i, v) in values.enumerate() {
        write!(s, "{v}{}", if i % 9 == 8 { '\n' } else { ' ' }).unwrap();
    }
    s.push('\n');
    s
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

fn expect_err(path: &Path, opts: &LoadOptions, kind: ErrorKind) -> vge_io::Error {
    let e = load(path, opts).expect_err("should fail");
    assert_eq!(e.kind(), kind, "{e}");
    let name = path.file_name().unwrap().to_string_lossy().into_owned();
    assert!(e.to_string().contains(&name), "{e} does not name {name}");
    e
}

#[test]
fn ironprot_loads() {
    let Some(p) = ironprot() else { return };
    let l = load(&p, &common::opts()).unwrap();
    assert_eq!(l.format, Format::Vtk);
    let v = &l.volume;
    assert_eq!(v.dims(), [68, 68, 68]);
    assert_eq!(v.dtype(), DType::U8);
    assert_eq!(v.spacing(), [1.0, 1.0, 1.0]);
    assert_eq!(v.range(), (0.0, 255.0));
    assert_eq!(v.geometry().origin, [0.0; 3]);
    assert!(l.notes[0].contains("data at byte 209"), "{:?}", l.notes);
    // The voxels are the 314,432 bytes after the header (SOURCE.md: offset 209).
    let raw = std::fs::read(&p).unwrap();
    assert_eq!(
        v.data(),
        &VoxelData::U8(raw[209..209 + 68 * 68 * 68].to_vec())
    );
    let VoxelData::U8(d) = v.data() else {
        unreachable!()
    };
    let mean = d.iter().map(|&x| x as f64).sum::<f64>() / d.len() as f64;
    assert!((mean - 13.138).abs() < 0.001, "mean {mean}");
    let nonzero = d.iter().filter(|&&x| x != 0).count() as f64 / d.len() as f64;
    assert!((nonzero - 0.3393).abs() < 0.0001);
}

#[test]
fn ironprot_ascii_copy_loads_equal() {
    let Some(p) = ironprot() else { return };
    let binary = load(&p, &common::opts()).unwrap().volume;
    let dir = tempfile::tempdir().unwrap();
    let body = ascii_body((0..binary.voxel_count()).map(|i| binary.data().get_f64(i)));
    let text = header(false, [68, 68, 68], "ASPECT_RATIO 1 1 1", "unsigned_char") + &body;
    let a = write(dir.path(), "iron_ascii.vtk", text.as_bytes());
    let ascii = load(&a, &common::opts()).unwrap();
    assert_eq!(ascii.format, Format::Vtk);
    assert!(ascii.volume == binary, "ASCII and binary copies differ");

    // Cut copies of the real file: the data ends early, or the header does.
    let raw = std::fs::read(&p).unwrap();
    let cut = write(dir.path(), "iron_cut.vtk", &raw[..raw.len() / 2]);
    let e = expect_err(&cut, &common::opts(), ErrorKind::Truncated);
    assert_eq!(e.location(), &Location::Byte(209));
    let cut = write(dir.path(), "iron_cut2.vtk", &raw[..150]);
    expect_err(&cut, &common::opts(), ErrorKind::Truncated);
    // A header that declares one more slice than the file holds.
    let text = String::from_utf8_lossy(&raw[..209])
        .replace("DIMENSIONS 68 68 68", "DIMENSIONS 68 68 69")
        .replace("POINT_DATA 314432", "POINT_DATA 319056");
    let mut lie = text.into_bytes();
    lie.extend_from_slice(&raw[209..]);
    let lie = write(dir.path(), "iron_lie.vtk", &lie);
    expect_err(&lie, &common::opts(), ErrorKind::Truncated);
    // ASCII cut short.
    let text =
        header(false, [68, 68, 68], "SPACING 1 1 1", "unsigned_char") + &body[..body.len() / 3];
    let a = write(dir.path(), "iron_ascii_cut.vtk", text.as_bytes());
    expect_err(&a, &common::opts(), ErrorKind::Truncated);
}

#[test]
fn headsq_binary_and_ascii_in_every_type_load_equal() {
    let Some(slices) = headsq(40, 6) else { return };
    let dims = [64usize, 64, 6];
    let reference = VoxelData::U16(slices.clone());
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&str, DType); 8] = [
        ("unsigned_short", DType::U16),
        ("short", DType::I16),
        ("int", DType::I32),
        ("unsigned_int", DType::U32),
        ("float", DType::F32),
        ("double", DType::F64),
        ("unsigned_char", DType::U8),
        ("char", DType::I8),
    ];
    for (ty, dtype) in cases {
        // 8-bit types hold the values shifted down so that they fit.
        let values = if dtype.size() == 1 {
            let shift = if dtype == DType::I8 { 5 } else { 4 };
            reference.map_to(dtype, move |v| (v as u32 >> shift) as f64)
        } else {
            reference.map_to(dtype, |v| v)
        };
        let le = values.to_le_bytes();
        let be: Vec<u8> = le
            .chunks(dtype.size())
            .flat_map(|c| c.iter().rev().copied().collect::<Vec<_>>())
            .collect();
        let mut bin = header(true, dims, "SPACING 3.2 3.2 1.5", ty).into_bytes();
        bin.extend(&be);
        bin.push(b'\n');
        let b = write(dir.path(), &format!("h_{ty}.vtk"), &bin);
        let text = header(false, dims, "SPACING 3.2 3.2 1.5", ty)
            + &ascii_body((0..values.len()).map(|i| values.get_f64(i)));
        let a = write(dir.path(), &format!("h_{ty}_ascii.vtk"), text.as_bytes());
        let lb = load(&b, &common::opts()).unwrap();
        let la = load(&a, &common::opts()).unwrap();
        assert!(lb.volume.data() == &values, "{ty} binary");
        assert!(la.volume == lb.volume, "{ty} ascii vs binary");
        assert_eq!(lb.volume.spacing(), [3.2, 3.2, 1.5]);
        assert_eq!(lb.volume.dims(), [64, 64, 6]);
    }
    // The head's CT values survive: slice 40 of headsq, as read directly.
    let b = load(&dir.path().join("h_unsigned_short.vtk"), &common::opts()).unwrap();
    assert_eq!(b.volume.get(32, 32, 0), slices[32 * 64 + 32] as f64);
    assert_eq!(b.volume.range().1, *slices.iter().max().unwrap() as f64);
}

#[test]
fn bad_headers_fail_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let opts = common::opts();
    let body = vec![7u8; 24];
    let mk = |name: &str, head: String| {
        let mut b = head.into_bytes();
        b.extend(&body);
        write(dir.path(), name, &b)
    };
    let good = header(true, [4, 3, 2], "SPACING 1 1 1", "unsigned_char");
    let ok = mk("ok.vtk", good.clone());
    assert_eq!(
        load(&ok, &opts).unwrap().volume.data(),
        &VoxelData::U8(body.clone())
    );

    // Absurd dims are refused before anything is allocated.
    let huge = good
        .replace("DIMENSIONS 4 3 2", "DIMENSIONS 100000 100000 100000")
        .replace("POINT_DATA 24", "POINT_DATA 1000000000000000");
    let e = expect_err(&mk("huge.vtk", huge), &opts, ErrorKind::TooLarge);
    assert_eq!(e.location(), &Location::Line(5));
    let e = expect_err(
        &mk("lim.vtk", good.clone()),
        &LoadOptions {
            max_voxels: 10,
            ..common::opts()
        },
        ErrorKind::TooLarge,
    );
    assert!(e.message().contains("max-voxels"));
    // More data declared than present.
    let more = good
        .replace("DIMENSIONS 4 3 2", "DIMENSIONS 40 30 20")
        .replace("POINT_DATA 24", "POINT_DATA 24000");
    expect_err(&mk("more.vtk", more), &opts, ErrorKind::Truncated);
    // Zero, negative and NaN spacing.
    for s in ["SPACING 0 1 1", "SPACING 1 -1 1", "ASPECT_RATIO 1 1 nan"] {
        let e = expect_err(
            &mk("sp.vtk", good.replace("SPACING 1 1 1", s)),
            &opts,
            ErrorKind::Header,
        );
        assert_eq!(e.location(), &Location::Line(6), "{e}");
    }
    // POINT_DATA disagreeing with DIMENSIONS.
    let e = expect_err(
        &mk("pd.vtk", good.replace("POINT_DATA 24", "POINT_DATA 23")),
        &opts,
        ErrorKind::Header,
    );
    assert_eq!(e.location(), &Location::Line(8));
    // Unknown types, several components, other datasets.
    for (from, to, word) in [
        ("unsigned_char 1", "bit 1", "bit"),
        ("unsigned_char 1", "long 1", "long"),
        ("unsigned_char 1", "vtkstring 1", "vtkstring"),
        ("unsigned_char 1", "unsigned_char 3", "3 components"),
        ("STRUCTURED_POINTS", "STRUCTURED_GRID", "STRUCTURED_GRID"),
        ("STRUCTURED_POINTS", "POLYDATA", "POLYDATA"),
        (
            "STRUCTURED_POINTS",
            "UNSTRUCTURED_GRID",
            "UNSTRUCTURED_GRID",
        ),
        ("POINT_DATA 24", "CELL_DATA 6", "CELL_DATA"),
        ("SCALARS values", "VECTORS values", "VECTORS"),
    ] {
        let e = expect_err(
            &mk("ty.vtk", good.replace(from, to)),
            &opts,
            ErrorKind::Unsupported,
        );
        assert!(e.message().contains(word), "{e}");
        assert!(matches!(e.location(), Location::Line(_)));
    }
    // Malformed numbers and missing pieces name the line.
    let e = expect_err(
        &mk(
            "num.vtk",
            good.replace("DIMENSIONS 4 3 2", "DIMENSIONS 4 x 2"),
        ),
        &opts,
        ErrorKind::Header,
    );
    assert_eq!(e.location(), &Location::Line(5));
    let e = expect_err(
        &mk("nodim.vtk", good.replace("DIMENSIONS 4 3 2\n", "")),
        &opts,
        ErrorKind::Header,
    );
    assert!(e.message().contains("DIMENSIONS"), "{e}");
    // ASCII with something that is not a number.
    let text = header(false, [2, 1, 1], "SPACING 1 1 1", "float") + "1.5 abc\n";
    let e = expect_err(
        &write(dir.path(), "nan.vtk", text.as_bytes()),
        &opts,
        ErrorKind::Format,
    );
    assert!(e.message().contains("abc"));
}

#[test]
fn random_bytes_fail_fast() {
    let dir = tempfile::tempdir().unwrap();
    let mut x = 0x9e37_79b9_7f4a_7c15u64;
    let mut rand = |n: usize| -> Vec<u8> {
        (0..n)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                x as u8
            })
            .collect()
    };
    for round in 0..40 {
        let bytes = rand(50 + round * 500);
        let p = write(dir.path(), "rand.vtk", &bytes);
        let e = vge_io::load_as(&p, Format::Vtk, &common::opts()).expect_err("random bytes");
        assert_eq!(e.kind(), ErrorKind::Format, "{e}");
        assert!(e.to_string().contains("rand.vtk"));
        // A valid first line followed by noise: an error, never a panic or a huge allocation.
        let mut b = b"# vtk DataFile Version 3.0\n".to_vec();
        b.extend(rand(50 + round * 500));
        let p = write(dir.path(), "rand2.vtk", &b);
        let e = load(&p, &common::opts()).expect_err("noise after the first line");
        assert!(e.to_string().contains("rand2.vtk"));
        // A good header followed by noisy ASCII data.
        let mut b = header(false, [4, 4, 4], "SPACING 1 1 1", "short").into_bytes();
        b.extend(rand(round * 10));
        let p = write(dir.path(), "rand3.vtk", &b);
        let e = load(&p, &common::opts()).expect_err("noise instead of numbers");
        assert!(
            matches!(e.kind(), ErrorKind::Format | ErrorKind::Truncated),
            "{e}"
        );
    }
}
