// A 3D Slicer segmentation's header (`.seg.nrrd`): its segments read or an error naming the
// line, never a panic; and the label volume the rest of the input makes (dims from its first
// three bytes, voxels after) placed on a small scan grid: a label map or a clear error.
#![no_main]
use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;
use vge_volume::{Geometry, VoxelSlice};

static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();

fuzz_target!(|data: &[u8]| {
    let dir = DIR.get_or_init(|| tempfile::tempdir().expect("temp dir"));
    let path = dir.path().join("x.seg.nrrd");
    std::fs::write(&path, data).expect("writing the input");
    if let Ok(Some(table)) = vge_io::segment_table(&path) {
        for (v, l) in &table.labels {
            assert!(*v <= vge_io::MAX_LABEL);
            assert!(l.rgb.iter().all(|c| (0.0..=1.0).contains(c)), "{l:?}");
        }
    }
    if data.len() > 3 {
        let dims = [1 + data[0] as usize % 9, 1 + data[1] as usize % 9, 1 + data[2] as usize % 9];
        let n = dims.iter().product::<usize>();
        let voxels = &data[3..];
        let mut g = Geometry::new(dims, [0.5 + (data[0] % 4) as f64; 3]);
        g.origin = [(data[1] as f64) - 128.0, 0.0, (data[2] as f64) * 0.25];
        let scan = Geometry::new([7, 5, 6], [1.0; 3]);
        let slice = VoxelSlice::U8(&voxels[..voxels.len().min(n)]);
        if let Ok(m) = vge_render::LabelMap::new(&g, slice, &scan) {
            assert_eq!(m.dims(), [7, 5, 6]);
            let style = vge_render::LabelStyle::default();
            for p in [[0.0f32, 0.0, 0.0], [3.3, 2.2, 4.9], [-5.0, 99.0, f32::NAN]] {
                let o = m.occupancy(&style, p);
                assert!((0.0..=1.0 + 1e-6).contains(&o), "{o}");
            }
        }
    }
});
