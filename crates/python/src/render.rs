//! `vge._vge.Renderer`: the sample grid and maps of one volume, kept between frames; frames
//! rendered with the GIL released and stopped by Ctrl-C.

use std::sync::atomic::Ordering;
use std::sync::mpsc::RecvTimeoutError;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::PyMemoryError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use vge_render::{Camera, Image, MemoryLayout, Prepared, Renderer, Settings, Watch};
use vge_transfer::VolumeStats;

use crate::error::value_error;
use crate::image::to_array;
use crate::options::{Options, background, parse_name};
use crate::tf::PyTf;
use crate::volume::PyVolume;

/// What `render` returns: the images, each frame's statistics, and the depth images (none
/// unless asked for).
type RenderedPy<'py> = (
    Vec<Bound<'py, PyAny>>,
    Bound<'py, PyList>,
    Vec<Bound<'py, PyAny>>,
);

/// A volume's renderer (see the Python class `vge.Renderer`).
#[pyclass(name = "Renderer", module = "vge._vge", frozen)]
pub struct PyRenderer {
    renderer: Renderer,
    stats: VolumeStats,
    format: &'static str,
    /// The TF-dependent state of the last frame's TF and settings, reused while they stay.
    prepared: Mutex<Option<(String, Arc<Prepared>)>>,
    /// Worker threads of every frame (`Renderer(threads=)`); None: rayon's, one per core.
    threads: Option<usize>,
    /// The thread pools made for `threads` counts so far.
    pools: Mutex<Vec<(usize, Arc<rayon::ThreadPool>)>>,
}

/// The frames of one call and the statistics of the last.
struct Rendered {
    images: Vec<Image>,
    /// Each frame's depth image, when asked for (`Renderer::depth`).
    depths: Vec<Vec<f32>>,
    /// Each frame's statistics and the grey window a projection frame was shown through.
    frames: Vec<(vge_render::Stats, Option<[f64; 2]>)>,
    /// Milliseconds of all frames.
    ms: f64,
}

impl PyRenderer {
    /// The prepared state for `tf` and `s`, from the cache when they are the last ones.
    ///
    /// The cache's lock is taken only with the GIL held and never held while the GIL is
    /// released: the maps are built outside it. (Building them under the lock deadlocked two
    /// threads sharing a renderer: one held the lock and waited for the GIL after building,
    /// the other held the GIL and waited for the lock.) Two threads asking for new maps at
    /// once may both build them; the last one stays cached.
    fn prepared(
        &self,
        py: Python<'_>,
        tf: &PyTf,
        s: &Settings,
        pool: Option<&rayon::ThreadPool>,
    ) -> Arc<Prepared> {
        let key = format!("{}\n{s:?}", tf.tf.to_json());
        {
            let cache = self.prepared.lock().unwrap_or_else(|e| e.into_inner());
            if let Some((k, p)) = cache.as_ref()
                && *k == key
            {
                return p.clone();
            }
        }
        let build = || self.renderer.prepare(&tf.tf, s);
        let p = Arc::new(py.detach(|| match pool {
            Some(pool) => pool.install(build),
            None => build(),
        }));
        let mut cache = self.prepared.lock().unwrap_or_else(|e| e.into_inner());
        *cache = Some((key, p.clone()));
        p
    }

    /// Renders `cameras` with the GIL released (on `pool`'s threads when given), checking for
    /// Ctrl-C (and other signals) every 20 ms meanwhile and telling `progress` (called with
    /// the bundles of rays done and their total) when more are done; a signal's exception, or
    /// one the callback raises, stops the frame and is raised.
    fn frames(
        &self,
        py: Python<'_>,
        prep: &Prepared,
        cameras: &[Camera],
        size: (usize, usize),
        s: &Settings,
        watch: Watched<'_>,
    ) -> PyResult<Rendered> {
        let w = Watch::default();
        let Watched {
            progress,
            pool,
            depth,
        } = watch;
        let passes = if depth.is_some() { 2 } else { 1 };
        let total = Watch::bundles(size.0, size.1) * cameras.len() * passes;
        py.detach(|| {
            std::thread::scope(|scope| {
                let (tx, rx) = std::sync::mpsc::channel();
                let w = &w;
                let worker = scope.spawn(move || {
                    let run = || {
                        let mut images = Vec::with_capacity(cameras.len());
                        let mut depths = Vec::new();
                        let mut frames = Vec::with_capacity(cameras.len());
                        let mut ms = 0.0;
                        let mut s = s.clone();
                        for cam in cameras {
                            let Some(f) = self.renderer.render_until(prep, cam, size, &s, w) else {
                                frames.clear();
                                break;
                            };
                            if let Some(t) = depth {
                                let d = self.renderer.depth(prep, cam, size, &s, t, Some(w));
                                let Some(d) = d else {
                                    frames.clear();
                                    break;
                                };
                                depths.push(d);
                            }
                            ms += f.stats.ms;
                            images.push(f.image);
                            s.window = s.window.keeping(f.window);
                            frames.push((f.stats, f.window));
                        }
                        (!frames.is_empty()).then_some(Rendered {
                            images,
                            depths,
                            frames,
                            ms,
                        })
                    };
                    let r = match pool {
                        Some(p) => p.install(run),
                        None => run(),
                    };
                    // The receiver waits for this message (or for the sender to go, if the
                    // frame panicked).
                    let _ = tx.send(r);
                });
                let mut interrupted = None;
                let mut told = usize::MAX;
                let mut tell = |done: usize| -> PyResult<()> {
                    match &progress {
                        Some(p) if done != told => {
                            told = done;
                            Python::attach(|py| p.bind(py).call1((done, total)).map(drop))
                        }
                        _ => Ok(()),
                    }
                };
                let done = loop {
                    match rx.recv_timeout(Duration::from_millis(20)) {
                        Ok(r) => break r,
                        Err(RecvTimeoutError::Disconnected) => break None,
                        Err(RecvTimeoutError::Timeout) => {}
                    }
                    if interrupted.is_none() {
                        let now = w.bundles_done.load(Ordering::Relaxed);
                        let checked =
                            Python::attach(|py| py.check_signals()).and_then(|()| tell(now));
                        if let Err(e) = checked {
                            w.stop.store(true, Ordering::Relaxed);
                            interrupted = Some(e);
                        }
                    }
                };
                if worker.join().is_err() {
                    return Err(value_error("the renderer failed (a bug: please report it)"));
                }
                match (interrupted, done) {
                    (Some(e), _) => Err(e),
                    (None, Some(r)) => tell(total).map(|()| r),
                    (None, None) => Err(value_error("the frame was stopped")),
                }
            })
        })
    }

    /// A pool of `threads` workers, made once per count and kept.
    fn pool(&self, threads: Option<usize>) -> PyResult<Option<Arc<rayon::ThreadPool>>> {
        let Some(n) = threads.or(self.threads) else {
            return Ok(None);
        };
        if n == 0 || n > 4096 {
            return Err(value_error(format!(
                "threads is 1..4096 (or None for one per core), not {n}"
            )));
        }
        let mut pools = self.pools.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((_, p)) = pools.iter().find(|(k, _)| *k == n) {
            return Ok(Some(p.clone()));
        }
        let p = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .thread_name(|i| format!("vge-{i}"))
            .build()
            .map_err(|e| value_error(format!("threads={n}: {e}")))?;
        let p = Arc::new(p);
        pools.push((n, p.clone()));
        Ok(Some(p))
    }
}

/// What watches a call's frames: the progress callback and the pool they run on; and the
/// depth images' threshold, when they are asked for.
struct Watched<'a> {
    progress: Option<Py<PyAny>>,
    pool: Option<&'a rayon::ThreadPool>,
    depth: Option<f32>,
}

#[pymethods]
impl PyRenderer {
    /// Builds the sample grid of `volume` (values and gradients, the voxels read in place).
    #[new]
    #[pyo3(signature = (
        volume, layout="bricked", max_memory=None, threads=None, labels=None, label_colors=None,
        show_labels=None, hide_labels=None, label_opacity=1.0, overlay=None, overlay_tf=None
    ))]
    #[allow(clippy::too_many_arguments, clippy::fn_params_excessive_bools)] // Python's keyword arguments, one per option.
    fn new(
        py: Python<'_>,
        volume: &PyVolume,
        layout: &str,
        max_memory: Option<u64>,
        threads: Option<usize>,
        labels: Option<&PyVolume>,
        label_colors: Option<crate::labels::Colors>,
        show_labels: Option<Vec<crate::labels::LabelRef>>,
        hide_labels: Option<Vec<crate::labels::LabelRef>>,
        label_opacity: f32,
        overlay: Option<&PyVolume>,
        overlay_tf: Option<&PyTf>,
    ) -> PyResult<Self> {
        let layout: MemoryLayout = layout
            .parse()
            .map_err(|_| value_error(format!("layout '{layout}' is not 'bricked' or 'linear'")))?;
        let g = volume.geometry().clone();
        let dtype = volume.with_voxels(py, |v| v.dtype())?;
        let need = vge_render::memory_estimate(g.dims, dtype);
        if let Some(limit) = max_memory.or_else(vge_io::available_memory)
            && need > limit
        {
            let [x, y, z] = g.dims;
            return Err(PyMemoryError::new_err(format!(
                "rendering this {x}x{y}x{z} {dtype} volume needs about {:.2} GB (the sample grid and its maps), more than {:.2} GB {}",
                need as f64 / 1e9,
                limit as f64 / 1e9,
                if max_memory.is_some() {
                    "(max_memory)"
                } else {
                    "available"
                }
            )));
        }
        let stats = volume.stats(py)?;
        // The grid is read with the GIL held, so that no Python thread writes the array meanwhile.
        let renderer = volume.with_voxels(py, |v| Renderer::from_voxels(&g, v, layout))?;
        let mut renderer = renderer.map_err(value_error)?;
        if let Some(l) = labels {
            let options = (show_labels, hide_labels, label_opacity);
            let (map, style) = crate::labels::labels_for(py, &g, l, label_colors, options)?;
            renderer
                .set_labels(Some(map))
                .map_err(|e| value_error(format!("labels: {e}")))?;
            renderer.set_label_style(style);
        }
        if let (Some(o), Some(tf)) = (overlay, overlay_tf) {
            let og = o.geometry().clone();
            let ov = o
                .with_voxels(py, |v| vge_render::Overlay::new(&og, v, &g))?
                .map_err(|e| value_error(format!("overlay: {e}")))?;
            renderer
                .set_overlay(Some((ov, tf.tf.clone())))
                .map_err(|e| value_error(format!("overlay: {e}")))?;
        }
        Ok(PyRenderer {
            renderer,
            stats,
            format: volume.format_name(),
            prepared: Mutex::new(None),
            threads,
            pools: Mutex::new(Vec::new()),
        })
    }

    /// The labels' values and voxel counts (the background 0 first), empty without labels.
    fn label_counts(&self) -> Vec<(u32, u64)> {
        self.renderer
            .labels()
            .map(|m| m.counts().collect())
            .unwrap_or_default()
    }

    /// Renders `frames` frames (a turntable when more than one) and returns them as arrays
    /// with each frame's statistics (one dict per frame).
    #[pyo3(signature = (
        tf, *, width=512, height=512, frames=1, azimuth=None, elevation=None, zoom=1.5, pan=None,
        view=None, up=None, roll=0.0, projection="perspective".to_string(), fov=30.0, mode="composite".to_string(),
        iso=None, window=None, colormap="gray".to_string(), accel=None, integrator=None, step=1.0,
        ert=vge_render::DEFAULT_ERT, refine_tolerance=vge_render::DEFAULT_REFINE_TOLERANCE,
        epsilon=vge_render::DEFAULT_EPSILON, reference=false, jitter=None, shading=true,
        light=None, shadows=false, ao=false, ao_radius=None, ambient=None, diffuse=None, specular=None, shininess=None, background=None, crop=None, simd="auto".to_string(), float=false,
        threads=None, progress=None, depth=None
    ))]
    #[allow(clippy::too_many_arguments, clippy::fn_params_excessive_bools)] // Python's keyword arguments, one per option.
    fn render<'py>(
        &self,
        py: Python<'py>,
        tf: &PyTf,
        width: usize,
        height: usize,
        frames: usize,
        azimuth: Option<f64>,
        elevation: Option<f64>,
        zoom: f64,
        pan: Option<[f64; 2]>,
        view: Option<String>,
        up: Option<String>,
        roll: f64,
        projection: String,
        fov: f64,
        mode: String,
        iso: Option<f64>,
        window: Option<[f64; 2]>,
        colormap: String,
        accel: Option<String>,
        integrator: Option<String>,
        step: f64,
        ert: f32,
        refine_tolerance: f32,
        epsilon: f32,
        reference: bool,
        jitter: Option<u64>,
        shading: bool,
        light: Option<[f64; 3]>,
        shadows: bool,
        ao: bool,
        ao_radius: Option<f32>,
        ambient: Option<f32>,
        diffuse: Option<f32>,
        specular: Option<f32>,
        shininess: Option<f32>,
        background: Option<Bound<'py, PyAny>>,
        crop: Option<([f64; 3], [f64; 3])>,
        simd: String,
        float: bool,
        threads: Option<usize>,
        progress: Option<Py<PyAny>>,
        depth: Option<f32>,
    ) -> PyResult<RenderedPy<'py>> {
        if depth.is_some_and(|t| !(t > 0.0 && t <= 1.0)) {
            return Err(value_error(format!(
                "depth is the opacity at which a ray's depth is taken, in (0, 1], not {}",
                depth.unwrap_or_default()
            )));
        }
        if frames == 0 {
            return Err(value_error("frames must be at least 1"));
        }
        vge_render::check_pixel_budget(width, height, frames, vge_render::DEFAULT_MAX_PIXELS)
            .map_err(|e| value_error(format!("size: {e}")))?;
        let o = Options {
            width,
            height,
            azimuth,
            elevation,
            zoom,
            pan,
            view,
            up,
            roll,
            projection,
            fov,
            mode: parse_name(&mode)?,
            iso,
            window,
            colormap,
            accel,
            integrator,
            step,
            ert,
            refine_tolerance,
            epsilon,
            reference,
            jitter,
            shading,
            light,
            shadows,
            ao,
            ao_radius,
            ambient,
            diffuse,
            specular,
            shininess,
            background: match &background {
                Some(b) => crate::options::background(b)?,
                None => [0.0; 3],
            },
            crop,
            simd,
        };
        let g = self.renderer.geometry().clone();
        let mut settings = o.settings(&g, self.stats.range)?;
        if (self.renderer.labels().is_some() || self.renderer.overlay().is_some())
            && let Some(what) = settings.labels_unsupported()
        {
            return Err(value_error(format!(
                "labels and overlays are drawn in composite mode by the refined integrator (the default) or integrator='rectangle', with accel 'leap+ert', 'leap' or 'none'; not with {}",
                what.replace("--reference", "reference=True")
                    .replace("--accel adaptive", "accel='adaptive'")
            )));
        }
        let cameras = o.cameras(&g, frames)?;
        // Shadows without a light: from the first frame's camera, as on the command line.
        settings.light_from(&cameras[0]);
        let pool = self.pool(threads)?;
        let prep = self.prepared(py, tf, &settings, pool.as_deref());
        let watched = Watched {
            progress,
            pool: pool.as_deref(),
            depth,
        };
        let r = self.frames(py, &prep, &cameras, (o.width, o.height), &settings, watched)?;
        let images = r
            .images
            .iter()
            .map(|im| to_array(py, im, float))
            .collect::<PyResult<Vec<_>>>()?;
        let depths = r
            .depths
            .into_iter()
            .map(|d| {
                Ok(PyArray1::from_vec(py, d)
                    .reshape([o.height, o.width])?
                    .into_any())
            })
            .collect::<PyResult<Vec<_>>>()?;
        let stats = PyList::empty(py);
        for (s, window) in &r.frames {
            let d = PyDict::new(py);
            d.set_item("ms", s.ms)?;
            d.set_item("frames_ms", r.ms)?;
            d.set_item("rays", s.rays)?;
            d.set_item("rays_hit", s.rays_hit)?;
            d.set_item("samples", s.counts.samples)?;
            d.set_item("visits", s.counts.visits)?;
            d.set_item("leaps", s.counts.leaps)?;
            d.set_item("terminated", s.counts.terminated)?;
            d.set_item("samples_per_voxel", s.samples_per_voxel())?;
            d.set_item("visits_per_voxel", s.visits_per_voxel())?;
            d.set_item("voxels", s.voxels)?;
            d.set_item("dims", g.dims)?;
            d.set_item("format", self.format)?;
            d.set_item("width", o.width)?;
            d.set_item("height", o.height)?;
            d.set_item("tf", tf.name.clone())?;
            d.set_item("step", settings.step)?;
            d.set_item("accel", settings.accel.name())?;
            d.set_item("integrator", settings.integrator.name())?;
            d.set_item("simd", settings.simd.name())?;
            d.set_item("packet_rays", s.packets.rays)?;
            d.set_item("packet_steps", s.packets.steps)?;
            d.set_item("reference", settings.reference)?;
            d.set_item("window", *window)?;
            prep_stats(&d, &prep, &settings)?;
            stats.append(d)?;
        }
        Ok((images, stats, depths))
    }

    /// Voxels along x, y, z.
    #[getter]
    fn dims(&self) -> [usize; 3] {
        self.renderer.geometry().dims
    }
}

/// A frame's statistics of its prepared maps: their build times and the light used.
fn prep_stats(d: &Bound<'_, PyDict>, prep: &Prepared, settings: &Settings) -> PyResult<()> {
    d.set_item("mask_ms", prep.mask_ms)?;
    d.set_item("distance_ms", prep.distance_ms)?;
    d.set_item("encode_ms", prep.encode_ms)?;
    d.set_item("light_ms", prep.light_ms)?;
    d.set_item("light", settings.shading.and_then(|s| s.light))
}

/// A background argument checked (for the Python side's own use).
#[pyfunction]
pub fn check_background(b: &Bound<'_, PyAny>) -> PyResult<[f32; 3]> {
    background(b)
}
