//! The bounded inference pool: activity and interaction windows (and per-frame posture, with
//! `posture_on_pool`) run here, never on the async workers.
//!
//! A fixed number of OS threads take jobs from one channel (they sleep when idle, rather than
//! spin, so the async side keeps the cores). A semaphore bounds how many jobs may be queued or
//! running. `reserve` waits for a place (per-frame posture on its own pool: back-pressure on the
//! robot); `try_reserve` refuses at once when every place is taken (activity windows: shed and
//! announced under overload). Posture and windows never share a pool: a burst of windows
//! filling a shared queue once left posture jobs waiting for places that only finished windows
//! free, and put hundreds of milliseconds on their latency (BENCHMARKS.md, "The robot stream").

use std::sync::Arc;
use tokio::sync::{oneshot, Semaphore};

/// Gives the calling thread the lowest scheduling priority (nice 19 on Linux), so that the
/// async workers, which carry every robot's per-frame answers, get the cores first when a burst
/// of windows keeps the pool busy; the pool then runs in the time left (and sheds windows,
/// announced, once its queue is full). A refusal by the system is logged and changes nothing
/// else.
fn lower_priority() {
    if let Err(e) =
        thread_priority::set_current_thread_priority(thread_priority::ThreadPriority::Min)
    {
        tracing::warn!(error = ?e, "cannot lower the inference thread's priority");
    }
}

/// The scheduling priority of the pool's threads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PoolPriority {
    /// As the async workers: for a pool that per-frame answers wait on.
    Normal,
    /// The lowest: for a pool of background work (activity windows) that must not take the
    /// cores from the per-frame path.
    Background,
}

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
    jobs: crossbeam_channel::Sender<Job>,
    threads: usize,
    places: Arc<Semaphore>,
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
    /// jobs in it, at `priority`. The threads end when the last handle is dropped.
    pub fn new(threads: usize, queue: usize, priority: PoolPriority) -> std::io::Result<Self> {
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
        let (jobs, jobs_rx) = crossbeam_channel::unbounded::<Job>();
        for i in 0..threads {
            let jobs_rx = jobs_rx.clone();
            std::thread::Builder::new()
                .name(format!("inference-{i}"))
                .spawn(move || {
                    if priority == PoolPriority::Background {
                        lower_priority();
                    }
                    // Ends when the last handle (and with it the last sender) is dropped.
                    for job in jobs_rx {
                        job();
                    }
                })?;
        }
        Ok(Self {
            jobs,
            threads,
            places: Arc::new(Semaphore::new(queue.max(1))),
        })
    }

    /// Waits for a place in the queue (back-pressure).
    pub async fn reserve(&self) -> Result<Slot, PoolError> {
        let permit = self
            .places
            .clone()
            .acquire_owned()
            .await
            .map_err(|_| PoolError::Failed)?;
        Ok(Slot {
            jobs: self.jobs.clone(),
            permit,
        })
    }

    /// Takes a place in the queue if there is one now.
    pub fn try_reserve(&self) -> Result<Slot, PoolError> {
        let permit = self
            .places
            .clone()
            .try_acquire_owned()
            .map_err(|_| PoolError::Full)?;
        Ok(Slot {
            jobs: self.jobs.clone(),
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
        let pool = InferencePool::new(1, 1, PoolPriority::Normal).unwrap();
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
        let window = pool.try_reserve().unwrap();
        assert!(
            tokio::time::timeout(std::time::Duration::from_millis(50), pool.reserve())
                .await
                .is_err(),
            "reserve waits while every place is taken"
        );
        let waiting = tokio::spawn({
            let pool = pool.clone();
            async move { pool.run(|| 3).await }
        });
        assert_eq!(window.run(|| 1).await, Ok(1));
        assert_eq!(
            waiting.await.unwrap(),
            Ok(3),
            "and gets the place once freed"
        );
        assert_eq!(
            pool.run(|| -> u8 { panic!("boom") }).await,
            Err(PoolError::Failed)
        );
    }

    /// A background pool's threads run at the lowest priority (nice 19), below the async
    /// workers; a normal pool's as the thread that made it.
    #[cfg(target_os = "linux")]
    #[tokio::test]
    async fn pool_threads_yield_the_cores_to_the_async_workers() {
        fn nice() -> String {
            let stat = std::fs::read_to_string("/proc/thread-self/stat").unwrap();
            // Fields after the command name (in parentheses) start at field 3; nice is 19.
            let after = &stat[stat.rfind(')').unwrap() + 2..];
            after.split(' ').nth(19 - 3).unwrap().to_string()
        }
        let background = InferencePool::new(1, 1, PoolPriority::Background).unwrap();
        assert_eq!(background.run(nice).await.unwrap(), "19");
        let normal = InferencePool::new(1, 1, PoolPriority::Normal).unwrap();
        assert_eq!(
            normal.run(nice).await.unwrap(),
            nice(),
            "as the caller's thread"
        );
    }
}
