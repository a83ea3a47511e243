//! K-means: linfa-clustering 0.8.1's algorithm (k-means++ seeding, then Lloyd's iterations with
//! each old centroid counted as one more member of its cluster), re-implemented so that the
//! assignment step, nearly all of the time, computes a frame's squared distances to four
//! centroids at once, and skips the frames that provably keep their centroid (Hamerly's bounds,
//! [`Bounds`]), and the update sums a cluster's members again only when they changed
//! ([`MemberSums`]; both steps in [`lloyd`](super::lloyd)). Every sum runs in linfa's order,
//! so the clusterings are linfa's bit for bit
//! (the test `the_clustering_is_linfas_bit_for_bit` checks); k is capped at the distinct rows.
//!
//! Why not linfa's own: its distance is one sequential sum per frame and centroid, a chain of
//! dependent additions the core waits on (a quarter of the thesis preset's protocol time,
//! BENCHMARKS.md "Where an evaluation's time goes"), and its loops go through rayon, which for
//! one sample's frames costs more in hand-offs than it saves.

use super::lloyd::{Bounds, MemberSums};
use super::memo::{memoised, Method};
use super::nearest::{squared_distance, Nearest};
use super::Clustering;
use crate::error::{HarError, Result};
use ndarray::{Array2, ArrayView1, Axis};
use rand::distributions::{Distribution, WeightedIndex};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256Plus;

/// Iterations at most, and the centroid shift (Euclidean, over all centroids) below which the
/// iterations stop.
const MAX_ITERATIONS: usize = 100;
const TOLERANCE: f64 = 1e-6;

/// Cluster the rows of `data` into `k` clusters (fewer if there are fewer distinct rows), from
/// k-means++ seeds drawn with `seed`.
/// Inside a [`KeyPoseMemo`](super::KeyPoseMemo) scope, a repeat is answered from the memo.
pub fn kmeans(data: &Array2<f64>, k: usize, seed: u64) -> Result<Clustering> {
    memoised(data, Method::KMeans { k, seed }, || {
        kmeans_with(data, k, seed, None)
    })
}

/// [`kmeans`] without the memo; `init` seeds the centroids when given (used by X-means), else
/// k-means++ does.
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
            .mean_axis(Axis(0))
            .ok_or_else(|| HarError::NotEnoughData("no rows".into()))?;
        return Ok(Clustering {
            centroids: centroid.insert_axis(Axis(0)),
            labels: vec![0; data.nrows()],
        });
    }
    if data.iter().any(|v| !v.is_finite()) {
        return Err(HarError::Numerical {
            stage: "k-means",
            reason: "a value is not finite".into(),
        });
    }
    let data = data.as_standard_layout();
    let dims = data.ncols();
    // a standard-layout matrix is one slice, row after row (and k ≥ 2 distinct rows: dims ≥ 1)
    let Some(rows) = data.as_slice().filter(|_| dims > 0) else {
        return Err(HarError::Numerical {
            stage: "k-means",
            reason: "the rows are not one slice".into(),
        });
    };
    let mut centroids = match init {
        Some(c) if c.nrows() == k && c.ncols() == dims => c.as_standard_layout().into_owned(),
        _ => kmeans_plus_plus(rows, dims, k, &mut Xoshiro256Plus::seed_from_u64(seed)),
    };
    let mut memberships = vec![0usize; data.nrows()];
    let mut nearest = Nearest::new(dims);
    let mut bounds = Bounds::new(data.nrows());
    let mut sums = MemberSums::new(k, dims);
    for _ in 0..MAX_ITERATIONS {
        nearest.set_centroids(&centroids, k);
        bounds.assign(rows, &nearest, &centroids, &mut memberships);
        sums.update(rows, &memberships);
        let moved = sums.centroids(&centroids);
        bounds.moved(&centroids, &moved, &memberships);
        let shift = squared_distance(centroids.iter(), moved.iter()).sqrt();
        centroids = moved;
        if shift < TOLERANCE {
            break;
        }
    }
    // the labels are the nearest of the final centroids (as linfa's `predict`): one more
    // assignment step, whose bounds already hold for them (widened by the last update)
    nearest.set_centroids(&centroids, k);
    bounds.assign(rows, &nearest, &centroids, &mut memberships);
    Ok(Clustering {
        centroids,
        labels: memberships,
    })
}

/// k-means++ seeding as linfa draws it: the first centroid uniformly (a weighted draw with
/// every weight 1), each next one with probability proportional to the squared distance to the
/// nearest centroid chosen so far. `rows` holds the rows one after another, `dims` values each.
fn kmeans_plus_plus(rows: &[f64], dims: usize, k: usize, rng: &mut impl Rng) -> Array2<f64> {
    let n = rows.len() / dims;
    let row = |i: usize| ArrayView1::from(&rows[i * dims..(i + 1) * dims]);
    let mut centroids = Array2::zeros((k, dims));
    let ones = vec![1.0_f64; n];
    let first = WeightedIndex::new(ones.iter()).map_or(0, |w| w.sample(rng));
    centroids.row_mut(0).assign(&row(first));
    let mut nearest = Nearest::new(dims);
    let mut dists = vec![0.0_f64; n];
    for chosen in 1..k {
        nearest.set_centroids(&centroids, chosen);
        for (x, d) in rows.chunks_exact(dims).zip(dists.iter_mut()) {
            *d = nearest.closest(x).1;
        }
        // every distance 0: each row already sits on a centroid, any row will do
        let next = WeightedIndex::new(dists.iter()).map_or(0, |w| w.sample(rng));
        centroids.row_mut(chosen).assign(&row(next));
    }
    centroids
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
    use linfa::traits::{Fit, Predict};
    use linfa::DatasetBase;
    use linfa_clustering::{KMeans, KMeansInit};

    /// linfa-clustering's K-means with the settings this module replaced it with.
    fn linfa_kmeans(
        data: &Array2<f64>,
        k: usize,
        seed: u64,
        init: Option<Array2<f64>>,
    ) -> Clustering {
        let k = k.min(distinct_rows(data, k));
        let rng = Xoshiro256Plus::seed_from_u64(seed);
        let mut params = KMeans::params_with_rng(k, rng)
            .max_n_iterations(MAX_ITERATIONS as u64)
            .tolerance(TOLERANCE)
            .n_runs(1);
        if let Some(c) = init {
            params = params.init_method(KMeansInit::Precomputed(c));
        }
        let model = params.fit(&DatasetBase::from(data.clone())).unwrap();
        let labels = model.predict(data).to_vec();
        Clustering {
            centroids: model.centroids().clone(),
            labels,
        }
    }

    fn bits(c: &Clustering) -> Vec<u64> {
        c.centroids.iter().map(|v| v.to_bits()).collect()
    }

    /// Ours against linfa's own on `data`: the same labels and centroids to the bit.
    fn assert_linfas(data: &Array2<f64>, k: usize, seed: u64, what: &str) -> Clustering {
        let ours = kmeans_with(data, k, seed, None).unwrap();
        let theirs = linfa_kmeans(data, k, seed, None);
        assert_eq!(ours.labels, theirs.labels, "{what}: labels");
        assert_eq!(bits(&ours), bits(&theirs), "{what}: centroids");
        ours
    }

    #[test]
    fn the_clustering_is_linfas_bit_for_bit() {
        let mut rng = Xoshiro256Plus::seed_from_u64(11);
        for trial in 0..60 {
            let rows = rng.gen_range(6..160);
            let cols = rng.gen_range(1..48);
            let blobs = rng.gen_range(1..7);
            let centres: Vec<f64> = (0..blobs * cols)
                .map(|_| rng.gen_range(-3.0..3.0))
                .collect();
            let mut data = Array2::from_shape_fn((rows, cols), |(r, c)| {
                centres[(r % blobs) * cols + c] + rng.gen_range(-0.5..0.5)
            });
            if trial % 3 == 0 {
                // repeated rows, as a person standing still gives
                for r in (1..rows).step_by(2) {
                    let previous = data.row(r - 1).to_owned();
                    data.row_mut(r).assign(&previous);
                }
            }
            let k = rng.gen_range(2..10);
            let seed = rng.gen();
            let ours = assert_linfas(&data, k, seed, &format!("trial {trial}"));
            // seeded with given centroids, as X-means seeds its splits
            let kk = ours.k();
            let init = data.select(Axis(0), &(0..kk).collect::<Vec<_>>());
            let ours = kmeans_with(&data, kk, seed, Some(init.clone())).unwrap();
            if distinct_rows(&data, kk) == kk {
                let theirs = linfa_kmeans(&data, kk, seed, Some(init));
                assert_eq!(
                    bits(&ours),
                    bits(&theirs),
                    "trial {trial}: seeded centroids"
                );
                assert_eq!(ours.labels, theirs.labels, "trial {trial}: seeded labels");
            }
        }
    }

    #[test]
    fn the_pruned_assignment_is_linfas_on_long_overlapping_trajectories() {
        // slow walks through overlapping clouds, as a person's frames are: many frames near the
        // borders between clusters, and many iterations, so the bounds skip and re-check often
        let mut rng = Xoshiro256Plus::seed_from_u64(12);
        for trial in 0..12 {
            let rows = rng.gen_range(400..2500);
            let cols = rng.gen_range(2..60);
            let mut point: Vec<f64> = (0..cols).map(|_| rng.gen_range(-1.0..1.0)).collect();
            let mut data = Array2::zeros((rows, cols));
            for r in 0..rows {
                for (c, p) in point.iter_mut().enumerate() {
                    *p += rng.gen_range(-0.05..0.05);
                    data[[r, c]] = *p + rng.gen_range(-0.3..0.3);
                }
                if trial % 4 == 0 && r % 5 != 0 && r > 0 {
                    // standing still: exact repeats
                    let previous = data.row(r - 1).to_owned();
                    data.row_mut(r).assign(&previous);
                }
            }
            let k = rng.gen_range(2..9);
            assert_linfas(&data, k, rng.gen(), &format!("trial {trial}"));
        }
    }

    #[test]
    fn values_that_are_not_finite_are_refused() {
        let mut data = Array2::from_shape_fn((10, 2), |(r, c)| (r * 2 + c) as f64);
        data[[3, 1]] = f64::NAN;
        assert!(matches!(
            kmeans_with(&data, 3, 1, None),
            Err(HarError::Numerical {
                stage: "k-means",
                ..
            })
        ));
    }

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
