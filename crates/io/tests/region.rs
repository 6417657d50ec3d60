//! Reading a box of a volume ([`LoadOptions::region`]): the voxels of the box, placed where they
//! lie, equal to the whole volume read and cut, for NRRD (attached and detached, raw and gzip)
//! and MetaImage (raw and zlib) and TIFF (a multi-page file, a folder of slices) read by
//! themselves, and for the readers that cut the whole.

use std::path::Path;

use vge_io::{LoadOptions, NrrdStream, Region};
use vge_volume::{Geometry, Volume, VoxelData};

/// A 37x23x11 16-bit volume whose voxels say where they are.
fn volume() -> Volume {
    let dims = [37, 23, 11];
    let data: Vec<u16> = (0..dims[0] * dims[1] * dims[2])
        .map(|i| (i * 7 % 65521) as u16)
        .collect();
    let mut g = Geometry::new(dims, [0.5, 0.7, 1.3]);
    g.origin = [10.0, -4.0, 2.5];
    Volume::new(g, VoxelData::U16(data)).unwrap()
}

fn opts(region: Option<Region>) -> LoadOptions {
    LoadOptions {
        progress: false,
        region,
        ..LoadOptions::default()
    }
}

fn check(path: &Path, streamed: bool) {
    let whole = vge_io::load(path, &opts(None)).unwrap().volume;
    for (lo, hi) in [
        ([0, 0, 0], [37, 23, 11]),
        ([3, 5, 2], [20, 23, 9]),
        ([36, 0, 10], [99, 99, 99]),
        ([0, 22, 0], [1, 23, 1]),
    ] {
        let l = vge_io::load(path, &opts(Some(Region { lo, hi }))).unwrap();
        let r = l.region.as_ref().expect("where the region lies");
        assert_eq!(r.lo, lo);
        assert_eq!(&r.whole, whole.geometry());
        let hi = [0, 1, 2].map(|a| hi[a].min(whole.dims()[a]));
        let want = whole.region(lo, hi).unwrap();
        assert_eq!(
            l.volume.data(),
            want.data(),
            "{}: {lo:?}..{hi:?}",
            path.display()
        );
        assert_eq!(l.volume.geometry(), want.geometry());
        let cut = l.notes.iter().any(|n| n.contains("reads whole volumes"));
        assert_eq!(cut, !streamed, "{}: {:?}", path.display(), l.notes);
    }
    let outside = Region {
        lo: [0, 0, 11],
        hi: [5, 5, 12],
    };
    let e = vge_io::load(path, &opts(Some(outside)))
        .unwrap_err()
        .to_string();
    assert!(e.contains("outside the volume"), "{e}");
}

#[test]
fn regions_equal_the_whole_volume_cut() {
    let dir = tempfile::tempdir().unwrap();
    let v = volume();
    for (name, gzip) in [
        ("a.nrrd", false),
        ("b.nrrd", true),
        ("c.nhdr", false),
        ("d.nhdr", true),
    ] {
        let p = dir.path().join(name);
        let mut s = NrrdStream::create(&p, v.geometry(), v.dtype(), None, gzip, false).unwrap();
        s.write(&v.data().to_le_bytes()).unwrap();
        s.finish().unwrap();
        check(&p, true);
    }
    for name in ["e.mha", "f.mhd", "g.nhdr"] {
        let p = dir.path().join(name);
        vge_io::save(&v, &p, false).unwrap();
        check(&p, true);
    }
    // TIFF: a multi-page file and a folder of slices decode only the region's pages.
    let slices: Vec<Vec<u16>> = match v.data() {
        VoxelData::U16(d) => d.chunks(37 * 23).map(<[u16]>::to_vec).collect(),
        _ => unreachable!(),
    };
    let encode = |pages: &[Vec<u16>]| {
        let mut buf = std::io::Cursor::new(Vec::new());
        {
            let mut enc = tiff::encoder::TiffEncoder::new(&mut buf).unwrap();
            for p in pages {
                enc.write_image::<tiff::encoder::colortype::Gray16>(37, 23, p)
                    .unwrap();
            }
        }
        buf.into_inner()
    };
    let p = dir.path().join("stack.tif");
    std::fs::write(&p, encode(&slices)).unwrap();
    check(&p, true);
    let folder = dir.path().join("slices");
    std::fs::create_dir(&folder).unwrap();
    for (i, sl) in slices.iter().enumerate() {
        std::fs::write(
            folder.join(format!("s{i:03}.tif")),
            encode(std::slice::from_ref(sl)),
        )
        .unwrap();
    }
    check(&folder, true);
    // A reader without region reads: VTK.
    let p = dir.path().join("h.vtk");
    let mut text =
        String::from("# vtk DataFile Version 3.0\nv\nBINARY\nDATASET STRUCTURED_POINTS\n");
    text += "DIMENSIONS 37 23 11\nSPACING 0.5 0.7 1.3\nORIGIN 10 -4 2.5\nPOINT_DATA 9361\n";
    text += "SCALARS v unsigned_short 1\nLOOKUP_TABLE default\n";
    let mut bytes = text.into_bytes();
    if let VoxelData::U16(d) = v.data() {
        for x in d {
            bytes.extend_from_slice(&x.to_be_bytes());
        }
    }
    std::fs::write(&p, bytes).unwrap();
    check(&p, false);
}
