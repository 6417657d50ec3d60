//! `vge sim` from the command line: its report, its agreement with `vge render`, its outputs and
//! its bad parameters.

mod common;
use common::*;

fn json(r: &Run) -> serde_json::Value {
    assert_eq!(r.code, 0, "{}", r.stderr);
    serde_json::from_str(r.stdout.trim()).expect("one JSON object")
}

const VIEW: [&str; 5] = ["--size", "48", "--projection", "parallel", "--json"];

#[test]
fn sim_reports_the_pipeline_and_samples_what_render_samples() {
    for accel in ["leap+ert", "adaptive"] {
        let mut a = vec!["sim", "--accel", accel];
        a.extend(VIEW);
        let s = json(&vge(&a));
        for k in [
            "efficiency",
            "fps",
            "cycles",
            "samples",
            "samples_per_voxel",
        ] {
            assert!(s[k].is_number(), "{k} missing: {s}");
        }
        let e = s["efficiency"].as_f64().unwrap();
        assert!(e > 0.3 && e <= 1.0, "efficiency {e}");
        let cycles = s["cycles"].as_f64().unwrap();
        assert!((s["fps"].as_f64().unwrap() - 100e6 / cycles).abs() < 1e-6 * cycles);
        assert_eq!(s["mismatches"], 0);
        a[0] = "render";
        let r = json(&vge(&a));
        assert_eq!(s["samples"], r["samples"], "{accel}");
        assert_eq!(s["visits"], r["visits"], "{accel}");
    }
}

#[test]
fn sim_writes_the_renderers_image_its_report_and_sweep_plots() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("sim");
    let png = d.path().join("render.png");
    let r = vge(&[
        "sim".as_ref(),
        "--size".as_ref(),
        "40".as_ref(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(r.stdout.contains("efficiency") && r.stdout.contains("138 Hz"));
    // The pipeline composites by the rectangle rule (it does not refine, vge render's default).
    let r = vge(&[
        "render".as_ref(),
        "--size".as_ref(),
        "40".as_ref(),
        "--integrator".as_ref(),
        "rectangle".as_ref(),
        "--out".as_ref(),
        png.as_os_str(),
    ]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let (a, b) = (
        vge_render::Image::read(&out.join("sim.png"), vge_render::DEFAULT_MAX_PIXELS).unwrap(),
        vge_render::Image::read(&png, vge_render::DEFAULT_MAX_PIXELS).unwrap(),
    );
    assert_eq!(
        a.rgb, b.rgb,
        "the simulator composites the renderer's image"
    );
    assert!(out.join("occupancy.png").is_file() && out.join("sim.json").is_file());

    let r = vge(&[
        "sim".as_ref(),
        "--size".as_ref(),
        "32".as_ref(),
        "--sweep".as_ref(),
        "queue=1..4".as_ref(),
        "--latencies".as_ref(),
        "2,8".as_ref(),
        "--json".as_ref(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    let v = json(&r);
    let pts = v["points"].as_array().unwrap();
    assert_eq!(pts.len(), 8, "queues 1, 2, 3, 4 x 2 latencies");
    // One ray at a time: efficiency falls as the latency grows.
    let eff = |q: u64, l: u64| {
        pts.iter()
            .find(|p| p["queue"] == q && p["loop_latency"] == 1 + l + 2)
            .unwrap()["efficiency"]
            .as_f64()
            .unwrap()
    };
    assert!(eff(1, 8) < eff(1, 2) && eff(1, 2) < eff(4, 2));
    assert!(out.join("sweep-queue.png").is_file());
}

#[test]
fn sim_rejects_bad_parameters() {
    let d = tempfile::tempdir().unwrap();
    assert_fails(&vge(&["sim", "--size", "16", "--queue", "0"]), &["queue"]);
    assert_fails(
        &vge(&["sim", "--size", "16", "--clock-mhz", "0"]),
        &["clock"],
    );
    assert_fails(
        &vge(&[
            "sim",
            "--size",
            "16",
            "--mem-latency",
            "8",
            "--mem-miss",
            "4",
        ]),
        &["mem_miss"],
    );
    let toml = write(d.path(), "pipe.toml", b"queue = 16\nqueue_depth = 4\n");
    assert_fails(
        &vge(&["sim".as_ref(), "--config".as_ref(), toml.as_os_str()]),
        &["pipe.toml", "queue_depth"],
    );
    let toml = write(d.path(), "typo.toml", b"queue = \"many\"\n");
    assert_fails(
        &vge(&["sim".as_ref(), "--config".as_ref(), toml.as_os_str()]),
        &["typo.toml", "queue"],
    );
    assert_fails(&vge(&["sim", "--sweep", "colour=1..3"]), &["colour"]);
    assert_fails(&vge(&["sim", "--sweep", "queue=4..1"]), &["queue=4..1"]);
    assert_fails(&vge(&["sim", "--mode", "mip"]), &["composite"]);
    // A user's file where a report would go is left alone.
    let out = d.path().join("mine");
    std::fs::create_dir(&out).unwrap();
    let notes = write(&out, "sim.json", b"my notes");
    let r = vge(&[
        "sim".as_ref(),
        "--size".as_ref(),
        "16".as_ref(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    assert_fails(&r, &["sim.json", "will not overwrite"]);
    assert_eq!(std::fs::read(&notes).unwrap(), b"my notes");
    assert!(!out.join("sim.png").exists());
}
