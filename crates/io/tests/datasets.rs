//! Every volume in ../shared/datasets loads with the dims, spacing, type and value range written
//! here (taken from each folder's SOURCE.md).

mod common;

use vge_io::{Format, LoadOptions, RawParams};
use vge_volume::DType;

struct Expect {
    path: &'static str,
    raw: Option<RawParams>,
    format: Format,
    dims: [usize; 3],
    spacing: [f64; 3],
    dtype: DType,
    range: (f64, f64),
}

#[expect(
    clippy::too_many_lines,
    reason = "one table of the shared datasets, an entry each; split up it would no longer read as a table"
)]
fn table() -> Vec<Expect> {
    let e = |path, format, dims, spacing, dtype, range| Expect {
        path,
        raw: None,
        format,
        dims,
        spacing,
        dtype,
        range,
    };
    vec![
        Expect {
            raw: Some(RawParams {
                dims: [256, 256, 113],
                dtype: DType::U16,
                big_endian: true,
                spacing: Some([1.0, 1.0, 2.0]),
                offset: 0,
                rescale: None,
                units: None,
            }),
            ..e(
                "cthead",
                Format::RawSlices,
                [256, 256, 113],
                [1.0, 1.0, 2.0],
                DType::U16,
                (0.0, 3272.0),
            )
        },
        e(
            "cthead-dicom",
            Format::Dicom,
            [256, 256, 113],
            [1.0, 1.0, 2.0],
            DType::I16,
            (-1024.0, 2248.0),
        ),
        e(
            "vtk-headsq/quarter.nhdr",
            Format::Nrrd,
            [64, 64, 93],
            [3.2, 3.2, 1.5],
            DType::I16,
            (0.0, 3926.0),
        ),
        e(
            "vtk-headsq",
            Format::Nrrd,
            [64, 64, 93],
            [3.2, 3.2, 1.5],
            DType::I16,
            (0.0, 3926.0),
        ),
        e(
            "volvis-engine/engine.nhdr",
            Format::Nrrd,
            [256, 256, 128],
            [1.0; 3],
            DType::U8,
            (0.0, 255.0),
        ),
        e(
            "volvis-bonsai/bonsai.nhdr",
            Format::Nrrd,
            [256, 256, 256],
            [1.0; 3],
            DType::U8,
            (0.0, 255.0),
        ),
        e(
            "volvis-fuel/fuel.nhdr",
            Format::Nrrd,
            [64, 64, 64],
            [1.0; 3],
            DType::U8,
            (0.0, 255.0),
        ),
        e(
            "volvis-hydrogenatom/hydrogenAtom.nhdr",
            Format::Nrrd,
            [128, 128, 128],
            [1.0; 3],
            DType::U8,
            (0.0, 250.0),
        ),
        e(
            "volvis-marschnerlobb/marschnerlobb.nhdr",
            Format::Nrrd,
            [41, 41, 41],
            [1.0; 3],
            DType::U8,
            (0.0, 255.0),
        ),
        e(
            "volvis-neghip/neghip.nhdr",
            Format::Nrrd,
            [64, 64, 64],
            [1.0; 3],
            DType::U8,
            (0.0, 255.0),
        ),
        e(
            "volvis-tooth/tooth.nrrd",
            Format::Nrrd,
            [103, 94, 161],
            [1.0; 3],
            DType::U8,
            (0.0, 255.0),
        ),
        e(
            "lidc-chest-ct/LIDC2.mha",
            Format::MetaImage,
            [256, 256, 133],
            [1.40625, 1.40625, 2.5],
            DType::U8,
            (0.0, 255.0),
        ),
        e(
            "itk-kmeans-t1/KmeansTest_T1UCharRaw.nii.gz",
            Format::Nifti,
            [128, 128, 62],
            [2.0, 2.0, 3.0],
            DType::I16,
            (0.0, 255.0),
        ),
        e(
            "vtk-ironprot/ironProt.vtk",
            Format::Vtk,
            [68, 68, 68],
            [1.0; 3],
            DType::U8,
            (0.0, 255.0),
        ),
    ]
}

#[test]
fn every_shared_volume_loads_as_documented() {
    let Some(root) = common::datasets() else {
        return;
    };
    let table = table();
    // Every dataset folder (but the DICOM robustness samples, tested in dicom.rs) is covered.
    for entry in std::fs::read_dir(&root).unwrap() {
        let entry = entry.unwrap();
        if !entry.path().is_dir() {
            continue;
        }
        let name = entry.file_name().to_string_lossy().into_owned();
        if name == "dicom-samples" {
            continue;
        }
        assert!(
            table
                .iter()
                .any(|e| e.path.split('/').next() == Some(name.as_str())),
            "dataset folder {name} has no expectation in this test"
        );
    }
    for e in &table {
        let opts = LoadOptions {
            raw: e.raw.clone(),
            ..common::opts()
        };
        let p = root.join(e.path);
        let l = vge_io::load(&p, &opts).unwrap_or_else(|err| panic!("{}: {err}", e.path));
        let v = &l.volume;
        assert_eq!(l.format, e.format, "{}", e.path);
        assert_eq!(v.dims(), e.dims, "{}", e.path);
        for a in 0..3 {
            assert!(
                (v.spacing()[a] - e.spacing[a]).abs() < 1e-9,
                "{}: spacing {:?}",
                e.path,
                v.spacing()
            );
        }
        assert_eq!(v.dtype(), e.dtype, "{}", e.path);
        assert_eq!(v.range(), e.range, "{}", e.path);
    }
}

#[test]
fn engine_voxels_match_the_published_checksum_statistics() {
    let Some(root) = common::datasets() else {
        return;
    };
    let l = vge_io::load(&root.join("volvis-engine/engine.nhdr"), &common::opts()).unwrap();
    // SOURCE.md: 16-bin histogram of the decoded voxels.
    let h = l.volume.histogram(16);
    assert_eq!(
        h.counts,
        [
            6939152, 132458, 74281, 58665, 54406, 56475, 77976, 93377, 465554, 335084, 11062, 9327,
            21109, 16797, 6930, 35955
        ]
    );
}

#[test]
fn cthead_hist_matches_source_md() {
    let Some(root) = common::datasets() else {
        return;
    };
    let opts = LoadOptions {
        raw: Some(RawParams {
            dims: [256, 256, 113],
            dtype: DType::U16,
            big_endian: true,
            spacing: None,
            offset: 0,
            rescale: None,
            units: None,
        }),
        ..common::opts()
    };
    let l = vge_io::load(&root.join("cthead"), &opts).unwrap();
    let h = l.volume.histogram(16);
    assert_eq!(
        h.counts,
        [
            4975254, 367455, 112091, 74829, 220472, 1215792, 82338, 58704, 50930, 71294, 89294,
            48210, 28188, 6323, 1453, 2941
        ]
    );
    // Read little-endian it is garbage: the range says so.
    let le = LoadOptions {
        raw: Some(RawParams {
            big_endian: false,
            ..opts.raw.clone().unwrap()
        }),
        ..common::opts()
    };
    assert_ne!(
        vge_io::load(&root.join("cthead"), &le)
            .unwrap()
            .volume
            .range(),
        (0.0, 3272.0)
    );
}
