//! K-means through linfa-clustering, seeded, with k capped at the number of distinct rows.

use super::memo::{memoised, Method};
use super::{Clustering, KeyPoseMemo};
use crate::error::{HarError, Result};
use linfa::traits::{Fit, Predict};
use linfa::DatasetBase;
use linfa_clustering::{KMeans, KMeansInit};
use ndarray::Array2;
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256Plus;

thread_local! {
    /// linfa's K-means parallelises its assignment step with rayon. For one sample's frames the
    /// hand-offs between threads cost more than the work (BENCHMARKS.md: a 100-frame window with
    /// X-means, 1.7 → 0.9 ms), so each calling thread runs it in a one-thread pool of its own,
    /// where rayon's parallel loops run inline: one hand-off per call instead of one per loop.
    static ONE_THREAD: Option<rayon::ThreadPool> =
        rayon::ThreadPoolBuilder::new().num_threads(1).build().ok();
}

/// Runs `f` on the calling thread's one-thread rayon pool, or right here when this thread
/// already is the worker of a one-thread pool (so a whole classification, wrapped once, makes
/// one hand-off for all its K-means runs: under load every hand-off is a wake-up and a context
/// switch).
pub(crate) fn in_one_thread<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    if rayon::current_thread_index().is_some() && rayon::current_num_threads() == 1 {
        return f();
    }
    // the pool's thread is another thread: the caller's memo goes with the work
    let memo = KeyPoseMemo::current();
    let run = move || match memo {
        Some(m) => m.scope(f),
        None => f(),
    };
    ONE_THREAD.with(|pool| match pool {
        Some(pool) => pool.install(run),
        None => run(),
    })
}

/// Cluster the rows of `data` into `k` clusters (fewer if there are fewer distinct rows).
/// `init` seeds the centroids when given (used by X-means); otherwise k-means++ with `n_runs`
/// restarts picks them.
/// Inside a [`KeyPoseMemo`](super::KeyPoseMemo) scope, a repeat is answered from the memo.
pub fn kmeans(data: &Array2<f64>, k: usize, seed: u64) -> Result<Clustering> {
    memoised(data, Method::KMeans { k, seed }, || {
        kmeans_with(data, k, seed, None)
    })
}

pub(super) fn kmeans_with(
    data: &Array2<f64>,
    k: usize,
    seed: u64,
    init: Option<Array2<f64>>,
) -> Result<Clustering> {
    if data.nrows() == 0 || k == 0 {
        return Err(HarError::NotEnoughData(
            "k-means needs rows and k ≥ 1".into(),
        ));
    }
    let k = k.min(distinct_rows(data, k));
    if k == 1 {
        let centroid = data
            .mean_axis(ndarray::Axis(0))
            .ok_or_else(|| HarError::NotEnoughData("no rows".into()))?;
        return Ok(Clustering {
            centroids: centroid.insert_axis(ndarray::Axis(0)),
            labels: vec![0; data.nrows()],
        });
    }
    let rng = Xoshiro256Plus::seed_from_u64(seed);
    let dataset = DatasetBase::from(data.clone());
    let mut params = KMeans::params_with_rng(k, rng)
        .max_n_iterations(100)
        .tolerance(1e-6);
    params = match init {
        Some(c) if c.nrows() == k => params.init_method(KMeansInit::Precomputed(c)).n_runs(1),
        _ => params.n_runs(1),
    };
    let (model, labels) = in_one_thread(|| {
        let model = params.fit(&dataset)?;
        let labels = model.predict(data).to_vec();
        Ok((model, labels))
    })
    .map_err(|e: linfa_clustering::KMeansError| HarError::Numerical {
        stage: "k-means",
        reason: e.to_string(),
    })?;
    Ok(Clustering {
        centroids: model.centroids().clone(),
        labels,
    })
}

/// Number of distinct rows, counting no further than `cap`.
fn distinct_rows(data: &Array2<f64>, cap: usize) -> usize {
    let mut seen: Vec<ndarray::ArrayView1<f64>> = Vec::new();
    for row in data.rows() {
        if !seen.contains(&row) {
            seen.push(row);
            if seen.len() >= cap {
                break;
            }
        }
    }
    seen.len()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn separated_blobs_are_recovered() {
        let mut rows = vec![];
        for c in 0..3 {
            for i in 0..20 {
                let f = i as f64 * 0.01;
                rows.extend([c as f64 * 10.0 + f, -(c as f64) * 5.0 + f, f]);
            }
        }
        let data = Array2::from_shape_vec((60, 3), rows).unwrap();
        let cl = kmeans(&data, 3, 1).unwrap();
        assert_eq!(cl.k(), 3);
        for c in 0..3 {
            let l = cl.labels[c * 20];
            assert!(cl.labels[c * 20..(c + 1) * 20].iter().all(|&x| x == l));
        }
        let distinct: std::collections::HashSet<_> = cl.labels.iter().collect();
        assert_eq!(distinct.len(), 3);
        assert_eq!(
            cl,
            kmeans(&data, 3, 1).unwrap(),
            "same seed, same clustering"
        );
    }

    #[test]
    fn k_is_capped_by_distinct_rows() {
        let data =
            Array2::from_shape_vec((4, 2), vec![1.0, 1.0, 1.0, 1.0, 2.0, 2.0, 2.0, 2.0]).unwrap();
        let cl = kmeans(&data, 4, 1).unwrap();
        assert_eq!(cl.k(), 2);
        let one = Array2::from_shape_vec((3, 2), vec![1.0; 6]).unwrap();
        assert_eq!(kmeans(&one, 4, 1).unwrap().k(), 1);
    }
}
