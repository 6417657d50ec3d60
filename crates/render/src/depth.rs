//! A frame's depth: per pixel, how far along its ray the opacity composited front to back
//! first reaches a threshold (the first hit of what the transfer function shows), for analysis
//! code that wants surfaces' positions, not colours.
//!
//! The walk is the frame's own (its step, jitter, crop and clip planes, and leaping, which is
//! lossless here too: it skips only what the TF leaves transparent); opacity accumulates by the
//! rectangle rule at the lattice points, so the depth is found to within one step.

use crate::classify::Classifier;
use crate::walk::Visitor;

/// The first-hit visitor: opacity over the samples front to back until it reaches `threshold`;
/// `t` is then that sample's distance along the ray (world units).
pub(crate) struct FirstHit<'a> {
    pub cls: Classifier<'a>,
    pub threshold: f32,
    pub a: f32,
    pub t: Option<f32>,
}

impl Visitor for FirstHit<'_> {
    #[inline(always)]
    fn sample(&mut self, _k: u32, t: f32, s: [f32; 4]) -> bool {
        let c = self.cls.classify(s, t);
        if c.transparent {
            return true;
        }
        self.a += (1.0 - self.a) * c.alpha;
        if self.a >= self.threshold {
            self.t = Some(t);
            return false;
        }
        true
    }
}
