//! Clustering by a [`Method`] without consulting any memo.

use super::memo::Method;
use super::Clustering;
use crate::error::Result;
use ndarray::Array2;

/// `data` clustered by `method`, never from the memo (what [`memoised_frames`](super::memoised_frames) computes on a miss, stored under its own key).
pub fn cluster_uncached(data: &Array2<f64>, method: Method) -> Result<Clustering> {
    match method {
        Method::KMeans { k, seed } => super::kmeans::kmeans_with(data, k, seed, None),
        Method::XMeans {
            min_k,
            max_k,
            rounds,
            seed,
        } => super::xmeans::xmeans_uncached(
            data,
            &super::XMeansParams {
                min_k,
                max_k,
                rounds,
                seed,
            },
        ),
    }
}
