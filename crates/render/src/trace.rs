//! The record of a frame's ray walks, for the VGE simulator: per ray its visits (the cell read,
//! sample or leap, the segments composited) linked in walk order, stored flat so the simulator
//! streams them (`FrameTrace`, in renderer/mod.rs, holds one with the frame it belongs to).

/// One visit of a ray: the cell whose cube (or distance value) it read, whether the cube was
/// sampled (rather than a leap), what the visit composited, and the ray parameter t (world units)
/// there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Visit {
    /// The cell.
    pub cell: [u16; 3],
    /// A sample (cube read, classified, composited) rather than a leap.
    pub sample: bool,
    /// Segments this visit composited: `Trace::segments[seg..seg + segments]`. Under adaptive
    /// sampling a sample closes the previous segment and may composite its own, and a leap or the
    /// ray's end closes the open one.
    pub segments: u8,
    /// Distance along the ray (its depth key in the VGE's ray queue).
    pub t: f32,
    /// The first of this visit's segments.
    pub seg: u32,
    /// The same ray's next visit ([`NO_VISIT`] after the last).
    pub next: u32,
}

/// No visit.
pub const NO_VISIT: u32 = u32::MAX;

/// One ray of a trace.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayRecord {
    /// Its first visit ([`NO_VISIT`] if the ray misses the volume).
    pub first: u32,
    /// Its last visit.
    pub last: u32,
    /// Its visits.
    pub visits: u32,
    /// True if the ray ended by early termination at its last visit.
    pub terminated: bool,
}

impl Default for RayRecord {
    fn default() -> Self {
        RayRecord {
            first: NO_VISIT,
            last: NO_VISIT,
            visits: 0,
            terminated: false,
        }
    }
}

/// The walks of a set of rays. The visits of a bundle are stored in the order the renderer made
/// them (the bundle's rays advance together, front to back), each linked to its ray's next one;
/// so a consumer that follows the bundle's rays by depth reads them nearly in sequence.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trace {
    /// Per ray.
    pub rays: Vec<RayRecord>,
    /// Every visit.
    pub visits: Vec<Visit>,
    /// Every segment composited, as (opacity, r, g, b): compositing a ray's segments in order
    /// with [`crate::composite_segment`] and the frame's termination threshold gives its pixel.
    pub segments: Vec<[f32; 4]>,
}

impl Trace {
    /// The visits of ray `i`, in order.
    pub fn ray_visits(&self, i: usize) -> impl Iterator<Item = &Visit> + '_ {
        let mut k = self.rays[i].first;
        std::iter::from_fn(move || {
            let v = self.visits.get(k as usize)?;
            k = v.next;
            Some(v)
        })
    }

    /// Appends `o`'s rays after this trace's.
    pub(crate) fn append(&mut self, o: Trace) {
        let (dv, ds) = (self.visits.len() as u32, self.segments.len() as u32);
        let shift = |k: u32| if k == NO_VISIT { NO_VISIT } else { k + dv };
        self.rays.extend(o.rays.into_iter().map(|r| RayRecord {
            first: shift(r.first),
            last: shift(r.last),
            ..r
        }));
        self.visits.extend(o.visits.into_iter().map(|v| Visit {
            seg: v.seg + ds,
            next: shift(v.next),
            ..v
        }));
        self.segments.extend(o.segments);
    }

    /// Records a visit of ray `i`.
    pub(crate) fn push(&mut self, i: usize, v: Visit) {
        let k = self.visits.len() as u32;
        let r = &mut self.rays[i];
        if r.last == NO_VISIT {
            r.first = k;
        } else {
            self.visits[r.last as usize].next = k;
        }
        r.last = k;
        r.visits += 1;
        self.visits.push(v);
    }
}
