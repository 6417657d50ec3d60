//! The pipeline's state machine: the rays, the ready queue, the event wheel, the memory and the
//! counters of one frame, and the four steps [`crate::simulate`] runs each cycle: retire what
//! completes, let rays in, issue, advance time.

use std::collections::VecDeque;
use std::ops::Range;

use vge_render::{FrameTrace, Image, NO_VISIT, Trace, composite_segment, over_background};

use crate::config::{Config, Refill, Sort};
use crate::memory::Memory;
use crate::tournament::Tournament;
use crate::{Report, Stalls};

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
fn bundles(trace: &FrameTrace) -> (Vec<Range<usize>>, Vec<usize>) {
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

/// The rays that enter the volume, bundle by bundle, and where each bundle's rays end among
/// them (bundles whose rays all miss the volume left out: they take no cycles).
fn entering_rays(tr: &Trace, ranges: &[Range<usize>]) -> (Vec<Ray>, Vec<usize>) {
    let mut rays: Vec<Ray> = Vec::new();
    let mut bundle_end = Vec::with_capacity(ranges.len());
    for r in ranges {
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
    bundle_end.dedup();
    bundle_end.retain(|&e| e > 0);
    (rays, bundle_end)
}

/// What the issue stage did in a cycle.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Issue {
    /// A cube read entered the pipeline.
    Read,
    /// The rays in reach wait for their banks; the first bank accepts a read at this cycle.
    Blocked(u64),
    /// No ray was ready.
    Idle,
}

/// One frame's pipeline between cycles.
pub(crate) struct Pipeline<'a> {
    trace: &'a FrameTrace,
    tr: &'a Trace,
    cfg: &'a Config,
    dims: [usize; 3],
    /// The back end's latency (interpolation to compositing).
    backend: u32,
    /// The pixel of each of the trace's rays (queue order).
    pixel: Vec<usize>,
    /// The rays that enter the volume, bundle by bundle.
    rays: Vec<Ray>,
    /// `rays[..bundle_end[i]]`: the rays of the bundles up to the `i`th that enters the volume.
    bundle_end: Vec<usize>,
    /// Bundles a strict refill lets in at once.
    per_group: usize,
    ready: Ready,
    wheel: Wheel,
    mem: Memory,
    /// `rays[..admitted]` have entered the queue.
    admitted: usize,
    /// Strict refill: `rays[..group_end]` may enter.
    group_end: usize,
    next_bundle: usize,
    /// Rays in the queue.
    queued: usize,
    /// Rays exited or terminated.
    finished: usize,
    issued: u64,
    mismatches: u64,
    terminated: u64,
    stalls: Stalls,
    /// `occupancy[n]`: cycles with n rays in the queue.
    occupancy: Vec<u64>,
    /// The events being retired (the buffer trades places with the wheel's slot each cycle).
    events: Vec<Event>,
    /// The rays the issue stage looked past (depth, ray), in their order.
    held: Vec<(f32, u32)>,
}

impl<'a> Pipeline<'a> {
    /// An empty pipeline before the frame's first cycle: every ray waits to enter.
    pub(crate) fn new(trace: &'a FrameTrace, cfg: &'a Config) -> Pipeline<'a> {
        let (ranges, pixel) = bundles(trace);
        let tr = &trace.trace;
        assert_eq!(pixel.len(), tr.rays.len(), "trace and image disagree");
        let dims = trace.dims;
        let backend = cfg.interpolate + cfg.gradient + cfg.classify + cfg.shade + cfg.composite;
        let wheel = Wheel::new(cfg.address + cfg.mem_miss + backend.max(cfg.update));
        let mem = Memory::new(cfg, dims);
        let (rays, bundle_end) = entering_rays(tr, &ranges);
        let per_group = (cfg.queue / (cfg.bundle * cfg.bundle)).max(1);
        let ready = match cfg.sort {
            Sort::Depth => Ready::Depth(Tournament::new(cfg.queue), vec![0; rays.len()]),
            Sort::Fifo => Ready::Fifo(VecDeque::with_capacity(cfg.queue + 1)),
        };
        Pipeline {
            trace,
            tr,
            cfg,
            dims,
            backend,
            pixel,
            rays,
            bundle_end,
            per_group,
            ready,
            wheel,
            mem,
            admitted: 0,
            group_end: 0,
            next_bundle: 0,
            queued: 0,
            finished: 0,
            issued: 0,
            mismatches: 0,
            terminated: 0,
            stalls: Stalls::default(),
            occupancy: vec![0; cfg.queue + 1],
            events: Vec::new(),
            held: Vec::with_capacity(cfg.lookahead),
        }
    }

    /// Every ray has exited or terminated and nothing is left in flight: the frame is done.
    #[inline(always)]
    pub(crate) fn done(&self) -> bool {
        self.finished == self.rays.len() && self.wheel.pending == 0
    }

    /// A queued ray leaves the queue (exited or terminated).
    #[inline(always)]
    fn leave(&mut self, r: u32) {
        self.ready.leave(r);
        self.queued -= 1;
        self.finished += 1;
    }

    /// Step 1, retire what completes at `now`: updated rays become ready (or leave the volume),
    /// the back end composites.
    #[inline(always)]
    pub(crate) fn retire(&mut self, now: u64) {
        let slot = &mut self.wheel.slots[(now & self.wheel.mask) as usize];
        let mut events = std::mem::replace(slot, std::mem::take(&mut self.events));
        self.wheel.pending -= events.len();
        for e in events.drain(..) {
            match e {
                Event::Ready(r) => {
                    let ray = &self.rays[r as usize];
                    if ray.state == State::Queued {
                        self.ready.push(next_read(self.tr, ray, self.dims).1, r);
                    }
                }
                Event::Exit(r) => {
                    let ray = &mut self.rays[r as usize];
                    if ray.state == State::Queued {
                        ray.state = State::Exited;
                        self.leave(r);
                    }
                }
                Event::Composite(r, k, ord) => self.composite(r, k, ord),
            }
        }
        self.events = events;
    }

    /// The back end composites visit `k`, the `ord`th of ray `r` (unless the ray terminated
    /// before: then the visit is squashed). When that makes the ray opaque, it terminates and
    /// the recorded samples it issued since are squashed.
    #[inline(always)]
    fn composite(&mut self, r: u32, k: u32, ord: u32) {
        let tr = self.tr;
        let ray = &mut self.rays[r as usize];
        if ray.state == State::Terminated {
            return; // squashed
        }
        let v = tr.visits[k as usize];
        let mut opaque = false;
        for s in &tr.segments[v.seg as usize..][..v.segments as usize] {
            if !composite_segment(
                &mut ray.c,
                &mut ray.a,
                self.trace.ert,
                s[0],
                [s[1], s[2], s[3]],
            ) {
                opaque = true;
                break;
            }
        }
        let rec = tr.rays[ray.rec as usize];
        if !opaque && v.next == NO_VISIT && rec.terminated {
            self.mismatches += 1;
            opaque = true;
        }
        if !opaque {
            return;
        }
        if ray.state == State::Queued {
            self.leave(r);
            self.terminated += 1;
        }
        let ray = &mut self.rays[r as usize];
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

    /// Step 2, let rays in, as the refill policy allows, and count the cycle's occupancy.
    #[inline(always)]
    pub(crate) fn refill(&mut self) {
        match self.cfg.refill {
            Refill::Strict => {
                if self.queued == 0
                    && self.admitted == self.group_end
                    && self.next_bundle < self.bundle_end.len()
                {
                    self.next_bundle =
                        (self.next_bundle + self.per_group).min(self.bundle_end.len());
                    self.group_end = self.bundle_end[self.next_bundle - 1];
                }
            }
            Refill::Watermark => {
                if self.queued < self.cfg.watermark {
                    self.group_end = self.rays.len();
                }
            }
        }
        while self.queued < self.cfg.queue && self.admitted < self.group_end {
            let r = self.admitted as u32;
            let ray = &mut self.rays[self.admitted];
            ray.state = State::Queued;
            self.ready.admit(r);
            self.ready.push(self.tr.visits[ray.cur as usize].t, r);
            self.queued += 1;
            self.admitted += 1;
        }
        self.occupancy[self.queued] += 1;
    }

    /// Step 3, issue at `now`: the ready ray nearest the viewer, if its banks accept the read;
    /// with a lookahead, the next ready rays in order when they do not.
    #[inline(always)]
    pub(crate) fn issue(&mut self, now: u64) -> Issue {
        let mut blocked: Option<u64> = None;
        let mut did_issue = false;
        while let Some(r) = self.ready.pop() {
            let ray = self.rays[r as usize];
            if ray.state != State::Queued {
                continue; // terminated while it waited
            }
            let (cell, t) = next_read(self.tr, &ray, self.dims);
            let m = match self.mem.read(now, cell) {
                Ok(m) => m,
                Err(free) => {
                    self.held.push((t, r));
                    blocked = Some(blocked.map_or(free, |b| b.min(free)));
                    if self.held.len() == self.cfg.lookahead {
                        break;
                    }
                    continue;
                }
            };
            self.send(now, r, m);
            did_issue = true;
            break;
        }
        // The rays that could not issue go back, in their order.
        for &(t, r) in self.held.iter().rev() {
            self.ready.unpop(t, r);
        }
        self.held.clear();
        match (did_issue, blocked) {
            (true, _) => Issue::Read,
            (false, Some(free)) => Issue::Blocked(free),
            (false, None) => Issue::Idle,
        }
    }

    /// Ray `r`'s read, issued at `now`, enters the pipeline (its memory access takes `m`
    /// cycles): the back end will composite what it samples, the update stage will make the ray
    /// ready again or find it outside the volume.
    #[inline(always)]
    fn send(&mut self, now: u64, r: u32, m: u32) {
        self.issued += 1;
        let back = now + (self.cfg.address + m) as u64;
        let upd = back + self.cfg.update as u64;
        let ray = &mut self.rays[r as usize];
        let rec = self.tr.rays[ray.rec as usize];
        if let Some(v) = self.tr.visits.get(ray.cur as usize) {
            if v.segments > 0 || (v.next == NO_VISIT && rec.terminated) {
                self.wheel.push(
                    back + self.backend as u64,
                    Event::Composite(r, ray.cur, ray.issued),
                );
            }
            ray.samples += v.sample as u32;
            (ray.prev, ray.last) = (ray.last, ray.cur);
            ray.cur = v.next;
            if v.next == NO_VISIT && !rec.terminated {
                self.wheel.push(upd, Event::Exit(r));
            } else {
                self.wheel.push(upd, Event::Ready(r));
            }
        } else {
            self.wheel.push(upd, Event::Ready(r));
        }
        ray.issued += 1;
    }

    /// Step 4, advance time from `now`: to the next cycle after an issue; otherwise to the first
    /// cycle that can change something, charging the idle cycles to their stall and the queue's
    /// occupancy. Returns the new cycle.
    #[inline(always)]
    pub(crate) fn advance(&mut self, now: u64, issue: Issue) -> u64 {
        let next = match issue {
            Issue::Read => return now + 1,
            Issue::Blocked(free) => {
                // The rays in reach wait for their banks; only an event can bring another ray.
                let next = if self.wheel.pending > 0 {
                    self.wheel.next_after(now).min(free)
                } else {
                    free
                };
                self.stalls.bank += next - now;
                next
            }
            Issue::Idle => {
                // No ray is ready and nothing changes before the next event: skip to it.
                let cause = if self.admitted == self.rays.len() {
                    &mut self.stalls.drain
                } else if self.queued < self.cfg.queue {
                    &mut self.stalls.refill
                } else {
                    &mut self.stalls.latency
                };
                let next = self.wheel.next_after(now);
                *cause += next - now;
                next
            }
        };
        self.occupancy[self.queued] += next - now - 1;
        next
    }

    /// The report of the finished frame, `cycles` long.
    pub(crate) fn report(self, cycles: u64) -> Report {
        let trace = self.trace;
        let img = &trace.frame.image;
        let tr = self.tr;
        let mut image = Image::new(img.width, img.height, trace.background);
        let (mut visits, mut samples) = (0u64, 0u64);
        for ray in &self.rays {
            let rec = tr.rays[ray.rec as usize];
            visits += if ray.state == State::Terminated {
                ray.term as u64 + 1
            } else {
                rec.visits as u64
            };
            samples += ray.samples as u64;
            image.rgb[self.pixel[ray.rec as usize]] =
                over_background(ray.c, ray.a, trace.background);
        }
        let voxels = trace.frame.stats.voxels;
        let clock = self.cfg.clock_mhz * 1e6;
        let mem = &self.mem;
        let reads = mem.hits + mem.misses;
        let occupancy = self.occupancy;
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
        let issued = self.issued;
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
            stalls: self.stalls,
            rays: self.rays.len() as u64,
            terminated: self.terminated,
            mismatches: self.mismatches,
            samples_at_138hz: (clock / 138.0) as u64,
            image,
        }
    }
}
