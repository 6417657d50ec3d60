//! The paper's adaptive sampling: at ε = 0 it is leap+ERT exactly, it converges as ε shrinks, and
//! the heuristic encoder's codes are compared with the exhaustive ones on real data.

mod common;

use vge_render::{Accel, Camera, Encoder, Integrator, Orbit, Renderer, Settings, compare};
use vge_transfer::{VolumeStats, preset};

/// The paper's settings: leap+ERT, the rectangle rule (adaptive sampling at ε = 0 is it bit for
/// bit).
fn rect() -> Settings {
    Settings {
        integrator: Integrator::Rectangle,
        ..Settings::default()
    }
}

#[test]
fn at_epsilon_zero_adaptive_is_leap_ert_bit_for_bit() {
    let vol = common::engine();
    let stats = VolumeStats::of(&vol);
    let r = Renderer::new(&vol);
    for p in ["semi", "opaque", "transparent"] {
        let tf = preset(p, &stats).unwrap();
        for orbit in [
            Orbit {
                azimuth: 20.0,
                elevation: 15.0,
                ..Orbit::default()
            },
            Orbit {
                azimuth: 250.0,
                elevation: -40.0,
                perspective: None,
                ..Orbit::default()
            },
        ] {
            let cam = Camera::orbit(vol.geometry(), &orbit);
            let base = rect();
            let ad = Settings {
                accel: Accel::Adaptive,
                epsilon: 0.0,
                ..rect()
            };
            let a = r.render(&r.prepare(&tf, &base), &cam, 48, 40, &base);
            let b = r.render(&r.prepare(&tf, &ad), &cam, 48, 40, &ad);
            assert!(
                a.image.bits() == b.image.bits(),
                "{p}: ε = 0 changed the image"
            );
        }
    }
}

#[test]
fn adaptive_converges_to_leap_ert_as_epsilon_shrinks() {
    let vol = common::engine();
    let stats = VolumeStats::of(&vol);
    let tf = preset("semi", &stats).unwrap();
    let r = Renderer::new(&vol);
    let cam = Camera::orbit(
        vol.geometry(),
        &Orbit {
            azimuth: 35.0,
            elevation: 20.0,
            zoom: 1.4,
            ..Orbit::default()
        },
    );
    let base = rect();
    let leap = r.render(&r.prepare(&tf, &base), &cam, 64, 64, &base);
    let mut last = (f64::INFINITY, u64::MAX);
    for eps in [0.2f32, 0.05, 0.01, 0.002] {
        let s = Settings {
            accel: Accel::Adaptive,
            epsilon: eps,
            ..rect()
        };
        let f = r.render(&r.prepare(&tf, &s), &cam, 64, 64, &s);
        let e = compare(&f.image, &leap.image, [0.0; 3]).unwrap().e_rel;
        assert!(
            e <= last.0 + 1e-9,
            "ε {eps}: E_rel {e} grew from {}",
            last.0
        );
        assert!(f.stats.counts.samples <= leap.stats.counts.samples + 64 * 64);
        last = (e, f.stats.counts.samples);
    }
    assert!(
        last.0 < 1.0,
        "at ε 0.002 the image is within 1 % of leap+ERT: {}",
        last.0
    );
}

#[test]
fn heuristic_and_exhaustive_codes_on_real_data() {
    let Some(root) = common::datasets() else {
        return;
    };
    let vol = vge_io::load(&root.join("volvis-marschnerlobb"), &common::opts())
        .unwrap()
        .volume;
    let stats = VolumeStats::of(&vol);
    let tf = preset("semi", &stats).unwrap();
    let r = Renderer::new(&vol);
    let s = Settings {
        accel: Accel::Adaptive,
        epsilon: 0.01,
        ..rect()
    };
    let (heur, _) = r.encode_for(
        &tf,
        &Settings {
            encoder: Encoder::Heuristic,
            ..s.clone()
        },
    );
    let n = heur.len();
    let all: Vec<usize> = (0..n).collect();
    let (ex, _) = r.encode_exhaustive_sample(&tf, &s, &all, false);
    let empty = r.empty_space_voxels(&tf, &s);
    let used: Vec<usize> = (0..n).filter(|&i| !empty[i]).collect();
    let capped = |c: u8| c.min(vge_accel::HEURISTIC_START);
    let agree =
        used.iter().filter(|&&i| capped(ex[i]) == heur[i]).count() as f64 / used.len() as f64;
    let larger =
        used.iter().filter(|&&i| heur[i] > capped(ex[i])).count() as f64 / used.len() as f64;
    let by: Vec<u8> = used
        .iter()
        .filter(|&&i| heur[i] > capped(ex[i]))
        .map(|&i| heur[i] - capped(ex[i]))
        .collect();
    let worst = by.iter().copied().max().unwrap_or(0);
    eprintln!(
        "marschnerlobb: {} voxels compared, {:.1} % equal, heuristic larger on {:.1} % (by up to {worst})",
        used.len(),
        agree * 100.0,
        larger * 100.0
    );
    assert!(used.len() > 10_000);
    // Measured 2026-12-12: 92 % equal, 7 % larger; the bounds leave room for float differences.
    assert!(agree >= 0.85, "{agree}");
    assert!(larger <= 0.12, "{larger}");
}
