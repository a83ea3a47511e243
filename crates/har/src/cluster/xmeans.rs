//! X-means (ours: no crate has it), following Weka's `XMeans`, which the thesis used: distances
//! on attributes normalised to [0, 1] by the sample's own min/max; the distortion of a cluster is
//! the sum of (unsquared) distances to its centre; each centre is split along a random vector of
//! length √(distortion / (n − 1)), the two children are refined by 2-means (Lloyd's iterations)
//! on the parent's points, and the split is kept when the children's BIC beats the parent's.
//! The initial and the final clustering of all points use K-means (`kmeans`, linfa's algorithm). Defaults are Weka's:
//! 2 to 4 clusters, one improvement round, seed 10.

use super::kmeans::kmeans_with;
use super::memo::{memoised, Method};
use super::Clustering;
use crate::error::{HarError, Result};
use ndarray::{Array1, Array2, ArrayView1, Axis};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

/// X-means settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct XMeansParams {
    /// Fewest clusters.
    pub min_k: usize,
    /// Most clusters.
    pub max_k: usize,
    /// Improve-structure rounds.
    pub rounds: usize,
    /// Seed of every random choice.
    pub seed: u64,
}

impl Default for XMeansParams {
    fn default() -> Self {
        Self {
            min_k: 2,
            max_k: 4,
            rounds: 1,
            seed: 10,
        }
    }
}

/// Cluster the rows of `data`, choosing k between `min_k` and `max_k` by BIC.
/// Centroids are returned in the original (not normalised) space.
/// Inside a [`KeyPoseMemo`](super::KeyPoseMemo) scope, a repeat is answered from the memo.
pub fn xmeans(data: &Array2<f64>, params: &XMeansParams) -> Result<Clustering> {
    let method = Method::XMeans {
        min_k: params.min_k,
        max_k: params.max_k,
        rounds: params.rounds,
        seed: params.seed,
    };
    memoised(data, method, || xmeans_uncached(data, params))
}

pub(super) fn xmeans_uncached(data: &Array2<f64>, params: &XMeansParams) -> Result<Clustering> {
    if params.min_k == 0 || params.max_k < params.min_k {
        return Err(HarError::InvalidParameter {
            name: "x-means k range",
            reason: format!("{}..{} is empty", params.min_k, params.max_k),
        });
    }
    let norm = normalise(data);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(params.seed);
    let mut current = kmeans_with(&norm, params.min_k, params.seed, None)?;
    for _ in 0..params.rounds {
        if current.k() >= params.max_k {
            break;
        }
        // candidate splits, with the BIC gain of each
        let mut candidates = Vec::new();
        for c in 0..current.k() {
            let members: Vec<usize> = (0..norm.nrows())
                .filter(|&i| current.labels[i] == c)
                .collect();
            if members.len() < 3 {
                continue;
            }
            let points = norm.select(Axis(0), &members);
            let centre = current.centroids.row(c);
            let parent_distortion = distortion(&points, centre);
            let parent_bic = bic(&[(members.len(), parent_distortion)], points.ncols());
            let variance = parent_distortion / (members.len() as f64 - 1.0);
            let mut r: Array1<f64> = (0..points.ncols())
                .map(|_| rng.gen_range(-1.0..1.0))
                .collect();
            let len = r.dot(&r).sqrt().max(1e-12);
            r *= variance.sqrt() / len;
            let mut init = Array2::zeros((2, points.ncols()));
            init.row_mut(0).assign(&(&centre + &r));
            init.row_mut(1).assign(&(&centre - &r));
            let children = lloyd(&points, init, 100);
            if children.k() < 2 || children.labels.iter().all(|&l| l == children.labels[0]) {
                continue;
            }
            let parts: Vec<(usize, f64)> = (0..2)
                .map(|h| {
                    let idx: Vec<usize> = (0..points.nrows())
                        .filter(|&i| children.labels[i] == h)
                        .collect();
                    (
                        idx.len(),
                        distortion(&points.select(Axis(0), &idx), children.centroids.row(h)),
                    )
                })
                .collect();
            let child_bic = bic(&parts, points.ncols());
            if child_bic > parent_bic {
                candidates.push((child_bic - parent_bic, c, children.centroids));
            }
        }
        if candidates.is_empty() {
            break;
        }
        candidates.sort_by(|a, b| b.0.total_cmp(&a.0));
        let room = params.max_k - current.k();
        let split: Vec<_> = candidates.into_iter().take(room).collect();
        let mut rows: Vec<Array1<f64>> = Vec::new();
        for c in 0..current.k() {
            match split.iter().find(|s| s.1 == c) {
                Some((_, _, kids)) => {
                    rows.push(kids.row(0).to_owned());
                    rows.push(kids.row(1).to_owned());
                }
                None => rows.push(current.centroids.row(c).to_owned()),
            }
        }
        let mut init = Array2::zeros((rows.len(), norm.ncols()));
        for (i, r) in rows.iter().enumerate() {
            init.row_mut(i).assign(r);
        }
        current = kmeans_with(&norm, rows.len(), params.seed, Some(init))?;
    }
    // centroids back in the original space: the mean of each cluster's original rows
    let k = current.k();
    let mut centroids = Array2::zeros((k, data.ncols()));
    let mut counts = vec![0usize; k];
    for (i, &l) in current.labels.iter().enumerate() {
        let mut row = centroids.row_mut(l);
        row += &data.row(i);
        counts[l] += 1;
    }
    for (l, n) in counts.iter().enumerate() {
        if *n > 0 {
            let mut row = centroids.row_mut(l);
            row /= *n as f64;
        }
    }
    Ok(Clustering {
        centroids,
        labels: current.labels,
    })
}

/// Lloyd's iterations from given centres (the local 2-means of a split: a handful of points,
/// where a general-purpose parallel K-means costs more in overhead than in work). An emptied
/// centre keeps its position.
fn lloyd(points: &Array2<f64>, mut centres: Array2<f64>, max_iter: usize) -> Clustering {
    let k = centres.nrows();
    let mut labels = vec![usize::MAX; points.nrows()];
    for _ in 0..max_iter {
        let mut changed = false;
        for (i, p) in points.rows().into_iter().enumerate() {
            let mut best = (f64::INFINITY, 0);
            for (c, centre) in centres.rows().into_iter().enumerate() {
                let d: f64 = p
                    .iter()
                    .zip(centre.iter())
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum();
                if d < best.0 {
                    best = (d, c);
                }
            }
            if labels[i] != best.1 {
                labels[i] = best.1;
                changed = true;
            }
        }
        if !changed {
            break;
        }
        let mut sums = Array2::<f64>::zeros(centres.raw_dim());
        let mut counts = vec![0usize; k];
        for (i, &l) in labels.iter().enumerate() {
            let mut row = sums.row_mut(l);
            row += &points.row(i);
            counts[l] += 1;
        }
        for (c, &n) in counts.iter().enumerate() {
            if n > 0 {
                let mean = &sums.row(c) / n as f64;
                centres.row_mut(c).assign(&mean);
            }
        }
    }
    Clustering {
        centroids: centres,
        labels,
    }
}

/// Each attribute scaled to [0, 1] by the data's own min and max (constant attributes become 0).
fn normalise(data: &Array2<f64>) -> Array2<f64> {
    let mut out = data.clone();
    for mut col in out.columns_mut() {
        let (lo, hi) = col
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        let span = hi - lo;
        col.mapv_inplace(|v| if span > 0.0 { (v - lo) / span } else { 0.0 });
    }
    out
}

/// Sum of Euclidean (unsquared) distances of the rows to `centre`.
fn distortion(points: &Array2<f64>, centre: ArrayView1<f64>) -> f64 {
    points
        .rows()
        .into_iter()
        .map(|r| (&r - &centre).mapv(|v| v * v).sum().sqrt())
        .sum()
}

/// Weka's BIC of a set of clusters given as (size, distortion), in `dims` dimensions.
fn bic(clusters: &[(usize, f64)], dims: usize) -> f64 {
    let k = clusters.len();
    let params = (k - 1) + k * dims + k;
    let total: usize = clusters.iter().map(|c| c.0).sum();
    let mut loglike = 0.0;
    for &(n, dist) in clusters {
        if n > 1 {
            let nf = n as f64;
            let variance = (dist / (nf - 1.0)).max(1e-300);
            let p1 = -(nf / 2.0) * (2.0 * std::f64::consts::PI).ln();
            // Weka divides an int here: keep its integer division
            let p2 = -(((n * dims) / 2) as f64) * variance.ln();
            let p3 = -(nf - 1.0) / 2.0;
            let p4 = nf * nf.ln();
            loglike += p1 + p2 + p3 + p4;
        }
    }
    let t = total.max(1) as f64;
    loglike - t * t.ln() - (params as f64 / 2.0) * t.ln()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_distr::{Distribution, Normal};

    fn blobs(n_blobs: usize, per: usize, dims: usize, seed: u64) -> Array2<f64> {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let noise = Normal::new(0.0, 0.3).unwrap();
        let centres: Vec<Vec<f64>> = (0..n_blobs)
            .map(|_| (0..dims).map(|_| rng.gen_range(-10.0..10.0)).collect())
            .collect();
        let mut rows = Vec::new();
        for c in &centres {
            for _ in 0..per {
                rows.extend(c.iter().map(|v| v + noise.sample(&mut rng)));
            }
        }
        Array2::from_shape_vec((n_blobs * per, dims), rows).unwrap()
    }

    #[test]
    fn finds_the_number_of_separated_blobs() {
        for (n, dims) in [(2, 3), (3, 5), (4, 6), (3, 42)] {
            let data = blobs(n, 40, dims, n as u64 * 7 + dims as u64);
            let params = XMeansParams {
                rounds: 3,
                ..XMeansParams::default()
            };
            let cl = xmeans(&data, &params).unwrap();
            assert_eq!(cl.k(), n, "{n} blobs in {dims} dimensions");
            // each blob in one cluster
            for b in 0..n {
                let l = cl.labels[b * 40];
                assert!(cl.labels[b * 40..(b + 1) * 40].iter().all(|&x| x == l));
            }
        }
    }

    #[test]
    fn one_blob_stays_at_the_minimum() {
        let data = blobs(1, 80, 4, 3);
        let cl = xmeans(&data, &XMeansParams::default()).unwrap();
        assert_eq!(cl.k(), 2);
    }

    #[test]
    fn centroids_are_in_the_original_space() {
        let data = blobs(2, 30, 3, 11);
        let cl = xmeans(&data, &XMeansParams::default()).unwrap();
        let mean0 = data
            .select(
                Axis(0),
                &(0..60).filter(|&i| cl.labels[i] == 0).collect::<Vec<_>>(),
            )
            .mean_axis(Axis(0))
            .unwrap();
        assert!((&mean0 - &cl.centroids.row(0)).mapv(f64::abs).sum() < 1e-9);
    }

    #[test]
    fn bic_prefers_two_clusters_for_two_far_groups() {
        // parent: 20 points with large spread; children: two tight groups
        let parent = bic(&[(20, 20.0 * 0.5)], 2);
        let children = bic(&[(10, 10.0 * 0.01), (10, 10.0 * 0.01)], 2);
        assert!(children > parent);
    }
}
