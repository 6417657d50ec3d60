//! The window: the latest frame in the middle, the controls on the side, the mouse and keys.

use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, channel};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use eframe::egui::{self, Color32, Key, Pos2, Rect, TextureOptions, Vec2};
use vge_render::{Accel, Camera, Image, Mode, Renderer};
use vge_transfer::{PRESETS, VolumeStats};
use vge_volume::{Histogram, Volume};

use crate::session::{Session, ShadeState, VolumeSource};
use crate::tfedit::{self, EditState};
use crate::worker::{Done, Request, Worker};
use crate::{Headless, Options, Outcome};

/// The last frame's ms, samples per pixel, safe mode and map-build times.
type LastFrame = (f64, f64, bool, Option<(f64, f64)>);

/// How long after the last input the view still counts as moving (LOD frames).
const SETTLE: Duration = Duration::from_millis(250);

/// A loaded volume with its renderer.
pub(crate) struct Loaded {
    pub volume: Volume,
    pub renderer: Arc<Renderer>,
    pub hist: Histogram,
    pub stats: VolumeStats,
    pub source: VolumeSource,
}

impl Loaded {
    pub(crate) fn new(volume: Volume, source: VolumeSource) -> Loaded {
        let renderer = Arc::new(Renderer::new(&volume));
        let stats = VolumeStats::of(&volume);
        let hist = stats.histogram.clone();
        Loaded {
            volume,
            renderer,
            hist,
            stats,
            source,
        }
    }
}

/// Loads a volume on a helper thread.
fn load_async(source: VolumeSource) -> Receiver<Result<Loaded, String>> {
    let (tx, rx) = channel();
    std::thread::spawn(move || {
        let r = source
            .options()
            .and_then(|o| vge_io::load(&source.path, &o).map_err(|e| e.to_string()))
            .map(|l| Loaded::new(l.volume, source.clone()));
        let _ = tx.send(r);
    });
    rx
}

/// The frame-rate bookkeeping of delivered frames.
#[derive(Default)]
struct Rate {
    times: std::collections::VecDeque<Instant>,
}

impl Rate {
    fn tick(&mut self) {
        let now = Instant::now();
        self.times.push_back(now);
        while self
            .times
            .front()
            .is_some_and(|t| now.duration_since(*t) > Duration::from_secs(2))
        {
            self.times.pop_front();
        }
    }

    fn fps(&self) -> f64 {
        match (self.times.front(), self.times.back()) {
            (Some(a), Some(b)) if self.times.len() > 1 => {
                (self.times.len() - 1) as f64 / b.duration_since(*a).as_secs_f64().max(1e-6)
            }
            _ => 0.0,
        }
    }
}

struct HeadlessRun {
    spec: Headless,
    /// The last frame received (a watchdog ends a run that stalls).
    progress: Instant,
    done_frames: usize,
    start: Option<Instant>,
    finished_at: Option<Instant>,
    waiting_screenshot: bool,
}

pub(crate) struct App {
    s: Session,
    vol: Loaded,
    volume_id: u64,
    worker: Worker,
    generation: u64,
    /// What was last posted: generation, size, full.
    posted: Option<(u64, usize, usize, bool)>,
    texture: Option<egui::TextureHandle>,
    shown: Option<(u64, bool, usize, usize)>,
    last_input: Option<Instant>,
    lod: bool,
    target_fps: f32,
    lod_scale: f32,
    image_scale: f32,
    fixed_size: Option<(usize, usize)>,
    rate: Rate,
    /// The last frame's ms, samples per pixel, safe mode and map times.
    last: Option<LastFrame>,
    edit: EditState,
    preset: String,
    load_path: String,
    session_path: String,
    message: Option<(String, bool)>,
    loading: Option<Receiver<Result<Loaded, String>>>,
    screenshot: Option<(u64, PathBuf)>,
    headless: Option<HeadlessRun>,
    outcome: Arc<Mutex<Outcome>>,
}

impl App {
    pub(crate) fn new(
        cc: &eframe::CreationContext<'_>,
        vol: Loaded,
        o: Options,
        outcome: Arc<Mutex<Outcome>>,
    ) -> App {
        let ctx = cc.egui_ctx.clone();
        let worker = Worker::start(move || ctx.request_repaint());
        App {
            preset: String::new(),
            load_path: vol.source.path.display().to_string(),
            session_path: "vge-session.json".into(),
            s: o.session,
            vol,
            volume_id: 1,
            worker,
            generation: 1,
            posted: None,
            texture: None,
            shown: None,
            last_input: None,
            lod: o.lod,
            target_fps: o.target_fps,
            lod_scale: 0.5,
            image_scale: 1.0,
            fixed_size: o.size,
            rate: Rate::default(),
            last: None,
            edit: EditState::default(),
            message: None,
            loading: None,
            screenshot: None,
            headless: o.headless.map(|spec| HeadlessRun {
                spec,
                progress: Instant::now(),
                done_frames: 0,
                start: None,
                finished_at: None,
                waiting_screenshot: false,
            }),
            outcome,
        }
    }

    fn changed(&mut self) {
        self.generation += 1;
    }

    fn moved(&mut self) {
        self.changed();
        self.last_input = Some(Instant::now());
    }

    fn interacting(&self) -> bool {
        self.headless
            .as_ref()
            .is_some_and(|h| h.spec.orbit && h.done_frames < h.spec.frames)
            || self.last_input.is_some_and(|t| t.elapsed() < SETTLE)
    }

    fn request(&self, w: usize, h: usize, full: bool) -> Result<Request, String> {
        let settings = self.s.render.settings(self.vol.volume.min_spacing())?;
        let camera = Camera::orbit(self.vol.volume.geometry(), &self.s.camera.orbit());
        Ok(Request {
            generation: self.generation,
            renderer: self.vol.renderer.clone(),
            volume_id: self.volume_id,
            tf: self.s.tf.clone(),
            settings,
            camera,
            width: w.max(1),
            height: h.max(1),
            full,
        })
    }

    /// Posts a frame for the current state if it is not already on its way.
    fn post(&mut self, w: usize, h: usize, full: bool) {
        let key = (self.generation, w, h, full);
        if self.posted == Some(key) {
            return;
        }
        match self.request(w, h, full) {
            Ok(r) => {
                self.worker.post(r);
                self.posted = Some(key);
            }
            Err(e) => self.message = Some((e, true)),
        }
    }

    fn receive(&mut self, ctx: &egui::Context, d: Done) {
        self.rate.tick();
        self.last = Some((d.ms, d.samples_per_pixel, d.safe, d.maps_ms));
        // Level of detail: steer the scale towards the target frame time.
        if !d.full && self.interacting() && self.lod {
            let target = 1000.0 / self.target_fps.max(1.0) as f64;
            let f = (target / d.ms.max(0.1)).sqrt().clamp(0.7, 1.3) as f32;
            self.lod_scale = (self.lod_scale * f).clamp(0.15, 1.0);
        }
        if let Some((g, path)) = &self.screenshot
            && d.full
            && d.generation == *g
        {
            let r = write_screenshot(&d.image, path);
            self.message = Some(match r {
                Ok(()) => (format!("wrote {}", path.display()), false),
                Err(e) => (e, true),
            });
            let path = path.clone();
            self.screenshot = None;
            if let Some(h) = &mut self.headless
                && h.waiting_screenshot
            {
                let mut o = self.outcome.lock().expect("outcome");
                o.screenshot = Some(path);
                o.error = self.message.as_ref().filter(|m| m.1).map(|m| m.0.clone());
                drop(o);
                self.finish_headless(ctx, Some((d.image.width, d.image.height)));
            }
        }
        let img = egui::ColorImage::from_rgb([d.image.width, d.image.height], &d.image.to_rgb8());
        match &mut self.texture {
            Some(t) => t.set(img, TextureOptions::LINEAR),
            None => {
                self.texture = Some(ctx.load_texture("frame", img, TextureOptions::LINEAR));
            }
        }
        self.shown = Some((d.generation, d.full, d.image.width, d.image.height));
        // The scripted orbit: one step per delivered frame of the current state.
        if let Some(h) = &mut self.headless
            && d.generation == self.generation
            && !d.safe
            && h.done_frames < h.spec.frames
        {
            if h.start.is_none() {
                h.start = Some(Instant::now());
            } else {
                h.done_frames += 1;
            }
            if h.done_frames == h.spec.frames {
                h.finished_at = Some(Instant::now());
                let secs = h
                    .finished_at
                    .zip(h.start)
                    .map(|(b, a)| b.duration_since(a).as_secs_f64())
                    .unwrap_or(0.0);
                let mut o = self.outcome.lock().expect("outcome");
                o.frames = h.done_frames;
                o.fps = h.done_frames as f64 / secs.max(1e-9);
                o.last_ms = d.ms;
                o.lod_scale = if self.lod && h.spec.orbit {
                    self.lod_scale
                } else {
                    1.0
                };
                drop(o);
                match h.spec.screenshot.clone() {
                    Some(p) => {
                        h.waiting_screenshot = true;
                        self.screenshot = Some((self.generation, p));
                    }
                    None => self.finish_headless(ctx, None),
                }
            } else {
                // The next frame: turned a step, or the same view drawn again.
                if h.spec.orbit {
                    self.s.camera.azimuth += 360.0 / h.spec.frames as f64;
                }
                self.generation += 1;
            }
        }
    }

    /// Ends a scripted run: records the session, takes the window's picture if asked, closes.
    fn finish_headless(&mut self, ctx: &egui::Context, full: Option<(usize, usize)>) {
        let mut s = self.s.clone();
        s.volume = self.vol.source.clone();
        if let Some((w, h)) = full {
            (s.render.width, s.render.height) = (w, h);
        }
        self.outcome.lock().expect("outcome").session = Some(s);
        let shot = self
            .headless
            .as_ref()
            .and_then(|h| h.spec.window_shot.clone());
        match shot {
            Some(p) => {
                let (c, out) = (ctx.clone(), self.outcome.clone());
                ctx.request_screenshot(move |img| {
                    let mut im = Image::new(img.width(), img.height(), [0.0; 3]);
                    for (d, px) in im.rgb.iter_mut().zip(&img.pixels) {
                        *d = [px.r(), px.g(), px.b()].map(|v| v as f32 / 255.0);
                    }
                    if let Err(e) = write_screenshot(&im, &p) {
                        out.lock().expect("outcome").error = Some(e);
                    }
                    c.send_viewport_cmd(egui::ViewportCommand::Close);
                    c.request_repaint();
                });
                ctx.request_repaint();
            }
            None => ctx.send_viewport_cmd(egui::ViewportCommand::Close),
        }
    }

    fn keys(&mut self, ctx: &egui::Context) {
        if ctx.egui_wants_keyboard_input() {
            return;
        }
        let (shift, pressed): (bool, Vec<Key>) = ctx.input(|i| {
            (
                i.modifiers.shift,
                i.events
                    .iter()
                    .filter_map(|e| match e {
                        egui::Event::Key {
                            key, pressed: true, ..
                        } => Some(*key),
                        _ => None,
                    })
                    .collect(),
            )
        });
        for k in pressed {
            let c = &mut self.s.camera;
            // Azimuth 0 looks along +y (the eye at -y); 90 puts the eye at +x.
            let view = |az: f64, el: f64, c: &mut crate::session::CameraState| {
                c.azimuth = az;
                c.elevation = el;
                c.pan = [0.0, 0.0];
            };
            match k {
                Key::X => view(if shift { -90.0 } else { 90.0 }, 0.0, c),
                Key::Y => view(if shift { 0.0 } else { 180.0 }, 0.0, c),
                Key::Z => view(0.0, if shift { -89.9 } else { 89.9 }, c),
                Key::R => *c = crate::session::CameraState::default(),
                Key::P => {
                    c.perspective = match c.perspective {
                        Some(_) => None,
                        None => Some(30.0),
                    }
                }
                Key::S => {
                    let p = next_free("vge-view", "png");
                    self.screenshot = Some((self.generation, p));
                    continue;
                }
                _ => continue,
            }
            self.moved();
        }
    }

    fn side_panel(&mut self, ui: &mut egui::Ui) {
        let mut changed = false;
        ui.heading("vge");
        ui.label(format!(
            "{} · {}x{}x{}",
            self.vol
                .source
                .path
                .file_name()
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_default(),
            self.vol.volume.dims()[0],
            self.vol.volume.dims()[1],
            self.vol.volume.dims()[2]
        ));
        ui.horizontal(|ui| {
            ui.text_edit_singleline(&mut self.load_path);
            if ui.button("Open").clicked() && self.loading.is_none() {
                let source = VolumeSource {
                    path: PathBuf::from(self.load_path.trim()),
                    raw: None,
                    series: None,
                    max_voxels: self.vol.source.max_voxels,
                };
                self.loading = Some(load_async(source));
                self.message = Some(("loading…".into(), false));
            }
        });
        ui.separator();
        egui::ComboBox::from_label("preset")
            .selected_text(if self.preset.is_empty() {
                "choose…"
            } else {
                &self.preset
            })
            .show_ui(ui, |ui| {
                for p in PRESETS {
                    if ui.selectable_label(self.preset == *p, *p).clicked() {
                        match vge_transfer::preset(p, &self.vol.stats) {
                            Ok(tf) => {
                                self.s.tf = tf;
                                self.preset = p.to_string();
                                changed = true;
                            }
                            Err(e) => self.message = Some((e.to_string(), true)),
                        }
                    }
                }
            });
        ui.label("opacity (√ scale) over the log histogram");
        changed |= tfedit::editor(ui, &mut self.s.tf, &self.vol.hist, &mut self.edit);
        ui.separator();
        let r = &mut self.s.render;
        egui::ComboBox::from_label("blend mode")
            .selected_text(r.mode.clone())
            .show_ui(ui, |ui| {
                for m in Mode::NAMES {
                    if ui.selectable_label(r.mode == *m, *m).clicked() {
                        r.mode = m.to_string();
                        if r.needs_iso() && r.iso.is_none() {
                            let (lo, hi) = self.vol.stats.range;
                            r.iso = Some((lo + hi) / 2.0);
                        }
                        changed = true;
                    }
                }
            });
        if r.needs_iso() {
            let (lo, hi) = self.vol.stats.range;
            let mut v = r.iso.unwrap_or((lo + hi) / 2.0);
            if ui
                .add(egui::Slider::new(&mut v, lo..=hi).text("isovalue"))
                .changed()
            {
                r.iso = Some(v);
                changed = true;
            }
        }
        let mut shade = r.shading.is_some();
        if ui.checkbox(&mut shade, "Phong shading").changed() {
            r.shading = shade.then(ShadeState::default);
            changed = true;
        }
        if let Some(sh) = &mut r.shading {
            changed |= ui
                .add(egui::Slider::new(&mut sh.ambient, 0.0..=1.0).text("ambient"))
                .changed();
            changed |= ui
                .add(egui::Slider::new(&mut sh.diffuse, 0.0..=1.0).text("diffuse"))
                .changed();
            changed |= ui
                .add(egui::Slider::new(&mut sh.specular, 0.0..=1.0).text("specular"))
                .changed();
            changed |= ui
                .add(egui::Slider::new(&mut sh.shininess, 1.0..=128.0).text("shininess"))
                .changed();
        }
        ui.separator();
        ui.label("quality");
        changed |= ui
            .add(
                egui::Slider::new(&mut r.step, 0.25..=4.0)
                    .logarithmic(true)
                    .text("step (voxels)"),
            )
            .changed();
        changed |= ui
            .add(egui::Slider::new(&mut r.ert, 0.5..=1.0).text("termination"))
            .changed();
        egui::ComboBox::from_label("acceleration")
            .selected_text(r.accel.name())
            .show_ui(ui, |ui| {
                for a in Accel::ALL {
                    if ui.selectable_label(r.accel == *a, a.name()).clicked() {
                        r.accel = *a;
                        changed = true;
                    }
                }
            });
        if r.accel == Accel::Adaptive {
            changed |= ui
                .add(
                    egui::Slider::new(&mut r.epsilon, 0.0..=0.2)
                        .text("ε")
                        .logarithmic(true)
                        .smallest_positive(0.001),
                )
                .changed();
        }
        changed |= ui
            .add(egui::Slider::new(&mut self.image_scale, 0.25..=1.0).text("image scale"))
            .changed();
        ui.horizontal(|ui| {
            ui.checkbox(&mut self.lod, "level of detail");
            ui.add(egui::Slider::new(&mut self.target_fps, 5.0..=60.0).text("fps"));
        });
        ui.separator();
        let r = &mut self.s.render;
        let mut crop = r.crop.is_some();
        let dims = self.vol.volume.dims();
        if ui.checkbox(&mut crop, "crop box").changed() {
            r.crop = crop.then(|| {
                (
                    [0.0; 3],
                    [0, 1, 2].map(|i| dims[i].saturating_sub(1) as f64),
                )
            });
            changed = true;
        }
        if let Some((a, b)) = &mut r.crop {
            for (i, name) in ["x", "y", "z"].iter().enumerate() {
                let max = dims[i].saturating_sub(1) as f64;
                ui.horizontal(|ui| {
                    changed |= ui
                        .add(egui::Slider::new(&mut a[i], 0.0..=max).text(format!("{name} from")))
                        .changed();
                });
                ui.horizontal(|ui| {
                    changed |= ui
                        .add(egui::Slider::new(&mut b[i], 0.0..=max).text(format!("{name} to")))
                        .changed();
                });
                if a[i] > b[i] {
                    std::mem::swap(&mut a[i], &mut b[i]);
                }
            }
        }
        ui.separator();
        ui.horizontal(|ui| {
            ui.text_edit_singleline(&mut self.session_path);
        });
        ui.horizontal(|ui| {
            if ui.button("Save session").clicked() {
                let mut s = self.s.clone();
                s.volume = self.vol.source.clone();
                let (w, h) = self.full_size_hint();
                (s.render.width, s.render.height) = (w, h);
                let p = PathBuf::from(self.session_path.trim());
                self.message = Some(match s.write(&p) {
                    Ok(()) => (format!("saved {}", p.display()), false),
                    Err(e) => (e, true),
                });
            }
            if ui.button("Load session").clicked() {
                match Session::read(Path::new(self.session_path.trim())) {
                    Ok(s) => {
                        if s.volume != self.vol.source {
                            self.loading = Some(load_async(s.volume.clone()));
                        }
                        self.s = s;
                        changed = true;
                        self.message = Some(("session loaded".into(), false));
                    }
                    Err(e) => self.message = Some((e, true)),
                }
            }
            if ui.button("Screenshot").clicked() {
                self.screenshot = Some((self.generation, next_free("vge-view", "png")));
            }
        });
        if let Some((m, err)) = &self.message {
            ui.colored_label(
                if *err {
                    Color32::from_rgb(255, 110, 90)
                } else {
                    Color32::LIGHT_GREEN
                },
                m,
            );
        }
        ui.separator();
        ui.small("left-drag orbit · wheel / right-drag zoom · middle-drag pan");
        ui.small("X Y Z (shift: opposite) axis views · R reset · P projection · S screenshot");
        if changed {
            self.preset_changed_camera_none();
        }
    }

    fn preset_changed_camera_none(&mut self) {
        self.changed();
        self.last_input = Some(Instant::now());
    }

    /// The size of the last full-quality frame, or the session's.
    fn full_size_hint(&self) -> (usize, usize) {
        match self.shown {
            Some((_, true, w, h)) => (w, h),
            _ => (self.s.render.width, self.s.render.height),
        }
    }

    fn central(&mut self, ui: &mut egui::Ui) {
        let rect = ui.available_rect_before_wrap();
        let resp = ui.allocate_rect(rect, egui::Sense::click_and_drag());
        // Mouse.
        let d = resp.drag_delta();
        let c = &mut self.s.camera;
        let mut moved = false;
        if resp.dragged_by(egui::PointerButton::Primary) && d != Vec2::ZERO {
            c.azimuth -= d.x as f64 * 0.4;
            c.elevation = (c.elevation + d.y as f64 * 0.4).clamp(-89.9, 89.9);
            moved = true;
        }
        if resp.dragged_by(egui::PointerButton::Secondary) && d.y != 0.0 {
            c.zoom = (c.zoom * (1.0 - d.y as f64 * 0.01).clamp(0.5, 2.0)).clamp(0.05, 100.0);
            moved = true;
        }
        if resp.dragged_by(egui::PointerButton::Middle) && d != Vec2::ZERO {
            let hgt = rect.height().max(1.0) as f64;
            c.pan[0] -= d.x as f64 / hgt;
            c.pan[1] += d.y as f64 / hgt;
            moved = true;
        }
        if resp.hovered() {
            let scroll = ui.input(|i| i.smooth_scroll_delta.y);
            if scroll != 0.0 {
                c.zoom =
                    (c.zoom * (1.0 + scroll as f64 * 0.002).clamp(0.5, 2.0)).clamp(0.05, 100.0);
                moved = true;
            }
        }
        if moved {
            self.moved();
        }
        // The render size: the panel in physical pixels (or the fixed size).
        let ppp = ui.ctx().pixels_per_point();
        let (fw, fh) = match self.fixed_size {
            Some(s) => s,
            None => (
                (rect.width() * ppp * self.image_scale).round().max(0.0) as usize,
                (rect.height() * ppp * self.image_scale).round().max(0.0) as usize,
            ),
        };
        // A tiny panel still gets a (tiny) frame, so that a scripted run always advances.
        let (fw, fh) = (fw.max(8), fh.max(8));
        {
            if let Some((g, _)) = &self.screenshot {
                let g = *g;
                if g == self.generation {
                    self.post(fw, fh, true);
                } else {
                    // The state moved on since the key press: shoot what is shown now.
                    let p = self.screenshot.take().map(|s| s.1);
                    self.screenshot = p.map(|p| (self.generation, p));
                }
            } else if self.interacting() && self.lod {
                let s = self.lod_scale;
                self.post(
                    ((fw as f32 * s) as usize).max(8),
                    ((fh as f32 * s) as usize).max(8),
                    false,
                );
            } else {
                self.post(fw, fh, false);
            }
        }
        // The image, fitted into the panel with its aspect.
        let painter = ui.painter_at(rect);
        painter.rect_filled(rect, 0.0, Color32::BLACK);
        if let (Some(t), Some((_, _, w, h))) = (&self.texture, self.shown) {
            let aspect = w as f32 / h.max(1) as f32;
            let size = if rect.width() / rect.height().max(1.0) > aspect {
                Vec2::new(rect.height() * aspect, rect.height())
            } else {
                Vec2::new(rect.width(), rect.width() / aspect)
            };
            let r = Rect::from_center_size(rect.center(), size);
            painter.image(
                t.id(),
                r,
                Rect::from_min_max(Pos2::ZERO, Pos2::new(1.0, 1.0)),
                Color32::WHITE,
            );
        }
        // The stats overlay.
        let mut lines = vec![format!("{:.1} fps", self.rate.fps())];
        if let Some((ms, spp, safe, maps)) = self.last {
            lines.push(format!("{ms:.1} ms/frame · {spp:.1} samples/pixel"));
            if let Some((w, h)) = self.shown.map(|s| (s.2, s.3)) {
                lines.push(format!(
                    "{w}x{h}{}",
                    if self.shown.is_some_and(|s| s.1) {
                        " full"
                    } else if safe {
                        " · safe mode (maps building)"
                    } else {
                        ""
                    }
                ));
            }
            if let Some((dist, enc)) = maps {
                lines.push(format!("maps {dist:.0} ms · step codes {enc:.0} ms"));
            }
        }
        painter.text(
            rect.left_top() + Vec2::new(8.0, 8.0),
            egui::Align2::LEFT_TOP,
            lines.join("\n"),
            egui::FontId::monospace(12.0),
            Color32::from_rgb(230, 230, 120),
        );
    }
}

impl eframe::App for App {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        let ctx = ui.ctx().clone();
        if let Some(rx) = &self.loading
            && let Ok(r) = rx.try_recv()
        {
            self.loading = None;
            match r {
                Ok(l) => {
                    self.message = Some((format!("opened {}", l.source.path.display()), false));
                    self.load_path = l.source.path.display().to_string();
                    if self.s.volume != l.source {
                        self.s.tf = vge_transfer::auto(&l.stats);
                        self.s.render.crop = None;
                    }
                    self.s.volume = l.source.clone();
                    self.vol = l;
                    self.volume_id += 1;
                    self.changed();
                }
                // The previous volume stays.
                Err(e) => self.message = Some((e, true)),
            }
        }
        while let Some(d) = self.worker.take() {
            if let Some(h) = &mut self.headless {
                h.progress = Instant::now();
            }
            self.receive(&ctx, d);
        }
        if let Some(h) = &self.headless {
            if h.progress.elapsed() > Duration::from_secs(120) {
                self.outcome.lock().expect("outcome").error =
                    Some("the scripted run stalled: no frame for 120 s".into());
                ctx.send_viewport_cmd(egui::ViewportCommand::Close);
            }
            ctx.request_repaint_after(Duration::from_secs(1));
        }
        self.keys(&ctx);
        egui::Panel::right("controls")
            .resizable(true)
            .default_size(320.0)
            .show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| self.side_panel(ui));
            });
        egui::CentralPanel::default().show(ui, |ui| self.central(ui));
        // Wake once the view settles, to post the full-size frame (frames wake the window
        // themselves; repainting more often only takes CPU from the renderer).
        if let Some(t) = self.last_input
            && t.elapsed() < SETTLE
        {
            ctx.request_repaint_after(SETTLE - t.elapsed() + Duration::from_millis(5));
        }
        if self.loading.is_some() {
            ctx.request_repaint_after(Duration::from_millis(100));
        }
    }
}

/// `stem-NNN.ext` in the working folder, the first that does not exist.
fn next_free(stem: &str, ext: &str) -> PathBuf {
    (1..)
        .map(|i| PathBuf::from(format!("{stem}-{i:03}.{ext}")))
        .find(|p| !p.exists())
        .expect("a free name")
}

/// Writes a screenshot; never replaces a file that is not an image.
pub(crate) fn write_screenshot(img: &Image, path: &Path) -> Result<(), String> {
    if !vge_render::may_replace(path) {
        return Err(format!(
            "{}: exists and is not a PNG or PFM image; not overwritten",
            path.display()
        ));
    }
    img.write_png(path).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_volume_that_fails_to_load_comes_back_as_a_message_naming_it() {
        let d = std::env::temp_dir().join(format!("vge-view-bad-{}.nrrd", std::process::id()));
        std::fs::write(&d, b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4 4\n\n").unwrap();
        for path in [d.clone(), PathBuf::from("/nonexistent/volume.nrrd")] {
            let rx = load_async(VolumeSource {
                path: path.clone(),
                raw: None,
                series: None,
                max_voxels: 1 << 20,
            });
            let e = rx
                .recv_timeout(Duration::from_secs(20))
                .unwrap()
                .err()
                .expect("an error");
            assert!(e.contains(&path.display().to_string()), "{e}");
        }
        let _ = std::fs::remove_file(&d);
    }

    #[test]
    fn the_frame_rate_counts_the_last_two_seconds() {
        let mut r = Rate::default();
        assert_eq!(r.fps(), 0.0);
        for _ in 0..5 {
            r.tick();
            std::thread::sleep(Duration::from_millis(10));
        }
        let f = r.fps();
        assert!(f > 5.0 && f <= 101.0, "{f}");
    }
}
