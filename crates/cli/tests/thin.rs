//! Degenerate shapes: volumes one or two voxels thin along some axis (a single slice, a line, a
//! voxel) go through every subcommand without a panic, and a slice renders as a slab seen
//! face-on.

mod common;

use common::{datasets, vge};
use std::path::Path;

/// A raw u8 volume of `dims` with a pattern that has visible and empty parts under the
/// default transfer function.
fn raw(dir: &Path, dims: [usize; 3]) -> std::path::PathBuf {
    let n = dims.iter().product::<usize>();
    let bytes: Vec<u8> = (0..n)
        .map(|i| {
            let x = i % dims[0];
            if x < dims[0] / 2 {
                20
            } else {
                200 + (i % 50) as u8
            }
        })
        .collect();
    let p = dir.join(format!("v_{}x{}x{}.raw", dims[0], dims[1], dims[2]));
    std::fs::write(&p, bytes).unwrap();
    p
}

fn ok(args: &[&str]) -> String {
    let r = vge(args);
    assert_eq!(r.code, 0, "vge {args:?}: {}", r.stderr);
    assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
    r.stdout
}

/// Every subcommand that reads a volume, on 1xNxM, Nx1xM, NxMx1, 1x1x1, 2x2x2 and a line.
#[test]
fn degenerate_shapes_pass_every_subcommand() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("o.png");
    let nrrd = d.path().join("o.nrrd");
    let (out, nrrd) = (out.to_str().unwrap(), nrrd.to_str().unwrap());
    for dims in [
        [1, 40, 30],
        [40, 1, 30],
        [40, 30, 1],
        [1, 1, 1],
        [2, 2, 2],
        [1, 1, 50],
    ] {
        let v = raw(d.path(), dims);
        let v = v.to_str().unwrap();
        let ds = format!("{},{},{}", dims[0], dims[1], dims[2]);
        let vol = ["--raw-dims", ds.as_str(), "--raw-type", "u8"];
        let with = |args: &[&str]| -> Vec<String> {
            let mut a: Vec<String> = args.iter().map(|s| s.to_string()).collect();
            a.push(v.to_string());
            a.extend(vol.iter().map(|s| s.to_string()));
            a
        };
        let run = |args: &[&str]| {
            let a = with(args);
            let a: Vec<&str> = a.iter().map(|s| s.as_str()).collect();
            ok(&a)
        };
        run(&["info"]);
        for m in ["composite", "mip", "minip", "average"] {
            run(&["render", "--size", "48", "--mode", m, "--out", out]);
            run(&[
                "render",
                "--size",
                "48",
                "--mode",
                m,
                "--simd",
                "scalar",
                "--azimuth",
                "30",
                "--out",
                out,
            ]);
        }
        // An isovalue the volume's values reach (a one-voxel volume has a single value).
        let bytes = std::fs::read(v).unwrap();
        let iso = (*bytes.iter().min().unwrap() as u32 + *bytes.iter().max().unwrap() as u32) / 2;
        let iso = iso.to_string();
        run(&[
            "render", "--size", "48", "--mode", "iso", "--iso", &iso, "--out", out,
        ]);
        run(&[
            "render", "--size", "48", "--accel", "adaptive", "--out", out,
        ]);
        run(&[
            "render",
            "--size",
            "48",
            "--integrator",
            "preintegrated",
            "--out",
            out,
        ]);
        run(&["render", "--size", "32", "--reference", "--out", out]);
        run(&["render", "--size", "48", "--layout", "linear", "--out", out]);
        run(&["encode", "--out", nrrd]);
        std::fs::remove_file(nrrd).unwrap();
        run(&["sim", "--size", "32"]);
        run(&[
            "bench", "frame", "--frames", "2", "--warmup", "0", "--size", "32",
        ]);
    }
}

/// A single slice is a slab one voxel thick: rendered face-on by default, it is the same image
/// as the slice stored twice (a 2-voxel-thick volume seen from the same camera), and a
/// projection of it shows the slice.
#[test]
fn a_single_slice_renders_face_on_as_its_two_voxel_slab() {
    let d = tempfile::tempdir().unwrap();
    let one = raw(d.path(), [40, 30, 1]);
    let two = d.path().join("two.raw");
    let b = std::fs::read(&one).unwrap();
    std::fs::write(&two, [b.clone(), b].concat()).unwrap();
    for mode in ["composite", "mip", "average"] {
        let mut imgs = Vec::new();
        for (v, dims) in [(&one, "40,30,1"), (&two, "40,30,2")] {
            let out = d.path().join(format!("{mode}_{dims}.png"));
            let r = vge(&[
                "render",
                v.to_str().unwrap(),
                "--raw-dims",
                dims,
                "--raw-type",
                "u8",
                "--mode",
                mode,
                "--view",
                "+z",
                "--size",
                "64",
                "--out",
                out.to_str().unwrap(),
            ]);
            assert_eq!(r.code, 0, "{}", r.stderr);
            imgs.push(std::fs::read(&out).unwrap());
        }
        assert_eq!(
            imgs[0], imgs[1],
            "{mode}: the slice and its 2-voxel slab differ"
        );
        // Face-on by default (no angle given): the same picture as --view +z.
        let out = d.path().join("default.png");
        let r = vge(&[
            "render",
            one.to_str().unwrap(),
            "--raw-dims",
            "40,30,1",
            "--raw-type",
            "u8",
            "--mode",
            mode,
            "--size",
            "64",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(r.code, 0, "{}", r.stderr);
        let img = vge_render::Image::read(&out, vge_render::DEFAULT_MAX_PIXELS).unwrap();
        // Composite: one voxel of semi-transparent material is faint, but it shows.
        let (floor, share) = if mode == "composite" {
            (0.01, 50)
        } else {
            (0.05, 10)
        };
        let lit = img.rgb.iter().filter(|p| p[0] > floor).count();
        assert!(
            lit > img.rgb.len() / share,
            "{mode}: the slice should fill part of the image face-on, {lit} pixels lit"
        );
    }
}

/// One DICOM file, the most common first try: every mode renders it, and face-on.
#[test]
fn one_dicom_file_renders() {
    let Some(ds) = datasets() else { return };
    let f = ds.join("dicom-samples/single/CT_small.dcm");
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("ct.png");
    for mode in ["composite", "mip", "minip", "average"] {
        let r = vge(&[
            "render",
            f.to_str().unwrap(),
            "--mode",
            mode,
            "--size",
            "96",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(r.code, 0, "{mode}: {}", r.stderr);
        let img = vge_render::Image::read(&out, vge_render::DEFAULT_MAX_PIXELS).unwrap();
        let lit = img.rgb.iter().filter(|p| p[0] > 0.05).count();
        assert!(lit > 200, "{mode}: only {lit} pixels show the slice");
    }
}
