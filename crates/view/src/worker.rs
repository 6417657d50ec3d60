//! The render thread: the window posts the latest request, the thread renders it and posts the
//! frame back, so the interface never waits for a frame.
//!
//! A transfer-function or settings change needs new acceleration maps (the distance map, and the
//! step codes for adaptive sampling). They are built on a helper thread. Until they are ready,
//! frames use the *safe mode*: no leaping, no step codes. Such frames are slower but never skip
//! newly visible material, and stale maps are never used.

use std::sync::{Arc, Condvar, Mutex};
use std::time::Instant;

use vge_render::{Accel, Camera, Image, LabelStyle, Mode, Prepared, Renderer, Settings};
use vge_transfer::TransferFunction;

/// One frame to render.
#[derive(Clone)]
pub struct Request {
    /// Increases with every state change; frames carry it back.
    pub generation: u64,
    /// The volume's renderer.
    pub renderer: Arc<Renderer>,
    /// Identifies the volume (a new one drops the maps).
    pub volume_id: u64,
    pub tf: TransferFunction,
    pub settings: Settings,
    pub camera: Camera,
    pub width: usize,
    pub height: usize,
    /// A full-quality frame (rendered only with the final maps).
    pub full: bool,
    /// A preview while the view moves (level of detail).
    pub preview: bool,
    /// How the renderer's labels look (`None`: the renderer's own look, or no labels).
    pub label_style: Option<LabelStyle>,
}

/// A finished frame.
pub struct Done {
    pub generation: u64,
    pub image: Image,
    /// The grey window a projection was shown through.
    pub window: Option<[f64; 2]>,
    /// Render time.
    pub ms: f64,
    /// Samples per pixel.
    pub samples_per_pixel: f64,
    /// The frame used the safe mode (the maps were being rebuilt).
    pub safe: bool,
    /// The last map rebuild: distance map and step codes, ms.
    pub maps_ms: Option<(f64, f64)>,
    pub full: bool,
    /// The request's [`Request::preview`].
    pub preview: bool,
}

/// The key of what a [`Prepared`] depends on.
#[derive(Clone, PartialEq)]
struct MapKey {
    volume: u64,
    tf: TransferFunction,
    mode: Mode,
    accel: Accel,
    epsilon: u32,
    step: u64,
    labels: Option<LabelStyle>,
}

impl MapKey {
    /// The same maps but for the step (whose tables differ, not its emptiness maps).
    fn same_but_step(&self, o: &MapKey) -> bool {
        self.volume == o.volume
            && self.tf == o.tf
            && self.mode == o.mode
            && self.accel == o.accel
            && self.epsilon == o.epsilon
            && self.labels == o.labels
    }

    fn of(r: &Request) -> MapKey {
        MapKey {
            volume: r.volume_id,
            tf: r.tf.clone(),
            mode: r.settings.mode,
            accel: r.settings.accel,
            epsilon: r.settings.epsilon.to_bits(),
            step: r.settings.step.to_bits(),
            labels: r.label_style.clone(),
        }
    }
}

#[derive(Default)]
struct Slot {
    request: Option<Request>,
    done: Option<Done>,
    /// Maps the builder finished.
    maps: Option<(MapKey, Prepared)>,
    /// A builder is running (one at a time: a burst of TF edits builds only the last).
    building: bool,
    quit: bool,
}

type Wake = Arc<dyn Fn() + Send + Sync>;

/// The render thread's handle.
pub struct Worker {
    shared: Arc<(Mutex<Slot>, Condvar)>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Worker {
    /// Starts the thread; `wake` is called after every frame (to repaint the window).
    pub fn start(wake: impl Fn() + Send + Sync + 'static) -> Worker {
        let shared = Arc::new((Mutex::new(Slot::default()), Condvar::new()));
        let s = shared.clone();
        let wake: Wake = Arc::new(wake);
        let thread = std::thread::Builder::new()
            .name("vge-render".into())
            .spawn(move || run(s, wake))
            .expect("spawning the render thread");
        Worker {
            shared,
            thread: Some(thread),
        }
    }

    /// Replaces any waiting request with `r`.
    pub fn post(&self, r: Request) {
        let (m, c) = &*self.shared;
        m.lock().expect("render slot").request = Some(r);
        c.notify_all();
    }

    /// The latest finished frame, if any since the last call.
    pub fn take(&self) -> Option<Done> {
        self.shared.0.lock().expect("render slot").done.take()
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        let (m, c) = &*self.shared;
        m.lock().expect("render slot").quit = true;
        c.notify_all();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn run(shared: Arc<(Mutex<Slot>, Condvar)>, wake: Wake) {
    let (m, c) = &*shared;
    let mut ready: Option<(MapKey, Arc<Prepared>)> = None;
    // The ready maps made for another step (the previews' while the view moves).
    let mut restepped: Option<(MapKey, Arc<Prepared>)> = None;
    // The last request rendered in the safe mode: rendered again when its maps arrive.
    let mut safe_last: Option<Request> = None;
    let mut maps_ms = None;
    loop {
        let (request, arrived, building) = {
            let mut g = m.lock().expect("render slot");
            loop {
                if g.quit {
                    return;
                }
                if g.request.is_some() || g.maps.is_some() {
                    break (g.request.take(), g.maps.take(), g.building);
                }
                g = c.wait(g).expect("render slot");
            }
        };
        if let Some((k, p)) = arrived {
            maps_ms = Some(build_ms(&p));
            ready = Some((k, Arc::new(p)));
        }
        let Some(r) = request.or_else(|| safe_last.take()) else {
            continue;
        };
        let key = MapKey::of(&r);
        let mut prep = match (&ready, &restepped) {
            (Some((k, p)), _) | (_, Some((k, p))) if *k == key => Some(p.clone()),
            _ => None,
        };
        if prep.is_none()
            && let Some((k, p)) = &ready
            && k.same_but_step(&key)
            && let Some(q) = r.renderer.restep(p, &r.tf, &r.settings)
        {
            let q = Arc::new(q);
            restepped = Some((key.clone(), q.clone()));
            prep = Some(q);
        }
        if prep.is_none() && !building {
            m.lock().expect("render slot").building = true;
            let (req, s) = (r.clone(), r.settings.clone());
            let (shared, wake, key) = (shared.clone(), wake.clone(), key.clone());
            std::thread::Builder::new()
                .name("vge-maps".into())
                .spawn(move || {
                    let p = prepare(&req, &s);
                    let (m, c) = &*shared;
                    let mut g = m.lock().expect("render slot");
                    g.maps = Some((key, p));
                    g.building = false;
                    c.notify_all();
                    drop(g);
                    wake();
                })
                .expect("spawning the map builder");
        }
        if r.full && prep.is_none() {
            // A full-quality frame never uses the safe mode: wait for its maps.
            let mut g = m.lock().expect("render slot");
            loop {
                if g.quit {
                    return;
                }
                if let Some((k, p)) = g.maps.take() {
                    maps_ms = Some(build_ms(&p));
                    let p = Arc::new(p);
                    let matches = k == key;
                    ready = Some((k, p.clone()));
                    if matches {
                        prep = Some(p);
                        break;
                    }
                }
                if !g.building {
                    // The builder was busy with older maps: build these now.
                    drop(g);
                    prep = Some(Arc::new(prepare(&r, &r.settings)));
                    ready = Some((key.clone(), prep.clone().expect("just built")));
                    break;
                }
                g = c.wait(g).expect("render slot");
            }
        }
        let done = match prep {
            Some(p) => render(&r, &p, &r.settings, false, maps_ms),
            None => {
                let safe = Settings {
                    accel: Accel::None,
                    ..r.settings.clone()
                };
                let p = prepare(&r, &safe);
                safe_last = Some(r.clone());
                // A stopgap frame: at most a quarter of the pixels, so that the map builder
                // gets the cores.
                let mut small = r.clone();
                if r.width * r.height > 128 * 128 {
                    (small.width, small.height) = (r.width.div_ceil(2), r.height.div_ceil(2));
                }
                render(&small, &p, &safe, true, maps_ms)
            }
        };
        m.lock().expect("render slot").done = Some(done);
        wake();
    }
}

/// The maps of request `r` under settings `s`, its labels in the request's look.
fn prepare(r: &Request, s: &Settings) -> Prepared {
    match &r.label_style {
        Some(style) => r.renderer.prepare_labelled(&r.tf, style, s),
        None => r.renderer.prepare(&r.tf, s),
    }
}

/// A map build's times: emptiness mask and distance map, and step codes, ms.
fn build_ms(p: &Prepared) -> (f64, f64) {
    (p.mask_ms + p.distance_ms, p.encode_ms)
}

fn render(
    r: &Request,
    p: &Prepared,
    s: &Settings,
    safe: bool,
    maps_ms: Option<(f64, f64)>,
) -> Done {
    let t = Instant::now();
    let f = r.renderer.render(p, &r.camera, r.width, r.height, s);
    Done {
        generation: r.generation,
        samples_per_pixel: f.stats.counts.samples as f64 / f.stats.rays.max(1) as f64,
        image: f.image,
        window: f.window,
        ms: t.elapsed().as_secs_f64() * 1e3,
        safe,
        maps_ms,
        full: r.full,
        preview: r.preview,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;
    use vge_render::Orbit;

    fn engine() -> vge_volume::Volume {
        let p =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/engine/engine.nhdr");
        let o = vge_io::LoadOptions {
            progress: false,
            ..Default::default()
        };
        vge_io::load(&p, &o).unwrap().volume
    }

    fn wait(w: &Worker) -> Done {
        for _ in 0..3000 {
            if let Some(d) = w.take() {
                return d;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        panic!("no frame in 15 s");
    }

    #[test]
    fn safe_frames_until_the_maps_arrive_then_the_renderers_own_image() {
        let vol = engine();
        let ren = Arc::new(Renderer::new(&vol));
        let stats = vge_transfer::VolumeStats::of(&vol);
        let tf = vge_transfer::preset("semi", &stats).unwrap();
        let settings = Settings::default();
        let camera = Camera::orbit(vol.geometry(), &Orbit::default());
        let w = Worker::start(|| {});
        let req = |generation, full| Request {
            generation,
            renderer: ren.clone(),
            volume_id: 1,
            tf: tf.clone(),
            settings: settings.clone(),
            camera,
            width: 48,
            height: 40,
            full,
            preview: false,
            label_style: None,
        };
        let expected = {
            let p = ren.prepare(&tf, &settings);
            ren.render(&p, &camera, 48, 40, &settings).image
        };
        let safe_img = {
            let s = Settings {
                accel: Accel::None,
                ..settings.clone()
            };
            let p = ren.prepare(&tf, &s);
            ren.render(&p, &camera, 48, 40, &s).image
        };
        w.post(req(1, false));
        let first = wait(&w);
        assert_eq!(first.generation, 1);
        if first.safe {
            assert_eq!(first.image.rgb, safe_img.rgb, "small frames stay full size");
            // The maps arrive and the same request is rendered again with them.
            let second = wait(&w);
            assert!(!second.safe);
            assert_eq!(second.image.rgb, expected.rgb);
        } else {
            assert_eq!(first.image.rgb, expected.rgb);
        }
        // A full-quality request never comes back in the safe mode, even for a new TF.
        let mut tf2 = tf.clone();
        tf2.opacity[1][1] *= 0.5;
        let r = Request {
            tf: tf2.clone(),
            ..req(2, true)
        };
        w.post(r);
        let d = wait(&w);
        assert!(!d.safe && d.full);
        let p = ren.prepare(&tf2, &settings);
        assert_eq!(
            d.image.rgb,
            ren.render(&p, &camera, 48, 40, &settings).image.rgb
        );
    }
}
