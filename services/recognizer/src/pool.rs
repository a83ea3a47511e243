//! The bounded inference pool: CPU-bound work runs here, never on the async workers.
//!
//! A fixed number of OS threads take jobs from two channels (they sleep when idle, rather than
//! spin, so the async side keeps the cores), and a semaphore bounds how many jobs may be queued
//! or running. `reserve` waits for a place and its job goes first (per-frame posture:
//! back-pressure on the robot, never stuck behind a burst of windows); `try_reserve` refuses at
//! once when the pool is full and its job runs when no urgent one waits (activity windows: shed
//! and announced under overload).

use std::sync::Arc;
use tokio::sync::{oneshot, Semaphore};

/// Why a job did not run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PoolError {
    /// The queue is full (only from `try_reserve`).
    Full,
    /// The job panicked or the pool is gone.
    Failed,
}

type Job = Box<dyn FnOnce() + Send>;

/// The inference pool.
#[derive(Clone)]
pub struct InferencePool {
    urgent: crossbeam_channel::Sender<Job>,
    background: crossbeam_channel::Sender<Job>,
    threads: usize,
    slots: Arc<Semaphore>,
}

impl std::fmt::Debug for InferencePool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("InferencePool")
            .field("threads", &self.threads)
            .finish()
    }
}

impl InferencePool {
    /// A pool of `threads` threads (0: one per core but one, at least one) with at most `queue`
    /// jobs in it. The
    /// threads end when the last handle is dropped.
    pub fn new(threads: usize, queue: usize) -> std::io::Result<Self> {
        // One core is left to the async side (sockets, JSON): on the 2-core machine one inference
        // thread gave half the p99 of two (BENCHMARKS.md, "The robot stream").
        let threads = if threads == 0 {
            std::thread::available_parallelism()
                .map(|n| n.get().saturating_sub(1))
                .unwrap_or(1)
                .max(1)
        } else {
            threads
        };
        let (urgent, urgent_rx) = crossbeam_channel::unbounded::<Job>();
        let (background, background_rx) = crossbeam_channel::unbounded::<Job>();
        for i in 0..threads {
            let (urgent_rx, background_rx) = (urgent_rx.clone(), background_rx.clone());
            std::thread::Builder::new().name(format!("inference-{i}")).spawn(move || loop {
                if let Ok(job) = urgent_rx.try_recv() {
                    job();
                    continue;
                }
                crossbeam_channel::select! {
                    recv(urgent_rx) -> job => match job { Ok(job) => job(), Err(_) => return },
                    recv(background_rx) -> job => match job { Ok(job) => job(), Err(_) => return },
                }
            })?;
        }
        Ok(Self {
            urgent,
            background,
            threads,
            slots: Arc::new(Semaphore::new(queue.max(1))),
        })
    }

    /// Waits for a place in the queue (back-pressure); the job runs before background ones.
    pub async fn reserve(&self) -> Result<Slot, PoolError> {
        let permit = self
            .slots
            .clone()
            .acquire_owned()
            .await
            .map_err(|_| PoolError::Failed)?;
        Ok(Slot {
            jobs: self.urgent.clone(),
            permit,
        })
    }

    /// Takes a place in the queue if there is one now; the job runs when no urgent one waits.
    pub fn try_reserve(&self) -> Result<Slot, PoolError> {
        let permit = self
            .slots
            .clone()
            .try_acquire_owned()
            .map_err(|_| PoolError::Full)?;
        Ok(Slot {
            jobs: self.background.clone(),
            permit,
        })
    }

    /// Runs `job` on the pool, waiting for a place in the queue.
    pub async fn run<T: Send + 'static>(
        &self,
        job: impl FnOnce() -> T + Send + 'static,
    ) -> Result<T, PoolError> {
        self.reserve().await?.run(job).await
    }
}

/// A place in the pool's queue, held until its job finishes.
#[derive(Debug)]
pub struct Slot {
    jobs: crossbeam_channel::Sender<Job>,
    permit: tokio::sync::OwnedSemaphorePermit,
}

impl Slot {
    /// Runs `job` on the pool; the place is freed when it ends.
    pub async fn run<T: Send + 'static>(
        self,
        job: impl FnOnce() -> T + Send + 'static,
    ) -> Result<T, PoolError> {
        let (tx, rx) = oneshot::channel();
        let permit = self.permit;
        let boxed: Job = Box::new(move || {
            let out = std::panic::catch_unwind(std::panic::AssertUnwindSafe(job));
            drop(permit);
            if let Ok(out) = out {
                let _ = tx.send(out);
            }
        });
        self.jobs.send(boxed).map_err(|_| PoolError::Failed)?;
        rx.await.map_err(|_| PoolError::Failed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn jobs_run_off_the_async_thread_and_a_full_pool_refuses() {
        let pool = InferencePool::new(1, 1).unwrap();
        let here = std::thread::current().id();
        let there = pool.run(move || std::thread::current().id()).await.unwrap();
        assert_ne!(here, there);
        let slot = pool.try_reserve().unwrap();
        assert_eq!(
            pool.try_reserve().err(),
            Some(PoolError::Full),
            "one place, taken"
        );
        assert_eq!(slot.run(|| 2 + 2).await, Ok(4));
        assert!(pool.try_reserve().is_ok(), "free again");
        assert_eq!(
            pool.run(|| -> u8 { panic!("boom") }).await,
            Err(PoolError::Failed)
        );
    }
}
