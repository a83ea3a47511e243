//! Key poses: K-means (linfa-clustering's algorithm, ours bit for bit) and X-means (ours, after
//! Weka's) over a sample's frames.

mod direct;
mod kmeans;
mod lloyd;
mod memo;
mod nearest;
mod xmeans;

pub use direct::cluster_uncached;
pub use kmeans::kmeans;
pub use memo::{
    memoised_frames, memoised_gram, memoised_vector, KeyPoseMemo, Method as ClusterMethod,
};
pub use xmeans::{xmeans, XMeansParams};

use ndarray::Array2;

/// A clustering of one sample's frames.
#[derive(Debug, Clone, PartialEq)]
pub struct Clustering {
    /// One centroid per cluster (rows), in the feature space of the input.
    pub centroids: Array2<f64>,
    /// The cluster of each input row.
    pub labels: Vec<usize>,
}

impl Clustering {
    /// Number of clusters.
    pub fn k(&self) -> usize {
        self.centroids.nrows()
    }
}
