//! Labels rendered with their scan: surfaces against analytic spheres, depth order in one ray,
//! visibility, a coarser label grid, leaping lossless with labels.

use std::collections::BTreeMap;

use vge_render::{
    Accel, Camera, Integrator, LabelLook, LabelMap, LabelStyle, Orbit, Renderer, Settings, Simd,
};
use vge_transfer::TransferFunction;
use vge_volume::{Geometry, Volume, VoxelData, VoxelSlice};

const N: usize = 48;

/// A volume of `dims` and `spacing` whose voxel at world point p is `f(p)`.
fn labels(dims: [usize; 3], spacing: f64, f: impl Fn([f64; 3]) -> u8) -> (Geometry, Vec<u8>) {
    let g = Geometry::new(dims, [spacing; 3]);
    let mut v = Vec::new();
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                v.push(f(g.index_to_world([x as f64, y as f64, z as f64])));
            }
        }
    }
    (g, v)
}

fn ball(p: [f64; 3], c: [f64; 3], r: f64) -> bool {
    (0..3).map(|a| (p[a] - c[a]).powi(2)).sum::<f64>() <= r * r
}

/// Two label spheres along y (label 1 at y = 14, label 2 at y = 33), radius 8.
fn two_spheres(p: [f64; 3]) -> u8 {
    if ball(p, [23.5, 14.0, 23.5], 8.0) {
        1
    } else if ball(p, [23.5, 33.0, 23.5], 8.0) {
        2
    } else {
        0
    }
}

/// A faint scan: a constant 40 that the TF makes 2 % opaque per unit.
fn faint() -> (Volume, TransferFunction) {
    let v = Volume::new(
        Geometry::new([N; 3], [1.0; 3]),
        VoxelData::U8(vec![40; N * N * N]),
    )
    .unwrap();
    let tf = TransferFunction::from_json(
        r#"{"opacity": [[0, 0], [30, 0.02], [255, 0.02]], "color": [[0, 0.8, 0.8, 0.8]]}"#,
        "test",
    )
    .unwrap();
    (v, tf)
}

const RED: [f32; 3] = [1.0, 0.0, 0.0];
const GREEN: [f32; 3] = [0.0, 1.0, 0.0];

fn style(hide_first: bool) -> LabelStyle {
    let look = |rgb, visible| LabelLook {
        rgb,
        opacity: 1.0,
        visible,
    };
    LabelStyle {
        looks: BTreeMap::from([(1, look(RED, !hide_first)), (2, look(GREEN, true))]),
        ..LabelStyle::default()
    }
}

fn frame(r: &Renderer, tf: &TransferFunction, azimuth: f64, s: &Settings) -> Vec<[f32; 3]> {
    let cam = Camera::orbit(
        r.geometry(),
        &Orbit {
            azimuth,
            ..Orbit::default()
        },
    );
    r.render(&r.prepare(tf, s), &cam, 64, 64, s).image.rgb
}

fn renderer(label_geometry: &Geometry, voxels: &[u8], hide_first: bool) -> Renderer {
    let (scan, _) = faint();
    let mut r = Renderer::new(&scan);
    let map = LabelMap::new(label_geometry, VoxelSlice::U8(voxels), scan.geometry()).unwrap();
    r.set_labels(Some(map)).unwrap();
    r.set_label_style(style(hide_first));
    r
}

/// Red and green of a pixel, the scan's grey taken out.
fn hue(p: [f32; 3]) -> (f32, f32) {
    (p[0] - p[2], p[1] - p[2])
}

#[test]
fn the_nearer_label_covers_the_farther_one_whichever_is_nearer() {
    let (_, tf) = faint();
    let (g, v) = labels([N; 3], 1.0, two_spheres);
    let r = renderer(&g, &v, false);
    let s = Settings::default();
    // Azimuth 0 looks along +y: label 1 (red) is in front; from 180, label 2 (green).
    let front = frame(&r, &tf, 0.0, &s);
    let (red, green) = hue(front[32 * 64 + 32]);
    assert!(red > 0.4 && green < 0.05, "{:?}", front[32 * 64 + 32]);
    let back = frame(&r, &tf, 180.0, &s);
    let (red, green) = hue(back[32 * 64 + 32]);
    assert!(green > 0.4 && red < 0.05, "{:?}", back[32 * 64 + 32]);
    // From the side, both.
    let side = frame(&r, &tf, 90.0, &s);
    assert!(side.iter().any(|&p| hue(p).0 > 0.4));
    assert!(side.iter().any(|&p| hue(p).1 > 0.4));
    // The faint scan shows around them.
    assert!(front[17 * 64 + 32][0] > 0.05, "{:?}", front[17 * 64 + 32]);
}

#[test]
fn a_hidden_front_label_shows_the_one_behind() {
    let (_, tf) = faint();
    let (g, v) = labels([N; 3], 1.0, two_spheres);
    let r = renderer(&g, &v, true);
    let front = frame(&r, &tf, 0.0, &Settings::default());
    let (red, green) = hue(front[32 * 64 + 32]);
    assert!(green > 0.4 && red < 0.05, "{:?}", front[32 * 64 + 32]);
    assert!(!front.iter().any(|&p| hue(p).0 > 0.1), "no red anywhere");
}

#[test]
fn a_label_map_on_a_coarser_grid_is_placed_by_its_geometry() {
    let (_, tf) = faint();
    // Half the resolution: 24³ voxels of spacing 2, the same world spheres.
    let (g, v) = labels([N / 2; 3], 2.0, two_spheres);
    let r = renderer(&g, &v, false);
    let s = Settings::default();
    let (fine_g, fine_v) = labels([N; 3], 1.0, two_spheres);
    let fine = renderer(&fine_g, &fine_v, false);
    for az in [0.0, 180.0] {
        let coarse = frame(&r, &tf, az, &s);
        let (red, green) = hue(coarse[32 * 64 + 32]);
        if az == 0.0 {
            assert!(red > 0.4 && green < 0.05, "{:?}", coarse[32 * 64 + 32]);
        } else {
            assert!(green > 0.4 && red < 0.05, "{:?}", coarse[32 * 64 + 32]);
        }
        // The same picture as the full-resolution map but at the spheres' rims.
        let f = frame(&fine, &tf, az, &s);
        let differ = coarse
            .iter()
            .zip(&f)
            .filter(|(a, b)| (0..3).any(|i| (a[i] - b[i]).abs() > 0.2))
            .count();
        assert!(differ < 64 * 64 / 50, "{differ} pixels differ");
    }
}

#[test]
fn leaping_termination_and_threads_change_no_pixel_with_labels() {
    let (_, tf) = faint();
    let (g, v) = labels([N; 3], 1.0, two_spheres);
    let r = renderer(&g, &v, false);
    let base = Settings::default();
    let at = |accel| {
        let s = Settings {
            accel,
            ..base.clone()
        };
        frame(&r, &tf, 30.0, &s)
    };
    // Leaping skips only cells where nothing, label or scan, shows: the same pixels.
    let all = at(Accel::None);
    assert_eq!(at(Accel::Leap), all);
    // Termination stops at 0.99 of opacity: the pixels are within what is left.
    let want = frame(&r, &tf, 30.0, &base);
    let worst = want
        .iter()
        .zip(&all)
        .flat_map(|(a, b)| (0..3).map(move |i| (a[i] - b[i]).abs()))
        .fold(0.0f32, f32::max);
    assert!(worst <= 0.02, "{worst}");
}

#[test]
fn labelled_packets_are_the_scalar_walk_bit_for_bit() {
    let (_, tf) = faint();
    let (g, v) = labels([N; 3], 1.0, two_spheres);
    for hide in [false, true] {
        let r = renderer(&g, &v, hide);
        for integrator in [Integrator::Refined, Integrator::Rectangle] {
            for shading in [true, false] {
                let base = Settings {
                    integrator,
                    shading: if shading {
                        Some(Default::default())
                    } else {
                        None
                    },
                    ..Settings::default()
                };
                let at = |simd| {
                    let s = Settings {
                        simd,
                        ..base.clone()
                    };
                    let cam = Camera::orbit(
                        r.geometry(),
                        &Orbit {
                            azimuth: 30.0,
                            ..Orbit::default()
                        },
                    );
                    r.render(&r.prepare(&tf, &s), &cam, 64, 64, &s)
                };
                let scalar = at(Simd::Scalar);
                for simd in Simd::PACKETS.into_iter().filter(|s| s.is_available()) {
                    let f = at(simd);
                    assert!(f.stats.packets.rays > 0, "{simd:?} took the scalar walk");
                    assert_eq!(
                        f.image.rgb, scalar.image.rgb,
                        "{integrator:?} {simd:?} hide {hide}"
                    );
                    assert_eq!(f.stats.counts, scalar.stats.counts);
                }
            }
        }
    }
}

/// The radius at which the occupancy crosses 1/2 along direction `d` from `c`, by bisection.
fn crossing(map: &LabelMap, style: &LabelStyle, c: [f64; 3], d: [f64; 3]) -> f64 {
    let (mut lo, mut hi) = (0.0f64, 20.0f64);
    for _ in 0..40 {
        let m = 0.5 * (lo + hi);
        let p = [0, 1, 2].map(|a| (c[a] + m * d[a]) as f32);
        if map.occupancy(style, p) >= 0.5 {
            lo = m;
        } else {
            hi = m;
        }
    }
    lo
}

/// Directions spread over the sphere (a Fibonacci lattice).
fn directions(n: usize) -> Vec<[f64; 3]> {
    (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let r = (1.0 - z * z).sqrt();
            let phi = i as f64 * 2.399_963_229_728_653;
            [r * phi.cos(), r * phi.sin(), z]
        })
        .collect()
}

/// The surface of a voxelized sphere label against the analytic sphere: its radius along
/// 400 directions (RMS and worst error) and its normal's angle to the radial direction (at the
/// crossings, in degrees, from the occupancy's gradient by central differences).
fn sphere_error(spacing: f64, radius: f64) -> (f64, f64, f64) {
    let c = [23.7, 24.2, 23.4];
    let (g, v) = labels([(N as f64 / spacing) as usize; 3], spacing, |p| {
        ball(p, c, radius) as u8
    });
    let scan = Geometry::new([N; 3], [1.0; 3]);
    let map = LabelMap::new(&g, VoxelSlice::U8(&v), &scan).unwrap();
    let st = LabelStyle::default();
    let (mut sq, mut worst, mut angle) = (0.0f64, 0.0f64, 0.0f64);
    let dirs = directions(400);
    for d in &dirs {
        let r = crossing(&map, &st, c, *d);
        sq += (r - radius).powi(2);
        worst = worst.max((r - radius).abs());
        let p = [0, 1, 2].map(|a| c[a] + r * d[a]);
        let h = 0.25;
        let grad = [0, 1, 2].map(|a| {
            let (mut p0, mut p1) = (p, p);
            p0[a] -= h;
            p1[a] += h;
            let f = |q: [f64; 3]| map.occupancy(&st, q.map(|x| x as f32)) as f64;
            f(p0) - f(p1) // outward: occupancy falls
        });
        let n = grad.iter().map(|x| x * x).sum::<f64>().sqrt();
        let cos = (0..3).map(|a| grad[a] / n * d[a]).sum::<f64>();
        angle += cos.clamp(-1.0, 1.0).acos().to_degrees();
    }
    let k = dirs.len() as f64;
    ((sq / k).sqrt(), worst, angle / k)
}

#[test]
fn sphere_labels_have_smooth_surfaces_where_the_analytic_sphere_is() {
    // Measured (docs/labels.md): on the scan's own grid and on one twice as coarse.
    let (rms, worst, angle) = sphere_error(1.0, 12.3);
    eprintln!("same grid: rms {rms:.3} worst {worst:.3} voxels, normal {angle:.2} deg");
    assert!(
        rms < 0.25 && worst < 0.5 && angle < 6.0,
        "{rms} {worst} {angle}"
    );
    let (rms, worst, angle) = sphere_error(2.0, 12.3);
    eprintln!("2x coarser: rms {rms:.3} worst {worst:.3} voxels, normal {angle:.2} deg");
    assert!(
        rms < 0.5 && worst < 1.0 && angle < 8.0,
        "{rms} {worst} {angle}"
    );
}

#[test]
fn bad_label_volumes_are_refused_with_what_is_wrong() {
    let scan = Geometry::new([8; 3], [1.0; 3]);
    let g = Geometry::new([2, 2, 2], [1.0; 3]);
    let f = [0.0f32, 1.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0];
    let e = LabelMap::new(&g, VoxelSlice::F32(&f), &scan).unwrap_err();
    assert!(e.to_string().contains("(0, 1, 0) has the value 0.5"), "{e}");
    let neg = [0i16, -3, 0, 0, 0, 0, 0, 0];
    assert!(LabelMap::new(&g, VoxelSlice::I16(&neg), &scan).is_err());
    // Far away from the scan.
    let mut away = g.clone();
    away.origin = [500.0, 0.0, 0.0];
    let e = LabelMap::new(&away, VoxelSlice::U8(&[1; 8]), &scan).unwrap_err();
    assert!(e.to_string().contains("does not overlap"), "{e}");
    // Too few voxels for the geometry.
    assert!(LabelMap::new(&g, VoxelSlice::U8(&[1; 7]), &scan).is_err());
    // A map made for another scan.
    let m = LabelMap::new(&g, VoxelSlice::U8(&[1; 8]), &scan).unwrap();
    let other = Volume::new(
        Geometry::new([9, 8, 8], [1.0; 3]),
        VoxelData::U8(vec![0; 9 * 64]),
    )
    .unwrap();
    let mut r = Renderer::new(&other);
    assert!(r.set_labels(Some(m)).is_err());
}

/// A scan nothing of which shows, a hot blob overlay on a 2x coarser grid at the centre, and a
/// green label sphere at y = 10 (in front of the blob from azimuth 0).
fn blob_scene() -> (Renderer, TransferFunction) {
    let scan = Volume::new(
        Geometry::new([N; 3], [1.0; 3]),
        VoxelData::U8(vec![0; N * N * N]),
    )
    .unwrap();
    let none = TransferFunction::from_json(r#"{"opacity": [[0, 0], [255, 0]]}"#, "t").unwrap();
    let g = Geometry::new([N / 2; 3], [2.0; 3]);
    let mut v = Vec::new();
    for z in 0..N / 2 {
        for y in 0..N / 2 {
            for x in 0..N / 2 {
                let p = [x, y, z].map(|i| i as f64 * 2.0 - 23.5);
                let r2: f64 = p.iter().map(|c| c * c).sum();
                v.push((10.0 * (-r2 / 32.0).exp()) as f32);
            }
        }
    }
    let hot = TransferFunction::from_json(
        r#"{"opacity": [[0, 0], [2, 0], [10, 0.5]], "color": [[0, 1, 0.1, 0], [10, 1, 0.1, 0]]}"#,
        "hot",
    )
    .unwrap();
    let overlay = vge_render::Overlay::new(&g, VoxelSlice::F32(&v), scan.geometry()).unwrap();
    let mut r = Renderer::new(&scan);
    r.set_overlay(Some((overlay, hot))).unwrap();
    let (lg, lv) = labels([N; 3], 1.0, |p| ball(p, [23.5, 10.0, 23.5], 5.0) as u8);
    let map = LabelMap::new(&lg, VoxelSlice::U8(&lv), scan.geometry()).unwrap();
    r.set_labels(Some(map)).unwrap();
    let look = LabelLook {
        rgb: GREEN,
        opacity: 1.0,
        visible: true,
    };
    r.set_label_style(LabelStyle {
        looks: BTreeMap::from([(1, look)]),
        ..LabelStyle::default()
    });
    (r, none)
}

#[test]
fn an_overlay_glows_at_its_place_in_depth_with_the_labels() {
    let (r, none) = blob_scene();
    let s = Settings::default();
    // From azimuth 0 the opaque label hides the blob's centre; from 180 the blob lies in front
    // of the label and reddens it.
    // (Red and green less blue: the label's highlight is white.)
    let front = frame(&r, &none, 0.0, &s)[32 * 64 + 32];
    assert!(hue(front).1 > 0.4 && hue(front).0 < 0.01, "{front:?}");
    let back = frame(&r, &none, 180.0, &s)[32 * 64 + 32];
    assert!(hue(back).0 > 0.3 && hue(back).1 > 0.05, "{back:?}");
    // Beside the label, the blob alone.
    let side = frame(&r, &none, 90.0, &s);
    assert!(side.iter().any(|&p| hue(p).0 > 0.3 && hue(p).1 < 0.1));
    // Leaping skips only what neither the scan, the label nor the overlay shows in; packets are
    // the scalar walk.
    let at = |accel, simd| {
        let s = Settings {
            accel,
            simd,
            ..Settings::default()
        };
        frame(&r, &none, 180.0, &s)
    };
    let all = at(Accel::None, Simd::Scalar);
    assert_eq!(at(Accel::Leap, Simd::Scalar), all);
    for simd in Simd::PACKETS.into_iter().filter(|s| s.is_available()) {
        assert_eq!(at(Accel::Leap, simd), all, "{simd:?}");
        assert_eq!(at(Accel::None, simd), all, "{simd:?}");
    }
}
