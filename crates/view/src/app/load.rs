//! What the window shows and loads: a volume with its renderer ([`Loaded`]), loaded on a
//! helper thread; a time point of it; the finer levels of a pyramid (progressive refinement).

use std::sync::Arc;
use std::sync::mpsc::{Receiver, channel};

use vge_render::Renderer;
use vge_transfer::VolumeStats;
use vge_volume::{Histogram, Volume};

use super::{App, Status};
use crate::session::VolumeSource;

/// A loaded volume with its renderer.
pub(crate) struct Loaded {
    pub volume: Volume,
    pub renderer: Arc<Renderer>,
    pub hist: Histogram,
    pub stats: VolumeStats,
    pub source: VolumeSource,
    /// The file's time points (1 without a time axis).
    pub times: usize,
}

impl Loaded {
    pub(crate) fn new(volume: Volume, source: VolumeSource, times: usize) -> Loaded {
        let renderer = Arc::new(Renderer::new(&volume));
        let stats = VolumeStats::of(&volume);
        let hist = stats.histogram.clone();
        Loaded {
            volume,
            renderer,
            hist,
            stats,
            source,
            times,
        }
    }
}

/// Loads a volume on a helper thread.
pub(super) fn load_async(source: VolumeSource) -> Receiver<Result<Loaded, String>> {
    let (tx, rx) = channel();
    std::thread::spawn(move || {
        let r = source
            .options()
            .and_then(|o| vge_io::load(&source.path, &o).map_err(|e| e.to_string()))
            .map(|l| {
                let times = l.series.map_or(1, |s| s.times);
                Loaded::new(l.volume, source.clone(), times)
            });
        let _ = tx.send(r);
    });
    rx
}

impl App {
    /// A volume finished loading (or failed: the previous one stays).
    pub(super) fn opened(&mut self, loaded: Result<Loaded, String>) {
        let l = match loaded {
            Ok(l) => l,
            Err(e) => {
                self.status = Some(Status::Error(e));
                self.refine_to = None;
                return;
            }
        };
        self.status = Some(Status::Info(match l.source.level {
            Some(k) => format!("opened {} (pyramid level {k})", l.source.path.display()),
            None => format!("opened {}", l.source.path.display()),
        }));
        self.load_path = l.source.path.display().to_string();
        // Another time point or pyramid level of the same file keeps the transfer function
        // and the crop (a level's crop scaled to its voxels).
        let other_time = VolumeSource {
            time: self.s.volume.time,
            level: self.s.volume.level,
            ..l.source.clone()
        };
        if self.s.volume != other_time {
            self.s.tf = vge_transfer::auto(&l.stats);
            self.s.render.crop = None;
        } else if self.s.volume.level != l.source.level
            && let Some((lo, hi)) = self.s.render.crop
        {
            let (from, to) = (self.vol.volume.dims(), l.volume.dims());
            let f = |a: usize| (to[a].max(2) - 1) as f64 / (from[a].max(2) - 1) as f64;
            let scale = |p: [f64; 3]| [p[0] * f(0), p[1] * f(1), p[2] * f(2)];
            self.s.render.crop = Some((scale(lo), scale(hi)));
        }
        if self.refine_to.is_some() {
            self.levels_shown.push(l.source.level.unwrap_or(0));
        }
        self.s.volume = l.source.clone();
        self.play.time = l.source.time.unwrap_or(0);
        self.vol = l;
        self.volume_id += 1;
        self.changed();
    }

    /// Progressive refinement: starts loading the next finer pyramid level while the one shown
    /// is coarser than [`App::refine_to`] (not while another load or playback runs).
    pub(super) fn refine(&mut self) {
        let Some(target) = self.refine_to else {
            return;
        };
        let shown = self.vol.source.level.unwrap_or(0);
        if shown <= target {
            self.refine_to = None;
            return;
        }
        if self.loading.is_some() || self.play.playing {
            return;
        }
        let next = shown - 1;
        let source = VolumeSource {
            level: (next > 0).then_some(next),
            ..self.vol.source.clone()
        };
        self.status = Some(Status::Info(format!(
            "pyramid level {shown} shown; loading level {next}…"
        )));
        self.loading = Some(load_async(source));
    }

    /// True while progressive refinement has finer levels to load.
    pub(super) fn refining(&self) -> bool {
        self.refine_to.is_some()
    }

    /// Starts loading time point `t` of the volume shown.
    pub(crate) fn load_time(&mut self, t: usize) {
        if self.loading.is_some() {
            return;
        }
        let source = VolumeSource {
            time: Some(t),
            ..self.vol.source.clone()
        };
        self.loading = Some(load_async(source));
    }
}

#[cfg(test)]
mod tests {
    use std::path::PathBuf;
    use std::time::Duration;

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
                time: None,
                level: None,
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
}
