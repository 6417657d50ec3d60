//! Space leaping never changes a single pixel: on every shared dataset and every preset, in
//! composite and iso modes, perspective and parallel, the leaping render equals the plain one
//! bit for bit. And the rendering is deterministic whatever the thread count.

mod common;

use vge_render::{Accel, Camera, Integrator, Mode, Orbit, Renderer, Settings};
use vge_transfer::{PRESETS, VolumeStats, preset};

/// The first pixel where two images differ in any bit.
fn first_difference(a: &[[f32; 3]], b: &[[f32; 3]]) -> Option<(usize, [f32; 3], [f32; 3])> {
    a.iter()
        .zip(b)
        .enumerate()
        .find(|(_, (p, q))| p.map(f32::to_bits) != q.map(f32::to_bits))
        .map(|(i, (p, q))| (i, *p, *q))
}

#[test]
fn leaping_is_lossless_on_every_dataset_and_preset() {
    for (name, vol) in common::shared_volumes() {
        let stats = VolumeStats::of(&vol);
        let r = Renderer::new(&vol);
        let cams = common::two_views(vol.geometry());
        let mid = 0.5 * (vol.range().0 + vol.range().1);
        let mut checked = 0;
        for p in PRESETS {
            let tf = preset(p, &stats).unwrap();
            let modes = [
                (Mode::Composite, Integrator::Rectangle),
                (Mode::Composite, Integrator::PreIntegrated),
                (Mode::Composite, Integrator::Refined),
                (Mode::Iso(mid), Integrator::Rectangle),
            ];
            for (mode, integrator) in modes {
                let plain = Settings {
                    mode,
                    integrator,
                    accel: Accel::None,
                    ..Settings::default()
                };
                let leap = Settings {
                    accel: Accel::Leap,
                    ..plain.clone()
                };
                let (pp, pl) = (r.prepare(&tf, &plain), r.prepare(&tf, &leap));
                for cam in &cams {
                    let a = r.render(&pp, cam, 40, 32, &plain);
                    let b = r.render(&pl, cam, 40, 32, &leap);
                    let diff = first_difference(&a.image.rgb, &b.image.rgb);
                    assert!(
                        diff.is_none(),
                        "{name}, {p}, {mode:?} {integrator:?}: leaping changed pixel {diff:?}"
                    );
                    assert!(b.stats.counts.samples <= a.stats.counts.samples);
                    checked += 1;
                }
            }
        }
        assert_eq!(checked, PRESETS.len() * 8);
    }
}

#[test]
fn leaping_skips_most_of_the_engine() {
    let vol = common::engine();
    let stats = VolumeStats::of(&vol);
    let tf = preset("opaque", &stats).unwrap();
    let r = Renderer::new(&vol);
    let cam = Camera::orbit(vol.geometry(), &Orbit::default());
    let plain = Settings {
        accel: Accel::None,
        ..Settings::default()
    };
    let fast = Settings::default();
    let a = r.render(&r.prepare(&tf, &plain), &cam, 64, 64, &plain);
    let b = r.render(&r.prepare(&tf, &fast), &cam, 64, 64, &fast);
    assert!(
        b.stats.counts.samples * 5 < a.stats.counts.samples,
        "{:?} vs {:?}",
        b.stats.counts,
        a.stats.counts
    );
}

#[test]
fn identical_bytes_with_1_2_and_8_threads() {
    let vol = common::engine();
    let stats = VolumeStats::of(&vol);
    let tf = preset("semi", &stats).unwrap();
    let r = Renderer::new(&vol);
    let cam = Camera::orbit(
        vol.geometry(),
        &Orbit {
            azimuth: 40.0,
            elevation: 25.0,
            ..Orbit::default()
        },
    );
    for s in [
        Settings::default(),
        Settings {
            jitter: Some(7),
            ..Settings::default()
        },
        Settings {
            reference: true,
            ..Settings::default()
        },
        Settings {
            integrator: Integrator::Refined,
            ..Settings::default()
        },
    ] {
        let prep = r.prepare(&tf, &s);
        let images: Vec<Vec<u32>> = [1, 2, 8]
            .iter()
            .map(|&n| {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build()
                    .unwrap();
                pool.install(|| r.render(&prep, &cam, 50, 37, &s).image.bits())
            })
            .collect();
        assert!(images[0] == images[1], "1 and 2 threads differ");
        assert!(images[0] == images[2], "1 and 8 threads differ");
    }
}

/// The maps of one step serve another (the viewer's previews at twice the step): restepped,
/// they render what maps prepared for that step render, bit for bit; and a TF whose visible
/// bins change with the step is refused.
#[test]
fn restepped_maps_render_as_maps_prepared_for_the_step() {
    let vol = common::engine();
    let stats = VolumeStats::of(&vol);
    let r = Renderer::new(&vol);
    let cam = Camera::orbit(vol.geometry(), &Orbit::default());
    for name in ["semi", "opaque"] {
        let tf = preset(name, &stats).unwrap();
        for mode in [Mode::Composite, Mode::Iso(150.0)] {
            let base = Settings {
                mode,
                ..Settings::default()
            };
            let p = r.prepare(&tf, &base);
            let twice = Settings {
                step: 2.0 * base.step,
                integrator: Integrator::Rectangle,
                ..base.clone()
            };
            let q = r.restep(&p, &tf, &twice).expect("the same visible bins");
            assert!(r.is_prepared_for(&q, &tf, &twice));
            let fresh = r.prepare(&tf, &twice);
            let (a, b) = (
                r.render(&q, &cam, 48, 40, &twice).image,
                r.render(&fresh, &cam, 48, 40, &twice).image,
            );
            assert_eq!(a.bits(), b.bits(), "{name} {mode:?}");
        }
    }
    // Adaptive steps' codes depend on the step: never restepped.
    let tf = preset("semi", &stats).unwrap();
    let adaptive = Settings {
        accel: Accel::Adaptive,
        ..Settings::default()
    };
    let p = r.prepare(&tf, &adaptive);
    let twice = Settings {
        step: 2.0 * adaptive.step,
        ..adaptive.clone()
    };
    assert!(r.restep(&p, &tf, &twice).is_none());
}
