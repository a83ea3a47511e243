//! Jobs on every core: the folds of a protocol, the training sets of model selection.

use carebridge_har::cluster::KeyPoseMemo;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// `f` of every job, as many at a time as there are cores, the results in the order of `jobs`.
/// Each worker enters the caller's key-pose memo (if any), so that clusterings are shared.
/// `done` hears of each finished job (its index and how many are done).
pub(crate) fn par_map<J: Sync, R: Send>(
    jobs: &[J],
    f: impl Fn(&J) -> R + Sync,
    done: impl Fn(usize, usize) + Sync,
) -> Vec<R> {
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(jobs.len())
        .max(1);
    let next = AtomicUsize::new(0);
    let finished = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<R>>> = Mutex::new((0..jobs.len()).map(|_| None).collect());
    let memo = KeyPoseMemo::current().unwrap_or_default();
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| {
                memo.scope(|| loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(job) = jobs.get(i) else { break };
                    let r = f(job);
                    if let Ok(mut all) = results.lock() {
                        all[i] = Some(r);
                    }
                    done(i, finished.fetch_add(1, Ordering::SeqCst) + 1);
                })
            });
        }
    });
    // a worker that panicked has already taken the panic out of `scope`; every slot is filled
    results
        .into_inner()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
        .into_iter()
        .flatten()
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_keep_the_order_of_the_jobs() {
        let jobs: Vec<u64> = (0..50).collect();
        let count = AtomicUsize::new(0);
        let out = par_map(
            &jobs,
            |j| j * j,
            |_, _| {
                count.fetch_add(1, Ordering::SeqCst);
            },
        );
        assert_eq!(out, jobs.iter().map(|j| j * j).collect::<Vec<_>>());
        assert_eq!(count.load(Ordering::SeqCst), 50);
        assert!(par_map(&Vec::<u64>::new(), |j| *j, |_, _| {}).is_empty());
    }
}
