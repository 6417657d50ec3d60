//! The packet walk is the scalar walk, 16 (AVX-512) or 8 (AVX2) rays at a time: on every shared
//! dataset and preset, leaping on and off, termination on and off, shaded and not, perspective
//! and parallel, the rectangle rule and refinement below one step, each packet path this CPU has
//! renders the scalar image bit for bit, counts included.

mod common;

use vge_render::{Accel, Integrator, Mode, Renderer, Settings, Simd};
use vge_transfer::{PRESETS, VolumeStats, preset};

/// The packet paths this CPU has; each one it lacks is named on stderr, so that a run (under
/// CI too) says which paths it did not check.
fn packet_paths() -> Vec<Simd> {
    common::packet_paths()
}

#[test]
fn packets_equal_the_scalar_walk_bit_for_bit() {
    let paths = packet_paths();
    if paths.is_empty() {
        eprintln!("skipping: no packet path to check on this CPU");
        return;
    }
    let mut vols = vec![("engine".to_string(), common::engine())];
    vols.extend(common::shared_volumes());
    let mut checked = 0;
    for (name, vol) in vols {
        let stats = VolumeStats::of(&vol);
        let r = Renderer::new(&vol);
        let cams = common::two_views(vol.geometry());
        let (lo, hi) = vol.range();
        // Each preset, and with leap+ERT also with gradient opacity (edges over a tenth of the
        // value range per world unit fully opaque, flat regions clear).
        let tfs = PRESETS.iter().flat_map(|&p| {
            let tf = preset(p, &stats).unwrap();
            let mut g = tf.clone();
            g.gradient_opacity = Some(vec![[0.0, 0.0], [(hi - lo) / 10.0, 1.0]]);
            [(p, tf, false), (p, g, true)]
        });
        for (p, tf, gradient) in tfs {
            let accels = if gradient {
                &[Accel::LeapErt][..]
            } else {
                &[Accel::None, Accel::Leap, Accel::LeapErt][..]
            };
            // What a TF prepares depends on the acceleration and the integrator (refinement
            // reads the cells' potential), not on the shading: one preparation per pair.
            let runs: Vec<_> = accels
                .iter()
                .flat_map(|&a| [Integrator::Rectangle, Integrator::Refined].map(|i| (a, i)))
                .collect();
            let preps: Vec<_> = runs
                .iter()
                .map(|&(accel, integrator)| {
                    let s = Settings {
                        accel,
                        integrator,
                        ..Settings::default()
                    };
                    ((accel, integrator), r.prepare(&tf, &s))
                })
                .collect();
            for &(accel, integrator) in &runs {
                for shaded in [true, false] {
                    let scalar = Settings {
                        accel,
                        integrator,
                        simd: Simd::Scalar,
                        shading: if shaded {
                            Settings::default().shading
                        } else {
                            None
                        },
                        jitter: (!shaded).then_some(7),
                        ..Settings::default()
                    };
                    let prep = &preps
                        .iter()
                        .find(|(k, _)| *k == (accel, integrator))
                        .expect("prepared")
                        .1;
                    assert!(r.is_prepared_for(prep, &tf, &scalar));
                    for cam in &cams {
                        let a = r.render(prep, cam, 37, 29, &scalar);
                        assert_eq!(a.stats.packets.rays, 0);
                        for &simd in &paths {
                            let packets = Settings {
                                simd,
                                ..scalar.clone()
                            };
                            let b = r.render(prep, cam, 37, 29, &packets);
                            let what = format!(
                                "{name}, {p}, gradient opacity {gradient}, {accel:?}, \
                                 {integrator:?}, shaded {shaded}, {simd:?}"
                            );
                            assert!(
                                a.image.bits() == b.image.bits(),
                                "{what}: the packet image differs"
                            );
                            assert_eq!(a.stats.counts, b.stats.counts, "{what}: counts differ");
                            assert_eq!(b.stats.packets.rays, 37 * 29, "{what}: packets not taken");
                        }
                        checked += 1;
                    }
                }
            }
        }
    }
    assert!(checked >= 2 * 2 * 3 * 2 * PRESETS.len());
}

/// The projections through packets: the same pixels and counts as the scalar walk, on every
/// dataset and preset, both views (with jitter on the second pass).
#[test]
fn projection_packets_equal_the_scalar_walk_bit_for_bit() {
    let paths = packet_paths();
    if paths.is_empty() {
        eprintln!("skipping: no packet path to check on this CPU");
        return;
    }
    let mut vols = vec![("engine".to_string(), common::engine())];
    vols.extend(common::shared_volumes());
    let mut checked = 0;
    for (name, vol) in vols {
        let stats = VolumeStats::of(&vol);
        let r = Renderer::new(&vol);
        let cams = common::two_views(vol.geometry());
        for p in PRESETS {
            let tf = preset(p, &stats).unwrap();
            for mode in [Mode::Mip, Mode::Minip, Mode::Average] {
                for jitter in [None, Some(5)] {
                    let scalar = Settings {
                        mode,
                        jitter,
                        simd: Simd::Scalar,
                        ..Settings::default()
                    };
                    let prep = &r.prepare(&tf, &scalar);
                    for cam in &cams {
                        let a = r.render(prep, cam, 37, 29, &scalar);
                        for &simd in &paths {
                            let packets = Settings {
                                simd,
                                ..scalar.clone()
                            };
                            let b = r.render(prep, cam, 37, 29, &packets);
                            let what = format!("{name}, {p}, {mode:?}, {jitter:?}, {simd:?}");
                            assert!(
                                a.image.bits() == b.image.bits(),
                                "{what}: the packet image differs"
                            );
                            assert_eq!(a.stats.counts, b.stats.counts, "{what}: counts differ");
                            assert_eq!(b.stats.packets.rays, 37 * 29, "{what}: packets not taken");
                        }
                        checked += 1;
                    }
                }
            }
        }
    }
    assert!(checked >= 3 * 2 * 2 * PRESETS.len());
}

/// A table whose domain claims more bins than it holds (the fields are public) is refused by the
/// packet walk, which gathers up to the domain's last bin, instead of being read past its end.
#[test]
fn a_table_smaller_than_its_domain_is_refused_not_read_past() {
    let paths = packet_paths();
    let vol = common::engine();
    let r = Renderer::new(&vol);
    let tf = preset("semi", &VolumeStats::of(&vol)).unwrap();
    let cam = common::two_views(vol.geometry())[0];
    for simd in paths {
        let s = Settings {
            simd,
            ..Settings::default()
        };
        let mut p = r.prepare(&tf, &s);
        p.lut.domain.bins += 1000;
        let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            r.render(&p, &cam, 16, 16, &s)
        }));
        let Err(e) = run else {
            panic!("{simd}: a table too small for its domain must be refused");
        };
        let msg = e
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| e.downcast_ref::<&str>().copied())
            .unwrap_or_default();
        assert!(msg.contains("for a domain of"), "{simd}: {msg}");
    }
}
