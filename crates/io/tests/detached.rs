//! Errors about a file that a header names (NRRD `data file`, MetaImage `ElementDataFile`, in
//! their single, `LIST` and `%d` pattern forms) name the header and the field too, header first,
//! so a user who typed the header reads the name they typed. Data inside the header itself is
//! reported once, without a referrer.

mod common;

use std::io::Write;
use std::path::{Path, PathBuf};

use vge_io::{Error, ErrorKind};

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

fn load_err(p: &Path) -> Error {
    vge_io::load(p, &common::opts()).expect_err("the load fails")
}

fn gzip(data: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    e.write_all(data).unwrap();
    e.finish().unwrap()
}

fn zlib(data: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
    e.write_all(data).unwrap();
    e.finish().unwrap()
}

/// The error is about `data`, was reached through `field` of `header`, and its message says
/// `<header>: <field> <data>...`.
fn assert_via(e: &Error, header: &Path, field: &str, data: &Path) {
    assert_eq!(e.path(), data, "{e}");
    assert_eq!(e.referrer(), Some((header, field)), "{e}");
    let lead = format!("{}: {field} {}", header.display(), data.display());
    assert!(
        e.to_string().starts_with(&lead),
        "'{e}' does not start with '{lead}'"
    );
}

const NHDR: &str = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nencoding: gzip\n";

#[test]
fn nrrd_data_file_truncated_or_missing() {
    let d = tempfile::tempdir().unwrap();
    let gz = gzip(&[7u8; 64]);
    let data = write(d.path(), "trunc.raw.gz", &gz[..gz.len() / 2]);
    let h = write(
        d.path(),
        "trunc.nhdr",
        format!("{NHDR}data file: trunc.raw.gz\n").as_bytes(),
    );
    let e = load_err(&h);
    assert_eq!(e.kind(), ErrorKind::Truncated, "{e}");
    assert_via(&e, &h, "data file", &data);
    assert!(e.to_string().contains(": byte 0: the gzip stream"), "{e}");

    let h = write(
        d.path(),
        "missing.nhdr",
        format!("{NHDR}data file: nothere.raw.gz\n").as_bytes(),
    );
    let e = load_err(&h);
    assert_eq!(e.kind(), ErrorKind::Io, "{e}");
    assert_via(&e, &h, "data file", &d.path().join("nothere.raw.gz"));
}

#[test]
fn nrrd_list_and_pattern_name_the_file_that_failed() {
    let d = tempfile::tempdir().unwrap();
    write(d.path(), "s1.raw", &[1u8; 8]);
    let short = write(d.path(), "s2.raw", &[2u8; 5]);
    let h = write(
        d.path(),
        "list.nhdr",
        b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 4 2\nencoding: raw\ndata file: LIST\ns1.raw\ns2.raw\n",
    );
    let e = load_err(&h);
    assert_eq!(e.kind(), ErrorKind::Truncated, "{e}");
    assert_via(&e, &h, "data file", &short);
    assert!(e.message().contains("holds only 5"), "{e}");

    write(d.path(), "r001.raw", &[1, 2]);
    let h = write(
        d.path(),
        "pattern.nhdr",
        b"NRRD0004\ntype: uint8\ndimension: 2\nsizes: 2 2\nencoding: raw\ndata file: r%03d.raw 1 3 2\n",
    );
    let e = load_err(&h);
    assert_eq!(e.kind(), ErrorKind::Io, "{e}");
    assert_via(&e, &h, "data file", &d.path().join("r003.raw"));
}

#[test]
fn nrrd_ascii_data_file() {
    let d = tempfile::tempdir().unwrap();
    let data = write(d.path(), "v.txt", b"1 2 x 4");
    let h = write(
        d.path(),
        "a.nhdr",
        b"NRRD0004\ntype: float\ndimension: 1\nsizes: 4\nencoding: ascii\ndata file: v.txt\n",
    );
    let e = load_err(&h);
    assert_eq!(e.kind(), ErrorKind::Format, "{e}");
    assert_via(&e, &h, "data file", &data);
    assert!(e.to_string().contains("byte 4: 'x' is not a number"), "{e}");
}

#[test]
fn nrrd_attached_data_names_the_file_once() {
    let d = tempfile::tempdir().unwrap();
    let mut b = format!("{NHDR}\n").into_bytes();
    let gz = gzip(&[7u8; 64]);
    b.extend_from_slice(&gz[..gz.len() / 2]);
    let p = write(d.path(), "attached.nrrd", &b);
    let e = load_err(&p);
    assert_eq!(e.kind(), ErrorKind::Truncated, "{e}");
    assert_eq!(e.referrer(), None, "{e}");
    assert!(
        e.to_string()
            .starts_with(&format!("{}: byte ", p.display())),
        "{e}"
    );
}

const MHD: &str = "ObjectType = Image\nNDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\n";

#[test]
fn metaimage_element_data_file_missing_or_short() {
    let d = tempfile::tempdir().unwrap();
    let h = write(
        d.path(),
        "missing.mhd",
        format!("{MHD}ElementDataFile = nothere.raw\n").as_bytes(),
    );
    let e = load_err(&h);
    assert_eq!(e.kind(), ErrorKind::Io, "{e}");
    assert_via(&e, &h, "ElementDataFile", &d.path().join("nothere.raw"));

    let data = write(d.path(), "short.raw", &[0u8; 5]);
    let h = write(
        d.path(),
        "short.mhd",
        format!("{MHD}ElementDataFile = short.raw\n").as_bytes(),
    );
    let e = load_err(&h);
    assert_eq!(e.kind(), ErrorKind::Truncated, "{e}");
    assert_via(&e, &h, "ElementDataFile", &data);
}

#[test]
fn metaimage_compressed_data_file_is_truncated() {
    let d = tempfile::tempdir().unwrap();
    let z = zlib(&[3u8; 8]);
    let data = write(d.path(), "z.zraw", &z[..z.len() - 6]);
    let h = write(
        d.path(),
        "z.mhd",
        format!("{MHD}CompressedData = True\nElementDataFile = z.zraw\n").as_bytes(),
    );
    let e = load_err(&h);
    assert_eq!(e.kind(), ErrorKind::Truncated, "{e}");
    assert_via(&e, &h, "ElementDataFile", &data);
    assert!(e.message().contains("zlib stream"), "{e}");
}

#[test]
fn metaimage_list_and_pattern_name_the_file_that_failed() {
    let d = tempfile::tempdir().unwrap();
    write(d.path(), "a1.raw", &[1u8; 4]);
    let short = write(d.path(), "a2.raw", &[1u8; 3]);
    let h = write(
        d.path(),
        "list.mhd",
        format!("{MHD}ElementDataFile = LIST\na1.raw\na2.raw\n").as_bytes(),
    );
    let e = load_err(&h);
    assert_eq!(e.kind(), ErrorKind::Truncated, "{e}");
    assert_via(&e, &h, "ElementDataFile", &short);

    write(d.path(), "p1.raw", &[1u8; 4]);
    let h = write(
        d.path(),
        "pattern.mhd",
        format!("{MHD}ElementDataFile = p%d.raw 1 2 1\n").as_bytes(),
    );
    let e = load_err(&h);
    assert_eq!(e.kind(), ErrorKind::Io, "{e}");
    assert_via(&e, &h, "ElementDataFile", &d.path().join("p2.raw"));
}

#[test]
fn metaimage_local_data_names_the_file_once() {
    let d = tempfile::tempdir().unwrap();
    let mut b = format!("{MHD}ElementDataFile = LOCAL\n").into_bytes();
    b.extend_from_slice(&[0u8; 5]);
    let p = write(d.path(), "local.mha", &b);
    let e = load_err(&p);
    assert_eq!(e.kind(), ErrorKind::Truncated, "{e}");
    assert_eq!(e.referrer(), None, "{e}");
    assert!(
        e.to_string()
            .starts_with(&format!("{}: byte ", p.display())),
        "{e}"
    );
}
