// The step-map cache reader: a file found in the cache folder may be anything. The first byte
// chooses what the rest is: the whole file (checked as it is), or a payload wrapped in a valid
// header for small dims (so that the fuzzer reaches the decompression past the checksum).
#![no_main]
use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;
use vge_accel::cache;

static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();

const KEY: u64 = 0x5eed;

fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    let dir = DIR.get_or_init(|| tempfile::tempdir().expect("temp dir"));
    let dims = [
        1 + (mode as usize & 7),
        1 + ((mode as usize >> 3) & 7),
        1 + (mode as usize >> 6),
    ];
    let bytes = if mode & 1 == 0 {
        rest.to_vec()
    } else {
        // A valid header around the fuzzer's payload: encode() of nothing gives its layout.
        let mut b = cache::encode(&[], KEY, dims);
        b.truncate(56);
        b[40..48].copy_from_slice(&(rest.len() as u64).to_le_bytes());
        b[48..56].copy_from_slice(&cache::fnv1a(rest, 0).to_le_bytes());
        b.extend_from_slice(rest);
        b
    };
    let path = cache::cache_path(dir.path(), KEY);
    std::fs::write(&path, &bytes).expect("writing the input");
    let voxels = dims.iter().product::<usize>();
    for got in [
        cache::decode(&bytes, KEY, dims),
        cache::load(dir.path(), KEY, dims).map_err(|e| format!("{e:?}")),
    ] {
        if let Ok(codes) = got {
            assert_eq!(codes.len(), voxels);
        }
    }
});
