//! A volume cut into bricks, each rendered on its own with its ghost layers and the parts
//! composited in visibility order, makes the whole volume's picture: for 1 to 4 bricks (k-d
//! trees of 2s and 3s), every blend mode, both integrators, both projections, a crop box and
//! an eye inside the volume. This is the distributed render without the processes.

mod common;

use vge_render::{
    Accel, Brick, Camera, Integrator, KdTree, MemoryLayout, Mode, Orbit, Part, Renderer, Settings,
    compare, empty_part, footprint, ghost_layers, merge,
};
use vge_transfer::{TransferFunction, VolumeStats, preset};
use vge_volume::Volume;

/// A volume cut into the bricks of a k-d tree, each brick's renderer built once.
struct Bricked {
    tree: KdTree,
    bricks: Vec<Renderer>,
    whole: Renderer,
    ghost: [usize; 3],
}

impl Bricked {
    /// `vol` cut by the k-d tree of `factors`, with the ghost layers of samples `step` apart.
    fn new(vol: &Volume, factors: &[usize], step: f64) -> Bricked {
        let g = vol.geometry();
        let tree = KdTree::new(g.dims, factors, 2).unwrap();
        let ghost = ghost_layers(g, step);
        let bricks = tree
            .boxes()
            .iter()
            .map(|b| {
                let start = [0, 1, 2].map(|a| b[a][0].saturating_sub(ghost[a]));
                let end = [0, 1, 2].map(|a| (b[a][1] + 1 + ghost[a]).min(g.dims[a]));
                let part = vol.region(start, end).unwrap();
                let brick = Brick {
                    whole: g.clone(),
                    range: vol.range(),
                    start,
                    owned: *b,
                    within: None,
                };
                Renderer::for_brick(&part, brick, MemoryLayout::Bricked)
            })
            .collect();
        Bricked {
            tree,
            bricks,
            whole: Renderer::new(vol),
            ghost,
        }
    }

    /// The picture of the bricks' parts composited front to back.
    fn render(
        &self,
        tf: &TransferFunction,
        s: &Settings,
        cam: &Camera,
        (w, h): (usize, usize),
    ) -> vge_render::Image {
        let parts: Vec<Vec<Part>> = self
            .bricks
            .iter()
            .map(|r| r.render_parts(&r.prepare(tf, s), cam, w, h, s).parts)
            .collect();
        let order = self.tree.visibility_order(self.whole.geometry(), cam);
        let mut out = vec![empty_part(s.mode); w * h];
        for &i in &order {
            for (o, p) in out.iter_mut().zip(&parts[i]) {
                merge(s.mode, s.termination(), o, p);
            }
        }
        self.whole
            .finish(&self.whole.prepare(tf, s), s, &out, w, h)
            .0
    }

    /// The picture of the bricks rendered front to back, each behind the ones in front of it
    /// (`render_parts_behind`, given the transmittance they leave inside the screen rectangle
    /// both cover, as `vge render --distributed` does), composited front to back. Checks that
    /// every pixel a brick puts anything into is inside its rectangle (`footprint`).
    fn render_behind(
        &self,
        tf: &TransferFunction,
        s: &Settings,
        cam: &Camera,
        (w, h): (usize, usize),
    ) -> vge_render::Image {
        let g = self.whole.geometry();
        let order = self.tree.visibility_order(g, cam);
        let feet: Vec<_> = self
            .tree
            .boxes()
            .iter()
            .map(|b| footprint(g, cam, (w, h), *b, self.ghost))
            .collect();
        let inside = |f: Option<[usize; 4]>, i: usize| {
            f.is_some_and(|f| (f[0]..f[1]).contains(&(i % w)) && (f[2]..f[3]).contains(&(i / w)))
        };
        let mut done: Vec<(usize, Vec<Part>)> = Vec::new();
        let mut out = vec![empty_part(s.mode); w * h];
        for &b in &order {
            let front: Vec<f32> = (0..w * h)
                .map(|i| {
                    done.iter()
                        .filter(|(q, _)| inside(feet[*q], i) && inside(feet[b], i))
                        .map(|(_, p)| 1.0 - p[i][3])
                        .product()
                })
                .collect();
            let r = &self.bricks[b];
            let parts = r
                .render_parts_behind(&r.prepare(tf, s), cam, w, h, s, Some(&front))
                .parts;
            for (i, (o, p)) in out.iter_mut().zip(&parts).enumerate() {
                assert!(
                    p[3] == 0.0 || inside(feet[b], i),
                    "brick {b} pixel {i} outside"
                );
                merge(s.mode, s.termination(), o, p);
            }
            done.push((b, parts));
        }
        self.whole
            .finish(&self.whole.prepare(tf, s), s, &out, w, h)
            .0
    }
}

/// The largest difference of a channel between two pictures.
fn max_diff(a: &vge_render::Image, b: &vge_render::Image) -> f32 {
    a.rgb
        .iter()
        .flatten()
        .zip(b.rgb.iter().flatten())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

fn cameras(vol: &Volume) -> Vec<(&'static str, Camera)> {
    let g = vol.geometry();
    let orbit = |azimuth, elevation, perspective| Orbit {
        azimuth,
        elevation,
        perspective,
        ..Orbit::default()
    };
    let mut inside = Camera::orbit(g, &orbit(30.0, 20.0, Some(60.0)));
    // The eye in the volume, between its centre and a corner, looking at the centre.
    let d = g.dims.map(|n| n as f64 - 1.0);
    inside.eye = g.index_to_world([0.3 * d[0], 0.35 * d[1], 0.4 * d[2]]);
    inside.target = vge_render::bounds(g).0;
    vec![
        (
            "perspective",
            Camera::orbit(g, &orbit(37.0, 24.0, Some(30.0))),
        ),
        ("parallel", Camera::orbit(g, &orbit(200.0, -35.0, None))),
        ("inside", inside),
    ]
}

/// 1 to 4 bricks (a power of two and not); the distributed tests under mpirun cover 16-bit
/// data and more ranks' schedules.
const FACTORS: [&[usize]; 4] = [&[1], &[2], &[3], &[2, 2]];

/// The engine, with a preset.
fn volumes() -> Vec<(&'static str, Volume, TransferFunction)> {
    let vols = vec![("engine", common::engine(), "semi")];
    vols.into_iter()
        .map(|(n, v, p)| {
            let tf = preset(p, &VolumeStats::of(&v)).unwrap();
            (n, v, tf)
        })
        .collect()
}

/// Renders `settings` of each volume whole and as bricks, for every camera, with and without a
/// crop box, and returns the worst (largest channel difference, E_rel in percent) per case.
fn worst(settings: &dyn Fn(&Volume) -> Vec<Settings>) -> Vec<(String, f32, f64)> {
    let (w, h) = (96, 80);
    let mut out = Vec::new();
    for (name, vol, tf) in volumes() {
        let d = vol.dims().map(|n| n as f64);
        let crop = (
            [0.1 * d[0], 0.0, 0.2 * d[2]],
            [0.8 * d[0], 0.7 * d[1], d[2]],
        );
        let cuts: Vec<Bricked> = FACTORS
            .iter()
            .map(|f| Bricked::new(&vol, f, Settings::default().sample_step()))
            .collect();
        for base in settings(&vol) {
            for (view, cam) in cameras(&vol) {
                for cropped in [false, true] {
                    let s = Settings {
                        crop: cropped.then_some(crop),
                        ..base.clone()
                    };
                    let r = &cuts[0].whole;
                    let whole = r.render(&r.prepare(&tf, &s), &cam, w, h, &s).image;
                    for (cut, f) in cuts.iter().zip(FACTORS) {
                        let b = cut.render(&tf, &s, &cam, (w, h));
                        let m = compare(&b, &whole, [0.0; 3]).unwrap();
                        let what = format!(
                            "{name} {} {} {view} crop {cropped} {f:?}",
                            s.mode, s.integrator
                        );
                        out.push((what, max_diff(&b, &whole), m.e_rel));
                    }
                }
            }
        }
    }
    out
}

/// Asserts every case within one 8-bit level per channel and E_rel 0.05 %.
fn assert_within(cases: &[(String, f32, f64)]) {
    let bad: Vec<_> = cases
        .iter()
        .filter(|(_, d, e)| *d > 1.0 / 255.0 || *e > 0.05)
        .collect();
    assert!(
        bad.is_empty(),
        "{} of {} cases off: {bad:#?}",
        bad.len(),
        cases.len()
    );
}

/// The rectangle rule, the projections and the iso-surface, without early termination: the
/// bricks sample exactly the lattice points the whole volume samples, where it samples them,
/// so only the order of the compositing sums differs.
#[test]
fn bricks_composite_to_the_whole_volume() {
    assert_within(&worst(&|vol| {
        let (lo, hi) = vol.range();
        [
            Mode::Composite,
            Mode::Mip,
            Mode::Minip,
            Mode::Average,
            Mode::Iso(lo + 0.4 * (hi - lo)),
        ]
        .map(|mode| Settings {
            mode,
            integrator: Integrator::Rectangle,
            accel: Accel::Leap,
            window: vge_render::Window::Range([lo, hi]),
            ..Settings::default()
        })
        .to_vec()
    }));
}

/// Refinement below one step never halving (a huge tolerance) and always halving (none): a
/// ray leaving a brick closes its last interval in the brick (its tail), so the bricks
/// integrate exactly the whole volume's intervals.
#[test]
fn bricks_integrate_the_whole_volumes_intervals() {
    assert_within(&worst(&|_| {
        [1e9, 0.0]
            .map(|t| Settings {
                integrator: Integrator::Refined,
                refine_tolerance: t,
                accel: Accel::Leap,
                ..Settings::default()
            })
            .to_vec()
    }));
}

/// The defaults (refinement at its tolerance, early termination), each brick rendered behind
/// the ones in front of it: its rays terminate and refine as the whole volume's rays do there,
/// so the picture is the whole volume's within one 8-bit level and E_rel 0.05 %, also for
/// early termination alone and refinement alone.
#[test]
fn bricks_behind_their_front_render_the_defaults_of_the_whole_volume() {
    let d = Settings::default();
    assert_eq!(
        (d.accel, d.integrator),
        (Accel::LeapErt, Integrator::Refined)
    );
    let (w, h) = (96, 80);
    let mut cases = Vec::new();
    for (name, vol, tf) in volumes() {
        let cuts: Vec<Bricked> = FACTORS[1..]
            .iter()
            .map(|f| Bricked::new(&vol, f, d.sample_step()))
            .collect();
        let runs = [
            d.clone(),
            Settings {
                integrator: Integrator::Rectangle,
                ..d.clone()
            },
            Settings {
                accel: Accel::Leap,
                ..d.clone()
            },
        ];
        let d3 = vol.dims().map(|n| n as f64);
        let crop = (
            [30.0, 0.0, 20.0],
            [
                200.0f64.min(d3[0]),
                180.0f64.min(d3[1]),
                128.0f64.min(d3[2]),
            ],
        );
        // The crop box at the defaults only (each run is 3 views by 3 cuts).
        let cropped = Settings {
            crop: Some(crop),
            ..d.clone()
        };
        let runs: Vec<Settings> = runs.into_iter().chain([cropped]).collect();
        for s in runs {
            for (view, cam) in cameras(&vol) {
                let r = &cuts[0].whole;
                let whole = r.render(&r.prepare(&tf, &s), &cam, w, h, &s).image;
                for (cut, f) in cuts.iter().zip(&FACTORS[1..]) {
                    let b = cut.render_behind(&tf, &s, &cam, (w, h));
                    let m = compare(&b, &whole, [0.0; 3]).unwrap();
                    let what = format!(
                        "{name} {} {:?} ert {} {view} {f:?} crop {}",
                        s.integrator,
                        s.accel,
                        s.ert,
                        s.crop.is_some()
                    );
                    cases.push((what, max_diff(&b, &whole), m.e_rel));
                }
            }
        }
    }
    assert_within(&cases);
}

/// Behind a front, the packet walk still renders the scalar walk's parts bit for bit (each
/// lane's termination opacity and transmittance in front are the scalar ray's).
#[test]
fn packets_behind_a_front_equal_the_scalar_walk() {
    let vol = common::engine();
    let tf = preset("semi", &VolumeStats::of(&vol)).unwrap();
    let cut = Bricked::new(&vol, &[2], Settings::default().sample_step());
    let (w, h) = (64, 48);
    // A front that leaves every transmittance from 1 down to 0 (and the termination
    // opacity's neighbourhood).
    let front: Vec<f32> = (0..w * h).map(|i| 1.0 - (i % 97) as f32 / 96.0).collect();
    let mut paths = vec![vge_render::Simd::Scalar];
    paths.extend(common::packet_paths());
    for integrator in [Integrator::Refined, Integrator::Rectangle] {
        for (view, cam) in cameras(&vol) {
            for (b, r) in cut.bricks.iter().enumerate() {
                let bits: Vec<Vec<u32>> = paths
                    .iter()
                    .map(|&simd| {
                        let s = Settings {
                            simd,
                            integrator,
                            ..Settings::default()
                        };
                        let f = r.render_parts_behind(
                            &r.prepare(&tf, &s),
                            &cam,
                            w,
                            h,
                            &s,
                            Some(&front),
                        );
                        f.parts.iter().flatten().map(|v| v.to_bits()).collect()
                    })
                    .collect();
                for (p, got) in paths.iter().zip(&bits).skip(1) {
                    assert!(
                        got == &bits[0],
                        "{integrator} {view} brick {b}: {p:?} differs"
                    );
                }
            }
        }
    }
}

/// The defaults with every brick on its own (`--termination local`): a brick's rays do not know
/// the opacity in front of the brick, so they refine as if nothing were in front (more, never
/// less) and stop on their own. So the bricks' picture is not the whole volume's to the bit:
/// it is as close to the converged reference, within 0.05 points of E_rel.
#[test]
fn bricks_at_the_defaults_are_as_accurate_as_the_whole_volume() {
    let vol = common::engine();
    let tf = preset("semi", &VolumeStats::of(&vol)).unwrap();
    let s = Settings::default();
    assert_eq!(
        (s.accel, s.integrator),
        (Accel::LeapErt, Integrator::Refined)
    );
    let reference = Settings {
        reference: true,
        ..Settings::default()
    };
    let (w, h) = (96, 80);
    let r = Renderer::new(&vol);
    for (view, cam) in cameras(&vol) {
        let whole = r.render(&r.prepare(&tf, &s), &cam, w, h, &s).image;
        let truth = r
            .render(&r.prepare(&tf, &reference), &cam, w, h, &reference)
            .image;
        let e_whole = compare(&whole, &truth, [0.0; 3]).unwrap().e_rel;
        for f in [&[2][..], &[3], &[2, 2]] {
            let b = Bricked::new(&vol, f, s.sample_step()).render(&tf, &s, &cam, (w, h));
            let e = compare(&b, &truth, [0.0; 3]).unwrap().e_rel;
            let apart = compare(&b, &whole, [0.0; 3]).unwrap().e_rel;
            eprintln!("{view} {f:?}: E_rel {e:.3} % (whole {e_whole:.3} %), {apart:.3} % apart");
            assert!(e <= e_whole + 0.05, "{view} {f:?}: {e} against {e_whole}");
        }
    }
}
