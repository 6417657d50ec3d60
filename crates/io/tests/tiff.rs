//! TIFF reader: the committed files made from real volumes, multi-page files and folders written
//! here with the tiff crate's encoder (from real slices when the shared datasets are present),
//! and bad input.

mod common;

use std::io::Cursor;
use std::path::{Path, PathBuf};

use tiff::encoder::colortype::{self, ColorType};
use tiff::encoder::{Compression, DeflateLevel, Rational, TiffEncoder, TiffValue};
use tiff::tags::{ResolutionUnit, Tag};
use vge_io::{ErrorKind, Format, LoadOptions, Location, load};
use vge_volume::{DType, VoxelData};

const HEADSQ_FILE: &str = "tiff/headsq_u16_4pages.tif";
const IRON_FILE: &str = "tiff/ironprot_u8_4pages_deflate.tif";

/// Slices `first..first + n` of the vtk-headsq CT head, 64x64 u16 each.
fn headsq(first: usize, n: usize) -> Option<Vec<Vec<u16>>> {
    let dir = common::datasets()?.join("vtk-headsq");
    Some(
        (first..first + n)
            .map(|i| {
                let b = std::fs::read(dir.join(format!("quarter.{i}"))).unwrap();
                b.chunks(2)
                    .map(|c| u16::from_le_bytes([c[0], c[1]]))
                    .collect()
            })
            .collect(),
    )
}

/// Slices `first..first + n` of ironProt, 68x68 u8 each (the payload starts at byte 209).
fn ironprot(first: usize, n: usize) -> Option<Vec<Vec<u8>>> {
    let raw = std::fs::read(common::datasets()?.join("vtk-ironprot/ironProt.vtk")).unwrap();
    let s = 68 * 68;
    Some(
        (first..first + n)
            .map(|z| raw[209 + z * s..209 + (z + 1) * s].to_vec())
            .collect(),
    )
}

/// 64x64 slices: real CT slices when the datasets are present, else a synthetic pattern.
fn slices(n: usize) -> Vec<Vec<u16>> {
    headsq(30, n).unwrap_or_else(|| {
        (0..n)
            .map(|z| {
                (0..64 * 64)
                    .map(|i| ((i * 7 + z * 131) % 3927) as u16)
                    .collect()
            })
            .collect()
    })
}

/// Encodes pages of `w` x `h` pixels as one TIFF.
fn encode<C: ColorType>(
    w: u32,
    h: u32,
    pages: &[Vec<C::Inner>],
    compression: Compression,
    resolution: Option<(ResolutionUnit, Rational)>,
) -> Vec<u8>
where
    [C::Inner]: TiffValue,
{
    let mut buf = Cursor::new(Vec::new());
    {
        let mut enc = TiffEncoder::new(&mut buf)
            .unwrap()
            .with_compression(compression);
        for p in pages {
            let mut img = enc.new_image::<C>(w, h).unwrap();
            if let Some((unit, r)) = &resolution {
                img.resolution(*unit, r.clone());
            }
            img.write_data(p).unwrap();
        }
    }
    buf.into_inner()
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

/// Sets a SHORT or LONG tag of the first IFD of a little-endian classic TIFF to `value` (as LONG).
fn patch_tag(bytes: &mut [u8], tag: u16, value: u32) {
    assert_eq!(&bytes[..4], b"II*\0");
    let ifd = u32::from_le_bytes(bytes[4..8].try_into().unwrap()) as usize;
    let n = u16::from_le_bytes([bytes[ifd], bytes[ifd + 1]]) as usize;
    for e in 0..n {
        let o = ifd + 2 + 12 * e;
        if u16::from_le_bytes([bytes[o], bytes[o + 1]]) == tag {
            bytes[o + 2..o + 4].copy_from_slice(&4u16.to_le_bytes());
            bytes[o + 4..o + 8].copy_from_slice(&1u32.to_le_bytes());
            bytes[o + 8..o + 12].copy_from_slice(&value.to_le_bytes());
            return;
        }
    }
    panic!("tag {tag} not in the first IFD");
}

/// Rewrites the committed TIFFs from the shared datasets:
/// `cargo test -p vge-io --test tiff -- --ignored regenerate`.
#[test]
#[ignore = "writes tests/data/tiff; run by hand after changing how the files are made"]
fn regenerate_committed_files() {
    let head = headsq(45, 4).expect("the shared datasets are needed");
    // 3.2 mm pixels: 1 / 0.32 = 3.125 pixels per centimetre.
    let res = Some((ResolutionUnit::Centimeter, Rational { n: 3125, d: 1000 }));
    let bytes = encode::<colortype::Gray16>(64, 64, &head, Compression::Uncompressed, res);
    std::fs::write(common::repo_data(HEADSQ_FILE), bytes).unwrap();
    let iron = ironprot(32, 4).unwrap();
    let bytes = encode::<colortype::Gray8>(
        68,
        68,
        &iron,
        Compression::Deflate(DeflateLevel::Best),
        None,
    );
    std::fs::write(common::repo_data(IRON_FILE), bytes).unwrap();
}

#[test]
fn committed_files_load() {
    let p = common::repo_data(HEADSQ_FILE);
    let l = load(&p, &common::opts()).unwrap();
    assert_eq!(l.format, Format::Tiff);
    let v = &l.volume;
    assert_eq!(v.dims(), [64, 64, 4]);
    assert_eq!(v.dtype(), DType::U16);
    let s = v.spacing();
    assert!(
        (s[0] - 3.2).abs() < 1e-9 && (s[1] - 3.2).abs() < 1e-9 && s[2] == 1.0,
        "{s:?}"
    );
    assert!(
        l.notes.iter().any(|n| n.contains("centimetre")),
        "{:?}",
        l.notes
    );
    if let Some(head) = headsq(45, 4) {
        assert!(v.data() == &VoxelData::U16(head.concat()), "voxels differ");
    }
    // tests/data/tiff/SOURCE.md: values 0..3789 in these slices.
    assert_eq!(v.range(), (0.0, 3789.0));

    let p = common::repo_data(IRON_FILE);
    let l = load(&p, &common::opts()).unwrap();
    assert_eq!(l.format, Format::Tiff);
    let v = &l.volume;
    assert_eq!(v.dims(), [68, 68, 4]);
    assert_eq!(v.dtype(), DType::U8);
    assert_eq!(v.spacing(), [1.0, 1.0, 1.0]);
    if let Some(iron) = ironprot(32, 4) {
        assert!(v.data() == &VoxelData::U8(iron.concat()), "voxels differ");
    }
    assert_eq!(v.range(), (0.0, 255.0));
}

#[test]
fn multi_page_round_trips_in_every_type() {
    let src = slices(5);
    let dir = tempfile::tempdir().unwrap();
    let load_pages = |name: &str, bytes: Vec<u8>| {
        let p = write(dir.path(), name, &bytes);
        let l = load(&p, &common::opts()).unwrap();
        assert_eq!(l.format, Format::Tiff);
        assert_eq!(l.volume.dims(), [64, 64, 5], "{name}");
        l.volume
    };
    let conv = |f: &dyn Fn(u16) -> f64| -> Vec<Vec<f64>> {
        src.iter()
            .map(|s| s.iter().map(|&v| f(v)).collect())
            .collect()
    };
    let lzw = Compression::Lzw;
    let deflate = Compression::Deflate(DeflateLevel::Fast);
    let none = Compression::Uncompressed;

    let v = load_pages(
        "u16.tif",
        encode::<colortype::Gray16>(64, 64, &src, none, None),
    );
    assert!(v.data() == &VoxelData::U16(src.concat()), "voxels differ");

    let u8s: Vec<Vec<u8>> = src
        .iter()
        .map(|s| s.iter().map(|&v| (v >> 4) as u8).collect())
        .collect();
    let v = load_pages(
        "u8.tif",
        encode::<colortype::Gray8>(64, 64, &u8s, lzw, None),
    );
    assert!(v.data() == &VoxelData::U8(u8s.concat()), "voxels differ");

    let i8s: Vec<Vec<i8>> = src
        .iter()
        .map(|s| s.iter().map(|&v| ((v >> 5) as i16 - 64) as i8).collect())
        .collect();
    let v = load_pages(
        "i8.tif",
        encode::<colortype::GrayI8>(64, 64, &i8s, Compression::Packbits, None),
    );
    assert!(v.data() == &VoxelData::I8(i8s.concat()), "voxels differ");

    let f32s: Vec<Vec<f32>> = conv(&|v| v as f64 * 0.5 - 1024.25)
        .into_iter()
        .map(|s| s.into_iter().map(|x| x as f32).collect())
        .collect();
    let v = load_pages(
        "f32.tif",
        encode::<colortype::Gray32Float>(64, 64, &f32s, deflate, None),
    );
    assert!(v.data() == &VoxelData::F32(f32s.concat()), "voxels differ");
    assert_eq!(v.dtype(), DType::F32);

    let f64s = conv(&|v| v as f64 / 3.0);
    let v = load_pages(
        "f64.tif",
        encode::<colortype::Gray64Float>(64, 64, &f64s, none, None),
    );
    assert!(v.data() == &VoxelData::F64(f64s.concat()), "voxels differ");

    let i16s: Vec<Vec<i16>> = src
        .iter()
        .map(|s| s.iter().map(|&v| v as i16 - 1024).collect())
        .collect();
    let v = load_pages(
        "i16.tif",
        encode::<colortype::GrayI16>(64, 64, &i16s, deflate, None),
    );
    assert!(v.data() == &VoxelData::I16(i16s.concat()), "voxels differ");

    let u32s: Vec<Vec<u32>> = src
        .iter()
        .map(|s| s.iter().map(|&v| v as u32 * 100_000).collect())
        .collect();
    let v = load_pages(
        "u32.tif",
        encode::<colortype::Gray32>(64, 64, &u32s, lzw, None),
    );
    assert!(v.data() == &VoxelData::U32(u32s.concat()), "voxels differ");

    let i32s: Vec<Vec<i32>> = src
        .iter()
        .map(|s| s.iter().map(|&v| v as i32 * -70_000).collect())
        .collect();
    let v = load_pages(
        "i32.tif",
        encode::<colortype::GrayI32>(64, 64, &i32s, none, None),
    );
    assert!(v.data() == &VoxelData::I32(i32s.concat()), "voxels differ");
}

#[test]
fn folder_of_slices_in_numeric_order() {
    let src = slices(12);
    let dir = tempfile::tempdir().unwrap();
    for (i, s) in src.iter().enumerate() {
        let b = encode::<colortype::Gray16>(
            64,
            64,
            std::slice::from_ref(s),
            Compression::Uncompressed,
            None,
        );
        write(dir.path(), &format!("img{}.tif", i + 1), &b);
    }
    write(dir.path(), "README.txt", b"not an image");
    let l = load(dir.path(), &common::opts()).unwrap();
    assert_eq!(l.format, Format::Tiff);
    assert_eq!(l.volume.dims(), [64, 64, 12]);
    assert!(
        l.volume.data() == &VoxelData::U16(src.concat()),
        "voxels differ"
    );
    let names: Vec<String> = l
        .files
        .iter()
        .map(|f| f.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names[..3], ["img1.tif", "img2.tif", "img3.tif"]);
    assert_eq!(names[11], "img12.tif");

    // A slice of another size is named.
    let b = encode::<colortype::Gray16>(
        32,
        64,
        &[src[0][..32 * 64].to_vec()],
        Compression::Uncompressed,
        None,
    );
    write(dir.path(), "img7.tif", &b);
    let e = load(dir.path(), &common::opts()).expect_err("size mismatch");
    assert_eq!(e.kind(), ErrorKind::Header);
    assert!(
        e.to_string().contains("img7.tif") && e.message().contains("img1.tif"),
        "{e}"
    );
    // So is a slice of another type.
    let b = encode::<colortype::Gray8>(
        64,
        64,
        &[vec![0u8; 64 * 64]],
        Compression::Uncompressed,
        None,
    );
    write(dir.path(), "img7.tif", &b);
    let e = load(dir.path(), &common::opts()).expect_err("type mismatch");
    assert!(
        e.to_string().contains("img7.tif") && e.message().contains("u8"),
        "{e}"
    );
    // And a cut one.
    let b = encode::<colortype::Gray16>(64, 64, &[src[6].clone()], Compression::Uncompressed, None);
    write(dir.path(), "img7.tif", &b[..3000]);
    let e = load(dir.path(), &common::opts()).expect_err("cut slice");
    assert!(e.to_string().contains("img7.tif"), "{e}");
    assert!(
        matches!(e.kind(), ErrorKind::Truncated | ErrorKind::Format),
        "{e}"
    );
}

#[test]
fn pages_must_match_and_thumbnails_are_skipped() {
    let src = slices(3);
    let dir = tempfile::tempdir().unwrap();
    let mut buf = Cursor::new(Vec::new());
    {
        let mut enc = TiffEncoder::new(&mut buf).unwrap();
        enc.write_image::<colortype::Gray16>(64, 64, &src[0])
            .unwrap();
        // A reduced-resolution RGB thumbnail, which must be skipped.
        let mut thumb = enc.new_image::<colortype::RGB8>(2, 2).unwrap();
        thumb
            .encoder()
            .write_tag(Tag::NewSubfileType, 1u32)
            .unwrap();
        thumb.write_data(&[9u8; 12]).unwrap();
        enc.write_image::<colortype::Gray16>(64, 64, &src[1])
            .unwrap();
    }
    let p = write(dir.path(), "thumb.tif", &buf.into_inner());
    let l = load(&p, &common::opts()).unwrap();
    assert_eq!(l.volume.dims(), [64, 64, 2]);
    assert_eq!(
        l.volume.data(),
        &VoxelData::U16([src[0].clone(), src[1].clone()].concat())
    );
    assert!(
        l.notes.iter().any(|n| n.contains("thumbnail")),
        "{:?}",
        l.notes
    );

    let mut buf = Cursor::new(Vec::new());
    {
        let mut enc = TiffEncoder::new(&mut buf).unwrap();
        enc.write_image::<colortype::Gray16>(64, 64, &src[0])
            .unwrap();
        enc.write_image::<colortype::Gray16>(64, 64, &src[1])
            .unwrap();
        enc.write_image::<colortype::Gray16>(64, 32, &src[2][..64 * 32])
            .unwrap();
    }
    let p = write(dir.path(), "mixed.tif", &buf.into_inner());
    let e = expect_err(&p, &common::opts(), ErrorKind::Header);
    assert!(
        e.message().contains("page 2") && e.message().contains("page 0"),
        "{e}"
    );
    assert!(matches!(e.location(), Location::Byte(_)));
}

#[test]
fn resolution_and_imagej_spacing() {
    let dir = tempfile::tempdir().unwrap();
    let page = vec![vec![1u8; 16]];
    // 300 dpi: 25.4 / 300 mm.
    let b = encode::<colortype::Gray8>(
        4,
        4,
        &page,
        Compression::Uncompressed,
        Some((ResolutionUnit::Inch, Rational { n: 300, d: 1 })),
    );
    let s = load(&write(dir.path(), "dpi.tif", &b), &common::opts())
        .unwrap()
        .volume
        .spacing();
    assert!((s[0] - 25.4 / 300.0).abs() < 1e-12 && (s[1] - s[0]).abs() < 1e-12 && s[2] == 1.0);
    // No unit: 1, 1, 1 and a note.
    let b = encode::<colortype::Gray8>(
        4,
        4,
        &page,
        Compression::Uncompressed,
        Some((ResolutionUnit::None, Rational { n: 7, d: 1 })),
    );
    let l = load(&write(dir.path(), "nounit.tif", &b), &common::opts()).unwrap();
    assert_eq!(l.volume.spacing(), [1.0; 3]);
    assert!(
        l.notes.iter().any(|n| n.contains("no resolution")),
        "{:?}",
        l.notes
    );
    // ImageJ: 4 pixels per micron, slices 2.5 microns apart.
    let mut buf = Cursor::new(Vec::new());
    {
        let mut enc = TiffEncoder::new(&mut buf).unwrap();
        for _ in 0..2 {
            let mut img = enc.new_image::<colortype::Gray8>(4, 4).unwrap();
            img.resolution(ResolutionUnit::None, Rational { n: 4, d: 1 });
            img.encoder()
                .write_tag(
                    Tag::ImageDescription,
                    "ImageJ=1.53t\nimages=2\nslices=2\nunit=micron\nspacing=2.5\n",
                )
                .unwrap();
            img.write_data(&[3u8; 16]).unwrap();
        }
    }
    let l = load(
        &write(dir.path(), "ij.tif", &buf.into_inner()),
        &common::opts(),
    )
    .unwrap();
    let s = l.volume.spacing();
    assert!(
        (s[0] - 0.00025).abs() < 1e-15 && (s[2] - 0.0025).abs() < 1e-15,
        "{s:?}"
    );
}

#[test]
fn bad_files_fail_cleanly() {
    let src = slices(3);
    let dir = tempfile::tempdir().unwrap();
    let opts = common::opts();
    let good = encode::<colortype::Gray16>(64, 64, &src, Compression::Uncompressed, None);

    // Cut copies (of the committed real-slice file and of a written one): every length fails
    // cleanly and names the file. The encoder writes the directory after the pixels, so most cuts
    // lose the directory (Format or Truncated, as the tiff crate finds it).
    let committed = std::fs::read(common::repo_data(HEADSQ_FILE)).unwrap();
    for bytes in [&committed, &good] {
        for cut in [bytes.len() - 1, bytes.len() / 2, 9000, 100, 10, 5] {
            let p = write(dir.path(), "cut.tif", &bytes[..cut]);
            let e = expect_err_any(&p, &opts);
            assert!(
                matches!(e.kind(), ErrorKind::Truncated | ErrorKind::Format),
                "{cut}: {e}"
            );
        }
    }
    // The header says the first page is taller than its strips hold.
    let mut tall = good.clone();
    patch_tag(&mut tall, 257, 6000);
    let p = write(dir.path(), "tall.tif", &tall);
    let e = expect_err(&p, &opts, ErrorKind::Truncated);
    assert!(
        e.message().contains("page 0") && e.message().contains("hold only"),
        "{e}"
    );
    let one = encode::<colortype::Gray16>(64, 64, &src[..1], Compression::Uncompressed, None);
    let mut tall = one.clone();
    patch_tag(&mut tall, 257, 6000);
    let p = write(dir.path(), "tall1.tif", &tall);
    let e = expect_err(&p, &opts, ErrorKind::Truncated);
    assert!(e.message().contains("hold only"), "{e}");
    // Absurd dims: refused before decoding.
    let mut huge = one.clone();
    patch_tag(&mut huge, 256, 100_000);
    patch_tag(&mut huge, 257, 100_000);
    patch_tag(&mut huge, 278, 100_000);
    let p = write(dir.path(), "huge.tif", &huge);
    expect_err(&p, &opts, ErrorKind::TooLarge);
    let small = LoadOptions {
        max_voxels: 64 * 64 * 2,
        ..common::opts()
    };
    let e = expect_err(
        &write(dir.path(), "three.tif", &good),
        &small,
        ErrorKind::TooLarge,
    );
    assert!(e.message().contains("max-voxels"));
    // A strip offset past the end of the file.
    let mut far = one.clone();
    patch_tag(&mut far, 273, 1 << 30);
    let e = expect_err(
        &write(dir.path(), "far.tif", &far),
        &opts,
        ErrorKind::Truncated,
    );
    assert!(e.message().contains("past the end"), "{e}");
    // A compression method vge does not read (JPEG 2000).
    let mut j2k = one.clone();
    patch_tag(&mut j2k, 259, 34712);
    let e = expect_err(
        &write(dir.path(), "j2k.tif", &j2k),
        &opts,
        ErrorKind::Unsupported,
    );
    assert!(e.message().contains("34712"), "{e}");
    // Colour and unsupported sample types.
    let rgb = encode::<colortype::RGB8>(4, 4, &[vec![0u8; 48]], Compression::Uncompressed, None);
    let e = expect_err(
        &write(dir.path(), "rgb.tif", &rgb),
        &opts,
        ErrorKind::Unsupported,
    );
    assert!(e.message().contains("RGB"), "{e}");
    let g64 = encode::<colortype::Gray64>(4, 4, &[vec![0u64; 16]], Compression::Uncompressed, None);
    let e = expect_err(
        &write(dir.path(), "u64.tif", &g64),
        &opts,
        ErrorKind::Unsupported,
    );
    assert!(e.message().contains("64-bit"), "{e}");
    // Random bytes, with and without a TIFF signature.
    let mut x = 0x1234_5678_9abc_def1u64;
    for round in 0..40 {
        let mut bytes: Vec<u8> = (0..64 + round * 300)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                x as u8
            })
            .collect();
        let p = write(dir.path(), "rand.tif", &bytes);
        let e = vge_io::load_as(&p, Format::Tiff, &opts).expect_err("random bytes");
        assert_eq!(e.kind(), ErrorKind::Format, "{e}");
        bytes[..4].copy_from_slice(b"II*\0");
        bytes[4..8].copy_from_slice(&8u32.to_le_bytes());
        let p = write(dir.path(), "rand2.tif", &bytes);
        if let Err(e) = load(&p, &opts) {
            assert!(e.to_string().contains("rand2.tif"), "{e}");
        }
    }
}

fn expect_err_any(path: &Path, opts: &LoadOptions) -> vge_io::Error {
    let e = vge_io::load_as(path, Format::Tiff, opts).expect_err("should fail");
    let name = path.file_name().unwrap().to_string_lossy().into_owned();
    assert!(e.to_string().contains(&name), "{e} does not name {name}");
    e
}

#[test]
fn many_pages_with_progress_enabled() {
    let pages: Vec<Vec<u8>> = (0..60u8).map(|z| vec![z; 8 * 8]).collect();
    let dir = tempfile::tempdir().unwrap();
    let p = write(
        dir.path(),
        "many.tif",
        &encode::<colortype::Gray8>(8, 8, &pages, Compression::Uncompressed, None),
    );
    let opts = LoadOptions {
        progress: true,
        ..common::opts()
    };
    let l = load(&p, &opts).unwrap();
    assert_eq!(l.volume.dims(), [8, 8, 60]);
    assert_eq!(l.volume.get(3, 3, 59), 59.0);
}
