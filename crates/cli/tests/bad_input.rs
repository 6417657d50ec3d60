//! Bad input gets a clear error naming the file and the place, exit status 1, and no panic.

mod common;
use common::*;
use std::path::Path;

fn info(p: &Path) -> Run {
    vge(&["info".as_ref(), p.as_os_str()])
}

fn engine_gz() -> Vec<u8> {
    std::fs::read(engine().with_file_name("engine.raw.gz")).unwrap()
}

const ENGINE_NHDR: &str = "NRRD0001\ntype: unsigned char\ndimension: 3\nsizes: 256 256 128\nspacings: 1 1 1\nencoding: gzip\ndata file: ./engine.raw.gz\n";

#[test]
fn truncated_gzip_data() {
    let d = tempfile::tempdir().unwrap();
    let gz = engine_gz();
    write(d.path(), "engine.raw.gz", &gz[..gz.len() / 2]);
    let h = write(d.path(), "engine.nhdr", ENGINE_NHDR.as_bytes());
    assert_fails(&info(&h), &["engine.raw.gz", "byte 0", "truncated"]);
}

#[test]
fn header_declares_more_than_the_file_holds() {
    let d = tempfile::tempdir().unwrap();
    write(d.path(), "engine.raw.gz", &engine_gz());
    let h = write(
        d.path(),
        "engine.nhdr",
        ENGINE_NHDR.replace("256 256 128", "256 256 300").as_bytes(),
    );
    assert_fails(
        &info(&h),
        &[
            "engine.raw.gz",
            "declares 19660800 bytes",
            "holds only 8388608",
        ],
    );
    // Raw data: the file is checked before anything is allocated.
    write(d.path(), "small.raw", &[0u8; 1000]);
    let h = write(
        d.path(),
        "r.nhdr",
        b"NRRD0004\ntype: uint16\ndimension: 3\nsizes: 2048 2048 256\nendian: little\nencoding: raw\ndata file: small.raw\n",
    );
    assert_fails(
        &info(&h),
        &["small.raw", "declares 2147483648 bytes", "holds only 1000"],
    );
}

#[test]
fn absurd_dimensions_hit_the_guard() {
    let d = tempfile::tempdir().unwrap();
    let h = write(
        d.path(),
        "huge.nhdr",
        b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 100000 100000 100000\nencoding: raw\ndata file: x.raw\n",
    );
    assert_fails(&info(&h), &["huge.nhdr", "line 4", "--max-voxels"]);
    let m = write(
        d.path(),
        "huge.mha",
        b"ObjectType = Image\nNDims = 3\nDimSize = 100000 100000 100000\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n",
    );
    assert_fails(&info(&m), &["huge.mha", "line 3", "--max-voxels"]);
    let r = vge(&[
        "info".as_ref(),
        engine().as_os_str(),
        "--max-voxels".as_ref(),
        "1000".as_ref(),
    ]);
    assert_fails(&r, &["engine.nhdr", "more than the limit of 1000"]);
}

#[test]
fn zero_or_negative_spacing() {
    let d = tempfile::tempdir().unwrap();
    write(d.path(), "engine.raw.gz", &engine_gz());
    let h = write(
        d.path(),
        "z.nhdr",
        ENGINE_NHDR
            .replace("spacings: 1 1 1", "spacings: 1 0 1")
            .as_bytes(),
    );
    assert_fails(&info(&h), &["z.nhdr", "line 5", "spacing 0"]);
    let m = write(
        d.path(),
        "n.mha",
        b"ObjectType = Image\nNDims = 3\nDimSize = 2 2 2\nElementSpacing = 1 -2 1\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n\0\0\0\0\0\0\0\0",
    );
    assert_fails(&info(&m), &["n.mha", "line 4", "-2"]);
    let r = vge(&[
        "info",
        "x",
        "--raw-dims",
        "2,2,2",
        "--raw-type",
        "u8",
        "--raw-spacing",
        "1,0,1",
    ]);
    assert_eq!(r.code, 2, "clap rejects it: {}", r.stderr);
    assert!(r.stderr.contains("positive"));
}

#[test]
fn unknown_types() {
    let d = tempfile::tempdir().unwrap();
    let h = write(
        d.path(),
        "t.nhdr",
        ENGINE_NHDR
            .replace("unsigned char", "quaternion")
            .as_bytes(),
    );
    assert_fails(
        &info(&h),
        &["t.nhdr", "line 2", "unknown type 'quaternion'"],
    );
    let m = write(
        d.path(),
        "t.mha",
        b"NDims = 3\nDimSize = 2 2 2\nElementType = MET_COMPLEX\nElementDataFile = LOCAL\n",
    );
    assert_fails(&info(&m), &["t.mha", "line 3", "MET_COMPLEX"]);
    let r = vge(&[
        "info",
        "x",
        "--raw-dims",
        "2,2,2",
        "--raw-type",
        "u64",
        "--raw-endian",
        "little",
    ]);
    assert_eq!(r.code, 2);
    assert!(
        r.stderr.contains("unknown voxel type 'u64'"),
        "{}",
        r.stderr
    );
}

#[test]
fn random_bytes_and_missing_files() {
    let d = tempfile::tempdir().unwrap();
    // A fixed pseudo-random byte sequence (xorshift), so the test is repeatable.
    let mut x = 0x9e3779b97f4a7c15u64;
    let bytes: Vec<u8> = (0..4096)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x as u8
        })
        .collect();
    let p = write(d.path(), "noise.bin", &bytes);
    assert_fails(
        &info(&p),
        &["noise.bin", "not a volume format", "--raw-dims"],
    );
    let p = write(d.path(), "noise.nhdr", &bytes);
    assert_fails(&info(&p), &["noise.nhdr"]);
    let p = write(d.path(), "noise.mha", &bytes);
    assert_fails(&info(&p), &["noise.mha"]);
    assert_fails(&info(&d.path().join("absent.nrrd")), &["absent.nrrd"]);
}

#[test]
fn corrupt_gzip_stream() {
    let d = tempfile::tempdir().unwrap();
    let mut gz = engine_gz();
    let n = gz.len();
    for b in &mut gz[n / 3..n / 3 + 64] {
        *b ^= 0x5a;
    }
    write(d.path(), "engine.raw.gz", &gz);
    let h = write(d.path(), "engine.nhdr", ENGINE_NHDR.as_bytes());
    assert_fails(&info(&h), &["engine.raw.gz", "corrupt"]);
}

#[test]
fn folder_with_no_images() {
    let d = tempfile::tempdir().unwrap();
    write(d.path(), "README.txt", b"nothing to see");
    assert_fails(&info(d.path()), &["holds no images"]);
    let e = tempfile::tempdir().unwrap();
    assert_fails(&info(e.path()), &["holds no images"]);
}

#[test]
fn raw_file_smaller_than_its_parameters() {
    let d = tempfile::tempdir().unwrap();
    let p = write(d.path(), "v.raw", &[0u8; 100]);
    let r = vge(&[
        "info".as_ref(),
        p.as_os_str(),
        "--raw-dims".as_ref(),
        "10,10,2".as_ref(),
        "--raw-type".as_ref(),
        "u8".as_ref(),
        "--raw-offset".as_ref(),
        "4".as_ref(),
    ]);
    assert_fails(
        &r,
        &["v.raw", "byte 4", "declares 200 bytes", "holds only 96"],
    );
    let r = vge(&[
        "info".as_ref(),
        p.as_os_str(),
        "--raw-dims".as_ref(),
        "10,10,1".as_ref(),
        "--raw-type".as_ref(),
        "u16".as_ref(),
    ]);
    assert_fails(&r, &["--raw-endian"]);
}

#[test]
fn slice_folder_with_wrong_count_or_short_slice() {
    let d = tempfile::tempdir().unwrap();
    for i in 1..=3 {
        write(d.path(), &format!("s.{i}"), &[i as u8; 8]);
    }
    let args = |z: &str| {
        vge(&[
            "info".as_ref(),
            d.path().as_os_str(),
            "--raw-dims".as_ref(),
            format!("2,4,{z}").as_ref(),
            "--raw-type".as_ref(),
            "u8".as_ref(),
        ])
    };
    assert_eq!(args("3").code, 0);
    assert_fails(&args("4"), &["gives 4 slices but the folder holds 3"]);
    write(d.path(), "s.2", &[2u8; 5]);
    assert_fails(&args("3"), &["s.2", "holds only 5"]);
}

#[test]
fn an_error_in_a_data_file_names_the_header_too() {
    let d = tempfile::tempdir().unwrap();
    // NRRD: the gzip data file is cut in half.
    let gz = engine_gz();
    let data = write(d.path(), "trunc.raw.gz", &gz[..gz.len() / 2]);
    let h = write(
        d.path(),
        "trunc.nhdr",
        ENGINE_NHDR
            .replace("./engine.raw.gz", "trunc.raw.gz")
            .as_bytes(),
    );
    let lead = format!(
        "error: {}: data file {}: byte 0: ",
        h.display(),
        data.display()
    );
    assert_fails(&info(&h), &[&lead, "truncated"]);
    // MetaImage: ElementDataFile does not exist.
    let h = write(
        d.path(),
        "missing.mhd",
        b"ObjectType = Image\nNDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\nElementDataFile = nothere.raw\n",
    );
    let lead = format!(
        "error: {}: ElementDataFile {}: ",
        h.display(),
        d.path().join("nothere.raw").display()
    );
    assert_fails(&info(&h), &[&lead]);
}

/// Special files are refused at once, naming what they are, never opened: a FIFO as the volume,
/// as a detached data file, as the image to compare, and at the output path; a link to a device.
#[cfg(unix)]
#[test]
fn special_files_are_refused_without_blocking() {
    let d = tempfile::tempdir().unwrap();
    let fifo = |name: &str| {
        let p = d.path().join(name);
        let ok = std::process::Command::new("mkfifo").arg(&p).status();
        ok.is_ok_and(|s| s.success()).then_some(p)
    };
    let Some(vol) = fifo("f.nrrd") else {
        eprintln!("skipping: no mkfifo");
        return;
    };
    let t = std::time::Instant::now();
    assert_fails(
        &vge(&["info", vol.to_str().unwrap()]),
        &["f.nrrd", "a FIFO"],
    );
    // A header naming a FIFO as its data file.
    let data = fifo("data.raw").unwrap();
    let hdr = write(
        d.path(),
        "h.nhdr",
        format!(
            "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\ndata file: {}\n",
            data.file_name().unwrap().to_str().unwrap()
        )
        .as_bytes(),
    );
    assert_fails(
        &vge(&["info", hdr.to_str().unwrap()]),
        &["data.raw", "a FIFO"],
    );
    // The image to compare, and the output path.
    let img = fifo("img.png").unwrap();
    assert_fails(
        &vge(&["compare", img.to_str().unwrap(), img.to_str().unwrap()]),
        &["img.png", "a FIFO"],
    );
    let out = fifo("out.png").unwrap();
    assert_fails(
        &vge(&["render", "--size", "16", "--out", out.to_str().unwrap()]),
        &["out.png"],
    );
    // A link to /dev/zero as a volume.
    let link = d.path().join("zero.nrrd");
    std::os::unix::fs::symlink("/dev/zero", &link).unwrap();
    assert_fails(
        &vge(&["info", link.to_str().unwrap()]),
        &["zero.nrrd", "a device"],
    );
    assert!(t.elapsed().as_secs() < 30, "took {:?}", t.elapsed());
}
