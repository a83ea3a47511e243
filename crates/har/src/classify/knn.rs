//! k nearest neighbours (Euclidean) through linfa-nn's linear search; majority vote, ties to
//! the nearer neighbour's class.

use crate::error::{HarError, Result};
use linfa_nn::distance::L2Dist;
use linfa_nn::{LinearSearch, NearestNeighbour};
use ndarray::{Array2, ArrayView1};
use serde::{Deserialize, Serialize};

/// A k-NN classifier: its training rows and labels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Knn {
    x: Array2<f64>,
    y: Vec<usize>,
    n_classes: usize,
    k: usize,
}

impl Knn {
    /// Keep the training data.
    pub fn new(x: Array2<f64>, y: Vec<usize>, n_classes: usize, k: usize) -> Result<Self> {
        if k == 0 {
            return Err(HarError::InvalidParameter {
                name: "knn k",
                reason: "must be at least 1".into(),
            });
        }
        Ok(Self { x, y, n_classes, k })
    }

    /// Vote fractions of the k nearest training rows.
    pub fn scores(&self, x: ArrayView1<f64>) -> Vec<f64> {
        let mut votes = vec![0.0; self.n_classes];
        let k = self.k.min(self.x.nrows());
        let Ok(index) = LinearSearch::new().from_batch(&self.x, L2Dist) else {
            return votes;
        };
        let Ok(found) = index.k_nearest(x, k) else {
            return votes;
        };
        // nearest first: a decreasing bonus breaks ties towards nearer neighbours
        for (rank, (_, i)) in found.iter().enumerate() {
            votes[self.y[*i]] += 1.0 + 1e-6 * (k - rank) as f64;
        }
        let total: f64 = votes.iter().sum();
        if total > 0.0 {
            votes.iter_mut().for_each(|v| *v /= total);
        }
        votes
    }
}
