//! The MPI world of `vge render --distributed` (rsmpi over the system's MPI): ranks, the
//! collective check that ends every rank with one error when any rank fails, the reductions
//! the volume's statistics need, and the point-to-point [`Exchange`] of the compositing.

use std::time::{Duration, Instant};

use anyhow::{Result, anyhow};
use mpi::collective::SystemOperation;
use mpi::datatype::Equivalence;
use mpi::environment::Universe;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;

use super::schedule::Exchange;

/// An error the ranks have reported (rank 0 printed it): the process exits 1, quietly.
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
    /// How long a check waits for the other ranks before it ends the run.
    timeout: Duration,
    // Finalizes MPI when dropped: kept last.
    _universe: Universe,
}

impl Mpi {
    /// Initializes MPI (once per process); a check that waits longer than `timeout` for the
    /// other ranks ends the run.
    pub fn init(timeout: Duration) -> Result<Mpi> {
        // MPI's start waits for every process of the job: one that never starts MPI would
        // hold it for ever, so a watchdog ends this one if the start takes too long.
        let (started, watch) = std::sync::mpsc::channel::<()>();
        std::thread::spawn(move || {
            if watch.recv_timeout(timeout) == Err(std::sync::mpsc::RecvTimeoutError::Timeout) {
                eprintln!(
                    "error: MPI did not start within {} s: a rank of the job never started MPI (--rank-timeout sets the wait)",
                    timeout.as_secs()
                );
                std::process::exit(1);
            }
        });
        let universe = mpi::initialize();
        let _ = started.send(());
        let universe = universe.ok_or_else(|| {
            anyhow!(
                "--distributed: MPI could not be initialized (is this process started by mpirun?)"
            )
        })?;
        Ok(Mpi {
            world: universe.world(),
            timeout,
            _universe: universe,
        })
    }

    /// Every rank's `x`, rank by rank, waiting at most the timeout: a rank that never comes
    /// (it died before MPI noticed, or never started MPI) aborts the run instead of hanging it.
    fn gather<T: Equivalence + Copy + Default>(&self, x: &T, step: &str) -> Vec<T> {
        let mut all = vec![T::default(); self.size()];
        let deadline = Instant::now() + self.timeout;
        mpi::request::scope(|scope| {
            let mut req = self.world.immediate_all_gather_into(scope, x, &mut all[..]);
            loop {
                match req.test() {
                    Ok(_) => break,
                    Err(r) => req = r,
                }
                if Instant::now() > deadline {
                    eprintln!(
                        "error: rank {}: not every rank reached {step} within {} s (a rank died, is stuck, or never started MPI; --rank-timeout sets the wait): ending the run",
                        self.rank(),
                        self.timeout.as_secs()
                    );
                    self.world.abort(1);
                }
                std::thread::sleep(Duration::from_millis(1));
            }
        });
        all
    }

    /// This rank.
    pub fn rank(&self) -> usize {
        self.world.rank() as usize
    }

    /// The ranks in all.
    pub fn size(&self) -> usize {
        self.world.size() as usize
    }

    /// Every rank passes its own result; all learn whether any failed. On failure rank 0
    /// prints the message of the lowest rank that failed (naming it) and every rank returns
    /// [`Reported`], so the error is printed once.
    pub fn check<T>(&self, r: Result<T>) -> Result<T> {
        let failed = i32::from(r.is_err());
        let all = self.gather(&failed, "the same step");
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
        let text = String::from_utf8_lossy(&msg);
        let who = if self.size() > 1 {
            format!("rank {first}: ")
        } else {
            String::new()
        };
        Err(self.fail(&format!("{who}{text}")))
    }

    /// Rank 0 prints `message`; then every rank, once it has, returns [`Reported`] (a rank
    /// that exits first would have `mpirun` end the job before rank 0 said why).
    fn fail(&self, message: &str) -> anyhow::Error {
        if self.rank() == 0 {
            eprintln!("error: {message}");
        }
        self.world.barrier();
        Reported.into()
    }

    /// Fails every rank, as [`Mpi::check`], when the ranks' `key`s differ (say, hashes of
    /// their command lines).
    pub fn agree(&self, key: u64, what: &str) -> Result<()> {
        let all = self.gather(&key, "the start");
        let odd: Vec<usize> = (0..all.len()).filter(|&i| all[i] != all[0]).collect();
        if odd.is_empty() {
            return Ok(());
        }
        Err(self.fail(&format!("ranks {odd:?} {what} than rank 0")))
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
    pub fn gather_all(&self, values: &[f64]) -> Vec<Vec<f64>> {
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
