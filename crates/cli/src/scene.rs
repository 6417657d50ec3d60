//! The peers' scene files (../shared/peers/scenes/*.json): volume, transfer function, shading,
//! step, image size and camera path of a benchmark, so vge renders exactly what VTK renders.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use serde_json::Value;
use vge_io::{LoadOptions, Loaded, RawParams};
use vge_render::{Camera, Projection, Settings, Shading};
use vge_transfer::TransferFunction;
use vge_volume::DType;

/// A parsed scene.
pub struct Scene {
    /// The file it came from.
    pub path: PathBuf,
    /// Its name (file stem).
    pub name: String,
    /// The transfer function, in the volume's raw units.
    pub tf: TransferFunction,
    /// Phong parameters (None when shading is disabled).
    pub shading: Option<Shading>,
    /// World-space distance between samples.
    pub step: f64,
    /// Image size.
    pub width: usize,
    /// Image size.
    pub height: usize,
    /// Background colour, 0..1.
    pub background: [f32; 3],
    /// One camera per frame of the turntable.
    pub cameras: Vec<Camera>,
    volume: Value,
}

fn num(v: &Value, key: &str, path: &Path) -> Result<f64> {
    v.get(key)
        .and_then(Value::as_f64)
        .ok_or_else(|| anyhow!("{}: missing number '{key}'", path.display()))
}

fn vec3(v: &Value, key: &str, path: &Path) -> Result<[f64; 3]> {
    let a = v
        .get(key)
        .and_then(Value::as_array)
        .filter(|a| a.len() == 3)
        .ok_or_else(|| anyhow!("{}: '{key}' must be a list of 3 numbers", path.display()))?;
    let mut out = [0.0; 3];
    for (o, x) in out.iter_mut().zip(a) {
        *o = x
            .as_f64()
            .ok_or_else(|| anyhow!("{}: '{key}' must hold numbers", path.display()))?;
    }
    Ok(out)
}

impl Scene {
    /// Reads a scene file.
    pub fn read(path: &Path) -> Result<Scene> {
        let text =
            vge_volume::read_text(path).with_context(|| format!("reading {}", path.display()))?;
        let v: Value = serde_json::from_str(&text)
            .map_err(|e| anyhow!("{}: line {}: not valid JSON: {e}", path.display(), e.line()))?;
        let src = path.display().to_string();
        let tf_v = v
            .get("transfer_function")
            .ok_or_else(|| anyhow!("{src}: missing 'transfer_function'"))?;
        let tf = TransferFunction::from_value(tf_v, &src)?;
        let sh = v
            .get("shading")
            .ok_or_else(|| anyhow!("{src}: missing 'shading'"))?;
        let shading = if sh.get("enabled").and_then(Value::as_bool).unwrap_or(true) {
            Some(Shading {
                ambient: num(sh, "ambient", path)? as f32,
                diffuse: num(sh, "diffuse", path)? as f32,
                specular: num(sh, "specular", path)? as f32,
                shininess: num(sh, "specular_power", path)? as f32,
                ..Shading::default()
            })
        } else {
            None
        };
        let step = num(
            v.get("sampling").unwrap_or(&Value::Null),
            "sample_distance",
            path,
        )?;
        if !(step.is_finite() && step > 0.0) {
            bail!("{src}: sampling.sample_distance must be positive");
        }
        let im = v
            .get("image")
            .ok_or_else(|| anyhow!("{src}: missing 'image'"))?;
        let width = num(im, "width", path)? as usize;
        let height = num(im, "height", path)? as usize;
        if width == 0 || height == 0 || width > 16384 || height > 16384 {
            bail!("{src}: image size {width}x{height} is out of range");
        }
        let bg = vec3(im, "background", path).unwrap_or([0.0; 3]);
        let background = bg.map(|c| if c > 1.0 { c / 255.0 } else { c } as f32);
        let cam = v
            .get("camera")
            .ok_or_else(|| anyhow!("{src}: missing 'camera'"))?;
        let target = vec3(cam, "focal", path)?;
        let up = vec3(cam, "up", path)?;
        let projection = if cam
            .get("parallel")
            .and_then(Value::as_bool)
            .unwrap_or(false)
        {
            Projection::Parallel {
                half_height: num(cam, "parallel_scale", path)?,
            }
        } else {
            Projection::Perspective {
                fov_deg: num(cam, "view_angle_deg", path)?,
            }
        };
        let frames = cam
            .get("frames")
            .and_then(Value::as_array)
            .filter(|f| !f.is_empty())
            .ok_or_else(|| anyhow!("{src}: camera.frames must be a non-empty list"))?;
        let cameras = frames
            .iter()
            .map(|f| {
                Ok(Camera {
                    eye: vec3(f, "eye", path)?,
                    target,
                    up,
                    projection,
                })
            })
            .collect::<Result<Vec<_>>>()?;
        for (i, c) in cameras.iter().enumerate() {
            c.validate()
                .map_err(|e| anyhow!("{src}: camera.frames[{i}]: {e}"))?;
        }
        // The scene's shading and background are checked as flags are; its step needs the
        // volume's spacing and is checked with it (`SceneArgs::job`).
        let probe = Settings {
            shading,
            background,
            ..Settings::default()
        };
        probe.validate(1.0).map_err(|e| anyhow!("{src}: {e}"))?;
        let volume = v
            .get("volume")
            .cloned()
            .ok_or_else(|| anyhow!("{src}: missing 'volume'"))?;
        Ok(Scene {
            path: path.to_path_buf(),
            name: path
                .file_stem()
                .unwrap_or_default()
                .to_string_lossy()
                .into_owned(),
            tf,
            shading,
            step,
            width,
            height,
            background,
            cameras,
            volume,
        })
    }

    /// Loads the scene's volume: the dataset named by its `source` (relative to the working
    /// folder, or to the datasets folder beside the scene's `peers/`), read with the scene's
    /// dims, type and spacing when it is headerless.
    pub fn load_volume(&self, max_voxels: u64) -> Result<Loaded> {
        let src = self.path.display().to_string();
        let v = &self.volume;
        let source = v
            .get("source")
            .and_then(Value::as_str)
            .ok_or_else(|| anyhow!("{src}: volume.source is missing"))?;
        let first = source.split_whitespace().next().unwrap_or("");
        let mut candidates = vec![PathBuf::from(first)];
        if let Some(rest) = first.split("datasets/").nth(1) {
            let peers = self
                .path
                .parent()
                .and_then(Path::parent)
                .unwrap_or(Path::new("."));
            candidates.push(peers.join("..").join("datasets").join(rest));
        }
        let found = candidates.iter().find(|p| p.exists()).ok_or_else(|| {
            anyhow!("{src}: the scene's volume {first} was not found (tried {candidates:?})")
        })?;
        let mut opts = LoadOptions {
            max_voxels,
            ..LoadOptions::default()
        };
        if found.is_dir() {
            let dims = vec3(v, "dims", &self.path)?.map(|d| d as u64);
            let dtype = match v.get("dtype").and_then(Value::as_str) {
                Some("uint8") => DType::U8,
                Some("int8") => DType::I8,
                Some("uint16") => DType::U16,
                Some("int16") => DType::I16,
                Some("float32") => DType::F32,
                other => bail!("{src}: volume.dtype {other:?} is not supported"),
            };
            opts.raw = Some(RawParams {
                dims,
                dtype,
                // The scene's own raw is little-endian; its source slices say their byte order.
                big_endian: source.contains("big-endian"),
                spacing: Some(vec3(v, "spacing", &self.path)?),
                offset: 0,
                rescale: None,
                units: None,
            });
        }
        let mut loaded = vge_io::load(found, &opts)?;
        let spacing = vec3(v, "spacing", &self.path)?;
        if loaded.volume.spacing() != spacing {
            bail!(
                "{src}: the scene says spacing {spacing:?} but {} has {:?}",
                found.display(),
                loaded.volume.spacing()
            );
        }
        loaded
            .notes
            .push(format!("scene volume {}", found.display()));
        Ok(loaded)
    }
}
