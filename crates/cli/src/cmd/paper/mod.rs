//! `vge bench paper`: the paper's experiments on our data. Table 1 (encoding time, exhaustive
//! against heuristic), Table 2 (speed-up of adaptive sampling over leap+ERT and its image error,
//! against leap+ERT as the paper measures and against the reference), samples per frame as a
//! share of the voxels per TF class, and a speed/error plot sweeping ε with the equal-cost uniform
//! step and pre-integration on the same axes.

mod report;

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde_json::{Value, json};
use vge_io::{LoadOptions, RawParams};
use vge_render::{
    Accel, Camera, Encoder, Image, Integrator, Orbit, Prepared, Renderer, Settings, compare,
};
use vge_transfer::TransferFunction;
use vge_volume::{DType, Volume};

use self::report::write_report;
use crate::cmd::encode::sample_voxels;
use crate::numbers::median;

/// Arguments of `vge bench paper`.
#[derive(clap::Args)]
pub struct Args {
    /// Where the tables (tables.md), numbers (paper.json) and plot (speed-error.png) go.
    #[arg(long, default_value = "docs/paper")]
    pub out: PathBuf,
    /// A quick run for CI: the Marschner-Lobb volume only, small images, few frames.
    #[arg(long)]
    pub quick: bool,
    /// Image size of the timed frames.
    #[arg(long)]
    pub size: Option<usize>,
    /// Frames per timing (a turntable; the median is reported).
    #[arg(long)]
    pub frames: Option<usize>,
    /// Voxels sampled to extrapolate the exhaustive encoder's time on large volumes.
    #[arg(long, default_value_t = 2000)]
    pub exhaustive_sample: usize,
}

struct Case {
    name: &'static str,
    volume: Volume,
    tfs: Vec<(&'static str, TransferFunction)>,
}

fn datasets() -> PathBuf {
    let here = PathBuf::from("../shared/datasets");
    if here.is_dir() {
        here
    } else {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/datasets")
    }
}

fn tf_file(dir: &Path, name: &str) -> Result<TransferFunction> {
    let p = dir.join("tf").join(format!("{name}.json"));
    let text = vge_volume::read_text(&p).with_context(|| format!("reading {}", p.display()))?;
    Ok(TransferFunction::from_json(
        &text,
        &p.display().to_string(),
    )?)
}

fn load(path: &Path, raw: Option<RawParams>) -> Result<Volume> {
    let opts = LoadOptions {
        raw,
        progress: false,
        ..LoadOptions::default()
    };
    Ok(vge_io::load(path, &opts)?.volume)
}

fn cases(quick: bool, tf_dir: &Path) -> Result<Vec<Case>> {
    let d = datasets();
    let both = |v: &str| -> Result<Vec<(&'static str, TransferFunction)>> {
        Ok(vec![
            ("opaque", tf_file(tf_dir, &format!("{v}-opaque"))?),
            ("semi", tf_file(tf_dir, &format!("{v}-semi"))?),
        ])
    };
    if quick {
        return Ok(vec![Case {
            name: "marschnerlobb",
            volume: load(&d.join("volvis-marschnerlobb"), None)?,
            tfs: both("marschnerlobb")?,
        }]);
    }
    let cthead = RawParams {
        dims: [256, 256, 113],
        dtype: DType::U16,
        big_endian: true,
        spacing: Some([1.0, 1.0, 2.0]),
        offset: 0,
        rescale: None,
        units: None,
    };
    Ok(vec![
        Case {
            name: "engine",
            volume: load(&d.join("volvis-engine"), None)?,
            tfs: both("engine")?,
        },
        Case {
            name: "cthead",
            volume: load(&d.join("cthead"), Some(cthead))?,
            tfs: both("cthead")?,
        },
        Case {
            name: "bonsai",
            volume: load(&d.join("volvis-bonsai"), None)?,
            tfs: both("bonsai")?,
        },
        Case {
            name: "marschnerlobb",
            volume: load(&d.join("volvis-marschnerlobb"), None)?,
            tfs: both("marschnerlobb")?,
        },
    ])
}

/// One measured configuration.
struct Run {
    ms: f64,
    samples: f64,
    visits: f64,
    image: Image,
}

struct Bench<'a> {
    r: &'a Renderer,
    cams: Vec<Camera>,
    size: usize,
}

impl Bench<'_> {
    fn run(&self, prep: &Prepared, s: &Settings) -> Run {
        let mut ms = Vec::new();
        let (mut samples, mut visits) = (0.0, 0.0);
        let mut image = None;
        // One untimed warm-up frame, then the turntable.
        self.r.render(prep, &self.cams[0], self.size, self.size, s);
        for cam in &self.cams {
            let f = self.r.render(prep, cam, self.size, self.size, s);
            ms.push(f.stats.ms);
            samples += f.stats.counts.samples as f64;
            visits += f.stats.counts.visits as f64;
            if image.is_none() {
                image = Some(f.image);
            }
        }
        let n = self.cams.len() as f64;
        Run {
            ms: median(&ms),
            samples: samples / n,
            visits: visits / n,
            image: image.expect("at least one frame"),
        }
    }
}

fn erel(a: &Image, b: &Image) -> f64 {
    compare(a, b, [0.0; 3]).map(|m| m.e_rel).unwrap_or(f64::NAN)
}

/// Where the paper's transfer functions are (`docs/paper/tf`): from the working directory, else
/// from the source tree.
fn tf_dir() -> PathBuf {
    let tf_dir = PathBuf::from("docs/paper");
    if tf_dir.join("tf").is_dir() {
        tf_dir
    } else {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/paper")
    }
}

/// How much to measure, the same for every volume.
struct Plan {
    /// Image size of the timed frames.
    size: usize,
    /// Frames per timing.
    frames: usize,
    /// The error bound of the adaptive codes.
    eps: f32,
    /// Voxels sampled for the exhaustive encoder on large volumes.
    exhaustive_sample: usize,
    /// The CI run (a shorter ε sweep).
    quick: bool,
}

/// One volume's renderer and the leap+ERT settings every experiment starts from.
struct Subject<'a> {
    case: &'a Case,
    r: Renderer,
    /// leap+ERT at a step of one voxel of the smallest spacing: the paper's baseline.
    base: Settings,
    voxels: usize,
}

/// The adaptive settings with encoder `e` and bound `epsilon` over `base`.
fn adaptive(base: &Settings, e: Encoder, epsilon: f32) -> Settings {
    Settings {
        accel: Accel::Adaptive,
        encoder: e,
        epsilon,
        ..base.clone()
    }
}

/// A timed baseline and its reference image, kept for the ε sweep.
struct Measured<'a> {
    bench: Bench<'a>,
    baseline: Run,
    reference: Image,
}

/// Runs `vge bench paper`.
pub fn run(a: Args) -> Result<()> {
    let cases = cases(a.quick, &tf_dir())?;
    let plan = Plan {
        size: a.size.unwrap_or(if a.quick { 64 } else { 256 }),
        frames: a.frames.unwrap_or(if a.quick { 2 } else { 6 }),
        eps: vge_render::DEFAULT_EPSILON,
        exhaustive_sample: a.exhaustive_sample,
        quick: a.quick,
    };
    if plan.size == 0 || plan.frames == 0 {
        bail!("--size and --frames must be positive");
    }
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let total_steps = cases.iter().map(|c| 1 + c.tfs.len() * 2).sum::<usize>() as u64 + 1;
    let pb = progress(total_steps);
    let t_start = std::time::Instant::now();
    let mut table1 = Vec::new();
    let mut table2 = Vec::new();
    let mut sweep: Option<Value> = None;
    for case in &cases {
        let vol = &case.volume;
        let r = Renderer::new(vol);
        let voxels = r.voxel_dims().iter().product::<usize>();
        let base = Settings {
            step: vol.min_spacing(),
            integrator: Integrator::Rectangle,
            ..Settings::default()
        };
        let subject = Subject {
            case,
            r,
            base,
            voxels,
        };
        pb.set_message(format!("{}: encoders", case.name));
        let (row, full_exhaustive) = subject.table1_row(&plan)?;
        table1.push(row);
        pb.inc(1);
        for (class, tf) in &case.tfs {
            for (proj, fov) in [("parallel", None), ("perspective", Some(40.0))] {
                pb.set_message(format!("{} {class} {proj}", case.name));
                let (row, m) = subject.table2_row(&plan, (class, tf), (proj, fov), full_exhaustive);
                table2.push(row);
                // The speed/error sweep on the first volume's semi-transparent perspective scene.
                if sweep.is_none() && *class == "semi" && proj == "perspective" {
                    pb.set_message(format!("{}: sweep", case.name));
                    sweep = Some(sweep_eps(
                        &m.bench,
                        &subject.r,
                        tf,
                        &subject.base,
                        &m.baseline,
                        &m.reference,
                        plan.quick,
                    ));
                }
                pb.inc(1);
            }
        }
    }
    pb.finish_and_clear();
    let elapsed = t_start.elapsed().as_secs_f64();
    let report = json!({
        "machine": format!("{} threads", rayon::current_num_threads()),
        "size": plan.size,
        "frames": plan.frames,
        "epsilon": plan.eps.to_string().parse::<f64>().unwrap_or(0.0),
        "seconds": elapsed,
        "table1": table1,
        "table2": table2,
        "sweep": sweep,
    });
    write_report(&a.out, &report)?;
    eprintln!(
        "wrote {}/tables.md, paper.json and speed-error.png in {elapsed:.0} s",
        a.out.display()
    );
    Ok(())
}

fn progress(total_steps: u64) -> indicatif::ProgressBar {
    let pb = indicatif::ProgressBar::with_draw_target(
        Some(total_steps),
        indicatif::ProgressDrawTarget::stderr(),
    );
    pb.set_style(
        indicatif::ProgressStyle::with_template("{msg:>28} [{bar:30}] {pos}/{len} {elapsed}")
            .expect("template"),
    );
    pb
}

impl Subject<'_> {
    /// Table 1 on the semi-transparent TF (the harder case for the encoder): the heuristic
    /// encoder, in parallel and in raster order on one thread, against the exhaustive one (every
    /// voxel of a small volume, else a sample, timed with prefix sums and paper-literally), and
    /// how often their codes agree outside empty space. Also says whether every voxel was
    /// encoded exhaustively (Table 2 then renders with those codes too).
    fn table1_row(&self, plan: &Plan) -> Result<(Value, bool)> {
        let (r, eps, voxels) = (&self.r, plan.eps, self.voxels);
        let (_, semi) = self
            .case
            .tfs
            .iter()
            .find(|(c, _)| *c == "semi")
            .expect("a semi TF");
        let (heur, heur_ms) = r.encode_for(semi, &adaptive(&self.base, Encoder::Heuristic, eps));
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
        let sequential = adaptive(&self.base, Encoder::HeuristicSequential, eps);
        let seq_ms = pool.install(|| r.encode_for(semi, &sequential).1);
        let full_exhaustive = voxels <= 300_000;
        let list: Vec<usize> = if full_exhaustive {
            (0..voxels).collect()
        } else {
            sample_voxels(plan.exhaustive_sample, voxels)
        };
        let exhaustive = adaptive(&self.base, Encoder::Exhaustive, eps);
        let (ex, ex_ms) = r.encode_exhaustive_sample(semi, &exhaustive, &list, false);
        // 200 voxels spread over the whole list, not its first 200: those lie in one corner of
        // the volume (raster order), mostly empty space, which the literal encoder finishes
        // fast, so its time would not compare with the others'.
        let few: Vec<usize> = list
            .iter()
            .copied()
            .step_by((list.len() / 200).max(1))
            .take(200)
            .collect();
        let (_, lit_ms) = r.encode_exhaustive_sample(semi, &exhaustive, &few, true);
        let lit_per_voxel = lit_ms / few.len() as f64;
        let empty = r.empty_space_voxels(semi, &adaptive(&self.base, Encoder::Heuristic, eps));
        let capped = |c: u8| c.min(vge_accel::HEURISTIC_START);
        let used: Vec<(usize, u8)> = list
            .iter()
            .zip(&ex)
            .filter(|(i, _)| !empty[**i])
            .map(|(i, e)| (*i, *e))
            .collect();
        let agree = used.iter().filter(|(i, e)| capped(*e) == heur[*i]).count() as f64
            / used.len().max(1) as f64;
        let larger = used.iter().filter(|(i, e)| heur[*i] > capped(*e)).count() as f64
            / used.len().max(1) as f64;
        let row = json!({
            "volume": self.case.name,
            "dims": r.voxel_dims(),
            "voxels": voxels,
            "heuristic_ms": heur_ms,
            "heuristic_sequential_ms": seq_ms,
            "exhaustive_ms": ex_ms * voxels as f64 / list.len() as f64,
            "exhaustive_literal_ms": lit_per_voxel * voxels as f64,
            "exhaustive_extrapolated": !full_exhaustive,
            "exhaustive_sampled_voxels": list.len(),
            "agreement": agree,
            "heuristic_larger": larger,
            "compared_voxels": used.len(),
        });
        Ok((row, full_exhaustive))
    }

    /// The turntable of the timed frames, with a `fov` perspective or parallel.
    fn turntable(&self, frames: usize, fov: Option<f64>) -> Vec<Camera> {
        (0..frames)
            .map(|i| {
                Camera::orbit(
                    self.case.volume.geometry(),
                    &Orbit {
                        azimuth: 30.0 + 360.0 * i as f64 / frames as f64,
                        elevation: 20.0,
                        zoom: 1.4,
                        perspective: fov,
                        ..Orbit::default()
                    },
                )
            })
            .collect()
    }

    /// Table 2 for one TF class and projection: leap+ERT against adaptive sampling with the
    /// heuristic codes (and the exhaustive ones when `exhaustive`), the median time of a
    /// turntable, samples and visits as a share of the voxels, and the image error against
    /// leap+ERT and against the reference.
    fn table2_row(
        &self,
        plan: &Plan,
        (class, tf): (&str, &TransferFunction),
        (proj, fov): (&str, Option<f64>),
        exhaustive: bool,
    ) -> (Value, Measured<'_>) {
        let (r, base, size) = (&self.r, &self.base, plan.size);
        let bench = Bench {
            r,
            cams: self.turntable(plan.frames, fov),
            size,
        };
        let reference = {
            let s = Settings {
                reference: true,
                ..base.clone()
            };
            r.render(&r.prepare(tf, &s), &bench.cams[0], size, size, &s)
                .image
        };
        let baseline = bench.run(&r.prepare(tf, base), base);
        let s_h = adaptive(base, Encoder::Heuristic, plan.eps);
        let t0 = std::time::Instant::now();
        let p_h = r.prepare(tf, &s_h);
        let prep_h_ms = t0.elapsed().as_secs_f64() * 1e3;
        let adapt = bench.run(&p_h, &s_h);
        let exh = exhaustive.then(|| {
            let s_e = adaptive(base, Encoder::Exhaustive, plan.eps);
            let codes = r.encode_for(tf, &s_e).0;
            bench.run(&r.prepare_with(tf, &s_e, Some(codes)), &s_e)
        });
        let voxels = self.voxels as f64;
        let row = json!({
            "volume": self.case.name,
            "tf": class,
            "projection": proj,
            "baseline_ms": baseline.ms,
            "adaptive_ms": adapt.ms,
            "speedup": baseline.ms / adapt.ms,
            "baseline_samples_pct": 100.0 * baseline.samples / voxels,
            "adaptive_samples_pct": 100.0 * adapt.samples / voxels,
            "baseline_visits_pct": 100.0 * baseline.visits / voxels,
            "adaptive_visits_pct": 100.0 * adapt.visits / voxels,
            "erel_adaptive_vs_baseline": erel(&adapt.image, &baseline.image),
            "erel_adaptive_vs_reference": erel(&adapt.image, &reference),
            "erel_baseline_vs_reference": erel(&baseline.image, &reference),
            "exhaustive_ms": exh.as_ref().map(|e| e.ms),
            "speedup_exhaustive": exh.as_ref().map(|e| baseline.ms / e.ms),
            "erel_exhaustive_vs_baseline": exh.as_ref().map(|e| erel(&e.image, &baseline.image)),
            "erel_exhaustive_vs_reference": exh.as_ref().map(|e| erel(&e.image, &reference)),
            "adaptive_prepare_ms": prep_h_ms,
        });
        let measured = Measured {
            bench,
            baseline,
            reference,
        };
        (row, measured)
    }
}

/// Speed against error: adaptive over ε, the uniform step with the same sample count, and
/// pre-integration over the same steps (adaptive codes) and over the uniform steps.
fn sweep_eps(
    bench: &Bench,
    r: &Renderer,
    tf: &TransferFunction,
    base: &Settings,
    baseline: &Run,
    reference: &Image,
    quick: bool,
) -> Value {
    let eps_list: &[f32] = if quick {
        &[0.0, 0.02, 0.1]
    } else {
        &[0.0, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2]
    };
    let point = |run: &Run| json!({"ms": run.ms, "samples": run.samples, "erel_ref": erel(&run.image, reference), "erel_base": erel(&run.image, &baseline.image)});
    let mut out = serde_json::Map::new();
    let (mut adaptive, mut uniform, mut pre_a, mut pre_u) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for &e in eps_list {
        let s = Settings {
            accel: Accel::Adaptive,
            epsilon: e,
            ..base.clone()
        };
        let prep = r.prepare(tf, &s);
        let run = bench.run(&prep, &s);
        // The uniform step with about the same samples: scale the step by the sample ratio, then
        // correct once by the measured ratio.
        let mut step = base.step * (baseline.samples / run.samples.max(1.0)).max(1.0);
        let mut u = bench.run(
            &r.prepare(
                tf,
                &Settings {
                    step,
                    ..base.clone()
                },
            ),
            &Settings {
                step,
                ..base.clone()
            },
        );
        if e > 0.0 {
            step *= (u.samples / run.samples.max(1.0)).max(0.25);
            let su = Settings {
                step,
                ..base.clone()
            };
            u = bench.run(&r.prepare(tf, &su), &su);
        }
        let sp = Settings {
            integrator: Integrator::PreIntegrated,
            ..s.clone()
        };
        let pa = bench.run(&r.prepare_with(tf, &sp, prep.codes.clone()), &sp);
        let su = Settings {
            step,
            integrator: Integrator::PreIntegrated,
            ..base.clone()
        };
        let pu = bench.run(&r.prepare(tf, &su), &su);
        let mut p = point(&run);
        p["epsilon"] = json!(e.to_string().parse::<f64>().unwrap_or(0.0));
        adaptive.push(p);
        let mut q = point(&u);
        q["step"] = json!(step / base.step);
        uniform.push(q);
        let mut q = point(&pa);
        q["epsilon"] = json!(e.to_string().parse::<f64>().unwrap_or(0.0));
        pre_a.push(q);
        let mut q = point(&pu);
        q["step"] = json!(step / base.step);
        pre_u.push(q);
    }
    // The other direction: refinement below one step, against the uniform step (finer) with
    // about the same samples.
    let tolerances: &[f32] = if quick {
        &[0.02, vge_render::DEFAULT_REFINE_TOLERANCE]
    } else {
        &[
            0.04,
            0.02,
            0.01,
            vge_render::DEFAULT_REFINE_TOLERANCE,
            0.002,
        ]
    };
    let (mut refined, mut finer) = (Vec::new(), Vec::new());
    for &tol in tolerances {
        let s = Settings {
            integrator: Integrator::Refined,
            refine_tolerance: tol,
            ..base.clone()
        };
        let run = bench.run(&r.prepare(tf, &s), &s);
        let floor = base.step * vge_render::MIN_STEP_VOXELS;
        let uniform = |step: f64| {
            let su = Settings {
                step,
                ..base.clone()
            };
            bench.run(&r.prepare(tf, &su), &su)
        };
        let mut step =
            (base.step * baseline.samples / run.samples.max(1.0)).clamp(floor, base.step);
        let mut u = uniform(step);
        step = (step * u.samples / run.samples.max(1.0)).clamp(floor, base.step);
        u = uniform(step);
        let mut p = point(&run);
        p["tolerance"] = json!(tol.to_string().parse::<f64>().unwrap_or(0.0));
        refined.push(p);
        let mut q = point(&u);
        q["step"] = json!(step / base.step);
        finer.push(q);
    }
    out.insert("refined".into(), json!(refined));
    out.insert("uniform_equal_cost_refined".into(), json!(finer));
    out.insert("baseline".into(), point(baseline));
    out.insert("adaptive".into(), json!(adaptive));
    out.insert("uniform_equal_cost".into(), json!(uniform));
    out.insert("preintegrated_adaptive".into(), json!(pre_a));
    out.insert("preintegrated_uniform".into(), json!(pre_u));
    Value::Object(out)
}
