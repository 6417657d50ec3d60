//! `mpirun -n N vge render --distributed`: the distributed picture is the single process's,
//! for 1 to 4 ranks (oversubscribed on a small machine), every blend mode, both projections, a
//! crop box and an eye inside the volume; each rank holds about its share of the memory; and a
//! rank that fails, a rank that is missing, or ranks started with other options end the run
//! with one error, never a hang. Built and run with `--features mpi` (and Open MPI's mpirun).
#![cfg(feature = "mpi")]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

const VGE: &str = env!("CARGO_BIN_EXE_vge");

/// `mpirun -n n ... vge ARGS` (as root, oversubscribed), killed after two minutes.
fn mpirun(n: usize, args: &[&str]) -> Output {
    let mut all = vec!["120", "mpirun", "-n"];
    let ns = n.to_string();
    all.push(&ns);
    all.extend(["--oversubscribe", VGE]);
    all.extend(args);
    mpirun_raw(&all)
}

fn mpirun_raw(args: &[&str]) -> Output {
    Command::new("timeout")
        .args(args)
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .env("OMPI_MCA_rmaps_base_oversubscribe", "1")
        .output()
        .expect("timeout and mpirun run")
}

fn vge(args: &[&str]) -> Output {
    Command::new(VGE).args(args).output().expect("vge runs")
}

fn ok(o: &Output, what: &str) -> String {
    assert!(
        o.status.success(),
        "{what}: {}\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// E_rel (percent) and the largest difference (8-bit steps) of `a` against `b`.
fn compare(a: &Path, b: &Path) -> (f64, f64) {
    let out = ok(
        &vge(&[
            "compare",
            a.to_str().unwrap(),
            b.to_str().unwrap(),
            "--json",
        ]),
        "compare",
    );
    let j: Value = serde_json::from_str(&out).unwrap();
    (
        j["e_rel"].as_f64().unwrap(),
        j["max_diff"].as_f64().unwrap(),
    )
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The embedded engine through every blend mode, both projections, a crop box and an eye
/// inside the volume, on 1 to 4 ranks (3 is radix-k's one round of 3, 4 two rounds of 2 by
/// binary swap): at the rectangle rule without early termination the bricks sample what the
/// single process samples, so the pictures agree within an 8-bit step and E_rel 0.05 %.
#[test]
fn distributed_pictures_equal_the_single_process() {
    let dir = tempfile::tempdir().unwrap();
    let base = [
        "--size",
        "96x80",
        "--accel",
        "leap",
        "--integrator",
        "rectangle",
    ];
    let cases: Vec<(&str, Vec<&str>)> = vec![
        ("composite", vec![]),
        (
            "parallel",
            vec!["--projection", "parallel", "--azimuth", "210"],
        ),
        ("inside", vec!["--zoom", "12", "--azimuth", "30"]),
        ("crop", vec!["--crop", "30,0,20,200,180,128"]),
        ("mip", vec!["--mode", "mip"]),
        (
            "minip",
            vec!["--mode", "minip", "--crop", "60,60,30,200,200,100"],
        ),
        ("average", vec!["--mode", "average"]),
        ("iso", vec!["--mode", "iso", "--iso", "120"]),
    ];
    let ranks: Vec<(usize, Vec<&str>)> = (1..=4)
        .map(|n| {
            let sched = if n == 4 { "binary-swap" } else { "radix-k" };
            (n, vec!["--compositing", sched])
        })
        .collect();
    for (name, extra) in &cases {
        let mut args = base.to_vec();
        args.extend(extra.iter().copied());
        assert_ranks_equal_one_process(dir.path(), name, &args, &ranks);
    }
}

/// Renders `args` in one process, then on each `(n, more)` of `ranks` (`n` ranks with the
/// options `more` added), and asserts every distributed picture within an 8-bit step and
/// E_rel 0.05 % of the single process's; the single process's picture.
fn assert_ranks_equal_one_process(
    dir: &Path,
    name: &str,
    args: &[&str],
    ranks: &[(usize, Vec<&str>)],
) -> PathBuf {
    let single = dir.join(format!("{name}-single.png"));
    let mut one = vec!["render", "--out", s(&single)];
    one.extend(args);
    ok(&vge(&one), name);
    for (n, more) in ranks {
        let out = dir.join(format!("{name}-d{n}.png"));
        let mut dist = vec!["render", "--distributed", "--out", s(&out)];
        dist.extend(args);
        dist.extend(more.iter().copied());
        ok(&mpirun(*n, &dist), &format!("{name} on {n} ranks"));
        let (e, max) = compare(&out, &single);
        assert!(
            e <= 0.05 && max <= 1.0,
            "{name} on {n} ranks: E_rel {e} %, max {max} steps"
        );
    }
    single
}

/// At the defaults (refinement, early termination; `--termination global`) each rank takes the
/// opacity of the ranks in front of it, so its rays stop and refine as the single process's:
/// the same picture within an 8-bit step and E_rel 0.05 %, also in parallel projection, from
/// inside the volume and cropped. With `--termination local` every brick refines as if nothing
/// were in front and stops on its own: as close to the converged reference as the single
/// process (within 0.05 points of E_rel).
#[test]
fn distributed_defaults_equal_the_single_process() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n);
    let size = ["--size", "96x80"];
    let views: Vec<(&str, Vec<&str>)> = vec![
        ("perspective", vec![]),
        (
            "parallel",
            vec!["--projection", "parallel", "--azimuth", "210"],
        ),
        ("inside", vec!["--zoom", "12", "--azimuth", "30"]),
        ("crop", vec!["--crop", "30,0,20,200,180,128"]),
    ];
    let ranks = [(2, vec![]), (3, vec![]), (4, vec![])];
    let mut singles = Vec::new();
    for (name, extra) in &views {
        let mut args = size.to_vec();
        args.extend(extra.iter().copied());
        singles.push(assert_ranks_equal_one_process(
            dir.path(),
            name,
            &args,
            &ranks,
        ));
    }
    let (single, reference) = (&singles[0], p("reference.png"));
    let mut args = vec!["render", "--reference", "--out", s(&reference)];
    args.extend(size);
    ok(&vge(&args), "reference");
    let (e1, _) = compare(single, &reference);
    for n in [2, 4] {
        let out = p(&format!("local{n}.png"));
        let mut args = vec![
            "render",
            "--distributed",
            "--termination",
            "local",
            "--out",
            s(&out),
        ];
        args.extend(size);
        ok(&mpirun(n, &args), &format!("local on {n} ranks"));
        let (e, _) = compare(&out, &reference);
        assert!(
            e <= e1 + 0.05,
            "local on {n} ranks: E_rel {e} % against {e1} %"
        );
    }
}

/// A phantom no single process may render in core under the budget renders on 4 ranks under
/// it, each rank's peak memory a fraction of the single process's, and the picture is the
/// single process's (rendered without the budget). Under the budget the single process renders
/// it out of core, brick by brick from the file, to the same picture.
#[test]
fn ranks_render_a_volume_none_of_them_could_hold() {
    let dir = tempfile::tempdir().unwrap();
    let vol = dir.path().join("phantom.nrrd");
    ok(
        &vge(&[
            "synth",
            "phantom",
            s(&vol),
            "--size",
            "200",
            "--type",
            "u16",
        ]),
        "synth",
    );
    // One process's estimate for this volume is 85 MB (16-bit words of 5 bytes), a rank's of
    // its quarter with ghost layers about 25; a rank's process with MPI is about 30 MB more.
    let budget = (64u64 << 20).to_string();
    let common = [
        "--size",
        "96",
        "--accel",
        "leap",
        "--integrator",
        "rectangle",
    ];
    let single = dir.path().join("single.png");
    let outside = dir.path().join("single-out-of-core.png");
    let mut args = vec![
        "render",
        s(&vol),
        "--out",
        s(&outside),
        "--max-memory",
        &budget,
        "--json",
    ];
    args.extend(common);
    let j: Value = serde_json::from_str(&ok(&vge(&args), "out of core")).unwrap();
    assert_eq!(j["out_of_core"], true, "{j}");
    assert!(j["bricks"].as_u64().unwrap() >= 2, "{j}");
    let mut args = vec!["render", s(&vol), "--out", s(&single), "--json"];
    args.extend(common);
    ok(&vge(&args), "single without a budget");
    let peak_single = {
        let o = Command::new("/usr/bin/time")
            .args(["-f", "%M", VGE, "render", s(&vol), "--out"])
            .arg(dir.path().join("again.png"))
            .args(common)
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&o.stderr);
        text.lines().last().unwrap().trim().parse::<f64>().unwrap() * 1024.0
    };
    let out = dir.path().join("d4.png");
    let mut args = vec![
        "render",
        s(&vol),
        "--distributed",
        "--out",
        s(&out),
        "--json",
    ];
    args.extend(["--max-memory", &budget]);
    args.extend(common);
    let j: Value = serde_json::from_str(&ok(&mpirun(4, &args), "4 ranks")).unwrap();
    let (e, max) = compare(&out, &single);
    assert!(e <= 0.05 && max <= 1.0, "E_rel {e} %, max {max}");
    let (e, max) = compare(&outside, &single);
    assert!(
        e <= 0.05 && max <= 1.0,
        "out of core: E_rel {e} %, max {max}"
    );
    for r in j["per_rank"].as_array().unwrap() {
        let peak = r["peak_rss"].as_f64().unwrap();
        assert!(
            peak < 0.7 * peak_single,
            "rank {}: peak {peak} against {peak_single} for the single process",
            r["rank"]
        );
    }
}

/// A gzip NRRD cut short: the first ranks read their bricks, the last one's is missing. The
/// run ends on every rank, with one error naming the rank and the file.
#[test]
fn a_rank_that_cannot_read_its_brick_ends_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let vol = dir.path().join("t.nrrd");
    ok(
        &vge(&[
            "synth",
            "turbulence",
            s(&vol),
            "--size",
            "32,32,96",
            "--gzip",
        ]),
        "synth",
    );
    let bytes = std::fs::read(&vol).unwrap();
    let cut: PathBuf = dir.path().join("cut.nrrd");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let out = dir.path().join("x.png");
    let o = mpirun(3, &["render", s(&cut), "--distributed", "--out", s(&out)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert_ne!(o.status.code(), Some(124), "timed out: {err}");
    // Rank 0's brick is in the part that is left: another rank reports.
    let named = err.contains("rank 1:") || err.contains("rank 2:");
    assert!(named && err.contains("cut.nrrd"), "{err}");
    assert_eq!(err.matches("error:").count(), 1, "{err}");
    assert!(!out.exists());
}

/// Ranks started with other options, a compositing that does not fit the ranks, and a rank
/// that never starts MPI: one clear error, no hang.
#[test]
fn mismatched_and_missing_ranks_end_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.png");
    let o = mpirun_raw(&[
        "120",
        "mpirun",
        "--oversubscribe",
        "-n",
        "1",
        VGE,
        "render",
        "--distributed",
        "--out",
        s(&out),
        ":",
        "-n",
        "1",
        VGE,
        "render",
        "--distributed",
        "--out",
        s(&out),
        "--size",
        "64",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("other options"),
        "{err}"
    );
    assert_ne!(o.status.code(), Some(124), "timed out: {err}");

    let o = mpirun(
        3,
        &[
            "render",
            "--distributed",
            "--compositing",
            "binary-swap",
            "--out",
            s(&out),
        ],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("power-of-two"), "{err}");

    let o = mpirun_raw(&[
        "60",
        "mpirun",
        "--oversubscribe",
        "-n",
        "1",
        VGE,
        "render",
        "--distributed",
        "--out",
        s(&out),
        "--rank-timeout",
        "5",
        ":",
        "-n",
        "1",
        "true",
    ]);
    assert!(!o.status.success());
    assert_ne!(o.status.code(), Some(124), "a missing rank hung the run");
    assert!(!out.exists());
}
