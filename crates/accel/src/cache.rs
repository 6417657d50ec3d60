//! A cache for encoded step maps, keyed by the volume's content, the transfer function and the
//! encoding parameters. Files are written atomically; a corrupt, truncated or stale file is
//! detected (magic, version, key, dims, length and checksum) and reported, never trusted.

use std::fs;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

const MAGIC: &[u8; 8] = b"VGESTEP1";
const HEADER: usize = 8 + 8 + 3 * 8 + 8 + 8;

/// FNV-1a, 64 bits: a fast, stable content hash (not cryptographic; it only keys a cache).
pub fn fnv1a(bytes: &[u8], seed: u64) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64 ^ seed;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Why a cached map was not used.
#[derive(Debug, PartialEq, Eq)]
pub enum CacheMiss {
    /// No file for this key.
    Absent,
    /// The file exists but is unusable (the reason).
    Invalid(String),
}

/// The cache file of `key` in `dir`.
pub fn cache_path(dir: &Path, key: u64) -> PathBuf {
    dir.join(format!("stepmap-{key:016x}.vsm"))
}

/// Reads the step map of `key` for a grid of `dims` voxels.
pub fn load(dir: &Path, key: u64, dims: [usize; 3]) -> Result<Vec<u8>, CacheMiss> {
    let path = cache_path(dir, key);
    // A cache file holds a header and one code per voxel: anything longer is not one (and a
    // link to a device is refused, not read without end).
    let limit = 4096 + dims.iter().product::<usize>() as u64;
    let bytes = match vge_volume::read_regular(&path, limit) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Err(CacheMiss::Absent),
        Err(e) => return Err(CacheMiss::Invalid(format!("{}: {e}", path.display()))),
    };
    decode(&bytes, key, dims).map_err(|m| CacheMiss::Invalid(format!("{}: {m}", path.display())))
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().expect("8 bytes"))
}

/// Parses a cache file's bytes, checking everything.
pub fn decode(bytes: &[u8], key: u64, dims: [usize; 3]) -> Result<Vec<u8>, String> {
    if bytes.len() < HEADER {
        return Err(format!("truncated header ({} bytes)", bytes.len()));
    }
    if &bytes[..8] != MAGIC {
        return Err("not a vge step-map file (bad magic)".into());
    }
    if u64_at(bytes, 8) != key {
        return Err("made for another volume, transfer function or parameters (stale key)".into());
    }
    let fdims = [u64_at(bytes, 16), u64_at(bytes, 24), u64_at(bytes, 32)];
    if fdims != dims.map(|d| d as u64) {
        return Err(format!("dims {fdims:?} but the volume has {dims:?}"));
    }
    let len = u64_at(bytes, 40) as usize;
    let sum = u64_at(bytes, 48);
    let payload = &bytes[HEADER..];
    if payload.len() != len {
        return Err(format!(
            "payload of {} bytes, the header says {len} (truncated?)",
            payload.len()
        ));
    }
    if fnv1a(payload, 0) != sum {
        return Err("checksum mismatch (corrupt)".into());
    }
    let voxels = dims.iter().product::<usize>();
    let mut out = Vec::with_capacity(voxels);
    flate2::read::ZlibDecoder::new(payload)
        .take(voxels as u64 + 1)
        .read_to_end(&mut out)
        .map_err(|e| format!("corrupt compressed payload: {e}"))?;
    if out.len() != voxels {
        return Err(format!("{} codes for {voxels} voxels", out.len()));
    }
    Ok(out)
}

/// The bytes of a cache file for `codes`.
pub fn encode(codes: &[u8], key: u64, dims: [usize; 3]) -> Vec<u8> {
    let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
    z.write_all(codes).expect("writing to memory");
    let payload = z.finish().expect("writing to memory");
    let mut out = Vec::with_capacity(HEADER + payload.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&key.to_le_bytes());
    for d in dims {
        out.extend_from_slice(&(d as u64).to_le_bytes());
    }
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&fnv1a(&payload, 0).to_le_bytes());
    out.extend_from_slice(&payload);
    out
}

/// Writes the step map of `key` atomically (temporary file, then rename).
pub fn store(dir: &Path, key: u64, dims: [usize; 3], codes: &[u8]) -> std::io::Result<PathBuf> {
    fs::create_dir_all(dir)?;
    let path = cache_path(dir, key);
    write_atomic(&path, &encode(codes, key, dims))?;
    Ok(path)
}

/// Writes `bytes` to `path` through a temporary file beside it and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let name = path
        .file_name()
        .unwrap_or_default()
        .to_string_lossy()
        .into_owned();
    let tmp = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    let res = (|| {
        let mut f = fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        fs::rename(&tmp, path)
    })();
    if res.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    res
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_every_corruption_is_caught() {
        let dir = std::env::temp_dir().join(format!("vge-cache-test-{}", std::process::id()));
        let dims = [5, 4, 3];
        let codes: Vec<u8> = (0..60).map(|i| (i % 9 + 1) as u8).collect();
        let p = store(&dir, 42, dims, &codes).unwrap();
        assert_eq!(load(&dir, 42, dims).unwrap(), codes);
        assert_eq!(load(&dir, 43, dims), Err(CacheMiss::Absent));
        let good = fs::read(&p).unwrap();
        let bad = |b: &[u8]| decode(b, 42, dims).unwrap_err();
        assert!(bad(&good[..20]).contains("truncated header"));
        assert!(bad(&good[..good.len() - 3]).contains("truncated"));
        let mut flip = good.clone();
        let last = flip.len() - 2;
        flip[last] ^= 0xff;
        assert!(bad(&flip).contains("checksum"));
        let mut magic = good.clone();
        magic[0] = b'X';
        assert!(bad(&magic).contains("magic"));
        assert!(decode(&good, 7, dims).unwrap_err().contains("stale"));
        assert!(decode(&good, 42, [5, 4, 4]).unwrap_err().contains("dims"));
        fs::write(&p, b"garbage").unwrap();
        assert!(matches!(load(&dir, 42, dims), Err(CacheMiss::Invalid(_))));
        let _ = fs::remove_dir_all(dir);
    }
}
