//! The side panel, one function per section, top to bottom: the volume, the transfer function,
//! the blend mode and shading, quality, the crop box, the session, the help lines. Each section
//! says whether it changed what the frame shows.

use std::path::{Path, PathBuf};

use eframe::egui::{self, Color32};
use vge_render::{Accel, Blend, Integrator, Up};
use vge_transfer::PRESETS;

use super::{App, Status, load_async, next_free};
use crate::session::{Session, ShadeState, VolumeSource};
use crate::tfedit;

impl App {
    pub(super) fn side_panel(&mut self, ui: &mut egui::Ui) {
        self.volume_section(ui);
        ui.separator();
        let mut changed = self.transfer_section(ui);
        ui.separator();
        if self.labels.is_some() && self.volume_id == 1 {
            changed |= self.labels_section(ui);
            ui.separator();
        }
        changed |= self.blend_section(ui);
        ui.separator();
        changed |= self.camera_section(ui);
        ui.separator();
        changed |= self.quality_section(ui);
        ui.separator();
        changed |= self.crop_section(ui);
        ui.separator();
        changed |= self.session_section(ui);
        ui.separator();
        help(ui);
        if changed {
            self.moved();
        }
    }

    /// The volume's name and size, and a path to open another.
    fn volume_section(&mut self, ui: &mut egui::Ui) {
        ui.heading("vge");
        let dims = self.vol.volume.dims();
        let name = self
            .vol
            .source
            .path
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_default();
        ui.label(format!("{name} · {}x{}x{}", dims[0], dims[1], dims[2]));
        self.time_row(ui);
        ui.horizontal(|ui| {
            ui.text_edit_singleline(&mut self.load_path);
            if ui.button("Open").clicked() && self.loading.is_none() {
                let source = VolumeSource {
                    path: PathBuf::from(self.load_path.trim()),
                    raw: None,
                    series: None,
                    max_voxels: self.vol.source.max_voxels,
                    time: None,
                    level: None,
                };
                self.loading = Some(load_async(source));
                self.status = Some(Status::Info("loading…".into()));
            }
        });
    }

    /// A time series' point (a slider) and play/pause: playing steps to the next point only
    /// once the frame of this one is shown.
    fn time_row(&mut self, ui: &mut egui::Ui) {
        let times = self.vol.times;
        if times < 2 {
            return;
        }
        ui.horizontal(|ui| {
            let label = if self.play.playing { "Pause" } else { "Play" };
            if ui.button(label).clicked() {
                self.play.toggle();
            }
            let mut t = self.play.time;
            let slider = egui::Slider::new(&mut t, 0..=times - 1).text(format!("time of {times}"));
            if ui.add(slider).changed() {
                self.play.playing = false;
                self.play.time = t;
                self.load_time(t);
            }
        });
        if self.loading.is_some() {
            ui.label("loading the time point…");
        }
    }

    /// A preset, and the opacity editor over the histogram.
    fn transfer_section(&mut self, ui: &mut egui::Ui) -> bool {
        let mut changed = false;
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
                            Err(e) => self.status = Some(Status::Error(e.to_string())),
                        }
                    }
                }
            });
        ui.label("opacity (√ scale) over the log histogram");
        changed | tfedit::editor(ui, &mut self.s.tf, &self.vol.hist, &mut self.edit)
    }

    /// The segmentation's labels: per label a visibility box with its value and name and a
    /// colour swatch to change it; the opacity of all.
    fn labels_section(&mut self, ui: &mut egui::Ui) -> bool {
        let Some(l) = &mut self.labels else {
            return false;
        };
        let mut changed = false;
        ui.label("labels");
        changed |= ui
            .add(egui::Slider::new(&mut l.style.opacity, 0.0..=1.0).text("label opacity"))
            .changed();
        egui::ScrollArea::vertical()
            .id_salt("labels")
            .max_height(160.0)
            .show(ui, |ui| {
                for (v, name) in &l.rows {
                    let Some(look) = l.style.looks.get_mut(v) else {
                        continue;
                    };
                    ui.horizontal(|ui| {
                        changed |= ui.color_edit_button_rgb(&mut look.rgb).changed();
                        let text = if name.is_empty() {
                            v.to_string()
                        } else {
                            format!("{v} {name}")
                        };
                        changed |= ui.checkbox(&mut look.visible, text).changed();
                    });
                }
            });
        changed
    }

    /// Which world axis is up (the orbit turns about it) and the roll.
    fn camera_section(&mut self, ui: &mut egui::Ui) -> bool {
        let mut changed = false;
        let c = &mut self.s.camera;
        egui::ComboBox::from_label("up")
            .selected_text(c.up.name())
            .show_ui(ui, |ui| {
                for &up in Up::ALL {
                    if ui.selectable_label(c.up == up, up.name()).clicked() {
                        c.up = up;
                        changed = true;
                    }
                }
            });
        changed |= ui
            .add(egui::Slider::new(&mut c.roll, -180.0..=180.0).text("roll°"))
            .changed();
        changed
    }

    /// The blend mode (with the isovalue of `iso`) and Phong shading.
    fn blend_section(&mut self, ui: &mut egui::Ui) -> bool {
        let mut changed = false;
        // The last frame at rest's automatic window, for the window and level sliders.
        let auto = (self.s.render.mode().ok()).and_then(|m| self.auto_window_of(m));
        let r = &mut self.s.render;
        let (lo, hi) = self.vol.stats.range;
        egui::ComboBox::from_label("blend mode")
            .selected_text(r.mode.name())
            .show_ui(ui, |ui| {
                for &m in Blend::ALL {
                    if ui.selectable_label(r.mode == m, m.name()).clicked() {
                        r.mode = m;
                        if r.needs_iso() && r.iso.is_none() {
                            r.iso = Some((lo + hi) / 2.0);
                        }
                        changed = true;
                    }
                }
            });
        if r.needs_iso() {
            let mut v = r.iso.unwrap_or((lo + hi) / 2.0);
            if ui
                .add(egui::Slider::new(&mut v, lo..=hi).text("isovalue"))
                .changed()
            {
                r.iso = Some(v);
                changed = true;
            }
        }
        if r.is_projection() {
            // Window and level over the value range; "automatic" returns to the one each
            // frame takes from its projected values (the last frame at rest's is shown).
            let [a, b] = r.window.or(auto).unwrap_or([lo, hi]);
            let (mut level, mut width) = ((a + b) / 2.0, b - a);
            let span = (hi - lo).max(1e-9);
            let l = ui.add(egui::Slider::new(&mut level, lo..=hi).text("level"));
            let w = ui.add(
                egui::Slider::new(&mut width, span * 1e-3..=span * 2.0)
                    .logarithmic(true)
                    .text("window"),
            );
            if l.changed() || w.changed() {
                r.window = Some([level - width / 2.0, level + width / 2.0]);
                changed = true;
            }
            if r.window.is_some() && ui.button("automatic window").clicked() {
                r.window = None;
                changed = true;
            }
        }
        let mut shade = r.shading.is_some();
        if ui.checkbox(&mut shade, "Phong shading").changed() {
            r.shading = shade.then(ShadeState::default);
            changed = true;
        }
        if let Some(sh) = &mut r.shading {
            for (weight, name) in [
                (&mut sh.ambient, "ambient"),
                (&mut sh.diffuse, "diffuse"),
                (&mut sh.specular, "specular"),
            ] {
                changed |= ui
                    .add(egui::Slider::new(weight, 0.0..=1.0).text(name))
                    .changed();
            }
            changed |= ui
                .add(egui::Slider::new(&mut sh.shininess, 1.0..=128.0).text("shininess"))
                .changed();
        }
        changed |= self.light_section(ui);
        changed
    }

    /// Shadows, ambient occlusion and the light's direction: a pad dragged to where the light
    /// is, seen from the camera (centre: from the eye; the rim: from the side). The light map
    /// is rebuilt off the UI thread with the frame's other maps (the worker's).
    fn light_section(&mut self, ui: &mut egui::Ui) -> bool {
        let camera = self.s.camera.camera(self.vol.volume.geometry());
        let Some(sh) = &mut self.s.render.shading else {
            return false;
        };
        let mut changed = false;
        ui.horizontal(|ui| {
            if ui.checkbox(&mut sh.shadows, "shadows").changed() {
                if sh.shadows && sh.light.is_none() {
                    sh.light = Some(vge_render::camera_side_light(&camera));
                }
                changed = true;
            }
            changed |= ui.checkbox(&mut sh.ao, "ambient occlusion").changed();
        });
        if sh.ao {
            let range = vge_render::AO_RADIUS_RANGE;
            changed |= ui
                .add(egui::Slider::new(&mut sh.ao_radius, range).text("occlusion radius (voxels)"))
                .changed();
        }
        ui.horizontal(|ui| {
            let size = egui::vec2(72.0, 72.0);
            let (rect, resp) = ui.allocate_exact_size(size, egui::Sense::click_and_drag());
            let painter = ui.painter_at(rect);
            let (c, radius) = (rect.center(), rect.width() / 2.0 - 2.0);
            painter.circle_stroke(c, radius, (1.0, Color32::GRAY));
            // The light in the camera's frame: right, up, towards the eye.
            let basis = camera_basis(&camera);
            let l = sh.light.map(normalize).unwrap_or(basis[2]);
            let (u, v) = (dot(l, basis[0]), dot(l, basis[1]));
            let dot_at = c + egui::vec2(u as f32, -v as f32) * radius;
            painter.circle_filled(dot_at, 5.0, Color32::YELLOW);
            if let Some(p) = resp.interact_pointer_pos()
                && (resp.dragged() || resp.clicked())
            {
                let d = (p - c) / radius;
                let (mut u, mut v) = (d.x as f64, -d.y as f64);
                let r2 = u * u + v * v;
                if r2 > 0.98 {
                    let k = (0.98 / r2).sqrt();
                    (u, v) = (u * k, v * k);
                }
                let w = (1.0 - u * u - v * v).max(0.0).sqrt();
                let dir = [0, 1, 2].map(|i| u * basis[0][i] + v * basis[1][i] + w * basis[2][i]);
                sh.light = Some(dir);
                changed = true;
            }
            ui.vertical(|ui| {
                ui.label("light: drag the pad");
                if sh.light.is_some() && ui.button("headlight").clicked() {
                    sh.light = None;
                    sh.shadows = false;
                    changed = true;
                }
            });
        });
        changed
    }

    /// Step, termination, accelerations (with ε of adaptive sampling), integrator, image scale
    /// and level of detail.
    fn quality_section(&mut self, ui: &mut egui::Ui) -> bool {
        let mut changed = false;
        let r = &mut self.s.render;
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
        changed |= choose(ui, "acceleration", &mut r.accel, Accel::ALL, Accel::name);
        changed |= choose(
            ui,
            "integrator",
            &mut r.integrator,
            Integrator::ALL,
            Integrator::name,
        );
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
        changed
    }

    /// The crop box: on or off, and its bounds per axis in voxels.
    fn crop_section(&mut self, ui: &mut egui::Ui) -> bool {
        let mut changed = false;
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
        changed
    }

    /// The session file: save, load, a screenshot, and the status line.
    fn session_section(&mut self, ui: &mut egui::Ui) -> bool {
        let mut changed = false;
        ui.horizontal(|ui| {
            ui.text_edit_singleline(&mut self.session_path);
        });
        ui.horizontal(|ui| {
            if ui.button("Save session").clicked() {
                self.save_session();
            }
            if ui.button("Load session").clicked() {
                changed = self.load_session();
            }
            if ui.button("Screenshot").clicked() {
                self.take_screenshot(next_free("vge-view", "png"));
            }
        });
        if let Some(status) = &self.status {
            let (color, text) = match status {
                Status::Info(m) => (Color32::LIGHT_GREEN, m),
                Status::Error(m) => (Color32::from_rgb(255, 110, 90), m),
            };
            ui.colored_label(color, text);
        }
        changed
    }

    /// Saves the state, its size that of the last full-quality frame.
    fn save_session(&mut self) {
        let mut s = self.session();
        (s.render.width, s.render.height) = self.full_size_hint();
        let p = PathBuf::from(self.session_path.trim());
        self.status = Some(match s.write(&p) {
            Ok(()) => Status::Info(format!("saved {}", p.display())),
            Err(e) => Status::Error(e),
        });
    }

    /// Loads a session (its volume on a helper thread if it is another); true if it loaded.
    fn load_session(&mut self) -> bool {
        match Session::read(Path::new(self.session_path.trim())) {
            Ok(s) => {
                if s.volume != self.vol.source {
                    self.loading = Some(load_async(s.volume.clone()));
                }
                self.s = s;
                self.status = Some(Status::Info("session loaded".into()));
                true
            }
            Err(e) => {
                self.status = Some(Status::Error(e));
                false
            }
        }
    }
}

/// The mouse and the keys.
fn help(ui: &mut egui::Ui) {
    ui.small("left-drag orbit · wheel / right-drag zoom · middle-drag pan");
    ui.small("X Y Z (shift: opposite) axis views · R reset · P projection · S screenshot");
}

/// A menu of `choices` (named by `name`) labelled `label` for `value`: true when one was picked.
fn choose<T: Copy + PartialEq>(
    ui: &mut egui::Ui,
    label: &str,
    value: &mut T,
    choices: &[T],
    name: fn(T) -> &'static str,
) -> bool {
    let mut changed = false;
    egui::ComboBox::from_label(label)
        .selected_text(name(*value))
        .show_ui(ui, |ui| {
            for &c in choices {
                if ui.selectable_label(*value == c, name(c)).clicked() {
                    *value = c;
                    changed = true;
                }
            }
        });
    changed
}

/// A camera's right, up and towards-the-eye unit vectors, world space.
fn camera_basis(c: &vge_render::Camera) -> [[f64; 3]; 3] {
    let f = normalize([0, 1, 2].map(|i| c.target[i] - c.eye[i]));
    let r = normalize(cross(f, c.up));
    let u = cross(r, f);
    [r, u, f.map(|x| -x)]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn normalize(a: [f64; 3]) -> [f64; 3] {
    let n = dot(a, a).sqrt().max(1e-300);
    a.map(|x| x / n)
}
