//! The transfer-function editor: opacity points over a log-scaled histogram, colour stops below.
//!
//! Opacity is drawn on a square-root scale, so the lowest tenth of the opacity range takes a third
//! of the height: fine control near zero, where semi-transparent TFs live. Drag a point to move
//! it (it stays between its neighbours), double-click to add one, right-click to delete one (two
//! always remain).

use eframe::egui::{self, Color32, Pos2, Rect, Sense, Shape, Stroke, Vec2};
use vge_transfer::TransferFunction;
use vge_volume::Histogram;

/// Where a drag started.
#[derive(Clone, Copy, Default)]
pub struct EditState {
    dragging: Option<usize>,
}

/// Opacity to the editor's vertical fraction (0 bottom, 1 top).
pub fn opacity_to_frac(a: f64) -> f64 {
    a.clamp(0.0, 1.0).sqrt()
}

/// The inverse of [`opacity_to_frac`].
pub fn frac_to_opacity(f: f64) -> f64 {
    let f = f.clamp(0.0, 1.0);
    f * f
}

/// Inserts `(v, a)` keeping the points sorted by value; returns its index.
pub fn insert_point(pts: &mut Vec<[f64; 2]>, v: f64, a: f64) -> usize {
    let i = pts.partition_point(|p| p[0] < v);
    pts.insert(i, [v, a.clamp(0.0, 1.0)]);
    i
}

/// Moves point `i` to `(v, a)`, kept between its neighbours' values.
pub fn move_point(pts: &mut [[f64; 2]], i: usize, v: f64, a: f64) {
    let lo = if i > 0 { pts[i - 1][0] } else { f64::MIN };
    let hi = if i + 1 < pts.len() {
        pts[i + 1][0]
    } else {
        f64::MAX
    };
    pts[i] = [v.clamp(lo, hi), a.clamp(0.0, 1.0)];
}

/// Deletes point `i` if more than two remain.
pub fn delete_point(pts: &mut Vec<[f64; 2]>, i: usize) -> bool {
    if pts.len() > 2 && i < pts.len() {
        pts.remove(i);
        true
    } else {
        false
    }
}

fn to_color(c: [f64; 3]) -> Color32 {
    let b = |x: f64| (x.clamp(0.0, 1.0) * 255.0).round() as u8;
    Color32::from_rgb(b(c[0]), b(c[1]), b(c[2]))
}

/// Draws the editor; true if the TF changed.
pub fn editor(
    ui: &mut egui::Ui,
    tf: &mut TransferFunction,
    hist: &Histogram,
    state: &mut EditState,
) -> bool {
    let (lo, hi) = (hist.min, hist.max.max(hist.min + 1e-9));
    let width = ui.available_width().max(120.0);
    let (resp, painter) = ui.allocate_painter(Vec2::new(width, 150.0), Sense::click_and_drag());
    let plot = Plot {
        rect: resp.rect,
        lo,
        hi,
    };
    painter.rect_filled(plot.rect, 2.0, Color32::from_gray(24));
    draw_histogram(&painter, plot.rect, hist);
    let mut changed = edit_points(&resp, &plot, &mut tf.opacity, state);
    draw_opacity(&painter, &plot, tf);
    resp.on_hover_text("drag: move · double-click: add · right-click: delete");
    colour_bar(ui, width, tf, lo, hi);
    changed |= colour_stops(ui, tf, lo, hi);
    if changed {
        tf.color.sort_by(|a, b| a[0].total_cmp(&b[0]));
    }
    changed
}

/// The opacity plot: values `lo..hi` across `rect`, opacity up it on the square-root scale.
struct Plot {
    rect: Rect,
    lo: f64,
    hi: f64,
}

impl Plot {
    /// Where value `v` at opacity `a` is drawn.
    fn screen(&self, v: f64, a: f64) -> Pos2 {
        let r = self.rect;
        Pos2::new(
            r.left() + ((v - self.lo) / (self.hi - self.lo)) as f32 * r.width(),
            r.bottom() - opacity_to_frac(a) as f32 * r.height(),
        )
    }

    /// The value and opacity under a screen position.
    fn value_at(&self, p: Pos2) -> (f64, f64) {
        let r = self.rect;
        (
            self.lo + ((p.x - r.left()) / r.width()) as f64 * (self.hi - self.lo),
            frac_to_opacity(((r.bottom() - p.y) / r.height()) as f64),
        )
    }

    /// The point within 10 points of `pos`, the nearest.
    fn nearest(&self, pos: Pos2, pts: &[[f64; 2]]) -> Option<usize> {
        pts.iter()
            .enumerate()
            .map(|(i, p)| (i, self.screen(p[0], p[1]).distance(pos)))
            .filter(|(_, d)| *d < 10.0)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _)| i)
    }
}

/// The histogram, log-scaled, as bars across `rect`.
fn draw_histogram(painter: &egui::Painter, rect: Rect, hist: &Histogram) {
    let max = hist.counts.iter().copied().max().unwrap_or(1).max(1) as f64;
    let n = hist.counts.len().max(1);
    let bw = rect.width() / n as f32;
    for (i, &c) in hist.counts.iter().enumerate() {
        if c == 0 {
            continue;
        }
        let h = ((1.0 + c as f64).ln() / (1.0 + max).ln()) as f32 * rect.height();
        let x = rect.left() + i as f32 * bw;
        painter.rect_filled(
            Rect::from_min_max(
                Pos2::new(x, rect.bottom() - h),
                Pos2::new(x + bw, rect.bottom()),
            ),
            0.0,
            Color32::from_gray(70),
        );
    }
}

/// Drag, add and delete opacity points; true if they changed.
fn edit_points(
    resp: &egui::Response,
    plot: &Plot,
    pts: &mut Vec<[f64; 2]>,
    state: &mut EditState,
) -> bool {
    let mut changed = false;
    if resp.drag_started()
        && let Some(pos) = resp.interact_pointer_pos()
    {
        state.dragging = plot.nearest(pos, pts);
    }
    if resp.dragged()
        && let (Some(i), Some(pos)) = (state.dragging, resp.interact_pointer_pos())
        && i < pts.len()
    {
        let (v, a) = plot.value_at(pos);
        move_point(pts, i, v, a);
        changed = true;
    }
    if resp.drag_stopped() {
        state.dragging = None;
    }
    if resp.double_clicked()
        && let Some(pos) = resp.interact_pointer_pos()
        && plot.nearest(pos, pts).is_none()
    {
        let (v, a) = plot.value_at(pos);
        insert_point(pts, v, a);
        changed = true;
    }
    if resp.secondary_clicked()
        && let Some(pos) = resp.interact_pointer_pos()
        && let Some(i) = plot.nearest(pos, pts)
    {
        changed |= delete_point(pts, i);
    }
    changed
}

/// The opacity curve, its points coloured by the TF.
fn draw_opacity(painter: &egui::Painter, plot: &Plot, tf: &TransferFunction) {
    let pts: Vec<Pos2> = tf.opacity.iter().map(|p| plot.screen(p[0], p[1])).collect();
    painter.add(Shape::line(pts.clone(), Stroke::new(1.5, Color32::WHITE)));
    for (p, o) in pts.iter().zip(&tf.opacity) {
        painter.circle(
            *p,
            4.0,
            to_color(tf.color_at(o[0])),
            Stroke::new(1.0, Color32::WHITE),
        );
    }
}

/// The TF's colour over `lo..hi`, in 64 steps.
fn colour_bar(ui: &mut egui::Ui, width: f32, tf: &TransferFunction, lo: f64, hi: f64) {
    let (bar, bp) = ui.allocate_painter(Vec2::new(width, 14.0), Sense::hover());
    let steps = 64;
    for i in 0..steps {
        let v = lo + (i as f64 + 0.5) / steps as f64 * (hi - lo);
        let x0 = bar.rect.left() + i as f32 * bar.rect.width() / steps as f32;
        bp.rect_filled(
            Rect::from_min_max(
                Pos2::new(x0, bar.rect.top()),
                Pos2::new(
                    x0 + bar.rect.width() / steps as f32 + 1.0,
                    bar.rect.bottom(),
                ),
            ),
            0.0,
            to_color(tf.color_at(v)),
        );
    }
}

/// One row per colour stop (colour, value, delete), and a button to add one; true if they
/// changed.
fn colour_stops(ui: &mut egui::Ui, tf: &mut TransferFunction, lo: f64, hi: f64) -> bool {
    let mut changed = false;
    let mut delete = None;
    for (i, c) in tf.color.iter_mut().enumerate() {
        ui.horizontal(|ui| {
            let mut rgb = [c[1] as f32, c[2] as f32, c[3] as f32];
            if ui.color_edit_button_rgb(&mut rgb).changed() {
                (c[1], c[2], c[3]) = (rgb[0] as f64, rgb[1] as f64, rgb[2] as f64);
                changed = true;
            }
            let speed = (hi - lo) / 500.0;
            if ui
                .add(egui::DragValue::new(&mut c[0]).speed(speed).range(lo..=hi))
                .changed()
            {
                changed = true;
            }
            if ui
                .small_button("−")
                .on_hover_text("delete this colour stop")
                .clicked()
            {
                delete = Some(i);
            }
        });
    }
    if let Some(i) = delete
        && tf.color.len() > 1
    {
        tf.color.remove(i);
        changed = true;
    }
    if ui.button("+ colour stop").clicked() {
        let v = (lo + hi) / 2.0;
        let c = tf.color_at(v);
        let i = tf.color.partition_point(|p| p[0] < v);
        tf.color.insert(i, [v, c[0], c[1], c[2]]);
        changed = true;
    }
    changed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_opacity_scale_gives_low_opacities_room_and_inverts() {
        assert!((opacity_to_frac(0.1) - 0.316).abs() < 1e-3);
        for a in [0.0, 0.001, 0.05, 0.3, 1.0] {
            assert!((frac_to_opacity(opacity_to_frac(a)) - a).abs() < 1e-12);
        }
    }

    #[test]
    fn points_stay_sorted_and_two_always_remain() {
        let mut p = vec![[0.0, 0.0], [100.0, 1.0]];
        assert_eq!(insert_point(&mut p, 50.0, 0.5), 1);
        move_point(&mut p, 1, 150.0, 2.0);
        assert_eq!(
            p[1],
            [100.0, 1.0],
            "clamped between its neighbours and to 1"
        );
        assert!(delete_point(&mut p, 1));
        assert!(!delete_point(&mut p, 0));
        assert_eq!(p.len(), 2);
    }
}
