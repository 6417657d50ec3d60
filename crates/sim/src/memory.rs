//! The voxel memory: 8 memories interleaved by voxel parity, so that any 2x2x2 cube reads one
//! voxel from each; in each memory, banks with one open row each (ALGORITHMS.md §4.3).

use crate::config::{Config, RowLayout};

/// The state of the 8 memories' banks.
#[derive(Clone, Debug)]
pub(crate) struct Memory {
    banks: usize,
    /// log2 of the row brick's edge.
    shift: u32,
    layout: RowLayout,
    /// Half-resolution voxels along x, y (z is not needed).
    half: [usize; 2],
    /// Bricks along x, y.
    bricks: [usize; 2],
    /// Words per row (linear layout).
    row_words: usize,
    hit: u32,
    miss: u32,
    /// [`Memory::bank_strides`].
    bank_stride: [usize; 3],
    /// Per bank and memory (index bank * 8 + memory): the open row (`u32::MAX`: none).
    open: Vec<u32>,
    /// Per bank and memory: the cycle from which it accepts a request again.
    busy_until: Vec<u64>,
    /// Per bank: the latest `busy_until` of its 8 memories (busy times only grow, so this is
    /// their maximum).
    bank_busy: Vec<u64>,
    /// Voxel reads that found their row open.
    pub hits: u64,
    /// Voxel reads that had to open their row.
    pub misses: u64,
}

/// The rows and banks one cube read touches: per memory, (bank slot, row).
type Plan = [(u32, u32); 8];

impl Memory {
    pub(crate) fn new(cfg: &Config, dims: [usize; 3]) -> Memory {
        let half = [dims[0].div_ceil(2), dims[1].div_ceil(2)];
        let shift = cfg.row_brick.trailing_zeros();
        Memory {
            banks: cfg.banks,
            shift,
            layout: cfg.layout,
            half,
            bricks: half.map(|n| n.div_ceil(cfg.row_brick)),
            row_words: cfg.row_brick.pow(3),
            bank_stride: Memory::bank_strides(cfg.banks),
            hit: cfg.mem_hit,
            miss: cfg.mem_miss,
            open: vec![u32::MAX; 8 * cfg.banks],
            busy_until: vec![0; 8 * cfg.banks],
            bank_busy: vec![0; cfg.banks],
            hits: 0,
            misses: 0,
        }
    }

    /// The row that holds half-resolution voxel `h`.
    #[inline(always)]
    fn row(&self, h: [usize; 3]) -> u32 {
        match self.layout {
            RowLayout::Bricked => {
                let b = h.map(|x| x >> self.shift);
                (b[0] + self.bricks[0] * (b[1] + self.bricks[1] * b[2])) as u32
            }
            RowLayout::Linear => {
                ((h[0] + self.half[0] * (h[1] + self.half[1] * h[2])) / self.row_words) as u32
            }
        }
    }

    /// The bank of a brick whose key is `bx sx + by sy + bz sz` (the strides of
    /// [`Memory::bank_strides`]): neighbours along any axis are in different banks, and with 8
    /// banks or more so are the 8 bricks around any corner.
    #[inline(always)]
    fn brick_bank(&self, key: usize) -> usize {
        if self.banks.is_power_of_two() {
            key & (self.banks - 1)
        } else {
            key % self.banks
        }
    }

    /// Per axis, the brick coordinate's weight in the bank key: 1, 2, 4, none a multiple of the
    /// bank count (4 banks: 1, 2, 3; 2 or 3 banks: 1, 2 mod banks, 1).
    fn bank_strides(banks: usize) -> [usize; 3] {
        match banks {
            1..=3 => [1, if banks == 2 { 1 } else { 2 }, 1],
            4 => [1, 2, 3],
            _ => [1, 2, 4],
        }
    }

    #[inline(always)]
    fn plan(&self, cell: [u16; 3]) -> Plan {
        let mut plan = [(0, 0); 8];
        let c = cell.map(|x| x as usize);
        let bank = |row: u32| {
            if self.banks.is_power_of_two() {
                row as usize & (self.banks - 1)
            } else {
                row as usize % self.banks
            }
        };
        match self.layout {
            RowLayout::Bricked => {
                // The row index and the bank key are sums of one term per axis: per axis and
                // offset o in {0, 1}, voxel c + o's parity bit, its brick's row term and its
                // bank term.
                let stride = [1, self.bricks[0], self.bricks[0] * self.bricks[1]];
                let axis = |i: usize| {
                    [0, 1].map(|o| {
                        let v = c[i] + o;
                        let b = v >> 1 >> self.shift;
                        (
                            (v & 1) << i,
                            (b * stride[i]) as u32,
                            b * self.bank_stride[i],
                        )
                    })
                };
                let (x, y, z) = (axis(0), axis(1), axis(2));
                for (o, p) in plan.iter_mut().enumerate() {
                    let (a, b, d) = (x[o & 1], y[(o >> 1) & 1], z[o >> 2]);
                    let m = a.0 | b.0 | d.0;
                    let row = a.1 + b.1 + d.1;
                    *p = ((self.brick_bank(a.2 + b.2 + d.2) * 8 + m) as u32, row);
                }
            }
            RowLayout::Linear => {
                for (o, p) in plan.iter_mut().enumerate() {
                    let v = [c[0] + (o & 1), c[1] + ((o >> 1) & 1), c[2] + ((o >> 2) & 1)];
                    let m = (v[0] & 1) | (v[1] & 1) << 1 | (v[2] & 1) << 2;
                    let row = self.row(v.map(|x| x >> 1));
                    *p = ((bank(row) * 8 + m) as u32, row);
                }
            }
        }
        plan
    }

    /// Reads the cube at `cell` at cycle `now`: its latency, or `Err(t)` when a bank it needs is
    /// still opening a row until cycle `t` (the request is refused and nothing changes).
    #[inline(always)]
    pub(crate) fn read(&mut self, now: u64, cell: [u16; 3]) -> Result<u32, u64> {
        if self.layout == RowLayout::Bricked {
            // Most cubes lie in one brick: one row, the same bank of all 8 memories.
            let c = cell.map(|x| x as usize);
            let b0 = c.map(|x| x >> 1 >> self.shift);
            // (Scalar tests: comparing the arrays made the compiler store them and reload them
            // wider, a store-forwarding stall.)
            let same = |x: usize| (x >> 1 >> self.shift) == ((x + 1) >> 1 >> self.shift);
            if same(c[0]) & same(c[1]) & same(c[2]) {
                let row = (b0[0] + self.bricks[0] * (b0[1] + self.bricks[1] * b0[2])) as u32;
                let s = self.bank_stride;
                let bank = self.brick_bank(b0[0] * s[0] + b0[1] * s[1] + b0[2] * s[2]);
                let free = self.bank_busy[bank];
                if free > now {
                    return Err(free);
                }
                let base = bank * 8;
                let busy: &mut [u64; 8] =
                    (&mut self.busy_until[base..base + 8]).try_into().unwrap();
                let open: &mut [u32; 8] = (&mut self.open[base..base + 8]).try_into().unwrap();
                let hits = open.iter().filter(|&&r| r == row).count() as u64;
                self.hits += hits;
                self.misses += 8 - hits;
                if hits == 8 {
                    return Ok(self.hit);
                }
                let until = now + (self.miss - self.hit) as u64;
                self.bank_busy[bank] = until;
                for (o, b) in open.iter_mut().zip(busy.iter_mut()) {
                    if *o != row {
                        *o = row;
                        *b = until;
                    }
                }
                return Ok(self.miss);
            }
        }
        self.read_planned(now, cell)
    }

    /// [`Memory::read`] through the full plan of the cube's 8 voxels.
    #[inline(always)]
    fn read_planned(&mut self, now: u64, cell: [u16; 3]) -> Result<u32, u64> {
        let plan = self.plan(cell);
        let free = plan
            .iter()
            .map(|&(b, _)| self.busy_until[b as usize])
            .max()
            .unwrap_or(0);
        if free > now {
            return Err(free);
        }
        let mut latency = self.hit;
        let mut hits = 0;
        for (b, row) in plan {
            let b = b as usize;
            if self.open[b] == row {
                hits += 1;
            } else {
                // Precharge and activate: the bank is busy for the extra cycles of a miss.
                self.open[b] = row;
                self.busy_until[b] = now + (self.miss - self.hit) as u64;
                self.bank_busy[b / 8] = self.busy_until[b];
                latency = self.miss;
            }
        }
        self.hits += hits;
        self.misses += 8 - hits;
        Ok(latency)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_one_brick_shortcut_reads_like_the_full_plan() {
        let cfg = Config::default();
        let (mut a, mut b) = (
            Memory::new(&cfg, [100, 90, 70]),
            Memory::new(&cfg, [100, 90, 70]),
        );
        let mut x = 12345u64;
        let mut now = 0;
        for _ in 0..20000 {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let cell = [(x >> 20) % 99, (x >> 30) % 89, (x >> 40) % 69].map(|v| v as u16);
            assert_eq!(
                a.read(now, cell),
                b.read_planned(now, cell),
                "cell {cell:?}"
            );
            now += (x >> 60) % 3;
        }
        assert_eq!((a.hits, a.misses), (b.hits, b.misses));
        assert!(a.hits > 0 && a.misses > 0);
    }

    #[test]
    fn a_cube_reads_each_memory_once_and_reopens_rows_only_on_a_new_brick() {
        let cfg = Config::default();
        let m = Memory::new(&cfg, [64, 64, 64]);
        for cell in [[0, 0, 0], [1, 0, 0], [5, 7, 3], [31, 30, 29]] {
            let mut mems: Vec<u32> = m.plan(cell).iter().map(|(b, _)| b % 8).collect();
            mems.sort();
            assert_eq!(mems, (0..8).collect::<Vec<_>>(), "cell {cell:?}");
        }
        // Bank mapping: neighbours along each axis differ; with 8 banks or more, the 8 bricks
        // around a corner do.
        for (banks, corner) in [
            (16, true),
            (8, true),
            (6, false),
            (4, false),
            (3, false),
            (2, false),
        ] {
            let m = Memory::new(
                &Config {
                    banks,
                    ..cfg.clone()
                },
                [64, 64, 64],
            );
            let s = m.bank_stride;
            let key = |b: [usize; 3]| m.brick_bank(b[0] * s[0] + b[1] * s[1] + b[2] * s[2]);
            for b in [[0, 0, 0], [3, 1, 2], [2, 3, 1], [1, 1, 1], [7, 6, 5]] {
                let near: Vec<usize> = (0..8)
                    .map(|o| key([b[0] + (o & 1), b[1] + (o >> 1 & 1), b[2] + (o >> 2)]))
                    .collect();
                for axis in [1, 2, 4] {
                    assert_ne!(
                        near[0], near[axis],
                        "{banks} banks, brick {b:?}, axis {axis}"
                    );
                }
                if corner {
                    let mut n = near.clone();
                    n.sort();
                    n.dedup();
                    assert_eq!(n.len(), 8, "brick {b:?}");
                }
            }
        }
        // The per-axis row sums equal the row of each voxel's half-resolution position.
        let m = Memory::new(&cfg, [100, 90, 70]);
        for cell in [
            [0, 0, 0],
            [15, 15, 15],
            [16, 31, 47],
            [98, 88, 68],
            [33, 1, 62],
        ] {
            let plan = m.plan(cell);
            for (o, &(_, row)) in plan.iter().enumerate() {
                let v = [0, 1, 2].map(|i| (cell[i] as usize + (o >> i & 1)) >> 1);
                assert_eq!(row, m.row(v), "cell {cell:?} offset {o}");
            }
        }
        let mut m = Memory::new(&cfg, [64, 64, 64]);
        assert_eq!(m.read(0, [0, 0, 0]), Ok(cfg.mem_miss));
        // The banks are opening their rows until mem_miss - mem_hit cycles later.
        let free = (cfg.mem_miss - cfg.mem_hit) as u64;
        assert_eq!(m.read(1, [1, 1, 1]), Err(free));
        assert_eq!(m.read(free, [1, 1, 1]), Ok(cfg.mem_hit));
        assert_eq!((m.hits, m.misses), (8, 8));
        // Cell 15 reaches voxel 16, half-res 8: the next brick along x.
        assert_eq!(m.read(free, [15, 0, 0]), Ok(cfg.mem_miss));
    }
}
