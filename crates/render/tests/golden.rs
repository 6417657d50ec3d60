//! Every blend mode on the embedded engine against a small checked-in golden image, and the
//! opacity correction: images converge as the step shrinks.
//! `VGE_BLESS=1 cargo test -p vge-render --test golden` rewrites the golden images.

mod common;

use std::path::PathBuf;

use vge_render::{Camera, Image, Integrator, Mode, Orbit, Renderer, Settings, compare};
use vge_transfer::{VolumeStats, preset};

fn golden(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/golden")
        .join(format!("{name}.png"))
}

#[test]
fn every_blend_mode_matches_its_golden_image() {
    let vol = common::engine();
    let stats = VolumeStats::of(&vol);
    let semi = preset("semi", &stats).unwrap();
    // Projections show the value itself: a grey ramp that is opaque from the background up.
    let ramp = vge_transfer::TransferFunction::from_json(
        r#"{"opacity": [[0, 0.3], [255, 1]], "color": [[0, 0.25, 0.25, 0.25], [255, 1, 1, 1]]}"#,
        "ramp",
    )
    .unwrap();
    let r = Renderer::new(&vol);
    let cam = Camera::orbit(
        vol.geometry(),
        &Orbit {
            azimuth: 35.0,
            elevation: 25.0,
            zoom: 1.5,
            ..Orbit::default()
        },
    );
    let bless = std::env::var_os("VGE_BLESS").is_some();
    let (rect, refined) = (Integrator::Rectangle, Integrator::Refined);
    for (name, mode, integrator) in [
        ("composite", Mode::Composite, rect),
        ("composite-refined", Mode::Composite, refined),
        ("mip", Mode::Mip, rect),
        ("minip", Mode::Minip, rect),
        ("average", Mode::Average, rect),
        ("iso", Mode::Iso(150.0), rect),
    ] {
        let s = Settings {
            mode,
            integrator,
            ..Settings::default()
        };
        let tf = if matches!(mode, Mode::Composite | Mode::Iso(_)) {
            &semi
        } else {
            &ramp
        };
        let img = r.render(&r.prepare(tf, &s), &cam, 64, 64, &s).image;
        let path = golden(name);
        if bless {
            std::fs::create_dir_all(path.parent().unwrap()).unwrap();
            img.write_png(&path).unwrap();
            continue;
        }
        let want = Image::read(&path, vge_render::DEFAULT_MAX_PIXELS)
            .unwrap_or_else(|e| panic!("{e} (run with VGE_BLESS=1 to create it)"));
        // Quantise ours the same way before comparing: the golden image is 8-bit.
        let ours = Image {
            rgb: img
                .to_rgb8()
                .chunks(3)
                .map(|c| [0, 1, 2].map(|i| c[i] as f32 / 255.0))
                .collect(),
            ..img
        };
        let m = compare(&ours, &want, [0.0; 3]).unwrap();
        // Tolerance for other CPUs' float rounding: at most 2 steps anywhere, a tiny mean error.
        assert!(m.max_diff <= 2.0 && m.e_rel < 0.5, "{name}: {m:?}");
        assert!(m.object_pixels > 200, "{name}: the image shows too little");
    }
}

#[test]
fn opacity_correction_makes_the_step_irrelevant() {
    let vol = common::engine();
    let stats = VolumeStats::of(&vol);
    let tf = preset("semi", &stats).unwrap();
    let r = Renderer::new(&vol);
    let cam = Camera::orbit(
        vol.geometry(),
        &Orbit {
            azimuth: 15.0,
            elevation: 20.0,
            zoom: 1.5,
            ..Orbit::default()
        },
    );
    let render = |step: f64| {
        let s = Settings {
            step,
            shading: None,
            ..Settings::default()
        };
        r.render(&r.prepare(&tf, &s), &cam, 96, 96, &s).image
    };
    let (full, half) = (render(1.0), render(0.5));
    let m = compare(&full, &half, [0.0; 3]).unwrap();
    assert!(m.e_rel < 1.0, "step 1 against step 0.5: {m:?}");
    // Without correction the same opacities would double the optical depth at half the step.
    assert!(m.object_pixels > 3000);
}
