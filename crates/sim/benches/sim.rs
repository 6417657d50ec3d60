//! Simulation speed: one 256x256 parallel frame of the engine (the paper's volume), semi and
//! opaque TFs, leap+ERT, default pipeline, the camera of `vge sim --size 256 --projection parallel`. Reports time per frame; cycles per second = cycles / time (the
//! cycle count is printed once).

use std::path::PathBuf;

use criterion::{Criterion, criterion_group, criterion_main};
use vge_io::LoadOptions;
use vge_render::{Camera, Orbit, Renderer, Settings};
use vge_sim::{Config, simulate};
use vge_transfer::{VolumeStats, preset};

fn bench(c: &mut Criterion) {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/engine/engine.nhdr");
    let o = LoadOptions {
        progress: false,
        ..LoadOptions::default()
    };
    let vol = vge_io::load(&p, &o).unwrap().volume;
    let stats = VolumeStats::of(&vol);
    let r = Renderer::new(&vol);
    let s = Settings {
        integrator: vge_render::Integrator::Rectangle,
        ..Settings::default()
    };
    // `vge sim --size 256 --projection parallel`'s camera.
    let orbit = Orbit {
        elevation: 15.0,
        zoom: 1.5,
        perspective: None,
        ..Orbit::default()
    };
    let cam = Camera::orbit(vol.geometry(), &orbit);
    let mut g = c.benchmark_group("sim");
    g.sample_size(20);
    for tf in ["semi", "opaque"] {
        let prep = r.prepare(&preset(tf, &stats).unwrap(), &s);
        let trace = r.trace(&prep, &cam, 256, 256, &s);
        let cfg = Config::default();
        let rep = simulate(&trace, &cfg);
        eprintln!(
            "{tf}: {} cycles, {} issued per frame",
            rep.cycles, rep.issued
        );
        g.bench_function(format!("engine_256_parallel_{tf}"), |b| {
            b.iter(|| simulate(&trace, &cfg))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
