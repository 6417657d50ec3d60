//! A brick's frame as parts ([`Renderer::render_parts`]) and the picture made of merged parts
//! ([`Renderer::finish`]), with a projection's automatic window.

use super::Renderer;
use crate::composite::over_background;
use crate::image::Image;
use crate::part::{Part, projection_of};
use crate::prepare::Prepared;
use crate::settings::{Mode, Settings, Window};

impl Renderer {
    /// The picture of composited parts (`width` x `height`, row by row) for the frame
    /// settings `s` and the transfer function `prep` was prepared for: the background under
    /// compositing and the iso-surface, the window or the table for projections, as
    /// [`Renderer::render`] makes a pixel; and the grey window a projection was shown through
    /// ([`Window::Auto`] taken from `parts`: [`Renderer::auto_window`]).
    pub fn finish(
        &self,
        prep: &Prepared,
        s: &Settings,
        parts: &[Part],
        width: usize,
        height: usize,
    ) -> (Image, Option<[f64; 2]>) {
        assert_eq!(parts.len(), width * height, "one part per pixel");
        let mut image = Image::new(width, height, s.background);
        let window = match s.window {
            _ if !s.mode.is_projection() => None,
            Window::Auto => Some(self.auto_window(s.mode, parts).unwrap_or([0.0, 1.0])),
            w => w.range(),
        };
        for (px, p) in image.rgb.iter_mut().zip(parts) {
            *px = if s.mode.is_projection() {
                let v = projection_of(s.mode, p);
                crate::tile::projected(s.mode, window, s.background, &self.domain, prep, &v)
            } else {
                over_background([p[0], p[1], p[2]], p[3], s.background)
            };
        }
        (image, window)
    }

    /// The automatic window ([`Window::Auto`]) of projection `mode`'s composited parts, in the
    /// volume's units: the quantiles of the projected values of the pixels whose rays sampled
    /// the volume, at least a twentieth of the volume's value range wide (window.rs); `None`
    /// when no ray sampled it.
    pub fn auto_window(&self, mode: Mode, parts: &[Part]) -> Option<[f64; 2]> {
        // The grid holds value - offset (Domain).
        let mut values: Vec<f64> = parts
            .iter()
            .filter_map(|p| projection_of(mode, p).value(mode))
            .map(|v| v as f64 + self.domain.offset)
            .collect();
        crate::window::quantile_window(&mut values, self.range)
    }
}
