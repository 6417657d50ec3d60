//! Helpers for the renderer's tests: volumes from the repository and from ../shared/datasets.
#![allow(dead_code)]

use std::path::PathBuf;

use vge_io::{LoadOptions, RawParams};
use vge_render::{Camera, Orbit};
use vge_volume::{DType, Geometry, Volume};

/// The embedded engine (in the repository).
pub fn engine() -> Volume {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/engine/engine.nhdr");
    vge_io::load(&p, &opts()).unwrap().volume
}

/// Load options without progress bars.
pub fn opts() -> LoadOptions {
    LoadOptions {
        progress: false,
        ..LoadOptions::default()
    }
}

/// `../shared/datasets`; `None` (skip) locally when missing, a failure under CI.
pub fn datasets() -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/datasets");
    if p.is_dir() {
        Some(p)
    } else if std::env::var_os("CI").is_some() {
        panic!("CI is set but {} is missing", p.display());
    } else {
        eprintln!("skipping: {} is missing", p.display());
        None
    }
}

/// The packet paths this CPU has (widest first); each one it lacks is named on stderr, so that
/// a run (under CI too) says which paths it did not check.
pub fn packet_paths() -> Vec<vge_render::Simd> {
    vge_render::Simd::PACKETS
        .into_iter()
        .filter(|s| {
            if let Some(f) = s.missing_feature() {
                eprintln!("skipping the {s} packet path: this CPU lacks {f}");
            }
            s.is_available()
        })
        .collect()
}

/// Every shared volume (name, volume).
pub fn shared_volumes() -> Vec<(String, Volume)> {
    let Some(root) = datasets() else {
        return Vec::new();
    };
    let cthead = LoadOptions {
        raw: Some(RawParams {
            dims: [256, 256, 113],
            dtype: DType::U16,
            big_endian: true,
            spacing: Some([1.0, 1.0, 2.0]),
            offset: 0,
            rescale: None,
            units: None,
        }),
        ..opts()
    };
    let list: Vec<(&str, LoadOptions)> = vec![
        ("cthead", cthead),
        ("cthead-dicom", opts()),
        ("vtk-headsq", opts()),
        ("volvis-engine", opts()),
        ("volvis-bonsai", opts()),
        ("volvis-fuel", opts()),
        ("volvis-hydrogenatom", opts()),
        ("volvis-marschnerlobb", opts()),
        ("volvis-neghip/neghip.nhdr", opts()),
        ("volvis-tooth", opts()),
        ("lidc-chest-ct", opts()),
        ("itk-kmeans-t1", opts()),
        ("vtk-ironprot", opts()),
    ];
    list.into_iter()
        .map(|(name, o)| {
            (
                name.to_string(),
                vge_io::load(&root.join(name), &o)
                    .unwrap_or_else(|e| panic!("{e}"))
                    .volume,
            )
        })
        .collect()
}

/// Two views of a volume that the invariant tests render: oblique and zoomed in perspective, and
/// from below in parallel projection.
pub fn two_views(g: &Geometry) -> [Camera; 2] {
    [
        Camera::orbit(
            g,
            &Orbit {
                azimuth: 30.0,
                elevation: 20.0,
                zoom: 1.4,
                ..Orbit::default()
            },
        ),
        Camera::orbit(
            g,
            &Orbit {
                azimuth: 200.0,
                elevation: -35.0,
                perspective: None,
                ..Orbit::default()
            },
        ),
    ]
}
