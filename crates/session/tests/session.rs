//! Session files as earlier viewers wrote them: they load, mean the same settings, and are written
//! back byte for byte.

use vge_render::{Accel, Mode};
use vge_session::Session;

/// Files written by the viewer before the settings took their names from vge-render's tables.
const OLD: [(&str, &str); 2] = [
    (
        "composite-shaded.json",
        include_str!("sessions/composite-shaded.json"),
    ),
    (
        "mip-adaptive-crop.json",
        include_str!("sessions/mip-adaptive-crop.json"),
    ),
];

#[test]
fn old_session_files_load_and_are_written_back_unchanged() {
    for (name, text) in OLD {
        let s = Session::from_json(text, name).unwrap();
        assert_eq!(s.to_json(), text, "{name}");
    }
}

#[test]
fn old_session_files_mean_the_same_settings() {
    let s = Session::from_json(OLD[0].1, OLD[0].0).unwrap();
    let r = s.render.settings(0.5).unwrap();
    assert_eq!((r.mode, r.accel), (Mode::Composite, Accel::LeapErt));
    assert_eq!((r.step, r.ert, r.epsilon), (0.5, 0.98, 0.01));
    let sh = r.shading.unwrap();
    assert_eq!(
        [sh.ambient, sh.diffuse, sh.specular, sh.shininess],
        [0.15, 0.75, 0.25, 16.0]
    );
    assert_eq!((s.render.width, s.render.height), (200, 150));

    // An isovalue kept from a visit to mode iso does not make the MIP an isosurface.
    let s = Session::from_json(OLD[1].1, OLD[1].0).unwrap();
    assert_eq!(s.render.iso, Some(87.5));
    let r = s.render.settings(2.0).unwrap();
    assert_eq!((r.mode, r.accel), (Mode::Mip, Accel::Adaptive));
    assert_eq!((r.step, r.ert, r.epsilon), (1.0, 0.95, 0.02));
    assert!(r.shading.is_none());
    assert_eq!(r.background, [0.1, 0.2, 0.3]);
    assert_eq!(r.crop, Some(([1.0, 2.0, 3.0], [200.0, 210.0, 100.0])));
    let iso = OLD[1].1.replace("\"mip\"", "\"iso\"");
    let s = Session::from_json(&iso, "iso.json").unwrap();
    assert_eq!(s.render.settings(1.0).unwrap().mode, Mode::Iso(87.5));
}

#[test]
fn the_optional_fields_may_be_missing() {
    let text = OLD[0]
        .1
        .replace("    \"iso\": null,\n", "")
        .replace("    \"crop\": null,\n", "");
    assert_ne!(text, OLD[0].1);
    let s = Session::from_json(&text, "short.json").unwrap();
    assert_eq!(s, Session::from_json(OLD[0].1, "full.json").unwrap());
}

#[test]
fn unknown_names_are_refused_naming_the_file_the_setting_and_the_choices() {
    for (from, to, needles) in [
        (
            "\"leap+ert\"",
            "\"fast\"",
            ["accel 'fast'", "none, leap, leap+ert, adaptive"],
        ),
        (
            "\"composite\"",
            "\"glow\"",
            ["mode 'glow'", "composite, mip, minip, average, iso"],
        ),
    ] {
        let bad = OLD[0].1.replace(from, to);
        let e = Session::from_json(&bad, "t.json").unwrap_err();
        assert!(e.starts_with("t.json"), "{e}");
        for n in needles {
            assert!(e.contains(n), "{e}");
        }
    }
    let no_value = OLD[0].1.replace("\"composite\"", "\"iso\"");
    let e = Session::from_json(&no_value, "t.json").unwrap_err();
    assert!(e.contains("t.json") && e.contains("iso value"), "{e}");
}
