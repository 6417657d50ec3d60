// OME-Zarr multiscales metadata (a group's `.zattrs` or `zarr.json`): parse or error, never
// panic; what parses has an axis order vge reads, and every level a path inside the group and
// one positive, finite scale and one finite translation per axis.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = std::path::Path::new("fuzz/zarr.json");
    if let Ok(m) = vge_io::zarr::parse_multiscales(data, path) {
        assert!(["zyx", "czyx", "tzyx", "tczyx"].contains(&m.axes), "{m:?}");
        assert!(m.version == "0.4" || m.version == "0.5");
        assert!(!m.datasets.is_empty());
        for d in &m.datasets {
            assert!(!d.path.is_empty() && !d.path.starts_with('/'), "{d:?}");
            assert!(d.path.split('/').all(|s| s != ".." && s != "."), "{d:?}");
            assert_eq!(d.scale.len(), m.axes.len(), "{d:?}");
            assert_eq!(d.translation.len(), m.axes.len(), "{d:?}");
            assert!(d.scale.iter().all(|s| s.is_finite() && *s > 0.0), "{d:?}");
            assert!(d.translation.iter().all(|t| t.is_finite()), "{d:?}");
        }
    }
});
