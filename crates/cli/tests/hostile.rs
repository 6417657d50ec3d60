//! Hostile input, second pass: extreme header integers, image bombs, non-finite values and
//! files checked like flags. Each ends at once with exit 1 and a message naming the file and
//! the field, or (non-finite values) renders with a note; none panics, hangs or allocates
//! without bound.

mod common;
use common::*;
use std::path::Path;
use std::time::Instant;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Header integers near the 64-bit limits: numbered data-file patterns in NRRD and MetaImage,
/// and a PFM whose byte count wraps to 0.
#[test]
fn extreme_header_integers_are_refused_naming_the_field() {
    let d = tempfile::tempdir().unwrap();
    let t = Instant::now();
    for (i, range) in [
        "-9223372036854775808 9223372036854775807 1",
        "0 9223372036854775807 9223372036854775807",
        "9223372036854775807 -9223372036854775808 -1",
    ]
    .iter()
    .enumerate()
    {
        let h = write(
            d.path(),
            &format!("p{i}.nhdr"),
            format!("NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\ndata file: s%d.raw {range}\n").as_bytes(),
        );
        assert_fails(
            &vge(&["info", s(&h)]),
            &[&format!("p{i}.nhdr"), "data file"],
        );
        let m = write(
            d.path(),
            &format!("m{i}.mhd"),
            format!("ObjectType = Image\nNDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\nElementDataFile = s%d.raw {range}\n").as_bytes(),
        );
        assert_fails(
            &vge(&["info", s(&m)]),
            &[&format!("m{i}.mhd"), "ElementDataFile"],
        );
    }
    let pfm = write(d.path(), "wrap.pfm", b"PF\n4294967296 4294967296\n-1.0\n");
    assert_fails(
        &vge(&["compare", s(&pfm), s(&pfm)]),
        &["wrap.pfm", "4294967296x4294967296", "--max-pixels"],
    );
    assert!(t.elapsed().as_secs() < 20, "took {:?}", t.elapsed());
}

/// CRC-32 (ISO-HDLC), for a hand-made PNG chunk.
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// A PNG declaring `w` x `h` 8-bit RGB, with the start of a zlib stream for pixels: all a
/// decoder sees before it would allocate.
fn png_header(w: u32, h: u32) -> Vec<u8> {
    let mut v = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = w.to_be_bytes().to_vec();
    ihdr.extend(h.to_be_bytes());
    ihdr.extend([8, 2, 0, 0, 0]);
    for (kind, data) in [
        (b"IHDR", ihdr),
        (b"IDAT", vec![0x78, 0x9c]),
        (b"IEND", vec![]),
    ] {
        let mut chunk = kind.to_vec();
        chunk.extend(&data);
        v.extend((data.len() as u32).to_be_bytes());
        v.extend(&chunk);
        v.extend(crc32(&chunk).to_be_bytes());
    }
    v
}

/// Images are checked against the pixel budget from their header, before decoding; the check
/// that guards the output path sniffs the existing file's first bytes and decodes nothing.
#[test]
fn image_bombs_are_refused_from_the_header() {
    let d = tempfile::tempdir().unwrap();
    let t = Instant::now();
    let bomb = write(d.path(), "bomb.png", &png_header(16384, 16384));
    assert_fails(
        &vge(&["compare", s(&bomb), s(&bomb)]),
        &["bomb.png", "16384x16384", "--max-pixels"],
    );
    // A sparse PFM of 48 GiB of pixels, the right length: refused before a byte is read.
    let sparse = d.path().join("sparse.pfm");
    let f = std::fs::File::create(&sparse).unwrap();
    let header = b"PF\n65536 65536\n-1.0\n";
    std::io::Write::write_all(&mut &f, header).unwrap();
    f.set_len(header.len() as u64 + 65536 * 65536 * 12).unwrap();
    assert_fails(
        &vge(&["compare", s(&sparse), s(&sparse)]),
        &["sparse.pfm", "65536x65536", "--max-pixels"],
    );
    // The budget is the user's to raise: a 64x64 image over a budget of 4000 pixels, then within.
    let small = d.path().join("small.png");
    let r = vge(&["render", "--size", "64", "--out", s(&small)]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let a = vge(&["compare", s(&small), s(&small), "--max-pixels", "4000"]);
    assert_fails(&a, &["small.png", "64x64", "4000"]);
    let a = vge(&["compare", s(&small), s(&small), "--max-pixels", "4096"]);
    assert_eq!(a.code, 0, "{}", a.stderr);
    // The sparse PFM at the output path starts like an image vge writes: replaced without
    // being decoded (a decode would take 48 GiB).
    let r = vge(&[
        "render",
        "--size",
        "16",
        "--out",
        s(&small),
        "--out-float",
        s(&sparse),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(std::fs::metadata(&sparse).unwrap().len() < 4096);
    // A renderer too large for the memory budget, with no room for its bricks out of core
    // either, is refused before anything is built.
    assert_fails(
        &vge(&[
            "render",
            "--size",
            "16",
            "--max-memory",
            "1000000",
            "--out",
            s(&small),
        ]),
        &[
            "256x256x128 u8",
            "needs about",
            "--max-memory",
            "out of core",
            "no room",
        ],
    );
    // A render too large for the budget is refused before the volume is read.
    assert_fails(
        &vge(&["render", "--size", "16384", "--out", s(&small)]),
        &["--size", "16384x16384", "--max-pixels"],
    );
    assert_fails(
        &vge(&[
            "render",
            "--size",
            "2048",
            "--turntable",
            "17",
            "--out",
            s(&small),
        ]),
        &["17 frames", "--max-pixels"],
    );
    assert!(t.elapsed().as_secs() < 30, "took {:?}", t.elapsed());
}

/// A float volume holding NaN and infinities: the range and histogram leave them out with a
/// note, and every mode renders (the panic was an index of usize::MAX in the TF tables).
#[test]
fn non_finite_voxels_are_left_out_with_a_note() {
    let d = tempfile::tempdir().unwrap();
    let mut vals: Vec<f32> = (0..512).map(|i| (i % 64) as f32).collect();
    vals[5] = f32::INFINITY;
    vals[9] = f32::NEG_INFINITY;
    vals[77] = f32::NAN;
    let raw: Vec<u8> = vals.iter().flat_map(|v| v.to_le_bytes()).collect();
    write(d.path(), "v.raw", &raw);
    let h = write(
        d.path(),
        "v.nhdr",
        b"NRRD0004\ntype: float\ndimension: 3\nsizes: 8 8 8\nendian: little\nencoding: raw\ndata file: v.raw\n",
    );
    let r = vge(&["info", s(&h)]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(r.stdout.contains("range      0 .. 63"), "{}", r.stdout);
    assert!(
        r.stdout.contains("3 voxels are NaN or infinite"),
        "{}",
        r.stdout
    );
    for mode in ["composite", "mip", "minip", "average"] {
        let out = d.path().join(format!("{mode}.png"));
        let r = vge(&[
            "render",
            s(&h),
            "--mode",
            mode,
            "--size",
            "32",
            "--out",
            s(&out),
        ]);
        assert_eq!(r.code, 0, "{mode}: {}", r.stderr);
        assert!(
            r.stderr.contains("3 voxels are NaN or infinite"),
            "{}",
            r.stderr
        );
    }
    let out = d.path().join("iso.png");
    let r = vge(&[
        "render",
        s(&h),
        "--mode",
        "iso",
        "--iso",
        "30",
        "--size",
        "32",
        "--out",
        s(&out),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
}

/// A scene file based on the peers' engine scene, with the volume at the embedded engine and
/// `edit` applied.
fn scene(dir: &Path, name: &str, edit: impl Fn(&mut serde_json::Value)) -> std::path::PathBuf {
    let mut v = serde_json::json!({
        "volume": {"source": engine().to_str().unwrap(), "spacing": [1, 1, 1]},
        "transfer_function": {"opacity": [[0, 0], [255, 0.5]], "color_rgb": [[0, 1, 1, 1], [255, 1, 1, 1]]},
        "shading": {"enabled": true, "ambient": 0.2, "diffuse": 0.7, "specular": 0.3, "specular_power": 20},
        "sampling": {"sample_distance": 1.0},
        "image": {"width": 32, "height": 32, "background": [0, 0, 0]},
        "camera": {"focal": [128, 128, 64], "up": [0, 0, 1], "view_angle_deg": 30,
                   "frames": [{"eye": [128, -400, 64]}, {"eye": [528, 128, 64]}]},
    });
    edit(&mut v);
    write(dir, name, serde_json::to_string(&v).unwrap().as_bytes())
}

/// A change to a scene's JSON.
type Edit = dyn Fn(&mut serde_json::Value);

/// Scene files, sessions and simulator configs are checked like the flags, with the file and
/// the field named: the step's bounds, the pixel budget, the camera, shading, queue sizes.
#[test]
fn files_are_checked_like_flags() {
    let d = tempfile::tempdir().unwrap();
    let t = Instant::now();
    let out = d.path().join("o.png");
    let ok = scene(d.path(), "ok.json", |_| {});
    let r = vge(&["render", "--scene", s(&ok), "--out", s(&out)]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let cases: Vec<(&str, Box<Edit>, Vec<&str>)> = vec![
        (
            "step.json",
            Box::new(|v| v["sampling"]["sample_distance"] = 1e-6.into()),
            vec!["sampling.sample_distance", "1/64"],
        ),
        (
            "eye.json",
            Box::new(|v| v["camera"]["frames"][1]["eye"] = serde_json::json!([128, 128, 64])),
            vec!["camera.frames[1]", "focal point"],
        ),
        (
            "up.json",
            Box::new(|v| v["camera"]["up"] = serde_json::json!([0, 1, 0])),
            vec!["camera.frames[0]", "up"],
        ),
        (
            "fov.json",
            Box::new(|v| v["camera"]["view_angle_deg"] = 1e300.into()),
            vec!["camera.frames[0]", "view angle"],
        ),
        (
            "big.json",
            Box::new(|v| {
                v["image"]["width"] = 16384.into();
                v["image"]["height"] = 16384.into();
            }),
            vec!["image", "--max-pixels"],
        ),
        (
            "shade.json",
            Box::new(|v| v["shading"]["specular_power"] = 1e9.into()),
            vec!["shininess"],
        ),
        (
            "bg.json",
            Box::new(|v| v["image"]["background"] = serde_json::json!([-3, 0, 0])),
            vec!["background"],
        ),
    ];
    for (name, edit, needles) in cases {
        let p = scene(d.path(), name, edit);
        let mut want = vec![name];
        want.extend(needles);
        assert_fails(&vge(&["render", "--scene", s(&p), "--out", s(&out)]), &want);
    }
    // Flags that make no picture.
    assert_fails(
        &vge(&[
            "render",
            "--azimuth",
            "nan",
            "--fov",
            "inf",
            "--out",
            s(&out),
        ]),
        &["--azimuth"],
    );
    assert_fails(
        &vge(&["render", "--fov", "inf", "--out", s(&out)]),
        &["--fov"],
    );
    assert_fails(
        &vge(&["render", "--step", "0.001", "--out", s(&out)]),
        &["--step", "1/64"],
    );
    // A simulator config asking for a 4-billion-ray queue: refused before any allocation.
    let toml = write(d.path(), "q.toml", b"queue = 4294967295\n");
    assert_fails(&vge(&["sim", "--config", s(&toml)]), &["q.toml", "queue"]);
    // A session of 16384 x 16384 on the engine: refused before the volume is loaded.
    let session = |w: usize, zoom: f64| {
        serde_json::json!({
            "vge_session": 1,
            "volume": {"path": engine().to_str().unwrap(), "max_voxels": 1u64 << 31},
            "tf": {"opacity": [[0, 0], [255, 0.5]], "color": [[0, 1, 1, 1], [255, 1, 1, 1]], "unit_distance": 1.0},
            "camera": {"azimuth": 0.0, "elevation": 15.0, "zoom": zoom, "pan": [0.0, 0.0], "perspective": 30.0},
            "render": {"mode": "composite", "accel": "leap+ert", "epsilon": 0.01, "step": 1.0, "ert": 0.98,
                       "shading": null, "background": [0.0, 0.0, 0.0], "width": w, "height": w},
        })
        .to_string()
    };
    let p = write(d.path(), "ok-session.json", session(32, 1.5).as_bytes());
    let r = vge(&["render", "--session", s(&p), "--out", s(&out)]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let p = write(d.path(), "big-session.json", session(16384, 1.5).as_bytes());
    assert_fails(
        &vge(&["render", "--session", s(&p), "--out", s(&out)]),
        &["big-session.json", "the most a session takes"],
    );
    let p = write(d.path(), "zoom-session.json", session(32, -1.0).as_bytes());
    assert_fails(
        &vge(&["render", "--session", s(&p), "--out", s(&out)]),
        &["zoom-session.json", "zoom"],
    );
    assert!(t.elapsed().as_secs() < 60, "took {:?}", t.elapsed());
}
