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
mod tournament;

use std::collections::VecDeque;

use tournament::Tournament;

pub use config::{Config, ConfigError, MemLayout, Refill, Sort};
use memory::Memory;
use serde::Serialize;
use vge_render::{FrameTrace, Image, NO_VISIT, Trace, composite_segment, over_background};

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

/// Where a ray is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum State {
    /// Not yet in the queue.
    Waiting,
    /// In the queue (ready or in flight).
    Queued,
    /// Left the volume (its last composites may still be in the back end).
    Exited,
    /// Made opaque by compositing; `term` is the visit.
    Terminated,
}

#[derive(Clone, Copy, Debug)]
struct Ray {
    /// Index into the trace's rays (queue order).
    rec: u32,
    /// The next recorded visit to issue ([`NO_VISIT`] past the record: reads issued after a
    /// termination, squashed when the feedback arrives).
    cur: u32,
    /// The last two recorded visits issued (for continuing the ray past its record).
    last: u32,
    prev: u32,
    /// Visits issued so far (recorded or not).
    issued: u32,
    /// Recorded samples issued and not squashed.
    samples: u32,
    /// The visit (ordinal) that made the ray opaque.
    term: u32,
    state: State,
    c: [f32; 3],
    a: f32,
}

#[derive(Clone, Copy, Debug)]
enum Event {
    /// The ray's position is updated: it is ready for its next visit.
    Ready(u32),
    /// The ray's update found it outside the volume.
    Exit(u32),
    /// The back end composited a visit: ray, visit index, its ordinal along the ray.
    Composite(u32, u32, u32),
}

/// A ring of per-cycle event lists, longer than any latency.
struct Wheel {
    slots: Vec<Vec<Event>>,
    mask: u64,
    pending: usize,
}

impl Wheel {
    fn new(max_latency: u32) -> Wheel {
        let n = (max_latency as usize + 2).next_power_of_two();
        Wheel {
            slots: vec![Vec::new(); n],
            mask: n as u64 - 1,
            pending: 0,
        }
    }

    #[inline(always)]
    fn push(&mut self, at: u64, e: Event) {
        self.slots[(at & self.mask) as usize].push(e);
        self.pending += 1;
    }

    /// The first cycle after `now` with events (there must be some).
    fn next_after(&self, now: u64) -> u64 {
        (1..=self.mask + 1)
            .map(|d| now + d)
            .find(|&t| !self.slots[(t & self.mask) as usize].is_empty())
            .expect("pending events")
    }
}

/// The ready rays, by depth or in arrival order.
enum Ready {
    /// A tournament over the queue's slots; `slot[ray]` is the ray's while it is queued.
    Depth(Tournament, Vec<u32>),
    /// Rays that left the queue are skipped when they come up.
    Fifo(VecDeque<u32>),
}

/// A key whose unsigned order is the float order.
#[inline(always)]
fn depth_key(t: f32) -> u32 {
    let b = t.to_bits();
    if b >> 31 == 1 { !b } else { b | 1 << 31 }
}

impl Ready {
    /// A ray enters the queue.
    #[inline(always)]
    fn admit(&mut self, ray: u32) {
        if let Ready::Depth(tree, slot) = self {
            slot[ray as usize] = tree.take();
        }
    }

    /// A ray leaves the queue (exited or terminated), ready or not.
    #[inline(always)]
    fn leave(&mut self, ray: u32) {
        if let Ready::Depth(tree, slot) = self {
            tree.release(slot[ray as usize]);
        }
    }

    #[inline(always)]
    fn push(&mut self, t: f32, ray: u32) {
        match self {
            Ready::Depth(tree, slot) => {
                tree.set(slot[ray as usize], (depth_key(t) as u64) << 32 | ray as u64)
            }
            Ready::Fifo(q) => q.push_back(ray),
        }
    }

    #[inline(always)]
    fn pop(&mut self) -> Option<u32> {
        match self {
            Ready::Depth(tree, slot) => {
                let r = tree.min()? as u32;
                tree.set(slot[r as usize], u64::MAX);
                Some(r)
            }
            Ready::Fifo(q) => q.pop_front(),
        }
    }

    /// Puts back a ray that could not issue, at the head.
    #[inline(always)]
    fn unpop(&mut self, t: f32, ray: u32) {
        match self {
            Ready::Depth(..) => self.push(t, ray),
            Ready::Fifo(q) => q.push_front(ray),
        }
    }
}

/// The cell and depth of a ray's next read; past the record (reads issued after a termination,
/// squashed later) the ray continues its last step.
#[inline(always)]
fn next_read(t: &Trace, ray: &Ray, dims: [usize; 3]) -> ([u16; 3], f32) {
    if let Some(v) = t.visits.get(ray.cur as usize) {
        return (v.cell, v.t);
    }
    let last = t.visits[ray.last as usize];
    let prev = t.visits.get(ray.prev as usize).copied().unwrap_or(last);
    let m = (ray.issued + 1 - t.rays[ray.rec as usize].visits) as i64;
    let cell = [0, 1, 2].map(|i| {
        let c = last.cell[i] as i64 + m * (last.cell[i] as i64 - prev.cell[i] as i64);
        c.clamp(0, dims[i].saturating_sub(2) as i64) as u16
    });
    let dt = if ray.prev == NO_VISIT {
        1.0
    } else {
        last.t - prev.t
    };
    (cell, last.t + m as f32 * dt)
}

/// The rays of the trace in queue order, grouped by bundle, with their pixels.
fn bundles(trace: &FrameTrace) -> (Vec<std::ops::Range<usize>>, Vec<usize>) {
    let (w, h) = (trace.frame.image.width, trace.frame.image.height);
    let t = trace.bundle;
    let (tx, ty) = (w.div_ceil(t), h.div_ceil(t));
    let mut ranges = Vec::with_capacity(tx * ty);
    let mut pixel = Vec::with_capacity(w * h);
    for i in 0..tx * ty {
        let (x0, y0) = ((i % tx) * t, (i / tx) * t);
        let start = pixel.len();
        for y in y0..(y0 + t).min(h) {
            for x in x0..(x0 + t).min(w) {
                pixel.push(y * w + x);
            }
        }
        ranges.push(start..pixel.len());
    }
    (ranges, pixel)
}

/// Simulates one frame of `trace` (a [`vge_render::Renderer::trace`] record) on the pipeline
/// `cfg` describes. `cfg` must be valid ([`Config::validate`]).
pub fn simulate(trace: &FrameTrace, cfg: &Config) -> Report {
    let (ranges, pixel) = bundles(trace);
    let tr = &trace.trace;
    assert_eq!(pixel.len(), tr.rays.len(), "trace and image disagree");
    let dims = trace.dims;
    let backend = cfg.interpolate + cfg.gradient + cfg.classify + cfg.shade + cfg.composite;
    let mut wheel = Wheel::new(cfg.address + cfg.mem_miss + backend.max(cfg.update));
    let mut mem = Memory::new(cfg, dims);
    // The rays that enter the volume, bundle by bundle.
    let mut rays: Vec<Ray> = Vec::new();
    let mut bundle_end = Vec::with_capacity(ranges.len());
    for r in &ranges {
        for i in r.clone() {
            if tr.rays[i].first != NO_VISIT {
                rays.push(Ray {
                    rec: i as u32,
                    cur: tr.rays[i].first,
                    last: NO_VISIT,
                    prev: NO_VISIT,
                    issued: 0,
                    samples: 0,
                    term: u32::MAX,
                    state: State::Waiting,
                    c: [0.0; 3],
                    a: 0.0,
                });
            }
        }
        bundle_end.push(rays.len());
    }
    // Bundles whose rays all miss the volume take no cycles.
    bundle_end.dedup();
    bundle_end.retain(|&e| e > 0);
    let per_group = (cfg.queue / (cfg.bundle * cfg.bundle)).max(1);
    let mut ready = match cfg.sort {
        Sort::Depth => Ready::Depth(Tournament::new(cfg.queue), vec![0; rays.len()]),
        Sort::Fifo => Ready::Fifo(VecDeque::with_capacity(cfg.queue + 1)),
    };
    let ert = trace.ert;

    let mut now: u64 = 0;
    let mut admitted = 0usize; // rays[..admitted] have entered the queue
    let mut group_end = 0usize; // strict: rays[..group_end] may enter
    let mut next_bundle = 0usize;
    let mut queued = 0usize;
    let mut finished = 0usize; // rays exited or terminated
    let mut issued = 0u64;
    let mut mismatches = 0u64;
    let mut terminated = 0u64;
    let mut stalls = Stalls::default();
    let mut occupancy = vec![0u64; cfg.queue + 1];
    let mut last_event = 0u64;
    let mut events = Vec::new();
    let mut held: Vec<(f32, u32)> = Vec::with_capacity(cfg.lookahead);
    loop {
        // 1. Retire what completes now.
        std::mem::swap(&mut events, &mut wheel.slots[(now & wheel.mask) as usize]);
        wheel.pending -= events.len();
        if !events.is_empty() {
            last_event = now;
        }
        for e in events.drain(..) {
            match e {
                Event::Ready(r) => {
                    let ray = &rays[r as usize];
                    if ray.state == State::Queued {
                        ready.push(next_read(tr, ray, dims).1, r);
                    }
                }
                Event::Exit(r) => {
                    let ray = &mut rays[r as usize];
                    if ray.state == State::Queued {
                        ray.state = State::Exited;
                        ready.leave(r);
                        queued -= 1;
                        finished += 1;
                    }
                }
                Event::Composite(r, k, ord) => {
                    let ray = &mut rays[r as usize];
                    if ray.state == State::Terminated {
                        continue; // squashed
                    }
                    let v = tr.visits[k as usize];
                    let mut opaque = false;
                    for s in &tr.segments[v.seg as usize..][..v.segments as usize] {
                        if !composite_segment(&mut ray.c, &mut ray.a, ert, s[0], [s[1], s[2], s[3]])
                        {
                            opaque = true;
                            break;
                        }
                    }
                    let rec = tr.rays[ray.rec as usize];
                    if !opaque && v.next == NO_VISIT && rec.terminated {
                        mismatches += 1;
                        opaque = true;
                    }
                    if opaque {
                        if ray.state == State::Queued {
                            ready.leave(r);
                            queued -= 1;
                            finished += 1;
                            terminated += 1;
                        }
                        ray.state = State::Terminated;
                        ray.term = ord;
                        // The recorded samples issued after this one are squashed.
                        let after = ray.issued.min(rec.visits) - ord - 1;
                        let mut k = v.next;
                        for _ in 0..after {
                            let w = tr.visits[k as usize];
                            ray.samples -= w.sample as u32;
                            k = w.next;
                        }
                    }
                }
            }
        }
        if finished == rays.len() && wheel.pending == 0 {
            break;
        }

        // 2. Let rays in.
        match cfg.refill {
            Refill::Strict => {
                if queued == 0 && admitted == group_end && next_bundle < bundle_end.len() {
                    next_bundle = (next_bundle + per_group).min(bundle_end.len());
                    group_end = bundle_end[next_bundle - 1];
                }
            }
            Refill::Watermark => {
                if queued < cfg.watermark {
                    group_end = rays.len();
                }
            }
        }
        while queued < cfg.queue && admitted < group_end {
            let ray = &mut rays[admitted];
            ray.state = State::Queued;
            ready.admit(admitted as u32);
            ready.push(tr.visits[ray.cur as usize].t, admitted as u32);
            queued += 1;
            admitted += 1;
        }
        occupancy[queued] += 1;

        // 3. Issue: the ready ray nearest the viewer, if its banks accept the read; with a
        // lookahead, the next ready rays in order when they do not.
        let mut blocked: Option<u64> = None;
        let mut did_issue = false;
        while let Some(r) = ready.pop() {
            let ray = rays[r as usize];
            if ray.state != State::Queued {
                continue; // terminated while it waited
            }
            let (cell, t) = next_read(tr, &ray, dims);
            let m = match mem.read(now, cell) {
                Ok(m) => m,
                Err(free) => {
                    held.push((t, r));
                    blocked = Some(blocked.map_or(free, |b| b.min(free)));
                    if held.len() == cfg.lookahead {
                        break;
                    }
                    continue;
                }
            };
            issued += 1;
            did_issue = true;
            let back = now + (cfg.address + m) as u64;
            let upd = back + cfg.update as u64;
            let rec = tr.rays[ray.rec as usize];
            let ray = &mut rays[r as usize];
            if let Some(v) = tr.visits.get(ray.cur as usize) {
                if v.segments > 0 || (v.next == NO_VISIT && rec.terminated) {
                    wheel.push(
                        back + backend as u64,
                        Event::Composite(r, ray.cur, ray.issued),
                    );
                }
                ray.samples += v.sample as u32;
                (ray.prev, ray.last) = (ray.last, ray.cur);
                ray.cur = v.next;
                if v.next == NO_VISIT && !rec.terminated {
                    wheel.push(upd, Event::Exit(r));
                } else {
                    wheel.push(upd, Event::Ready(r));
                }
            } else {
                wheel.push(upd, Event::Ready(r));
            }
            ray.issued += 1;
            break;
        }
        // The rays that could not issue go back, in their order.
        for &(t, r) in held.iter().rev() {
            ready.unpop(t, r);
        }
        held.clear();
        if did_issue {
            now += 1;
        } else if let Some(free) = blocked {
            // The rays in reach wait for their banks; only an event can bring another ray.
            let next = if wheel.pending > 0 {
                wheel.next_after(now).min(free)
            } else {
                free
            };
            stalls.bank += next - now;
            occupancy[queued] += next - now - 1;
            now = next;
        } else {
            // No ray is ready and nothing changes before the next event: skip to it.
            let cause = if admitted == rays.len() {
                &mut stalls.drain
            } else if queued < cfg.queue {
                &mut stalls.refill
            } else {
                &mut stalls.latency
            };
            let next = wheel.next_after(now);
            let idle = next - now;
            *cause += idle;
            occupancy[queued] += idle - 1;
            now = next;
        }
    }
    let _ = last_event;
    finish(
        trace, cfg, &rays, &pixel, &mem, now, issued, stalls, occupancy, mismatches, terminated,
    )
}

/// The report of a finished frame.
#[allow(clippy::too_many_arguments)]
fn finish(
    trace: &FrameTrace,
    cfg: &Config,
    rays: &[Ray],
    pixel: &[usize],
    mem: &Memory,
    cycles: u64,
    issued: u64,
    stalls: Stalls,
    occupancy: Vec<u64>,
    mismatches: u64,
    terminated: u64,
) -> Report {
    let img = &trace.frame.image;
    let tr = &trace.trace;
    let mut image = Image::new(img.width, img.height, trace.background);
    let (mut visits, mut samples) = (0u64, 0u64);
    for ray in rays {
        let rec = tr.rays[ray.rec as usize];
        visits += if ray.state == State::Terminated {
            ray.term as u64 + 1
        } else {
            rec.visits as u64
        };
        samples += ray.samples as u64;
        image.rgb[pixel[ray.rec as usize]] = over_background(ray.c, ray.a, trace.background);
    }
    let voxels = trace.frame.stats.voxels;
    let clock = cfg.clock_mhz * 1e6;
    let reads = mem.hits + mem.misses;
    let total: u64 = occupancy.iter().sum();
    let mean_occupancy = if total == 0 {
        0.0
    } else {
        occupancy
            .iter()
            .enumerate()
            .map(|(n, c)| n as f64 * *c as f64)
            .sum::<f64>()
            / total as f64
    };
    Report {
        cycles,
        issued,
        efficiency: if cycles == 0 {
            1.0
        } else {
            issued as f64 / cycles as f64
        },
        fps: if cycles == 0 {
            f64::INFINITY
        } else {
            clock / cycles as f64
        },
        frame_ms: cycles as f64 / clock * 1e3,
        visits,
        samples,
        leaps: visits - samples,
        squashed: issued - visits,
        voxels,
        samples_per_voxel: samples as f64 / voxels.max(1) as f64,
        page_hit_rate: if reads == 0 {
            1.0
        } else {
            mem.hits as f64 / reads as f64
        },
        occupancy,
        mean_occupancy,
        stalls,
        rays: rays.len() as u64,
        terminated,
        mismatches,
        samples_at_138hz: (clock / 138.0) as u64,
        image,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vge_render::{Counts, Frame, RayRecord, Stats, Visit};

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
                },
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
