//! The bounded inference pool: CPU-bound work runs here, never on the async workers.
//!
//! A rayon pool with a fixed number of threads, and a semaphore that bounds how many jobs may be
//! queued or running. `run` waits for a place (per-frame posture: back-pressure on the robot);
//! `try_run` refuses at once when the pool is full (activity windows: shed and announced).

use std::sync::Arc;
use tokio::sync::{oneshot, Semaphore};

/// Why a job did not run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PoolError {
    /// The queue is full (only from `try_run`).
    Full,
    /// The job panicked or the pool is gone.
    Failed,
}

/// The inference pool.
#[derive(Clone)]
pub struct InferencePool {
    pool: Arc<rayon::ThreadPool>,
    slots: Arc<Semaphore>,
}

impl std::fmt::Debug for InferencePool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("InferencePool")
            .field("threads", &self.pool.current_num_threads())
            .finish()
    }
}

impl InferencePool {
    /// A pool of `threads` threads (0: one per core) with at most `queue` jobs in it.
    pub fn new(threads: usize, queue: usize) -> Result<Self, rayon::ThreadPoolBuildError> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("inference-{i}"))
            .build()?;
        Ok(Self {
            pool: Arc::new(pool),
            slots: Arc::new(Semaphore::new(queue.max(1))),
        })
    }

    /// Waits for a place in the queue (back-pressure).
    pub async fn reserve(&self) -> Result<Slot, PoolError> {
        let permit = self
            .slots
            .clone()
            .acquire_owned()
            .await
            .map_err(|_| PoolError::Failed)?;
        Ok(Slot {
            pool: self.pool.clone(),
            permit,
        })
    }

    /// Takes a place in the queue if there is one now.
    pub fn try_reserve(&self) -> Result<Slot, PoolError> {
        let permit = self
            .slots
            .clone()
            .try_acquire_owned()
            .map_err(|_| PoolError::Full)?;
        Ok(Slot {
            pool: self.pool.clone(),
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
    pool: Arc<rayon::ThreadPool>,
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
        self.pool.spawn(move || {
            let out = std::panic::catch_unwind(std::panic::AssertUnwindSafe(job));
            drop(permit);
            if let Ok(out) = out {
                let _ = tx.send(out);
            }
        });
        rx.await.map_err(|_| PoolError::Failed)
    }
}
