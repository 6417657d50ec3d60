//! Physical invariants of the integration, on volumes whose integrals are known.

use vge_render::{Accel, AxisView, Camera, Integrator, Orbit, Renderer, Settings};
use vge_transfer::TransferFunction;
use vge_volume::{Geometry, Volume, VoxelData};

fn volume(dims: [usize; 3], f: impl Fn(usize, usize, usize) -> u8) -> Volume {
    let mut v = Vec::with_capacity(dims[0] * dims[1] * dims[2]);
    for z in 0..dims[2] {
        for y in 0..dims[1] {
            for x in 0..dims[0] {
                v.push(f(x, y, z));
            }
        }
    }
    Volume::new(Geometry::new(dims, [1.0; 3]), VoxelData::U8(v)).unwrap()
}

fn tf(json: &str) -> TransferFunction {
    TransferFunction::from_json(json, "test").unwrap()
}

/// The centre pixel of a parallel view down the z axis, unshaded.
fn centre(vol: &Volume, tf: &TransferFunction, s: &Settings) -> [f32; 3] {
    let cam = Camera::axis(
        vol.geometry(),
        AxisView::NegZ,
        &Orbit {
            perspective: None,
            zoom: 4.0,
            ..Orbit::default()
        },
    );
    let r = Renderer::new(vol);
    let f = r.render(&r.prepare(tf, s), &cam, 9, 9, s);
    f.image.rgb[4 * 9 + 4]
}

fn settings(integrator: Integrator, reference: bool) -> Settings {
    Settings {
        shading: None,
        integrator,
        reference,
        accel: Accel::Leap,
        ..Settings::default()
    }
}

#[test]
fn homogeneous_slab_matches_beer_lambert() {
    // Value 200 everywhere; opacity 0.05 per unit: the ray crosses 31 units (voxel centres 0..31).
    let vol = volume([8, 8, 32], |_, _, _| 200);
    let t = tf(r#"{"opacity": [[0, 0], [100, 0.05]], "color": [[0, 1, 1, 1]]}"#);
    let want = 1.0 - 0.95f64.powf(31.0);
    let reference = centre(&vol, &t, &settings(Integrator::Rectangle, true))[0] as f64;
    assert!(
        (reference - want).abs() / want < 0.005,
        "reference {reference} vs {want}"
    );
    for i in [
        Integrator::Rectangle,
        Integrator::PreIntegrated,
        Integrator::Refined,
    ] {
        let got = centre(
            &vol,
            &t,
            &Settings {
                accel: Accel::LeapErt,
                ..settings(i, false)
            },
        )[0] as f64;
        assert!((got - want).abs() / want < 0.02, "{i:?}: {got} vs {want}");
    }
}

#[test]
fn preintegration_is_exact_for_a_linear_ramp_through_a_sharp_step() {
    // Value rises 4 per voxel along z; the TF jumps from transparent to 0.3 per unit at 101..102.
    let vol = volume([8, 8, 64], |_, _, z| (z * 4) as u8);
    let t =
        tf(r#"{"opacity": [[0, 0], [101, 0], [102, 0.3], [255, 0.3]], "color": [[0, 1, 1, 1]]}"#);
    let reference = centre(&vol, &t, &settings(Integrator::Rectangle, true))[0] as f64;
    let pre = centre(&vol, &t, &settings(Integrator::PreIntegrated, false))[0] as f64;
    assert!(
        (pre - reference).abs() / reference < 0.002,
        "pre-integrated {pre} vs reference {reference}"
    );
}

#[test]
fn refinement_resolves_a_sharp_step_that_one_step_misplaces() {
    // The ramp of the test above through a band of five voxels with sharp edges, moved through
    // a step's phases: the rectangle rule puts both edges on the lattice (the band one voxel too
    // thick or too thin), refinement finds them within 1/8 step.
    let mut worst_rect = 0f64;
    for offset in [0u8, 1, 2, 3] {
        let vol = volume([8, 8, 64], |_, _, z| (z * 4) as u8 + offset);
        let t = tf(
            r#"{"opacity": [[0, 0], [101, 0], [102, 0.3], [120, 0.3], [121, 0]],
            "color": [[0, 1, 1, 1]]}"#,
        );
        let reference = centre(&vol, &t, &settings(Integrator::Rectangle, true))[0] as f64;
        let err = |i| {
            let got = centre(&vol, &t, &settings(i, false))[0] as f64;
            (got - reference).abs() / reference
        };
        let (rect, refined) = (err(Integrator::Rectangle), err(Integrator::Refined));
        // Measured: 1.6e-3 at every phase (each edge placed within 1/8 step), the rectangle
        // rule 0.16 % to 4.6 %.
        assert!(
            refined < 2.5e-3,
            "offset {offset}: refined off by {refined}"
        );
        assert!(
            refined <= rect,
            "offset {offset}: refined {refined}, rectangle {rect}"
        );
        worst_rect = worst_rect.max(rect);
    }
    assert!(
        worst_rect > 0.02,
        "the rectangle rule's worst phase: {worst_rect}"
    );
}

#[test]
fn gradient_opacity_hides_homogeneous_material() {
    // A constant volume has no gradient: with opacity scaled to 0 at zero gradient magnitude it
    // disappears; a ramp along z (gradient 4 per voxel) stays visible.
    let flat = volume([8, 8, 32], |_, _, _| 200);
    let ramp = volume([8, 8, 64], |_, _, z| (z * 4) as u8);
    let plain = tf(r#"{"opacity": [[0, 0.05]], "color": [[0, 1, 1, 1]]}"#);
    let gated = tf(
        r#"{"opacity": [[0, 0.05]], "color": [[0, 1, 1, 1]], "gradient_opacity": [[0, 0], [2, 1]]}"#,
    );
    let s = settings(Integrator::Rectangle, false);
    assert!(centre(&flat, &plain, &s)[0] > 0.5);
    assert_eq!(centre(&flat, &gated, &s)[0], 0.0);
    let (a, b) = (centre(&ramp, &plain, &s)[0], centre(&ramp, &gated, &s)[0]);
    assert!((a - b).abs() < 1e-3 * a, "{a} vs {b}");
    // The reference applies it the same way.
    let r = settings(Integrator::Rectangle, true);
    assert_eq!(centre(&flat, &gated, &r)[0], 0.0);
}

#[test]
fn refinement_finds_a_layer_thinner_than_a_step_between_two_samples_that_miss_it() {
    // One voxel plane of value 200 in empty space: along z its trilinear profile is a hat two
    // voxels wide, and the table sees only its top (value 170 and up). Two samples a step
    // apart either side of the top miss it unless one lands within 0.15 voxel of it; its
    // cells' potential and the ends' slopes (rising, then falling) say it is there.
    let t =
        tf(r#"{"opacity": [[0, 0], [169, 0], [170, 0.5], [255, 0.5]], "color": [[0, 1, 1, 1]]}"#);
    let mut missed = 0;
    for depth in [40usize, 41, 42, 43, 44, 45, 46, 47] {
        for plane in [17usize, 18] {
            let vol = volume([8, 8, depth], |_, _, z| if z == plane { 200 } else { 0 });
            let reference = centre(&vol, &t, &settings(Integrator::Rectangle, true))[0] as f64;
            let rect = centre(&vol, &t, &settings(Integrator::Rectangle, false))[0] as f64;
            let refined = centre(&vol, &t, &settings(Integrator::Refined, false))[0] as f64;
            if rect == 0.0 {
                missed += 1;
            }
            assert!(
                reference > 0.02,
                "{depth} {plane}: the layer shows ({reference})"
            );
            // Measured: within 18 % at every phase (the top found to 1/8 step); the rectangle
            // rule shows nothing at 6 phases of 8, as refinement did before it weighed the
            // potential (both ends transparent: no change across the interval).
            assert!(
                (refined - reference).abs() <= 0.2 * reference,
                "{depth} {plane}: refined {refined} against the reference {reference}"
            );
        }
    }
    assert!(missed > 0, "no phase where one step misses the layer");
}
