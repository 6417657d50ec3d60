//! The first picture of every shared dataset, with no options but the volume, is a picture:
//! neither nearly empty nor nearly saturated, and with contrast.

mod common;

use common::{datasets, vge};

#[test]
fn the_default_picture_of_every_dataset_shows_something_with_contrast() {
    let Some(ds) = datasets() else { return };
    let d = tempfile::tempdir().unwrap();
    for v in [
        "volvis-engine/engine.nhdr",
        "volvis-bonsai/bonsai.nhdr",
        "volvis-fuel/fuel.nhdr",
        "volvis-hydrogenatom/hydrogenAtom.nhdr",
        "itk-kmeans-t1/KmeansTest_T1UCharRaw.nii.gz",
        "lidc-chest-ct/LIDC2.mha",
        "cthead-dicom",
    ] {
        let out = d.path().join("first.png");
        let r = vge(&[
            "render",
            ds.join(v).to_str().unwrap(),
            "--size",
            "128",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(r.code, 0, "{v}: {}", r.stderr);
        let img = vge_render::Image::read(&out, vge_render::DEFAULT_MAX_PIXELS).unwrap();
        let lum: Vec<f64> = img
            .rgb
            .iter()
            .map(|p| (0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2]) as f64)
            .collect();
        let object: Vec<f64> = lum.iter().copied().filter(|&l| l > 0.02).collect();
        let share = object.len() as f64 / lum.len() as f64;
        let mean = object.iter().sum::<f64>() / object.len().max(1) as f64;
        let sd = (object.iter().map(|l| (l - mean).powi(2)).sum::<f64>()
            / object.len().max(1) as f64)
            .sqrt();
        eprintln!("{v}: object {share:.3} of the image, mean {mean:.3}, sd {sd:.3}");
        assert!((0.03..0.97).contains(&share), "{v}: object share {share}");
        assert!((0.08..0.9).contains(&mean), "{v}: mean luminance {mean}");
        assert!(sd > 0.04, "{v}: contrast (sd) {sd}");
    }
}
