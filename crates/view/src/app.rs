//! The window: the latest frame in the middle, the controls on the side ([`panel`]), the mouse
//! and keys.

mod load;
mod panel;

use std::path::PathBuf;
use std::sync::mpsc::Receiver;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use eframe::egui::{self, Color32, Key, Pos2, Rect, TextureOptions, Vec2};
use vge_render::{Integrator, Mode, Window};

use crate::script::{Next, Script, write_screenshot};
use crate::session::{CameraState, Session};
use crate::tfedit::EditState;
use crate::worker::{Done, Request, Worker};
use crate::{Options, Outcome};
pub(crate) use load::Loaded;
use load::load_async;

/// How long after the last input the view still counts as moving (LOD frames).
const SETTLE: Duration = Duration::from_millis(250);

/// The smallest frame edge: a tiny panel still gets a (tiny) frame, so that a scripted run
/// always advances.
const MIN_EDGE: usize = 8;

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

/// Which frame: the state's generation, the size, whether at full quality, and whether a
/// preview while the view moves. What was posted to the worker and what is shown are both keyed
/// so.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct FrameKey {
    generation: u64,
    width: usize,
    height: usize,
    full_quality: bool,
    preview: bool,
}

impl FrameKey {
    fn of(d: &Done) -> FrameKey {
        FrameKey {
            generation: d.generation,
            width: d.image.width,
            height: d.image.height,
            full_quality: d.full,
            preview: d.preview,
        }
    }
}

/// What the last frame cost, for the overlay.
#[derive(Clone, Copy, Debug)]
struct FrameStats {
    ms: f64,
    samples_per_pixel: f64,
    /// Rendered in the safe mode (maps building).
    safe: bool,
    /// The last map build: distance map and step codes, ms.
    maps_ms: Option<(f64, f64)>,
}

/// The line under the session buttons: what the last action did.
#[derive(Clone, Debug, PartialEq)]
enum Status {
    Info(String),
    Error(String),
}

/// A screenshot on its way: the next full-quality frame of this generation is written to `path`.
#[derive(Clone, Debug)]
struct PendingShot {
    generation: u64,
    path: PathBuf,
}

pub(crate) struct App {
    s: Session,
    vol: Loaded,
    volume_id: u64,
    worker: Worker,
    /// Increases with every change of what a frame shows.
    generation: u64,
    /// The frame last posted to the worker.
    posted: Option<FrameKey>,
    texture: Option<egui::TextureHandle>,
    /// The frame in `texture`.
    shown: Option<FrameKey>,
    last_input: Option<Instant>,
    lod: bool,
    target_fps: f32,
    lod_scale: f32,
    image_scale: f32,
    fixed_size: Option<(usize, usize)>,
    rate: Rate,
    last: Option<FrameStats>,
    /// The automatic projection window of the last frame at rest, with its mode and volume:
    /// the frames while the view moves keep it (they do not flicker), the next frame at rest
    /// takes its own.
    auto_window: Option<(Mode, u64, [f64; 2])>,
    edit: EditState,
    preset: String,
    load_path: String,
    session_path: String,
    status: Option<Status>,
    loading: Option<Receiver<Result<Loaded, String>>>,
    /// Progressive refinement: the pyramid level to load down to, while finer than the one
    /// shown ([`Options::refine_to`]).
    refine_to: Option<usize>,
    /// The pyramid levels shown in turn while refining.
    levels_shown: Vec<usize>,
    screenshot: Option<PendingShot>,
    script: Option<Script>,
    /// The segmentation's labels and their look, while the first volume is shown.
    labels: Option<LabelPanel>,
    /// The time point shown and whether the series plays.
    play: crate::playback::Playback,
}

/// The labels in the side panel: each label's value, name and look, and the opacity factor.
pub(crate) struct LabelPanel {
    /// The look every frame is drawn in (every present label's look explicit).
    pub style: vge_render::LabelStyle,
    /// The labels present (value, name), the background left out.
    pub rows: Vec<(u32, String)>,
    /// The label volume's file.
    pub path: PathBuf,
}

impl LabelPanel {
    pub(crate) fn new(l: &crate::Labels) -> LabelPanel {
        let values: Vec<u32> = l.map.values().iter().copied().filter(|&v| v != 0).collect();
        // The shown and hidden lists and the palette made explicit per label, so that the
        // panel edits one look each.
        let looks = values
            .iter()
            .map(|&v| {
                let mut look = l.style.look(v);
                look.opacity = l.style.looks.get(&v).map_or(1.0, |x| x.opacity);
                (v, look)
            })
            .collect();
        LabelPanel {
            style: vge_render::LabelStyle {
                looks,
                opacity: l.style.opacity,
                shown: None,
                hidden: Vec::new(),
            },
            rows: values
                .iter()
                .map(|v| (*v, l.names.get(v).cloned().unwrap_or_default()))
                .collect(),
            path: l.path.clone(),
        }
    }

    /// The labels as a session keeps them.
    pub(crate) fn state(&self) -> crate::session::LabelsState {
        crate::session::LabelsState {
            path: self.path.clone(),
            looks: self
                .style
                .looks
                .iter()
                .map(|(&value, l)| crate::session::LabelLookState {
                    value,
                    color: l.rgb,
                    opacity: l.opacity,
                    visible: l.visible,
                })
                .collect(),
            opacity: self.style.opacity,
        }
    }
}

impl App {
    pub(crate) fn new(
        cc: &eframe::CreationContext<'_>,
        vol: Loaded,
        o: Options,
        outcome: Arc<Mutex<Outcome>>,
        labels: Option<LabelPanel>,
    ) -> App {
        let ctx = cc.egui_ctx.clone();
        let worker = Worker::start(move || ctx.request_repaint());
        let levels_shown = o
            .refine_to
            .map(|_| vec![vol.source.level.unwrap_or(0)])
            .unwrap_or_default();
        App {
            preset: o.preset.clone(),
            load_path: vol.source.path.display().to_string(),
            session_path: "vge-session.json".into(),
            play: crate::playback::Playback::new(vol_time(&o.session)),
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
            auto_window: None,
            edit: EditState::default(),
            status: None,
            loading: None,
            refine_to: o.refine_to,
            levels_shown,
            screenshot: None,
            script: o.headless.map(|spec| Script::new(spec, outcome)),
            labels,
        }
    }

    /// What a frame shows changed.
    fn changed(&mut self) {
        self.generation += 1;
    }

    /// The user changed the view: frames count as moving for a while (level of detail).
    fn moved(&mut self) {
        self.changed();
        self.last_input = Some(Instant::now());
    }

    fn interacting(&self) -> bool {
        self.script.as_ref().is_some_and(Script::orbiting)
            || self.last_input.is_some_and(|t| t.elapsed() < SETTLE)
    }

    /// The state as a session, with the loaded volume's source.
    fn session(&self) -> Session {
        let mut s = self.s.clone();
        s.volume = self.vol.source.clone();
        s.labels = self
            .labels
            .as_ref()
            .filter(|_| self.volume_id == 1)
            .map(LabelPanel::state);
        s
    }

    /// The size of the last full-quality frame, or the session's.
    fn full_size_hint(&self) -> (usize, usize) {
        match self.shown {
            Some(k) if k.full_quality => (k.width, k.height),
            _ => (self.s.render.width, self.s.render.height),
        }
    }

    /// Shoots the next full-quality frame of the current state.
    fn take_screenshot(&mut self, path: PathBuf) {
        self.screenshot = Some(PendingShot {
            generation: self.generation,
            path,
        });
    }

    fn request(&self, key: FrameKey) -> Result<Request, String> {
        let mut settings = self.s.render.settings(self.vol.volume.min_spacing())?;
        if key.preview
            && settings.window == Window::Auto
            && let Some(w) = self.auto_window_of(settings.mode)
        {
            settings.window = Window::Range(w);
        }
        // Level of detail's first rungs: while the view moves, the rectangle rule (2-3x faster
        // than refinement below one step, which the frame at rest does) at twice the step (as
        // VTK's interactive sample distance), before the image shrinks.
        if key.preview {
            if settings.integrator == Integrator::Refined {
                settings.integrator = Integrator::Rectangle;
            }
            let longest = vge_render::MAX_STEP_VOXELS * self.vol.volume.min_spacing();
            settings.step = (settings.step * 2.0).min(longest);
        }
        let camera = self.s.camera.camera(self.vol.volume.geometry());
        Ok(Request {
            generation: key.generation,
            renderer: self.vol.renderer.clone(),
            volume_id: self.volume_id,
            tf: self.s.tf.clone(),
            settings,
            camera,
            width: key.width.max(1),
            height: key.height.max(1),
            full: key.full_quality,
            preview: key.preview,
            label_style: self
                .labels
                .as_ref()
                .filter(|_| self.volume_id == 1)
                .map(|l| l.style.clone()),
        })
    }

    /// The automatic window of the last frame at rest, if it was of `mode` and this volume.
    pub(crate) fn auto_window_of(&self, mode: Mode) -> Option<[f64; 2]> {
        let (m, v, w) = self.auto_window?;
        (m == mode && v == self.volume_id).then_some(w)
    }

    /// Posts a frame of the current state if it is not already on its way.
    fn post(&mut self, width: usize, height: usize, full_quality: bool, preview: bool) {
        let key = FrameKey {
            generation: self.generation,
            width,
            height,
            full_quality,
            preview,
        };
        if self.posted == Some(key) {
            return;
        }
        match self.request(key) {
            Ok(r) => {
                self.worker.post(r);
                self.posted = Some(key);
            }
            Err(e) => self.status = Some(Status::Error(e)),
        }
    }

    /// A frame arrived: steer the level of detail, write a screenshot waiting for it, show it,
    /// and take the script's next step.
    fn receive(&mut self, ctx: &egui::Context, d: Done) {
        self.rate.tick();
        self.last = Some(FrameStats {
            ms: d.ms,
            samples_per_pixel: d.samples_per_pixel,
            safe: d.safe,
            maps_ms: d.maps_ms,
        });
        // Level of detail: steer the scale towards the target frame time.
        if !d.full && self.interacting() && self.lod {
            let target = 1000.0 / self.target_fps.max(1.0) as f64;
            let f = (target / d.ms.max(0.1)).sqrt().clamp(0.7, 1.3) as f32;
            self.lod_scale = (self.lod_scale * f).clamp(0.15, 1.0);
        }
        if !d.preview
            && d.generation == self.generation
            && self.s.render.window.is_none()
            && let (Ok(mode), Some(w)) = (self.s.render.mode(), d.window)
        {
            self.auto_window = Some((mode, self.volume_id, w));
        }
        self.write_pending_screenshot(ctx, &d);
        let img = egui::ColorImage::from_rgb([d.image.width, d.image.height], &d.image.to_rgb8());
        match &mut self.texture {
            Some(t) => t.set(img, TextureOptions::LINEAR),
            None => {
                self.texture = Some(ctx.load_texture("frame", img, TextureOptions::LINEAR));
            }
        }
        self.shown = Some(FrameKey::of(&d));
        // The script steps once per delivered frame of the current state.
        if d.generation == self.generation && !d.safe {
            self.script_step(ctx, d.ms);
        }
    }

    /// Writes the screenshot waiting for this frame, if it is the one.
    fn write_pending_screenshot(&mut self, ctx: &egui::Context, d: &Done) {
        let Some(shot) = self
            .screenshot
            .take_if(|s| d.full && d.generation == s.generation)
        else {
            return;
        };
        let written = write_screenshot(&d.image, &shot.path);
        let error = written.as_ref().err().cloned();
        self.status = Some(match written {
            Ok(()) => Status::Info(format!("wrote {}", shot.path.display())),
            Err(e) => Status::Error(e),
        });
        if let Some(script) = &mut self.script
            && script.screenshot_written(&shot.path, error.as_deref())
        {
            self.finish_script(ctx, Some((d.image.width, d.image.height)));
        }
    }

    /// The scripted run's next step after a frame of the current state that took `ms`.
    fn script_step(&mut self, ctx: &egui::Context, ms: f64) {
        let lod_scale = self.lod.then_some(self.lod_scale);
        // A scripted run counts its frames on the finest level: while refinement loads the
        // next level it draws nothing more (the level's arrival draws the next frame).
        if self.refining() {
            return;
        }
        let Some(next) = self.script.as_mut().map(|s| s.frame(ms, lod_scale)) else {
            return;
        };
        match next {
            Next::Nothing => {}
            Next::Turn(degrees) => {
                self.s.camera.azimuth += degrees;
                self.changed();
            }
            Next::Again => self.changed(),
            Next::Screenshot(path) => self.take_screenshot(path),
            Next::Finish => self.finish_script(ctx, None),
        }
    }

    /// Ends the scripted run with the state as it is, its size `size` (the screenshot's) if given.
    fn finish_script(&self, ctx: &egui::Context, size: Option<(usize, usize)>) {
        let mut s = self.session();
        if let Some((w, h)) = size {
            (s.render.width, s.render.height) = (w, h);
        }
        if let Some(script) = &self.script {
            script.finish(ctx, s, self.levels_shown.clone());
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
            let view = |az: f64, el: f64, c: &mut CameraState| {
                c.azimuth = az;
                c.elevation = el;
                c.pan = [0.0, 0.0];
            };
            match k {
                Key::X => view(if shift { -90.0 } else { 90.0 }, 0.0, c),
                Key::Y => view(if shift { 0.0 } else { 180.0 }, 0.0, c),
                Key::Z => view(0.0, if shift { -89.9 } else { 89.9 }, c),
                Key::R => *c = CameraState::default(),
                Key::P => {
                    c.perspective = match c.perspective {
                        Some(_) => None,
                        None => Some(30.0),
                    }
                }
                Key::S => {
                    self.take_screenshot(next_free("vge-view", "png"));
                    continue;
                }
                _ => continue,
            }
            self.moved();
        }
    }

    fn central(&mut self, ui: &mut egui::Ui) {
        let rect = ui.available_rect_before_wrap();
        let resp = ui.allocate_rect(rect, egui::Sense::click_and_drag());
        if self.mouse(ui, &resp, rect) {
            self.moved();
        }
        let (fw, fh) = self.frame_size(rect, ui.ctx().pixels_per_point());
        self.post_for_now(fw, fh);
        let painter = ui.painter_at(rect);
        painter.rect_filled(rect, 0.0, Color32::BLACK);
        self.paint_frame(&painter, rect);
        painter.text(
            rect.left_top() + Vec2::new(8.0, 8.0),
            egui::Align2::LEFT_TOP,
            self.overlay().join("\n"),
            egui::FontId::monospace(12.0),
            Color32::from_rgb(230, 230, 120),
        );
    }

    /// Orbit, zoom and pan by the mouse; true if the camera moved.
    fn mouse(&mut self, ui: &egui::Ui, resp: &egui::Response, rect: Rect) -> bool {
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
        moved
    }

    /// The full-quality render size: the panel in physical pixels (or the fixed size).
    fn frame_size(&self, rect: Rect, pixels_per_point: f32) -> (usize, usize) {
        let (fw, fh) = match self.fixed_size {
            Some(s) => s,
            None => {
                let scale = pixels_per_point * self.image_scale;
                (
                    (rect.width() * scale).round().max(0.0) as usize,
                    (rect.height() * scale).round().max(0.0) as usize,
                )
            }
        };
        (fw.max(MIN_EDGE), fh.max(MIN_EDGE))
    }

    /// Posts the frame the state wants now: a screenshot's at full quality, a smaller one while
    /// the view moves, else one at full size.
    fn post_for_now(&mut self, fw: usize, fh: usize) {
        if let Some(shot) = &mut self.screenshot {
            if shot.generation == self.generation {
                self.post(fw, fh, true, false);
            } else {
                // The state moved on since the key press: shoot what is shown now.
                shot.generation = self.generation;
            }
        } else if self.interacting() && self.lod {
            let s = self.lod_scale;
            self.post(
                ((fw as f32 * s) as usize).max(MIN_EDGE),
                ((fh as f32 * s) as usize).max(MIN_EDGE),
                false,
                true,
            );
        } else {
            self.post(fw, fh, false, false);
        }
    }

    /// The frame, fitted into the panel with its aspect.
    fn paint_frame(&self, painter: &egui::Painter, rect: Rect) {
        let (Some(t), Some(k)) = (&self.texture, self.shown) else {
            return;
        };
        let aspect = k.width as f32 / k.height.max(1) as f32;
        let size = if rect.width() / rect.height().max(1.0) > aspect {
            Vec2::new(rect.height() * aspect, rect.height())
        } else {
            Vec2::new(rect.width(), rect.width() / aspect)
        };
        painter.image(
            t.id(),
            Rect::from_center_size(rect.center(), size),
            Rect::from_min_max(Pos2::ZERO, Pos2::new(1.0, 1.0)),
            Color32::WHITE,
        );
    }

    /// The stats overlay's lines.
    fn overlay(&self) -> Vec<String> {
        let mut lines = vec![format!("{:.1} fps", self.rate.fps())];
        let Some(last) = self.last else {
            return lines;
        };
        lines.push(format!(
            "{:.1} ms/frame · {:.1} samples/pixel",
            last.ms, last.samples_per_pixel
        ));
        if let Some(k) = self.shown {
            let note = if k.full_quality {
                " full"
            } else if last.safe {
                " · safe mode (maps building)"
            } else {
                ""
            };
            lines.push(format!("{}x{}{note}", k.width, k.height));
        }
        if let Some((dist, enc)) = last.maps_ms {
            lines.push(format!("maps {dist:.0} ms · step codes {enc:.0} ms"));
        }
        lines
    }
}

impl eframe::App for App {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        let ctx = ui.ctx().clone();
        if let Some(rx) = &self.loading
            && let Ok(r) = rx.try_recv()
        {
            self.loading = None;
            self.opened(r);
        }
        while let Some(d) = self.worker.take() {
            if let Some(script) = &mut self.script {
                script.alive();
            }
            self.receive(&ctx, d);
        }
        // Playing: the next time point once this one's frame at rest is on screen (and the
        // frame interval has passed): the series never runs ahead of what was shown.
        let at_rest = self
            .shown
            .is_some_and(|k| k.generation == self.generation && k.full_quality);
        if let Some(t) = self.play.next(
            self.vol.times,
            at_rest && self.loading.is_none(),
            Instant::now(),
        ) {
            self.load_time(t);
        }
        if self.play.playing {
            ctx.request_repaint_after(Duration::from_millis(30));
        }
        self.refine();
        if let Some(script) = &self.script {
            script.watch(&ctx);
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

/// The time point a session shows.
fn vol_time(s: &Session) -> usize {
    s.volume.time.unwrap_or(0)
}

/// `stem-NNN.ext` in the working folder, the first that does not exist.
fn next_free(stem: &str, ext: &str) -> PathBuf {
    (1..)
        .map(|i| PathBuf::from(format!("{stem}-{i:03}.{ext}")))
        .find(|p| !p.exists())
        .expect("a free name")
}

#[cfg(test)]
mod tests {
    use super::*;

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
