//! `vge render --labels`: segmentations with their scan, from files as users have them (NRRD
//! label maps, 3D Slicer's .seg.nrrd, ITK-SNAP colour files), on synthetic spheres and on the
//! shared chest CT; `vge info` of a segmentation; bad input.

mod common;

use std::path::{Path, PathBuf};

use common::{assert_fails, datasets, vge, write};
use vge_render::{DEFAULT_MAX_PIXELS, Image};

/// An NRRD of u8 voxels `f(world point)` on a grid of `n`³ voxels of `spacing`, with extra
/// header lines.
fn nrrd(
    dir: &Path,
    name: &str,
    n: usize,
    spacing: f64,
    extra: &str,
    f: impl Fn([f64; 3]) -> u8,
) -> PathBuf {
    let mut v = Vec::with_capacity(n * n * n);
    for z in 0..n {
        for y in 0..n {
            for x in 0..n {
                v.push(f([x, y, z].map(|i| i as f64 * spacing)));
            }
        }
    }
    let extra = if extra.is_empty() {
        String::new()
    } else {
        format!("{extra}\n")
    };
    let header = format!(
        "NRRD0004\ntype: uint8\ndimension: 3\nsizes: {n} {n} {n}\nspacings: {spacing} {spacing} {spacing}\nencoding: raw\n{extra}\n"
    );
    let mut bytes = header.into_bytes();
    bytes.extend(v);
    write(dir, name, &bytes)
}

fn ball(p: [f64; 3], c: [f64; 3], r: f64) -> bool {
    (0..3).map(|a| (p[a] - c[a]).powi(2)).sum::<f64>() <= r * r
}

/// Label 1 at y = 14, label 2 at y = 33 (world mm), radius 8, in a 48 mm cube.
fn spheres(p: [f64; 3]) -> u8 {
    if ball(p, [23.5, 14.0, 23.5], 8.0) {
        1
    } else if ball(p, [23.5, 33.0, 23.5], 8.0) {
        2
    } else {
        0
    }
}

const ITK: &str = "# ITK-SNAP Label Description File\n\
    0     0    0    0        0  0  0    \"Clear Label\"\n\
    1   255    0    0        1  1  1    \"front\"\n\
    2     0  255    0        1  1  1    \"back\"\n";

struct Scene {
    dir: tempfile::TempDir,
    scan: PathBuf,
    labels: PathBuf,
    coarse: PathBuf,
    colors: PathBuf,
}

fn scene() -> Scene {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A faint scan: a constant that the TF below makes 2 % opaque per mm.
    let scan = nrrd(d, "scan.nrrd", 48, 1.0, "", |_| 40);
    let labels = nrrd(d, "labels.nrrd", 48, 1.0, "", spheres);
    let coarse = nrrd(d, "coarse.nrrd", 24, 2.0, "", spheres);
    let colors = write(d, "labels.txt", ITK.as_bytes());
    write(
        d,
        "faint.json",
        br#"{"opacity": [[0, 0], [30, 0.02], [255, 0.02]], "color": [[0, 0.8, 0.8, 0.8]]}"#,
    );
    Scene {
        dir,
        scan,
        labels,
        coarse,
        colors,
    }
}

/// The centre pixel's red and green, the grey taken out, of a render at `azimuth` with `args`.
fn centre(s: &Scene, labels: &Path, colors: &Path, azimuth: &str, extra: &[&str]) -> Image {
    let out = s.dir.path().join("o.png");
    let pfm = s.dir.path().join("o.pfm");
    let tf = s.dir.path().join("faint.json");
    let mut args: Vec<&str> = vec![
        "render",
        s.scan.to_str().unwrap(),
        "--labels",
        labels.to_str().unwrap(),
        "--label-colors",
        colors.to_str().unwrap(),
        "--tf",
        tf.to_str().unwrap(),
        "--azimuth",
        azimuth,
        "--elevation",
        "0",
        "--size",
        "64",
        "--out",
        out.to_str().unwrap(),
        "--out-float",
        pfm.to_str().unwrap(),
    ];
    args.extend(extra);
    let _ = std::fs::remove_file(&out);
    let _ = std::fs::remove_file(&pfm);
    let r = vge(&args);
    assert_eq!(r.code, 0, "{}", r.stderr);
    Image::read(&pfm, DEFAULT_MAX_PIXELS).unwrap()
}

fn hue(p: [f32; 3]) -> (f32, f32) {
    (p[0] - p[2], p[1] - p[2])
}

#[test]
fn the_nearer_label_covers_the_farther_at_the_centre_whichever_is_nearer() {
    let s = scene();
    for labels in [&s.labels, &s.coarse] {
        let front = centre(&s, labels, &s.colors, "0", &[]);
        let (r, g) = hue(front.rgb[32 * 64 + 32]);
        assert!(r > 0.4 && g < 0.05, "{labels:?} az 0: {r} {g}");
        let back = centre(&s, labels, &s.colors, "180", &[]);
        let (r, g) = hue(back.rgb[32 * 64 + 32]);
        assert!(g > 0.4 && r < 0.05, "{labels:?} az 180: {r} {g}");
        // From the side both colours show.
        let side = centre(&s, labels, &s.colors, "90", &[]);
        assert!(side.rgb.iter().any(|&p| hue(p).0 > 0.4), "red");
        assert!(side.rgb.iter().any(|&p| hue(p).1 > 0.4), "green");
    }
    // VIS 0 hides the front label: the one behind shows.
    let hidden = write(
        s.dir.path(),
        "hidden.txt",
        ITK.replace("1  1  1    \"front\"", "0  1  1    \"front\"")
            .as_bytes(),
    );
    let img = centre(&s, &s.labels, &hidden, "0", &[]);
    let (r, g) = hue(img.rgb[32 * 64 + 32]);
    assert!(g > 0.4 && r < 0.05, "VIS 0: {r} {g}");
    // So does --hide-labels, by name, and --show-labels by value.
    for flag in [["--hide-labels", "front"], ["--show-labels", "2"]] {
        let img = centre(&s, &s.labels, &s.colors, "0", &flag);
        let (r, g) = hue(img.rgb[32 * 64 + 32]);
        assert!(g > 0.4 && r < 0.05, "{flag:?}: {r} {g}");
    }
    // Half opacity: the front label tints what lies behind it.
    let img = centre(&s, &s.labels, &s.colors, "0", &["--label-opacity", "0.05"]);
    let (r, g) = hue(img.rgb[32 * 64 + 32]);
    assert!(r > 0.05 && g > 0.05, "--label-opacity 0.05: {r} {g}");
}

#[test]
fn slicer_segmentations_bring_their_colours_and_names() {
    let s = scene();
    let extra = "Segment0_Color:=0 0 1\nSegment0_LabelValue:=1\nSegment0_Name:=front\nSegment0_Layer:=0\n\
                 Segment1_Color:=1 1 0\nSegment1_LabelValue:=2\nSegment1_Name:=back\nSegment1_Layer:=0";
    let seg = nrrd(s.dir.path(), "s.seg.nrrd", 48, 1.0, extra, spheres);
    let out = s.dir.path().join("seg.png");
    let pfm = s.dir.path().join("seg.pfm");
    let r = vge(&[
        "render",
        s.scan.to_str().unwrap(),
        "--labels",
        seg.to_str().unwrap(),
        "--elevation",
        "0",
        "--size",
        "64",
        "--tf",
        s.dir.path().join("faint.json").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--out-float",
        pfm.to_str().unwrap(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let img = Image::read(&pfm, DEFAULT_MAX_PIXELS).unwrap();
    let p = img.rgb[32 * 64 + 32];
    assert!(
        p[2] > p[0] + 0.3 && p[2] > p[1] + 0.3,
        "blue in front: {p:?}"
    );
    let r = vge(&["info", seg.to_str().unwrap()]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(r.stdout.contains("labels     2"), "{}", r.stdout);
    let line = r.stdout.lines().find(|l| l.contains("front")).unwrap();
    let n: u64 = line.split_whitespace().nth(2).unwrap().parse().unwrap();
    // A ball of radius 8 voxels: about 4/3 pi 8^3 = 2145 of them.
    assert!((2000..2300).contains(&n), "{line}");
    let r = vge(&["info", "--json", seg.to_str().unwrap()]);
    let j: serde_json::Value = serde_json::from_str(&r.stdout).unwrap();
    assert_eq!(j["labels"][2]["name"], "back");
}

/// A segmentation of the chest CT `ct` written into `dir` as a .seg.nrrd: bone and vessels.
fn chest_segmentation(ct: &Path, dir: &Path) -> PathBuf {
    // Labels by thresholds from the CT itself, every second voxel, placed by the CT's own
    // geometry with the spacing doubled (its axes are flipped: RPS).
    let loaded = vge_io::load(ct, &vge_io::LoadOptions::default()).unwrap();
    let v = &loaded.volume;
    let g = v.geometry();
    let vox = v.data().as_slice();
    let vge_volume::VoxelSlice::U8(vox) = vox else {
        panic!("LIDC2 is 8-bit")
    };
    let [nx, ny, nz] = g.dims;
    let half = [nx / 2, ny / 2, nz.div_ceil(2)];
    let mut labels = Vec::new();
    let (mut bone, mut vessels) = (0, 0);
    for z in 0..half[2] {
        for y in 0..half[1] {
            for x in 0..half[0] {
                let c = vox[2 * x + nx * (2 * y + ny * 2 * z)];
                let l = if c >= 200 {
                    bone += 1;
                    1
                } else if (120..200).contains(&c) {
                    vessels += 1;
                    2
                } else {
                    0
                };
                labels.push(l);
            }
        }
    }
    assert!(bone > 1000 && vessels > 1000, "{bone} {vessels}");
    let d = g.direction;
    let sp = g.spacing.map(|s| s * 2.0);
    let dirs: Vec<String> = (0..3)
        .map(|a| {
            format!(
                "({},{},{})",
                d[0][a] * sp[a],
                d[1][a] * sp[a],
                d[2][a] * sp[a]
            )
        })
        .collect();
    let header = format!(
        "NRRD0004\ntype: uint8\ndimension: 3\nspace: left-posterior-superior\nsizes: {} {} {}\n\
         space directions: {}\nspace origin: ({},{},{})\nencoding: raw\n\
         Segment0_Color:=0.95 0.9 0.75\nSegment0_LabelValue:=1\nSegment0_Name:=bone\n\
         Segment1_Color:=0.9 0.1 0.1\nSegment1_LabelValue:=2\nSegment1_Name:=vessels\n\n",
        half[0],
        half[1],
        half[2],
        dirs.join(" "),
        g.origin[0],
        g.origin[1],
        g.origin[2]
    );
    let mut bytes = header.into_bytes();
    bytes.extend(&labels);
    write(dir, "lidc.seg.nrrd", &bytes)
}

#[test]
fn a_chest_ct_with_bone_and_vessel_labels_at_half_resolution() {
    let Some(data) = datasets() else { return };
    let ct = data.join("lidc-chest-ct/LIDC2.mha");
    let dir = tempfile::tempdir().unwrap();
    let seg = chest_segmentation(&ct, dir.path());
    let pfm = dir.path().join("l.pfm");
    let out = dir.path().join("l.png");
    let r = vge(&[
        "render",
        ct.to_str().unwrap(),
        "--labels",
        seg.to_str().unwrap(),
        "--preset",
        "transparent",
        "--size",
        "128",
        "--out",
        out.to_str().unwrap(),
        "--out-float",
        pfm.to_str().unwrap(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let img = Image::read(&pfm, DEFAULT_MAX_PIXELS).unwrap();
    // Vessels: red well above green and blue; bone: a warm white.
    let red = img
        .rgb
        .iter()
        .filter(|p| p[0] > 0.3 && p[0] > 2.0 * p[1] && p[0] > 2.0 * p[2])
        .count();
    let white = img
        .rgb
        .iter()
        .filter(|p| p[0] > 0.5 && p[1] > 0.45 && p[2] > 0.3 && p[0] > p[2])
        .count();
    assert!(red > 200, "{red} red pixels");
    assert!(white > 20, "{white} bone pixels");
    // Hiding both: the CT alone.
    let alone = dir.path().join("a.pfm");
    let r = vge(&[
        "render",
        ct.to_str().unwrap(),
        "--preset",
        "transparent",
        "--size",
        "128",
        "--out",
        dir.path().join("a.png").to_str().unwrap(),
        "--out-float",
        alone.to_str().unwrap(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let hidden = dir.path().join("h.pfm");
    let r = vge(&[
        "render",
        ct.to_str().unwrap(),
        "--labels",
        seg.to_str().unwrap(),
        "--hide-labels",
        "bone,vessels",
        "--preset",
        "transparent",
        "--size",
        "128",
        "--out",
        dir.path().join("h.png").to_str().unwrap(),
        "--out-float",
        hidden.to_str().unwrap(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let a = Image::read(&alone, DEFAULT_MAX_PIXELS).unwrap();
    let h = Image::read(&hidden, DEFAULT_MAX_PIXELS).unwrap();
    let worst = a
        .rgb
        .iter()
        .zip(&h.rgb)
        .flat_map(|(x, y)| (0..3).map(move |i| (x[i] - y[i]).abs()))
        .fold(0.0f32, f32::max);
    // The same picture, within the scalar and packet walks' rounding (labelled frames walk
    // scalar): bit-equal by the packet tests, so 0 here.
    assert!(worst <= 1e-6, "{worst}");
}

#[test]
fn bad_label_input_is_refused_with_what_and_where() {
    let s = scene();
    let d = s.dir.path();
    let scan = s.scan.to_str().unwrap();
    let out = d.join("bad.png");
    let out = out.to_str().unwrap();
    // Non-integer floats.
    let mut f =
        b"NRRD0004\ntype: float\ndimension: 3\nsizes: 2 2 2\nencoding: raw\nendian: little\n\n"
            .to_vec();
    for v in [0.0f32, 1.0, 2.5, 0.0, 0.0, 0.0, 0.0, 0.0] {
        f.extend(v.to_le_bytes());
    }
    let floats = write(d, "f.nrrd", &f);
    let r = vge(&[
        "render",
        scan,
        "--labels",
        floats.to_str().unwrap(),
        "--out",
        out,
    ]);
    assert_fails(&r, &["f.nrrd", "voxel (0, 1, 0) has the value 2.5"]);
    // A label grid far from the scan.
    let away = nrrd(
        d,
        "away.nrrd",
        4,
        1.0,
        "space origin: (500,0,0)\nspace: left-posterior-superior",
        |_| 1,
    );
    let r = vge(&[
        "render",
        scan,
        "--labels",
        away.to_str().unwrap(),
        "--out",
        out,
    ]);
    assert_fails(&r, &["away.nrrd", "does not overlap"]);
    // A colour file with a bad row, named by line.
    let bad = write(
        d,
        "bad.txt",
        b"0 0 0 0 0 0 0 \"Clear\"\n1 300 0 0 1 1 1 \"x\"\n",
    );
    let labels = s.labels.to_str().unwrap();
    let r = vge(&[
        "render",
        scan,
        "--labels",
        labels,
        "--label-colors",
        bad.to_str().unwrap(),
        "--out",
        out,
    ]);
    assert_fails(&r, &["bad.txt", "line 2"]);
    // Modes and integrators that do not draw labels.
    let r = vge(&[
        "render", scan, "--labels", labels, "--mode", "mip", "--out", out,
    ]);
    assert_fails(&r, &["--labels", "projection"]);
    let r = vge(&[
        "render", scan, "--labels", labels, "--accel", "adaptive", "--out", out,
    ]);
    assert_fails(&r, &["--labels", "adaptive"]);
    // Lists naming what is not there.
    let r = vge(&[
        "render",
        scan,
        "--labels",
        labels,
        "--hide-labels",
        "liver",
        "--out",
        out,
    ]);
    assert_fails(&r, &["--hide-labels", "liver"]);
    let r = vge(&[
        "render",
        scan,
        "--labels",
        labels,
        "--show-labels",
        "9",
        "--out",
        out,
    ]);
    assert_fails(&r, &["--show-labels", "label 9"]);
    let r = vge(&["render", scan, "--label-opacity", "0.5", "--out", out]);
    assert_eq!(r.code, 2, "needs --labels: {}", r.stderr);
    assert!(!Path::new(out).exists(), "no picture from bad input");
}

/// A float NRRD of `n`³ voxels of `spacing`, values `f(world point)`.
fn float_nrrd(
    dir: &Path,
    name: &str,
    n: usize,
    spacing: f64,
    f: impl Fn([f64; 3]) -> f32,
) -> PathBuf {
    let mut bytes = format!(
        "NRRD0004\ntype: float\ndimension: 3\nsizes: {n} {n} {n}\nspacings: {spacing} {spacing} {spacing}\nencoding: raw\nendian: little\n\n"
    )
    .into_bytes();
    for z in 0..n {
        for y in 0..n {
            for x in 0..n {
                bytes.extend(f([x, y, z].map(|i| i as f64 * spacing)).to_le_bytes());
            }
        }
    }
    write(dir, name, &bytes)
}

#[test]
fn an_overlay_is_drawn_through_its_own_tf_in_the_same_rays() {
    let s = scene();
    let d = s.dir.path();
    // A hot blob at the centre, on a grid twice as coarse, and the front label sphere before it.
    let blob = float_nrrd(d, "blob.nrrd", 24, 2.0, |p| {
        let r2: f64 = p.iter().map(|c| (c - 23.5).powi(2)).sum();
        (10.0 * (-r2 / 32.0).exp()) as f32
    });
    let front = nrrd(d, "front.nrrd", 48, 1.0, "", |p| {
        ball(p, [23.5, 10.0, 23.5], 5.0) as u8
    });
    let run = |az: &str, extra: &[&str]| {
        let mut args = vec!["--overlay", blob.to_str().unwrap()];
        args.extend(extra);
        centre(&s, &front, &s.colors, az, &args)
    };
    let at = |img: &Image| hue(img.rgb[32 * 64 + 32]);
    // The default TF: the blob glows red to yellow behind the red label from 0, alone (the label
    // behind it) from 180 it is orange-yellow: red and green both above blue.
    let back = run("180", &[]);
    let (r, g) = at(&back);
    assert!(r > 0.2 && g > 0.05, "{r} {g}");
    // A preset by name, and a TF file.
    let tf = write(
        d,
        "blue.json",
        br#"{"opacity": [[0, 0], [2, 0], [10, 0.8]], "color": [[0, 0, 0, 1]]}"#,
    );
    let img = run("180", &["--overlay-tf", tf.to_str().unwrap()]);
    let p = img.rgb[32 * 64 + 32];
    assert!(p[2] > p[0] + 0.2, "blue overlay: {p:?}");
    // Refused: an unknown preset, an overlay away from the scan, a projection.
    let out = d.join("o2.png");
    let scan = s.scan.to_str().unwrap();
    let r = vge(&[
        "render",
        scan,
        "--overlay",
        blob.to_str().unwrap(),
        "--overlay-tf",
        "no-such",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_fails(&r, &["--overlay-tf", "no-such"]);
    let away = nrrd(
        d,
        "far.nrrd",
        4,
        1.0,
        "space origin: (900,0,0)\nspace: left-posterior-superior",
        |_| 1,
    );
    let r = vge(&[
        "render",
        scan,
        "--overlay",
        away.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_fails(&r, &["far.nrrd", "does not overlap"]);
    let r = vge(&[
        "render",
        scan,
        "--overlay",
        blob.to_str().unwrap(),
        "--mode",
        "mip",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_fails(&r, &["--overlay", "projection"]);
}

#[test]
fn the_viewer_draws_the_labels_its_panel_lists() {
    // The viewer needs a display (CI runs the tests under xvfb-run).
    if std::env::var_os("DISPLAY").is_none() && std::env::var_os("WAYLAND_DISPLAY").is_none() {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI runs the tests under xvfb-run"
        );
        eprintln!("skipping: no DISPLAY");
        return;
    }
    let s = scene();
    let shot = s.dir.path().join("view.png");
    let session = s.dir.path().join("labels-session.json");
    // The front label hidden by the colour file: the session keeps that look.
    let hidden = write(
        s.dir.path(),
        "hidden.txt",
        ITK.replace("1  1  1    \"front\"", "0  1  1    \"front\"")
            .as_bytes(),
    );
    let r = vge(&[
        "view",
        s.scan.to_str().unwrap(),
        "--labels",
        s.labels.to_str().unwrap(),
        "--label-colors",
        hidden.to_str().unwrap(),
        "--tf",
        s.dir.path().join("faint.json").to_str().unwrap(),
        "--frames",
        "3",
        "--size",
        "64",
        "--screenshot",
        shot.to_str().unwrap(),
        "--save-session",
        session.to_str().unwrap(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let img = Image::read(&shot, DEFAULT_MAX_PIXELS).unwrap();
    // The default view (azimuth 0): the front label hidden, the green one behind it shows.
    let (red, green) = hue(img.rgb[32 * 64 + 32]);
    assert!(green > 0.4 && red < 0.05, "{red} {green}");
    // The session renders the same labels in the same look.
    let text = std::fs::read_to_string(&session).unwrap();
    assert!(text.contains("\"labels\""), "{text}");
    let again = s.dir.path().join("again.png");
    let r = vge(&[
        "render",
        "--session",
        session.to_str().unwrap(),
        "--out",
        again.to_str().unwrap(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let img = Image::read(&again, DEFAULT_MAX_PIXELS).unwrap();
    let c = img.rgb[(img.height / 2) * img.width + img.width / 2];
    let (red, green) = hue(c);
    assert!(green > 0.4 && red < 0.05, "session: {c:?}");
}
