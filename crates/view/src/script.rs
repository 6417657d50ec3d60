//! The headless scripted run (`vge view --frames N [--orbit] [--screenshot] [--window-shot]
//! [--save-session]`), for tests and demos: N frames of the current state after the first (turned
//! 360/N degrees each with `--orbit`), their rate, then the full-quality screenshot, the final
//! session and a picture of the whole window, and the window closes.
//!
//! The window tells the script what happened (a frame arrived, a frame of the current state was
//! drawn, the screenshot was written); the script answers with what to do [`Next`] and keeps the
//! run's [`Outcome`].

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use eframe::egui;
use vge_render::Image;

use crate::{Outcome, Session};

/// A scripted run.
#[derive(Clone, Debug)]
pub struct Headless {
    /// Frames to draw (after the first).
    pub frames: usize,
    /// Turn the camera 360/N degrees per frame.
    pub orbit: bool,
    /// Where to write the last frame, at full quality.
    pub screenshot: Option<PathBuf>,
    /// Where to write a picture of the whole window at the end.
    pub window_shot: Option<PathBuf>,
}

/// How long a run may go without a frame before it ends as stalled.
const STALL: Duration = Duration::from_secs(120);

/// What the window does after a frame of the script.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Next {
    /// Nothing: the script's frames are all drawn.
    Nothing,
    /// Turn the camera by this many degrees of azimuth and draw again.
    Turn(f64),
    /// Draw the same view again.
    Again,
    /// Take the full-quality screenshot to this file; the run ends once it is written.
    Screenshot(PathBuf),
    /// End the run.
    Finish,
}

/// A scripted run under way.
pub(crate) struct Script {
    spec: Headless,
    /// Where the run's measurements go.
    outcome: Arc<Mutex<Outcome>>,
    /// When the last frame arrived (the watchdog ends a run that stalls).
    progress: Instant,
    /// Frames drawn after the first.
    frames: usize,
    /// When the first frame arrived: the frame rate's clock.
    start: Option<Instant>,
    /// The frames are drawn and the screenshot is on its way.
    waiting_screenshot: bool,
}

impl Script {
    pub(crate) fn new(spec: Headless, outcome: Arc<Mutex<Outcome>>) -> Script {
        Script {
            spec,
            outcome,
            progress: Instant::now(),
            frames: 0,
            start: None,
            waiting_screenshot: false,
        }
    }

    /// True while the orbit turns: the view counts as moving (frames at the level of detail).
    pub(crate) fn orbiting(&self) -> bool {
        self.spec.orbit && self.frames < self.spec.frames
    }

    /// A frame arrived, of whatever state.
    pub(crate) fn alive(&mut self) {
        self.progress = Instant::now();
    }

    /// A frame of the current state, not in the safe mode, took `ms`; `lod_scale` is the level
    /// of detail's scale, `None` with it off. The first frame starts the clock; once N more are
    /// drawn the run records its rate and goes on to the screenshot, or ends.
    pub(crate) fn frame(&mut self, ms: f64, lod_scale: Option<f32>) -> Next {
        if self.frames >= self.spec.frames {
            return Next::Nothing;
        }
        match self.start {
            None => self.start = Some(Instant::now()),
            Some(_) => self.frames += 1,
        }
        if self.frames < self.spec.frames {
            return if self.spec.orbit {
                Next::Turn(360.0 / self.spec.frames as f64)
            } else {
                Next::Again
            };
        }
        let secs = self.start.map_or(0.0, |t| t.elapsed().as_secs_f64());
        let mut o = self.outcome.lock().expect("outcome");
        o.frames = self.frames;
        o.fps = self.frames as f64 / secs.max(1e-9);
        o.last_ms = ms;
        o.lod_scale = lod_scale.filter(|_| self.spec.orbit).unwrap_or(1.0);
        drop(o);
        match self.spec.screenshot.clone() {
            Some(p) => {
                self.waiting_screenshot = true;
                Next::Screenshot(p)
            }
            None => Next::Finish,
        }
    }

    /// A full-quality screenshot was written to `path`, or failed with `error`. True when it was
    /// the script's: the run then ends.
    pub(crate) fn screenshot_written(&mut self, path: &Path, error: Option<&str>) -> bool {
        if !self.waiting_screenshot {
            return false;
        }
        self.waiting_screenshot = false;
        let mut o = self.outcome.lock().expect("outcome");
        o.screenshot = Some(path.to_path_buf());
        o.error = error.map(str::to_string);
        true
    }

    /// Ends the run: records the final `session` (`--save-session` writes it), takes the
    /// window's picture if asked, then closes the window.
    pub(crate) fn finish(&self, ctx: &egui::Context, session: Session, levels: Vec<usize>) {
        {
            let mut o = self.outcome.lock().expect("outcome");
            o.session = Some(session);
            o.levels = levels;
        }
        let Some(path) = self.spec.window_shot.clone() else {
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
            return;
        };
        let (c, out) = (ctx.clone(), self.outcome.clone());
        ctx.request_screenshot(move |img| {
            if let Err(e) = write_screenshot(&window_image(&img), &path) {
                out.lock().expect("outcome").error = Some(e);
            }
            c.send_viewport_cmd(egui::ViewportCommand::Close);
            c.request_repaint();
        });
        ctx.request_repaint();
    }

    /// Ends a run that stalled; keeps the window waking so that this watchdog runs.
    pub(crate) fn watch(&self, ctx: &egui::Context) {
        if self.progress.elapsed() > STALL {
            self.outcome.lock().expect("outcome").error = Some(format!(
                "the scripted run stalled: no frame for {} s",
                STALL.as_secs()
            ));
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
        }
        ctx.request_repaint_after(Duration::from_secs(1));
    }
}

/// The window's picture as an image.
fn window_image(img: &egui::ColorImage) -> Image {
    let mut im = Image::new(img.width(), img.height(), [0.0; 3]);
    for (d, px) in im.rgb.iter_mut().zip(&img.pixels) {
        *d = [px.r(), px.g(), px.b()].map(|v| v as f32 / 255.0);
    }
    im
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

    fn script(frames: usize, orbit: bool, screenshot: Option<&str>) -> Script {
        let spec = Headless {
            frames,
            orbit,
            screenshot: screenshot.map(PathBuf::from),
            window_shot: None,
        };
        Script::new(spec, Arc::new(Mutex::new(Outcome::default())))
    }

    #[test]
    fn an_orbit_turns_a_full_circle_in_n_frames_after_the_first() {
        let mut s = script(4, true, None);
        let mut turned = 0.0;
        let mut drawn = 0;
        loop {
            assert!(s.orbiting());
            drawn += 1;
            match s.frame(2.0, Some(0.5)) {
                Next::Turn(d) => turned += d,
                Next::Finish => break,
                n => panic!("{n:?}"),
            }
        }
        assert_eq!((drawn, turned), (5, 360.0));
        assert!(!s.orbiting());
        assert_eq!(s.frame(2.0, None), Next::Nothing);
        let o = s.outcome.lock().unwrap();
        assert_eq!((o.frames, o.last_ms, o.lod_scale), (4, 2.0, 0.5));
    }

    #[test]
    fn without_an_orbit_the_view_is_drawn_again_then_the_screenshot_ends_the_run() {
        let mut s = script(2, false, Some("shot.png"));
        assert!(!s.orbiting());
        assert_eq!(s.frame(1.0, Some(0.5)), Next::Again);
        assert_eq!(s.frame(1.0, Some(0.5)), Next::Again);
        assert_eq!(s.frame(1.0, Some(0.5)), Next::Screenshot("shot.png".into()));
        // A user's screenshot is not the script's; the script's ends the run with its error.
        assert!(s.screenshot_written(Path::new("shot.png"), Some("disk full")));
        assert!(!s.screenshot_written(Path::new("other.png"), None));
        let o = s.outcome.lock().unwrap();
        assert_eq!(o.lod_scale, 1.0, "no orbit: frames at full size");
        assert_eq!(o.screenshot.as_deref(), Some(Path::new("shot.png")));
        assert_eq!(o.error.as_deref(), Some("disk full"));
    }
}
