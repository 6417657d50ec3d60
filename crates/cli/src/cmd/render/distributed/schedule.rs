//! Sort-last compositing of the ranks' parts, written once over an [`Exchange`] (MPI's
//! point-to-point messages in `vge render --distributed`, threads and channels in the tests):
//! radix-k (Peterka et al. 2009), of which binary swap (every round 2) and direct send (one
//! round of all ranks) are the two ends.
//!
//! Rank `p` renders brick `p`. Its digits in the mixed radix of the rounds' factors
//! `k_0, k_1, ...` (the k-d tree's fan-outs, the deepest level first) place it: in round `r`
//! it exchanges with the ranks that differ from it only in digit `r`, which hold the
//! composites of the sibling subtrees of its own over the same pixels. The group's pixels are
//! cut into `k_r` ranges; member `j` keeps range `j`, receives it from the others and
//! composites the `k_r` of them in the order their subtrees come front to back. After the
//! last round every rank holds one range of the finished image; rank 0 gathers them.

#![cfg_attr(not(feature = "mpi"), allow(dead_code))]

use std::ops::Range;

use rayon::prelude::*;

use vge_render::{Mode, Part, merge};

/// Messages between ranks: each rank sends its pieces and receives the others', in one step.
pub trait Exchange {
    /// This rank.
    fn rank(&self) -> usize;
    /// The ranks in all.
    fn size(&self) -> usize;
    /// Sends each `(to, data)` and returns what each rank of `from` sent to this one, in the
    /// order of `from`.
    fn exchange(&self, sends: Vec<(usize, Vec<f32>)>, from: &[usize]) -> Vec<Vec<f32>>;
}

/// What one rank's compositing cost.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Traffic {
    /// Bytes it sent (the gather to rank 0 included).
    pub bytes_sent: u64,
    /// Exchange rounds (the gather included).
    pub rounds: u32,
}

/// Piece `j` of `k` of the pixel range `r`.
fn piece(r: &Range<usize>, k: usize, j: usize) -> Range<usize> {
    let n = r.end - r.start;
    r.start + n * j / k..r.start + n * (j + 1) / k
}

/// The pixels rank `p` holds after the rounds `factors` over `npix` pixels.
fn held(p: usize, factors: &[usize], npix: usize) -> Range<usize> {
    let mut r = 0..npix;
    let mut stride = 1;
    for &k in factors {
        r = piece(&r, k, (p / stride) % k);
        stride *= k;
    }
    r
}

fn flat(parts: &[Part]) -> Vec<f32> {
    parts.as_flattened().to_vec()
}

fn unflat(v: &[f32]) -> Vec<Part> {
    v.chunks_exact(4)
        .map(|c| [c[0], c[1], c[2], c[3]])
        .collect()
}

/// Composites the ranks' parts by radix-k with rounds of `factors` (their product is the rank
/// count): `parts` is this rank's whole frame, `order` the bricks front to back. Rank 0 gets
/// the composited frame, the others `None`; each gets what it sent.
pub fn composite(
    ex: &dyn Exchange,
    mut parts: Vec<Part>,
    order: &[usize],
    factors: &[usize],
    (mode, ert): (Mode, f32),
) -> (Option<Vec<Part>>, Traffic) {
    let (p, n, npix) = (ex.rank(), ex.size(), parts.len());
    assert_eq!(
        factors.iter().product::<usize>(),
        n,
        "the rounds cover the ranks"
    );
    let mut pos = vec![0; n];
    for (i, &b) in order.iter().enumerate() {
        pos[b] = i;
    }
    let mut traffic = Traffic::default();
    // `mine` holds this rank's composited pixels of `range`.
    let mut range = 0..npix;
    let mut stride = 1;
    for &k in factors {
        if k > 1 {
            let digit = (p / stride) % k;
            let members: Vec<usize> = (0..k).map(|j| p - digit * stride + j * stride).collect();
            let sends = members
                .iter()
                .enumerate()
                .filter(|&(j, _)| j != digit)
                .map(|(j, &m)| {
                    let r = piece(&range, k, j);
                    let local = r.start - range.start..r.end - range.start;
                    (m, flat(&parts[local]))
                })
                .collect::<Vec<_>>();
            traffic.bytes_sent += sends.iter().map(|(_, v)| v.len() as u64 * 4).sum::<u64>();
            traffic.rounds += 1;
            let others: Vec<usize> = members.iter().copied().filter(|&m| m != p).collect();
            let got = ex.exchange(sends, &others);
            let keep = piece(&range, k, digit);
            let local = keep.start - range.start..keep.end - range.start;
            let own = parts[local].to_vec();
            // The group's fragments of the kept pixels, front to back.
            let mut frags: Vec<(usize, Vec<Part>)> = vec![(pos[p], own)];
            frags.extend(others.iter().zip(got).map(|(&m, v)| (pos[m], unflat(&v))));
            frags.sort_by_key(|f| f.0);
            // Over this rank's threads: each pixel's fragments front to back.
            let mut acc = vec![vge_render::empty_part(mode); keep.len()];
            acc.par_chunks_mut(4096).enumerate().for_each(|(c, out)| {
                let at = c * 4096;
                for (_, f) in &frags {
                    for (a, b) in out.iter_mut().zip(&f[at..]) {
                        merge(mode, ert, a, b);
                    }
                }
            });
            parts = acc;
            range = keep;
        }
        stride *= k;
    }
    debug_assert_eq!(range, held(p, factors, npix));
    // The gather: every rank's range to rank 0.
    traffic.rounds += 1;
    if p == 0 {
        let from: Vec<usize> = (1..n).collect();
        let got = ex.exchange(Vec::new(), &from);
        let mut out = vec![vge_render::empty_part(mode); npix];
        out[range].copy_from_slice(&parts);
        for (q, v) in from.iter().zip(got) {
            let r = held(*q, factors, npix);
            out[r].copy_from_slice(&unflat(&v));
        }
        (Some(out), traffic)
    } else {
        traffic.bytes_sent += parts.len() as u64 * 16;
        ex.exchange(vec![(0, flat(&parts))], &[]);
        (None, traffic)
    }
}

/// Pixel rectangles `[x0, x1, y0, y1]` (ends excluded).
pub type Rect = [usize; 4];

fn overlap(a: Option<Rect>, b: Option<Rect>) -> Option<Rect> {
    let (a, b) = (a?, b?);
    let r = [
        a[0].max(b[0]),
        a[1].min(b[1]),
        a[2].max(b[2]),
        a[3].min(b[3]),
    ];
    (r[0] < r[1] && r[2] < r[3]).then_some(r)
}

/// A rank's neighbours in depth for `--termination global`: the ranks in front of it whose
/// bricks overlap it on screen (each with the rectangle they share), whose opacity it waits
/// for, and those behind it that overlap it, which wait for its opacity. Ranks whose
/// rectangles do not overlap never wait for each other, so bricks side by side on screen
/// render at once and a rank waits only for the chain of bricks in front of it.
#[derive(Clone, Debug, PartialEq)]
pub struct Depth {
    pub front: Vec<(usize, Rect)>,
    pub back: Vec<(usize, Rect)>,
}

impl Depth {
    /// Rank `p`'s neighbours, given the bricks front to back (`order`) and each brick's pixel
    /// rectangle (`vge_render::footprint`; `None` when no ray meets it).
    pub fn new(p: usize, order: &[usize], feet: &[Option<Rect>]) -> Depth {
        let at = order
            .iter()
            .position(|&b| b == p)
            .expect("the rank is in the order");
        let near = |qs: &[usize]| -> Vec<(usize, Rect)> {
            qs.iter()
                .filter_map(|&q| overlap(feet[q], feet[p]).map(|r| (q, r)))
                .collect()
        };
        Depth {
            front: near(&order[..at]),
            back: near(&order[at + 1..]),
        }
    }

    /// Waits for the opacity of the ranks in front and returns each pixel's transmittance in
    /// front of this rank (`width` per row; 1 where nothing is in front), multiplied in the
    /// visibility order, so every run gives the same bytes.
    pub fn receive(&self, ex: &dyn Exchange, (width, height): (usize, usize)) -> Vec<f32> {
        let from: Vec<usize> = self.front.iter().map(|f| f.0).collect();
        let got = ex.exchange(Vec::new(), &from);
        let mut t = vec![1f32; width * height];
        for ((_, r), v) in self.front.iter().zip(got) {
            assert_eq!(
                v.len(),
                (r[1] - r[0]) * (r[3] - r[2]),
                "one opacity per pixel"
            );
            let mut k = 0;
            for y in r[2]..r[3] {
                for x in r[0]..r[1] {
                    t[x + width * y] *= 1.0 - v[k];
                    k += 1;
                }
            }
        }
        t
    }

    /// Sends this rank's opacity (`parts`, `width` per row) to the ranks behind, each over the
    /// rectangle they share; the bytes sent.
    pub fn send(&self, ex: &dyn Exchange, parts: &[Part], width: usize) -> u64 {
        let sends: Vec<(usize, Vec<f32>)> = self
            .back
            .iter()
            .map(|&(q, r)| {
                let v = (r[2]..r[3])
                    .flat_map(|y| (r[0]..r[1]).map(move |x| parts[x + width * y][3]))
                    .collect();
                (q, v)
            })
            .collect();
        let bytes = sends.iter().map(|(_, v)| v.len() as u64 * 4).sum();
        ex.exchange(sends, &[]);
        bytes
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::mpsc::{Receiver, Sender, channel};

    /// Ranks as threads, a channel for each ordered pair.
    struct Threads {
        rank: usize,
        size: usize,
        tx: Vec<Sender<Vec<f32>>>,
        rx: Vec<Receiver<Vec<f32>>>,
    }

    impl Exchange for Threads {
        fn rank(&self) -> usize {
            self.rank
        }
        fn size(&self) -> usize {
            self.size
        }
        fn exchange(&self, sends: Vec<(usize, Vec<f32>)>, from: &[usize]) -> Vec<Vec<f32>> {
            for (to, v) in sends {
                self.tx[to].send(v).unwrap();
            }
            from.iter().map(|&f| self.rx[f].recv().unwrap()).collect()
        }
    }

    fn world(n: usize) -> Vec<Threads> {
        // chan[from][to]
        let mut tx: Vec<Vec<Option<Sender<Vec<f32>>>>> = (0..n).map(|_| vec![None; n]).collect();
        let mut rx: Vec<Vec<Option<Receiver<Vec<f32>>>>> =
            (0..n).map(|_| (0..n).map(|_| None).collect()).collect();
        for (f, row) in tx.iter_mut().enumerate() {
            for (t, slot) in row.iter_mut().enumerate() {
                let (s, r) = channel();
                *slot = Some(s);
                rx[t][f] = Some(r);
            }
        }
        tx.into_iter()
            .zip(rx)
            .enumerate()
            .map(|(rank, (t, r))| Threads {
                rank,
                size: n,
                tx: t.into_iter().map(Option::unwrap).collect(),
                rx: r.into_iter().map(Option::unwrap).collect(),
            })
            .collect()
    }

    /// `rank` run on `n` ranks, each a thread; their results in rank order.
    fn on_threads<T: Send>(n: usize, rank: impl Fn(Threads) -> T + Sync) -> Vec<T> {
        std::thread::scope(|s| {
            let hs: Vec<_> = world(n)
                .into_iter()
                .map(|ex| {
                    let rank = &rank;
                    s.spawn(move || rank(ex))
                })
                .collect();
            hs.into_iter().map(|h| h.join().unwrap()).collect()
        })
    }

    /// Each rank waits for the ranks in front that overlap it on screen and gets the product of
    /// their transparencies; ranks side by side wait for nobody.
    #[test]
    fn ranks_take_the_opacity_in_front_of_them() {
        let (w, h) = (6, 4);
        // Front to back: 2, 0, 1, 3. Brick 3 is beside the others (no overlap).
        let order = vec![2, 0, 1, 3];
        let feet = vec![
            Some([0, 4, 0, 4]),
            Some([2, 6, 1, 3]),
            Some([1, 5, 0, 2]),
            Some([5, 6, 3, 4]),
        ];
        let alpha = |b: usize, x: usize, y: usize| {
            let f = feet[b].unwrap();
            if x >= f[0] && x < f[1] && y >= f[2] && y < f[3] {
                0.1 * (b + 1) as f32 + 0.01 * (x + y) as f32
            } else {
                0.0
            }
        };
        assert_eq!(Depth::new(3, &order, &feet).front, vec![]);
        assert_eq!(
            Depth::new(1, &order, &feet).front,
            vec![(2, [2, 5, 1, 2]), (0, [2, 4, 1, 3])]
        );
        let got = on_threads(4, |ex| {
            let d = Depth::new(ex.rank, &order, &feet);
            let t = d.receive(&ex, (w, h));
            let parts: Vec<Part> = (0..w * h)
                .map(|i| [0.0, 0.0, 0.0, alpha(ex.rank, i % w, i / w)])
                .collect();
            d.send(&ex, &parts, w);
            t
        });
        // Inside each brick's own rectangle (outside it the brick puts nothing in).
        for (b, t) in got.iter().enumerate() {
            let at = order.iter().position(|&q| q == b).unwrap();
            let f = feet[b].unwrap();
            for y in f[2]..f[3] {
                for x in f[0]..f[1] {
                    let want: f32 = order[..at].iter().map(|&q| 1.0 - alpha(q, x, y)).product();
                    assert!((t[x + w * y] - want).abs() < 1e-6, "brick {b} ({x}, {y})");
                }
            }
        }
    }

    /// Radix-k, binary swap and direct send give the sequential front-to-back composite.
    #[test]
    fn every_schedule_composites_in_visibility_order() {
        for (n, factors) in [
            (1, vec![1]),
            (2, vec![2]),
            (3, vec![3]),
            (4, vec![2, 2]),
            (4, vec![4]),
            (6, vec![2, 3]),
            (6, vec![3, 2]),
            (8, vec![2, 2, 2]),
            (5, vec![5]),
        ] {
            let npix = 37;
            // Brick b's part of pixel i: a little colour, a little opacity.
            let part = |b: usize, i: usize| -> Part {
                let a = ((b * 7 + i * 3) % 10) as f32 / 20.0;
                [a * 0.5, a * 0.25, a * (b as f32 / n as f32), a]
            };
            let order: Vec<usize> = (0..n).rev().collect();
            let mut want = vec![[0.0f32; 4]; npix];
            for &b in &order {
                for (i, w) in want.iter_mut().enumerate() {
                    merge(Mode::Composite, 2.0, w, &part(b, i));
                }
            }
            let got = on_threads(n, |ex| {
                let mine: Vec<Part> = (0..npix).map(|i| part(ex.rank, i)).collect();
                composite(&ex, mine, &order, &factors, (Mode::Composite, 2.0))
            });
            let image = got[0].0.clone().expect("rank 0 gathers");
            for (g, w) in image.iter().zip(&want) {
                for c in 0..4 {
                    assert!((g[c] - w[c]).abs() < 1e-6, "{n} {factors:?}: {g:?} {w:?}");
                }
            }
            assert!(got[1..].iter().all(|(img, _)| img.is_none()));
            // Each round but the gather sends (k-1)/k of the rank's pixels.
            let rounds = factors.iter().filter(|&&k| k > 1).count() as u32 + 1;
            assert!(got.iter().all(|(_, t)| t.rounds == rounds));
            let sent: u64 = got.iter().map(|(_, t)| t.bytes_sent).sum();
            assert!(n == 1 || sent >= (npix * 16) as u64, "{n}: {sent} bytes");
        }
    }
}
