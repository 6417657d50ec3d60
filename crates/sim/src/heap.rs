//! A binary min-heap of `u64` keys whose sift-down picks the child without a branch: the ray
//! queue pops and pushes once per issued read, and the standard heap's unpredictable
//! comparisons were a third of the simulator's time.

/// A min-heap of `u64`.
#[derive(Clone, Debug, Default)]
pub(crate) struct MinHeap {
    data: Vec<u64>,
}

impl MinHeap {
    pub(crate) fn with_capacity(n: usize) -> MinHeap {
        MinHeap {
            data: Vec::with_capacity(n),
        }
    }

    #[inline(always)]
    pub(crate) fn push(&mut self, key: u64) {
        self.data.push(key);
        let d = &mut self.data[..];
        let mut pos = d.len() - 1;
        while pos > 0 {
            let parent = (pos - 1) / 2;
            if d[parent] <= key {
                break;
            }
            d[pos] = d[parent];
            pos = parent;
        }
        d[pos] = key;
    }

    #[inline(always)]
    pub(crate) fn pop(&mut self) -> Option<u64> {
        let last = self.data.pop()?;
        let d = &mut self.data[..];
        let n = d.len();
        if n == 0 {
            return Some(last);
        }
        let top = d[0];
        // Move the hole to the bottom along the smaller children, then sift `last` up into it.
        let mut pos = 0;
        let mut child = 1;
        while child + 1 < n {
            child += (d[child + 1] < d[child]) as usize;
            d[pos] = d[child];
            pos = child;
            child = 2 * pos + 1;
        }
        if child < n {
            d[pos] = d[child];
            pos = child;
        }
        while pos > 0 {
            let parent = (pos - 1) / 2;
            if d[parent] <= last {
                break;
            }
            d[pos] = d[parent];
            pos = parent;
        }
        d[pos] = last;
        Some(top)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn pops_in_order_like_a_sorted_list(ops in prop::collection::vec(prop::option::of(0u64..50), 0..300)) {
            let mut h = MinHeap::with_capacity(4);
            let mut v: Vec<u64> = Vec::new();
            for op in ops {
                match op {
                    Some(k) => { h.push(k); v.push(k); v.sort_unstable_by(|a, b| b.cmp(a)); }
                    None => prop_assert_eq!(h.pop(), v.pop()),
                }
            }
            while let Some(k) = v.pop() {
                prop_assert_eq!(h.pop(), Some(k));
            }
            prop_assert_eq!(h.pop(), None);
        }
    }
}
