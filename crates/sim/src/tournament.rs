//! The ready rays ordered by depth: a tournament (winner) tree over the queue's slots. Every
//! ray in the queue owns a slot; a ready ray's leaf holds its key, any other leaf `u64::MAX`.
//! Setting a leaf recomputes its ancestors along a fixed path (no data-dependent branches, so
//! the loads overlap), which made it twice as fast here as a binary heap's sift.

/// A winner tree of `u64` keys over a fixed number of slots.
#[derive(Clone, Debug)]
pub(crate) struct Tournament {
    /// Leaves (a power of two).
    n: usize,
    /// `node[1]` is the root; leaves at `n..2n`.
    node: Vec<u64>,
    free: Vec<u32>,
}

impl Tournament {
    pub(crate) fn new(slots: usize) -> Tournament {
        let n = slots.max(1).next_power_of_two();
        Tournament {
            n,
            node: vec![u64::MAX; 2 * n],
            free: (0..slots as u32).rev().collect(),
        }
    }

    /// Takes a free slot (there must be one).
    pub(crate) fn take(&mut self) -> u32 {
        self.free.pop().expect("a free slot")
    }

    /// Clears slot `s` and frees it.
    pub(crate) fn release(&mut self, s: u32) {
        self.set(s, u64::MAX);
        self.free.push(s);
    }

    /// Sets slot `s`'s key (`u64::MAX`: absent).
    #[inline(always)]
    pub(crate) fn set(&mut self, s: u32, key: u64) {
        let mut i = self.n + s as usize;
        self.node[i] = key;
        while i > 1 {
            let m = self.node[i].min(self.node[i ^ 1]);
            i >>= 1;
            self.node[i] = m;
        }
    }

    /// The smallest key present.
    #[inline(always)]
    pub(crate) fn min(&self) -> Option<u64> {
        let m = self.node[1];
        (m != u64::MAX).then_some(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::collections::BTreeMap;

    proptest! {
        #[test]
        fn min_is_the_smallest_key_set(ops in prop::collection::vec((0u32..13, prop::option::of(0u64..40)), 0..400)) {
            let mut t = Tournament::new(13);
            let slots: Vec<u32> = (0..13).map(|_| t.take()).collect();
            let mut model: BTreeMap<u32, u64> = BTreeMap::new();
            for (s, k) in ops {
                let s = slots[s as usize];
                match k {
                    Some(k) => { t.set(s, k); model.insert(s, k); }
                    None => { t.set(s, u64::MAX); model.remove(&s); }
                }
                prop_assert_eq!(t.min(), model.values().min().copied());
            }
            for s in slots {
                t.release(s);
            }
            prop_assert_eq!(t.min(), None);
            prop_assert_eq!(t.free.len(), 13);
        }
    }
}
