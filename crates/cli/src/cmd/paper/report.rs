//! The report of `vge bench paper`: paper.json, the tables in Markdown (tables.md) and the
//! speed/error plot (speed-error.png).

use std::path::Path;

use anyhow::Result;
use serde_json::Value;

use crate::plot::{Plot, Series};

/// paper.json, tables.md and (with a sweep) speed-error.png in `out`.
pub(super) fn write_report(out: &Path, report: &Value) -> Result<()> {
    std::fs::write(
        out.join("paper.json"),
        serde_json::to_string_pretty(report)?,
    )?;
    std::fs::write(out.join("tables.md"), tables_md(report))?;
    if let Some(sw) = &report["sweep"].as_object() {
        plot(sw, &out.join("speed-error.png"))?;
    }
    Ok(())
}

/// Speed-up over leap+ERT against E_rel, one line per method of the ε sweep.
fn plot(sw: &serde_json::Map<String, Value>, path: &Path) -> Result<()> {
    let base_ms = sw["baseline"]["ms"].as_f64().unwrap_or(1.0);
    let series = |key: &str, name: &str, color: [f32; 3]| Series {
        name: name.into(),
        color,
        points: sw[key]
            .as_array()
            .map(|v| {
                v.iter()
                    .map(|p| {
                        (
                            p["erel_ref"].as_f64().unwrap_or(0.0),
                            base_ms / p["ms"].as_f64().unwrap_or(1.0),
                        )
                    })
                    .collect()
            })
            .unwrap_or_default(),
    };
    let p = Plot {
        title: "SPEED-UP OVER LEAP+ERT AGAINST IMAGE ERROR (EPSILON SWEEP)".into(),
        x_label: "E_REL AGAINST THE REFERENCE (%)".into(),
        y_label: "SPEED-UP".into(),
        series: vec![
            series("adaptive", "ADAPTIVE (TRAPEZOID)", [0.85, 0.2, 0.1]),
            series(
                "uniform_equal_cost",
                "UNIFORM, EQUAL SAMPLES",
                [0.1, 0.35, 0.85],
            ),
            series(
                "preintegrated_adaptive",
                "PRE-INTEGRATED, ADAPTIVE",
                [0.2, 0.65, 0.2],
            ),
            series(
                "preintegrated_uniform",
                "PRE-INTEGRATED, UNIFORM",
                [0.6, 0.3, 0.7],
            ),
            series("refined", "REFINED BELOW ONE STEP", [0.9, 0.6, 0.0]),
            series(
                "uniform_equal_cost_refined",
                "UNIFORM FINER, EQUAL SAMPLES",
                [0.3, 0.75, 0.9],
            ),
        ],
        ..Plot::default()
    };
    p.draw(900, 600).write_png(path)?;
    Ok(())
}

/// The three tables of docs/paper/tables.md.
fn tables_md(r: &Value) -> String {
    let mut s = String::new();
    s += &format!(
        "Measured by `vge bench paper` ({} frames of {}x{} per timing, median; ε = {}; {}; {:.0} s in all).\n\n",
        r["frames"],
        r["size"],
        r["size"],
        r["epsilon"],
        r["machine"].as_str().unwrap_or(""),
        r["seconds"].as_f64().unwrap_or(0.0)
    );
    s += "### Table 1: encoding time (semi-transparent TF)\n\n";
    s += "| volume | voxels | heuristic, 2 threads (ms) | heuristic, raster order, 1 thread (ms) | exhaustive, prefix sums (ms) | exhaustive, paper-literal (ms) | codes equal (outside empty space) | heuristic larger |\n|---|---|---|---|---|---|---|---|\n";
    for t in r["table1"].as_array().into_iter().flatten() {
        let ext = if t["exhaustive_extrapolated"].as_bool() == Some(true) {
            format!(
                " (extrapolated from {} voxels)",
                t["exhaustive_sampled_voxels"]
            )
        } else {
            String::new()
        };
        s += &format!(
            "| {} | {} | {} | {} | {}{ext} | {} (extrapolated from 200 voxels spread over the volume) | {} % | {} % |\n",
            t["volume"].as_str().unwrap_or(""),
            t["voxels"],
            fmt(t["heuristic_ms"].as_f64().unwrap_or(f64::NAN), 0),
            fmt(t["heuristic_sequential_ms"].as_f64().unwrap_or(f64::NAN), 0),
            fmt(t["exhaustive_ms"].as_f64().unwrap_or(f64::NAN), 0),
            fmt(t["exhaustive_literal_ms"].as_f64().unwrap_or(f64::NAN), 0),
            fmt(100.0 * t["agreement"].as_f64().unwrap_or(f64::NAN), 1),
            fmt(
                100.0 * t["heuristic_larger"].as_f64().unwrap_or(f64::NAN),
                1
            ),
        );
    }
    s += "\n### Table 2: adaptive sampling (heuristic codes) against leap+ERT\n\n";
    s += "| volume | TF | projection | leap+ERT (ms) | adaptive (ms) | speed-up | E_rel vs leap+ERT | E_rel vs reference (leap+ERT's own) | samples, % of voxels (leap+ERT / adaptive) | exhaustive codes: speed-up, E_rel vs leap+ERT, vs reference |\n|---|---|---|---|---|---|---|---|---|---|\n";
    for t in r["table2"].as_array().into_iter().flatten() {
        let f = |k: &str, d: usize| fmt(t[k].as_f64().unwrap_or(f64::NAN), d);
        let ex = if t["exhaustive_ms"].is_null() {
            "not encoded (too large; see Table 1)".to_string()
        } else {
            format!(
                "{}x, {} %, {} %",
                f("speedup_exhaustive", 2),
                f("erel_exhaustive_vs_baseline", 2),
                f("erel_exhaustive_vs_reference", 2)
            )
        };
        s += &format!(
            "| {} | {} | {} | {} | {} | {}x | {} % | {} % ({} %) | {} / {} | {ex} |\n",
            t["volume"].as_str().unwrap_or(""),
            t["tf"].as_str().unwrap_or(""),
            t["projection"].as_str().unwrap_or(""),
            f("baseline_ms", 1),
            f("adaptive_ms", 1),
            f("speedup", 2),
            f("erel_adaptive_vs_baseline", 2),
            f("erel_adaptive_vs_reference", 2),
            f("erel_baseline_vs_reference", 2),
            f("baseline_samples_pct", 1),
            f("adaptive_samples_pct", 1),
        );
    }
    if let Some(sw) = r["sweep"].as_object() {
        s += "\n### The ε sweep (first volume, semi-transparent TF, 40° perspective): speed-up over leap+ERT and E_rel against the reference\n\n";
        s += "| ε / step | adaptive | uniform, equal samples | pre-integrated, adaptive steps | pre-integrated, uniform steps |\n|---|---|---|---|---|\n";
        let base_ms = sw["baseline"]["ms"].as_f64().unwrap_or(1.0);
        let n = sw["adaptive"].as_array().map_or(0, |v| v.len());
        let cell = |k: &str, i: usize| {
            let p = &sw[k][i];
            format!(
                "{}x, {} %",
                fmt(base_ms / p["ms"].as_f64().unwrap_or(f64::NAN), 2),
                fmt(p["erel_ref"].as_f64().unwrap_or(f64::NAN), 2)
            )
        };
        for i in 0..n {
            s += &format!(
                "| ε {} / step {} | {} | {} | {} | {} |\n",
                sw["adaptive"][i]["epsilon"],
                fmt(
                    sw["uniform_equal_cost"][i]["step"]
                        .as_f64()
                        .unwrap_or(f64::NAN),
                    2
                ),
                cell("adaptive", i),
                cell("uniform_equal_cost", i),
                cell("preintegrated_adaptive", i),
                cell("preintegrated_uniform", i),
            );
        }
        s += "\n### Refinement below one step (`--integrator refined`) against the uniform step with the same samples: speed-up over leap+ERT and E_rel against the reference\n\n";
        s += "| tolerance / step | refined | uniform, equal samples |\n|---|---|---|\n";
        let n = sw["refined"].as_array().map_or(0, |v| v.len());
        for i in 0..n {
            s += &format!(
                "| {} / step {} | {} | {} |\n",
                sw["refined"][i]["tolerance"],
                fmt(
                    sw["uniform_equal_cost_refined"][i]["step"]
                        .as_f64()
                        .unwrap_or(f64::NAN),
                    2
                ),
                cell("refined", i),
                cell("uniform_equal_cost_refined", i),
            );
        }
    }
    s
}

/// `v` to `d` decimals, or n/a.
fn fmt(v: f64, d: usize) -> String {
    if v.is_finite() {
        format!("{v:.d$}")
    } else {
        "n/a".into()
    }
}
