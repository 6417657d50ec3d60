//! A time series' playback: which time point is shown, whether it plays, and when the next
//! point is due. The next point is asked for only once the frame of the point shown is on
//! screen at rest (napari #2559: a player that runs ahead of its frames shows nothing), and
//! no sooner than [`Playback::interval`] after the last step.

use std::time::{Duration, Instant};

/// The time axis' state in the window.
#[derive(Clone, Debug)]
pub struct Playback {
    /// The time point shown (or being loaded).
    pub time: usize,
    /// Playing: stepping on by itself.
    pub playing: bool,
    /// The shortest time between two points while playing.
    pub interval: Duration,
    last_step: Option<Instant>,
}

impl Playback {
    /// Paused at `time`, a point every 200 ms at most when played.
    pub fn new(time: usize) -> Playback {
        Playback {
            time,
            playing: false,
            interval: Duration::from_millis(200),
            last_step: None,
        }
    }

    /// Play or pause.
    pub fn toggle(&mut self) {
        self.playing = !self.playing;
        self.last_step = None;
    }

    /// The time point to load now, if any: when playing a series of `times` points, the frame of
    /// the point shown is on screen (`shown`), and the interval has passed since the last step;
    /// after the last point, the first.
    pub fn next(&mut self, times: usize, shown: bool, now: Instant) -> Option<usize> {
        if !self.playing || times < 2 || !shown {
            return None;
        }
        if self
            .last_step
            .is_some_and(|t| now.duration_since(t) < self.interval)
        {
            return None;
        }
        self.last_step = Some(now);
        self.time = (self.time + 1) % times;
        Some(self.time)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn playing_waits_for_the_frame_and_the_interval_then_wraps() {
        let t0 = Instant::now();
        let mut p = Playback::new(0);
        assert_eq!(p.next(3, true, t0), None, "paused");
        p.toggle();
        assert_eq!(p.next(1, true, t0), None, "one point does not play");
        assert_eq!(
            p.next(3, false, t0),
            None,
            "the frame of point 0 is not shown yet"
        );
        assert_eq!(p.next(3, true, t0), Some(1));
        // Shown at once, but the interval has not passed.
        assert_eq!(p.next(3, true, t0 + Duration::from_millis(50)), None);
        // The interval passed, but point 1's frame is still loading: wait, however long.
        assert_eq!(p.next(3, false, t0 + Duration::from_secs(5)), None);
        assert_eq!(p.next(3, true, t0 + Duration::from_secs(5)), Some(2));
        assert_eq!(
            p.next(3, true, t0 + Duration::from_secs(6)),
            Some(0),
            "wraps"
        );
        p.toggle();
        assert_eq!(
            p.next(3, true, t0 + Duration::from_secs(7)),
            None,
            "paused again"
        );
        assert_eq!(p.time, 0);
    }
}
