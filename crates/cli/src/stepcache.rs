//! Step maps through the on-disk cache: keyed by the volume's content, the transfer function and
//! the encoding parameters; a missing, stale or corrupt file is rebuilt (and said so).

use std::path::PathBuf;

use vge_accel::cache::{self, CacheMiss, fnv1a};
use vge_render::{Renderer, Settings};
use vge_transfer::TransferFunction;
use vge_volume::Volume;

/// The format version of the key: bump when the encoder's output changes.
const KEY_VERSION: u64 = 1;

/// Where cached maps live: `$VGE_CACHE`, else `$XDG_CACHE_HOME/vge/stepmaps`, else
/// `~/.cache/vge/stepmaps`.
pub fn dir() -> PathBuf {
    if let Some(d) = std::env::var_os("VGE_CACHE") {
        return PathBuf::from(d);
    }
    let base = std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
        .unwrap_or_else(std::env::temp_dir);
    base.join("vge").join("stepmaps")
}

/// What the cache key takes of a volume: a hash of its voxels, and its dims, spacing,
/// direction and type; taken when the volume is loaded (the volume is not kept).
#[derive(Clone, Debug)]
pub struct VolumeKey {
    data: u64,
    meta: String,
}

impl VolumeKey {
    /// The key of `vol`.
    pub fn of(vol: &Volume) -> VolumeKey {
        let g = vol.geometry();
        VolumeKey {
            data: fnv1a(&vol.data().to_le_bytes(), KEY_VERSION),
            meta: format!(
                "{:?}{:?}{:?}{:?}|",
                g.dims,
                g.spacing,
                g.direction,
                vol.dtype()
            ),
        }
    }
}

/// The cache key of a volume, a transfer function and the settings that shape the codes.
pub fn key(vol: &VolumeKey, tf: &TransferFunction, s: &Settings) -> u64 {
    let mut h = vol.data;
    let mut meta = vol.meta.clone();
    meta += &tf.to_json().to_string();
    // The encoder's name from vge_render's table: the same names this key always spelled, so
    // existing cache files stay valid (see the test below).
    meta += &format!(
        "|{:08x}|{:016x}|{}",
        s.epsilon.to_bits(),
        s.step.to_bits(),
        s.encoder.name()
    );
    h ^= fnv1a(meta.as_bytes(), h);
    h
}

/// What happened when the codes were looked up.
pub struct Report {
    /// The codes came from the cache.
    pub hit: bool,
    /// Why the cache was not used (absent, or the reason it was rejected).
    pub miss: Option<String>,
    /// Milliseconds of encoding (0 on a hit).
    pub encode_ms: f64,
    /// The cache file.
    pub path: PathBuf,
}

/// The step codes for this volume, TF and settings: from the cache when valid, otherwise encoded
/// and stored (a failure to store is reported, not fatal).
pub fn codes(
    r: &Renderer,
    vol: &VolumeKey,
    tf: &TransferFunction,
    s: &Settings,
    use_cache: bool,
) -> (Vec<u8>, Report) {
    let k = key(vol, tf, s);
    let d = dir();
    let dims = r.voxel_dims();
    let path = cache::cache_path(&d, k);
    let miss = if use_cache {
        match cache::load(&d, k, dims) {
            Ok(c) => {
                return (
                    c,
                    Report {
                        hit: true,
                        miss: None,
                        encode_ms: 0.0,
                        path,
                    },
                );
            }
            Err(CacheMiss::Absent) => None,
            Err(CacheMiss::Invalid(why)) => Some(why),
        }
    } else {
        Some("cache disabled".to_string())
    };
    let (c, ms) = r.encode_for(tf, s);
    if use_cache && let Err(e) = cache::store(&d, k, dims, &c) {
        eprintln!(
            "warning: could not cache the step map in {}: {e}",
            d.display()
        );
    }
    if let Some(why) = &miss
        && use_cache
    {
        eprintln!("note: rebuilt the step map: {why}");
    }
    (
        c,
        Report {
            hit: false,
            miss,
            encode_ms: ms,
            path,
        },
    )
}

#[cfg(test)]
mod tests {
    use vge_render::Encoder;

    #[test]
    fn cache_keys_spell_the_encoders_as_they_always_did() {
        // The names in keys written before the name tables existed.
        let before = [
            (Encoder::Heuristic, "heuristic"),
            (Encoder::HeuristicSequential, "sequential"),
            (Encoder::Exhaustive, "exhaustive"),
        ];
        for (e, name) in before {
            assert_eq!(e.name(), name);
        }
    }
}
