//! The simulator runs on the renderer's own walk: on the embedded engine, in every accelerated
//! mode, it composites the renderer's image bit for bit and counts the renderer's samples.

use std::path::PathBuf;

use vge_io::LoadOptions;
use vge_render::{Accel, Camera, Integrator, Orbit, Renderer, Settings};
use vge_sim::{Config, Refill, Sort, simulate};
use vge_transfer::{VolumeStats, preset};

fn engine() -> vge_volume::Volume {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/engine/engine.nhdr");
    let o = LoadOptions {
        progress: false,
        ..LoadOptions::default()
    };
    vge_io::load(&p, &o).unwrap().volume
}

#[test]
fn the_simulator_composites_the_renderers_image_and_counts_its_samples() {
    let vol = engine();
    let stats = VolumeStats::of(&vol);
    let r = Renderer::new(&vol);
    let configs = [
        Config::default(),
        Config {
            queue: 16,
            refill: Refill::Watermark,
            watermark: 8,
            sort: Sort::Fifo,
            mem_miss: 30,
            ..Config::default()
        },
    ];
    for p in ["semi", "opaque", "transparent"] {
        let tf = preset(p, &stats).unwrap();
        for (accel, integrator) in [
            (Accel::LeapErt, Integrator::Rectangle),
            (Accel::Adaptive, Integrator::Rectangle),
            (Accel::Leap, Integrator::Rectangle),
            (Accel::LeapErt, Integrator::PreIntegrated),
        ] {
            for perspective in [Some(40.0), None] {
                let orbit = Orbit {
                    azimuth: 30.0,
                    elevation: 20.0,
                    perspective,
                    ..Orbit::default()
                };
                let cam = Camera::orbit(vol.geometry(), &orbit);
                let s = Settings {
                    accel,
                    integrator,
                    ..Settings::default()
                };
                let prep = r.prepare(&tf, &s);
                // 60 x 44: the last column and row of bundles are partial.
                let trace = r.trace(&prep, &cam, 60, 44, &s);
                let plain = r.render(&prep, &cam, 60, 44, &s);
                let what = format!("{p} {accel:?} {integrator:?} {perspective:?}");
                assert!(
                    trace.frame.image.bits() == plain.image.bits(),
                    "{what}: tracing changed the image"
                );
                let c = plain.stats.counts;
                assert!(c.samples > 0, "{what}");
                for cfg in &configs {
                    let rep = simulate(&trace, cfg);
                    assert_eq!(rep.mismatches, 0, "{what}");
                    assert!(
                        rep.image.bits() == plain.image.bits(),
                        "{what}: the simulator's image differs"
                    );
                    assert_eq!(
                        (rep.visits, rep.samples, rep.terminated),
                        (c.visits, c.samples, c.terminated),
                        "{what}"
                    );
                    assert_eq!(rep.issued, rep.visits + rep.squashed, "{what}");
                    assert!(rep.efficiency > 0.0 && rep.efficiency <= 1.0, "{what}");
                    if accel == Accel::Leap {
                        assert_eq!(rep.squashed, 0, "{what}: no termination, nothing squashed");
                    }
                }
            }
        }
    }
}
