//! A cycle-level model of the VGE ray-casting pipeline (Xia et al. 2002; ALGORITHMS.md §4),
//! driven by the renderer's own ray walk.
//!
//! Every ray is a thread in the ray queue. Each cycle the address stage pops the ready ray
//! nearest the viewer, reads its 2x2x2 cube and distance / step code from 8 parity-interleaved
//! memories, and the ray becomes ready again `address + memory + update` cycles later, unless it
//! left the volume. A sample flows on through the back end (interpolation, gradient,
//! classification, shading, compositing); when compositing makes the ray opaque, the address
//! stage learns it `address + memory + back end` cycles after the sample was issued and squashes
//! what the ray issued meanwhile. Rays enter the queue in 8x8 bundles.
//!
//! What the rays read, where they leap, where they sample and what they composite is
//! [`vge_render::Renderer::trace`]'s record of the renderer's walk, so the simulator composites
//! the renderer's image. Only what a ray issues after its termination (until the feedback
//! arrives) is not in the record: those squashed reads continue the ray's last step.
#![forbid(unsafe_code)]

pub mod config;
mod memory;
mod pipeline;
mod tournament;

pub use config::{Config, ConfigError, Refill, RowLayout, Sort};
use pipeline::Pipeline;
use serde::Serialize;
use vge_render::{FrameTrace, Image};

/// Why a cycle issued nothing.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Stalls {
    /// A ray was ready but a bank it needs was opening a row.
    pub bank: u64,
    /// Every ray in the queue was in flight (memory or update) and the queue was full, or no
    /// waiting ray could enter it yet: the loop latency was not hidden.
    pub latency: u64,
    /// The queue had free slots, rays were waiting to enter, but the refill policy held them
    /// back (a strict bundle's tail).
    pub refill: u64,
    /// Every ray had entered the queue: the frame's last rays and the back end draining.
    pub drain: u64,
}

/// What one simulated frame did.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// Cycles from the first issue to the last composite.
    pub cycles: u64,
    /// Cycles in which a new cube read entered the pipeline (useful, squashed and leaps).
    pub issued: u64,
    /// `issued / cycles`: the paper's pipeline efficiency.
    pub efficiency: f64,
    /// Frames per second at the clock.
    pub fps: f64,
    /// The frame's time at the clock, ms.
    pub frame_ms: f64,
    /// Useful visits (samples and leaps) up to each ray's end: the renderer's visits.
    pub visits: u64,
    /// Useful samples: the renderer's samples.
    pub samples: u64,
    /// Useful leaps (distance reads that skipped empty space).
    pub leaps: u64,
    /// Reads issued after a ray's termination and squashed when the feedback arrived.
    pub squashed: u64,
    /// Voxels in the volume.
    pub voxels: u64,
    /// `samples / voxels`.
    pub samples_per_voxel: f64,
    /// Voxel reads that found their memory row open / all voxel reads.
    pub page_hit_rate: f64,
    /// Rays in the queue: `occupancy[n]` cycles with n rays.
    pub occupancy: Vec<u64>,
    /// Mean rays in the queue.
    pub mean_occupancy: f64,
    /// Why cycles issued nothing.
    pub stalls: Stalls,
    /// Rays that entered the volume.
    pub rays: u64,
    /// Rays that ended by early termination.
    pub terminated: u64,
    /// Rays the record says terminated but whose segments did not make them opaque here
    /// (should be 0: it means the simulator's compositing disagrees with the renderer's).
    pub mismatches: u64,
    /// Samples per frame that the paper's 138 Hz allows at one sample per clock.
    pub samples_at_138hz: u64,
    /// The composited image.
    #[serde(skip)]
    pub image: Image,
}

/// Simulates one frame of `trace` (a [`vge_render::Renderer::trace`] record) on the pipeline
/// `cfg` describes. `cfg` must be valid ([`Config::validate`]).
pub fn simulate(trace: &FrameTrace, cfg: &Config) -> Report {
    let mut pipe = Pipeline::new(trace, cfg);
    let mut now: u64 = 0;
    loop {
        // 1. Retire what completes now.
        pipe.retire(now);
        if pipe.done() {
            break;
        }
        // 2. Let rays in.
        pipe.refill();
        // 3. Issue: the ready ray nearest the viewer, if its banks accept the read; with a
        // lookahead, the next ready rays in order when they do not.
        let issue = pipe.issue(now);
        // 4. Advance time: to the next cycle, or past a stall to the next cycle that can change
        // something.
        now = pipe.advance(now, issue);
    }
    pipe.report(now)
}

#[cfg(test)]
mod tests {
    use super::*;
    use vge_render::{
        Counts, Frame, NO_VISIT, RayRecord, Stats, Trace, Visit, composite_segment, over_background,
    };

    /// A trace of rays given as (cells, segment opacities, terminated), each visit a sample.
    fn build(n: usize, rays: impl Fn(usize) -> (Vec<[u16; 3]>, Vec<f32>, bool)) -> FrameTrace {
        let mut t = Trace::default();
        for i in 0..n {
            let (cells, alphas, terminated) = rays(i);
            let first = t.visits.len() as u32;
            for (j, c) in cells.iter().enumerate() {
                let k = t.visits.len() as u32;
                t.visits.push(Visit {
                    cell: *c,
                    sample: true,
                    segments: 1,
                    t: j as f32,
                    seg: t.segments.len() as u32,
                    next: if j + 1 < cells.len() { k + 1 } else { NO_VISIT },
                });
                t.segments.push([alphas[j], 1.0, 0.5, 0.25]);
            }
            t.rays.push(RayRecord {
                first,
                last: t.visits.len() as u32 - 1,
                visits: cells.len() as u32,
                terminated,
            });
        }
        FrameTrace {
            frame: Frame {
                image: Image::new(n, 1, [0.0; 3]),
                stats: Stats {
                    ms: 0.0,
                    rays: n as u64,
                    rays_hit: n as u64,
                    counts: Counts::default(),
                    voxels: 1000,
                    packets: Default::default(),
                },
                window: None,
            },
            trace: t,
            bundle: 8,
            ert: 0.98,
            background: [0.0; 3],
            dims: [10, 10, 256],
        }
    }

    /// `n` rays (an n x 1 image) each sampling `k` times at the same cell, so that every read
    /// after the first hits its open row.
    fn synthetic(n: usize, k: usize, terminate: bool) -> FrameTrace {
        build(n, |_| {
            let alphas = (0..k)
                .map(|j| if terminate && j + 1 == k { 1.0 } else { 0.001 })
                .collect();
            (vec![[2, 2, 2]; k], alphas, terminate)
        })
    }

    /// Every read hits (a miss costs as much as a hit and opens no bank late).
    fn flat(queue: usize) -> Config {
        Config {
            queue,
            mem_miss: Config::default().mem_hit,
            refill: Refill::Watermark,
            watermark: queue,
            ..Config::default()
        }
    }

    #[test]
    fn one_ray_issues_once_per_loop_latency() {
        let c = flat(1);
        let (l, k) = (c.loop_latency() as u64, 500u64);
        let r = simulate(&synthetic(1, k as usize, false), &c);
        // Issues at 0, L, ..., (k-1)L; the last sample composites A + M + back end later.
        let last = (k - 1) * l + c.feedback_latency(c.mem_hit) as u64;
        assert_eq!(r.cycles, last);
        assert_eq!(r.issued, k);
        assert_eq!(r.stalls.bank, 0);
        assert_eq!(
            r.stalls.latency + r.stalls.refill + r.stalls.drain,
            last - k
        );
        assert_eq!((r.samples, r.squashed, r.terminated), (k, 0, 0));
    }

    #[test]
    fn efficiency_is_min_of_one_and_rays_over_latency() {
        let k = 4000;
        for q in [1usize, 2, 3, 5, 7, 8, 12, 32] {
            let c = flat(q);
            let l = c.loop_latency() as f64;
            let r = simulate(&synthetic(q, k, false), &c);
            let want = (q as f64 / l).min(1.0);
            // Steady state: the first and last loop do not count.
            let steady = r.issued as f64 / (r.cycles - c.feedback_latency(c.mem_hit) as u64) as f64;
            assert!(
                (steady - want).abs() < 0.002,
                "queue {q}: {steady} vs {want}"
            );
        }
    }

    #[test]
    fn termination_squashes_what_was_issued_during_the_feedback() {
        let c = flat(1);
        let k = 20;
        let r = simulate(&synthetic(1, k, true), &c);
        assert_eq!((r.terminated, r.mismatches), (1, 0));
        assert_eq!(r.samples, k as u64);
        // Feedback arrives fb cycles after the last issue; the ray re-issues every L cycles.
        let (l, fb) = (c.loop_latency(), c.feedback_latency(c.mem_hit));
        assert_eq!(r.squashed, ((fb - 1) / l) as u64);
        assert_eq!(r.image.rgb[0], {
            let (mut col, mut a) = ([0.0f32; 3], 0.0f32);
            for s in &synthetic(1, k, true).trace.segments {
                if !composite_segment(&mut col, &mut a, 0.98, s[0], [s[1], s[2], s[3]]) {
                    break;
                }
            }
            over_background(col, a, [0.0; 3])
        });
    }

    #[test]
    fn a_record_that_disagrees_with_its_segments_is_counted() {
        let mut t = synthetic(1, 5, true);
        t.trace.segments[4][0] = 0.0;
        let r = simulate(&t, &flat(1));
        assert_eq!(r.mismatches, 1);
    }

    #[test]
    fn bank_conflicts_stall_and_are_counted() {
        // Eight rays reading different bricks in the same bank: every read misses.
        let t = build(8, |i| {
            (
                vec![[0, 0, (i * 16 * 4) as u16 % 200]; 50],
                vec![0.001; 50],
                false,
            )
        });
        let c = Config {
            queue: 8,
            ..Config::default()
        };
        let r = simulate(&t, &c);
        assert!(
            r.stalls.bank > 0 && r.page_hit_rate < 0.5,
            "{:?} {}",
            r.stalls,
            r.page_hit_rate
        );
        // The last four rays use another bank than the first four: looking past a blocked head
        // ray hides some of the row openings, and changes nothing the rays composite.
        let la = simulate(
            &t,
            &Config {
                lookahead: 8,
                ..c.clone()
            },
        );
        assert!(la.cycles < r.cycles, "{} vs {}", la.cycles, r.cycles);
        assert_eq!(
            (la.samples, la.image.rgb.clone()),
            (r.samples, r.image.rgb.clone())
        );
        assert!(Config { lookahead: 0, ..c }.validate().is_err());
    }
}
