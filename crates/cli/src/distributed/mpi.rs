//! The MPI world of `vge render --distributed` (rsmpi over the system's MPI): ranks, the
//! collective check that ends every rank with one error when any rank fails, the reductions
//! the volume's statistics need, and the point-to-point [`Exchange`] of the compositing.

use anyhow::{Result, anyhow};
use mpi::collective::SystemOperation;
use mpi::environment::Universe;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;

use super::schedule::Exchange;

/// An error another rank reported (rank 0 prints it; the others exit quietly).
#[derive(Debug)]
pub struct Reported;

impl std::fmt::Display for Reported {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("reported by rank 0")
    }
}

impl std::error::Error for Reported {}

/// This process's place in the MPI world.
pub struct Mpi {
    world: SimpleCommunicator,
    // Finalizes MPI when dropped: kept last.
    _universe: Universe,
}

impl Mpi {
    /// Initializes MPI (once per process).
    pub fn init() -> Result<Mpi> {
        let universe = mpi::initialize().ok_or_else(|| {
            anyhow!(
                "--distributed: MPI could not be initialized (is this process started by mpirun?)"
            )
        })?;
        Ok(Mpi {
            world: universe.world(),
            _universe: universe,
        })
    }

    /// This rank.
    pub fn rank(&self) -> usize {
        self.world.rank() as usize
    }

    /// The ranks in all.
    pub fn size(&self) -> usize {
        self.world.size() as usize
    }

    /// Every rank passes its own result; all learn whether any failed. On failure every rank
    /// returns an error: rank 0 the message of the lowest rank that failed (naming it), the
    /// others [`Reported`], so the error is printed once.
    pub fn check<T>(&self, r: Result<T>) -> Result<T> {
        let failed = i32::from(r.is_err());
        let mut all = vec![0i32; self.size()];
        self.world.all_gather_into(&failed, &mut all[..]);
        let Some(first) = all.iter().position(|&f| f != 0) else {
            return r;
        };
        let mut msg: Vec<u8> = match (&r, self.rank() == first) {
            (Err(e), true) => format!("{e:#}").into_bytes(),
            _ => Vec::new(),
        };
        let mut len = msg.len() as u64;
        let root = self.world.process_at_rank(first as i32);
        root.broadcast_into(&mut len);
        msg.resize(len as usize, 0);
        root.broadcast_into(&mut msg[..]);
        if self.rank() == 0 {
            let text = String::from_utf8_lossy(&msg);
            let who = if self.size() > 1 {
                format!("rank {first}: ")
            } else {
                String::new()
            };
            Err(anyhow!("{who}{text}"))
        } else {
            Err(Reported.into())
        }
    }

    /// Fails every rank, as [`Mpi::check`], when the ranks' `key`s differ (say, hashes of
    /// their command lines).
    pub fn agree(&self, key: u64, what: &str) -> Result<()> {
        let mut all = vec![0u64; self.size()];
        self.world.all_gather_into(&key, &mut all[..]);
        let odd: Vec<usize> = (0..all.len()).filter(|&i| all[i] != all[0]).collect();
        if odd.is_empty() {
            return Ok(());
        }
        if self.rank() == 0 {
            Err(anyhow!("ranks {odd:?} {what} than rank 0"))
        } else {
            Err(Reported.into())
        }
    }

    /// The smallest and largest of the ranks' `(lo, hi)`.
    pub fn range(&self, (lo, hi): (f64, f64)) -> (f64, f64) {
        let (mut a, mut b) = (0.0f64, 0.0f64);
        self.world
            .all_reduce_into(&lo, &mut a, SystemOperation::min());
        self.world
            .all_reduce_into(&hi, &mut b, SystemOperation::max());
        (a, b)
    }

    /// The ranks' `counts` summed, element by element.
    pub fn sum(&self, counts: &[u64]) -> Vec<u64> {
        let mut out = vec![0u64; counts.len()];
        self.world
            .all_reduce_into(counts, &mut out[..], SystemOperation::sum());
        out
    }

    /// Every rank's `values` (the same length on all), rank by rank.
    pub fn gather(&self, values: &[f64]) -> Vec<Vec<f64>> {
        let mut all = vec![0.0f64; values.len() * self.size()];
        self.world.all_gather_into(values, &mut all[..]);
        all.chunks(values.len().max(1))
            .map(<[f64]>::to_vec)
            .collect()
    }
}

impl Exchange for Mpi {
    fn rank(&self) -> usize {
        Mpi::rank(self)
    }

    fn size(&self) -> usize {
        Mpi::size(self)
    }

    fn exchange(&self, sends: Vec<(usize, Vec<f32>)>, from: &[usize]) -> Vec<Vec<f32>> {
        mpi::request::scope(|scope| {
            let pending: Vec<_> = sends
                .iter()
                .map(|(to, v)| {
                    self.world
                        .process_at_rank(*to as i32)
                        .immediate_send(scope, &v[..])
                })
                .collect();
            let got = from
                .iter()
                .map(|&f| self.world.process_at_rank(f as i32).receive_vec::<f32>().0)
                .collect();
            for p in pending {
                p.wait();
            }
            got
        })
    }
}
