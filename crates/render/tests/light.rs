//! Shadows and ambient occlusion: a floor and a sphere lit from the side and seen from above
//! (the sphere's shadow against the mirror spot), the fast path against the reference's shadow
//! rays, what crop boxes and projections do with them, leaping lossless, every walk the same.

use vge_render::{
    Accel, Camera, Integrator, Mode, Projection, Renderer, Settings, Shading, Simd, compare,
};
use vge_transfer::TransferFunction;
use vge_volume::{Geometry, Volume, VoxelData};

mod common;

const N: usize = 64;
/// The sphere's centre and radius, the floor's top (voxel centres at integers).
const CENTRE: [f64; 3] = [32.0, 32.0, 28.0];
const RADIUS: f64 = 7.0;
const FLOOR_TOP: f64 = 9.0;
/// Towards the light: from +x, 45 degrees up.
const LIGHT: [f64; 3] = [1.0, 0.0, 1.0];

/// A floor slab (z 4..=9) and a sphere above it, value 200 in air of 0; and `haze` in the air
/// (a faint medium that the reference test shades too).
fn floor_and_sphere(haze: u8) -> Volume {
    let mut v = Vec::with_capacity(N * N * N);
    for z in 0..N {
        for y in 0..N {
            for x in 0..N {
                let p = [x as f64, y as f64, z as f64];
                let d2: f64 = (0..3).map(|a| (p[a] - CENTRE[a]).powi(2)).sum();
                let solid = (4..=9).contains(&z) || d2 <= RADIUS * RADIUS;
                v.push(if solid { 200 } else { haze });
            }
        }
    }
    Volume::new(Geometry::new([N; 3], [1.0; 3]), VoxelData::U8(v)).unwrap()
}

fn opaque() -> TransferFunction {
    TransferFunction::from_json(
        r#"{"opacity": [[0, 0], [100, 0], [150, 1], [255, 1]], "color": [[0, 0.9, 0.9, 0.9]]}"#,
        "test",
    )
    .unwrap()
}

/// Seen from above, in parallel projection, the whole floor in view.
fn from_above() -> Camera {
    Camera {
        eye: [32.0, 32.0, 200.0],
        target: [32.0, 32.0, 0.0],
        up: [0.0, 1.0, 0.0],
        projection: Projection::Parallel { half_height: 34.0 },
    }
}

fn lit(shadows: bool, ao: bool) -> Settings {
    Settings {
        shading: Some(Shading {
            light: Some(LIGHT),
            shadows,
            ao,
            ..Shading::default()
        }),
        ..Settings::default()
    }
}

/// The mean grey of the 3x3 pixels around world point `p` of a `size`-square frame.
fn spot(frame: &vge_render::Frame, cam: &Camera, size: usize, p: [f64; 3]) -> f32 {
    let (x, y) = cam.rays(size, size).project(p).unwrap();
    let (x, y) = (x.round() as usize, y.round() as usize);
    let mut sum = 0.0;
    for yy in y - 1..=y + 1 {
        for xx in x - 1..=x + 1 {
            let c = frame.image.rgb[yy * size + xx];
            sum += (c[0] + c[1] + c[2]) / 3.0;
        }
    }
    sum / 9.0
}

/// The centre of the sphere's shadow on the floor and the spot mirrored about the sphere.
fn shadow_and_mirror() -> ([f64; 3], [f64; 3]) {
    let h = CENTRE[2] - FLOOR_TOP;
    (
        [CENTRE[0] - h, CENTRE[1], FLOOR_TOP],
        [CENTRE[0] + h, CENTRE[1], FLOOR_TOP],
    )
}

#[test]
fn the_sphere_casts_its_shadow_on_the_floor() {
    let v = floor_and_sphere(0);
    let r = Renderer::new(&v);
    let tf = opaque();
    let cam = from_above();
    let (shadow, mirror) = shadow_and_mirror();
    for (shadows, ao) in [(false, false), (true, false), (true, true), (false, true)] {
        let s = lit(shadows, ao);
        let f = r.render(&r.prepare(&tf, &s), &cam, N, N, &s);
        let (a, b) = (spot(&f, &cam, N, shadow), spot(&f, &cam, N, mirror));
        eprintln!("shadows {shadows} ao {ao}: shadow spot {a:.3}, mirror spot {b:.3}");
        if shadows {
            assert!(
                a <= 0.5 * b,
                "shadows on: shadow {a} against the lit mirror spot {b}"
            );
        } else {
            assert!((a - b).abs() <= 0.1 * b, "shadows off: {a} against {b}");
        }
    }
}

#[test]
fn what_a_crop_removes_casts_no_shadow() {
    let v = floor_and_sphere(0);
    let r = Renderer::new(&v);
    let (tf, cam) = (opaque(), from_above());
    let (shadow, mirror) = shadow_and_mirror();
    // The box below the sphere: the floor kept, the sphere cut away.
    let mut s = lit(true, false);
    s.crop = Some(([0.0; 3], [63.0, 63.0, 18.0]));
    let f = r.render(&r.prepare(&tf, &s), &cam, N, N, &s);
    let (a, b) = (spot(&f, &cam, N, shadow), spot(&f, &cam, N, mirror));
    assert!((a - b).abs() <= 0.02 * b, "cropped sphere: {a} against {b}");
    // A clip plane that keeps z <= 18 does the same.
    let mut s = lit(true, false);
    s.planes = vec![vge_render::ClipPlane {
        point: [0.0, 0.0, 18.0],
        normal: [0.0, 0.0, -1.0],
    }];
    let f = r.render(&r.prepare(&tf, &s), &cam, N, N, &s);
    let (a, b) = (spot(&f, &cam, N, shadow), spot(&f, &cam, N, mirror));
    assert!((a - b).abs() <= 0.02 * b, "clipped sphere: {a} against {b}");
}

#[test]
fn the_fast_path_is_within_two_percent_of_the_reference_shadow_rays() {
    // A faint haze in the air too, so that light is attenuated on its way and not only cut.
    let v = floor_and_sphere(60);
    let r = Renderer::new(&v);
    let tf = TransferFunction::from_json(
        r#"{"opacity": [[0, 0], [40, 0], [60, 0.01], [100, 0.01], [150, 1], [255, 1]],
            "color": [[0, 0.9, 0.8, 0.7], [255, 0.9, 0.9, 0.9]]}"#,
        "test",
    )
    .unwrap();
    let cam = Camera {
        eye: [-40.0, -70.0, 110.0],
        ..from_above()
    };
    let size = 48;
    for ao in [false, true] {
        let fast = lit(true, ao);
        let reference = Settings {
            reference: true,
            ..fast.clone()
        };
        let a = r.render(&r.prepare(&tf, &fast), &cam, size, size, &fast);
        let b = r.render(&r.prepare(&tf, &reference), &cam, size, size, &reference);
        let m = compare(&a.image, &b.image, [0.0; 3]).unwrap();
        eprintln!("ao {ao}: E_rel {:.3} % against the reference", m.e_rel);
        assert!(
            m.e_rel <= 2.0,
            "ao {ao}: E_rel {} % against the reference",
            m.e_rel
        );
        // And the shadows are there: the reference without them differs by far more.
        let unlit = Settings {
            reference: true,
            ..lit(false, ao)
        };
        let c = r.render(&r.prepare(&tf, &unlit), &cam, size, size, &unlit);
        let off = compare(&c.image, &b.image, [0.0; 3]).unwrap();
        eprintln!(
            "ao {ao}: the reference without shadows differs by {:.3} %",
            off.e_rel
        );
        assert!(
            off.e_rel > 5.0 * m.e_rel.max(1.0),
            "shadows change {} %",
            off.e_rel
        );
    }
}

#[test]
fn projections_ignore_the_lighting() {
    let v = floor_and_sphere(0);
    let r = Renderer::new(&v);
    let tf = opaque();
    let cam = from_above();
    for mode in [Mode::Mip, Mode::Average] {
        let plain = Settings {
            mode,
            ..lit(false, false)
        };
        let shadowed = Settings {
            mode,
            ..lit(true, true)
        };
        let a = r.render(&r.prepare(&tf, &plain), &cam, N, N, &plain);
        let b = r.render(&r.prepare(&tf, &shadowed), &cam, N, N, &shadowed);
        assert_eq!(a.image.rgb, b.image.rgb, "{mode:?}");
    }
}

#[test]
fn leaping_stays_lossless_and_every_walk_gives_the_same_bytes() {
    let v = floor_and_sphere(60);
    let r = Renderer::new(&v);
    let tf = opaque();
    let cam = Camera {
        eye: [-40.0, -70.0, 110.0],
        ..from_above()
    };
    for integrator in [Integrator::Rectangle, Integrator::Refined] {
        let with = |accel: Accel, simd: Simd| Settings {
            accel,
            integrator,
            simd,
            ..lit(true, true)
        };
        let base = with(Accel::None, Simd::Scalar);
        let want = r
            .render(&r.prepare(&tf, &base), &cam, N, N, &base)
            .image
            .rgb;
        let leap = with(Accel::Leap, Simd::Scalar);
        let got = r
            .render(&r.prepare(&tf, &leap), &cam, N, N, &leap)
            .image
            .rgb;
        assert_eq!(got, want, "{integrator:?}: leaping changed the picture");
        let scalar = with(Accel::LeapErt, Simd::Scalar);
        let want = r.render(&r.prepare(&tf, &scalar), &cam, N, N, &scalar);
        assert!(want.stats.packets.rays == 0);
        for simd in common::packet_paths() {
            let s = with(Accel::LeapErt, simd);
            let got = r.render(&r.prepare(&tf, &s), &cam, N, N, &s);
            assert!(got.stats.packets.rays > 0, "{simd}: no packets");
            assert_eq!(got.image.rgb, want.image.rgb, "{integrator:?} {simd}");
        }
    }
}
