//! k nearest neighbours (Euclidean), majority vote, ties to the nearer neighbour's class.
//! Our own linear scan rather than linfa-nn's: with partial-distance pruning (a row is dropped
//! as soon as its running sum exceeds the k-th best) it is several times faster for the small
//! k and high dimensions of key-pose windows, and needs no index built per query.

use crate::error::{HarError, Result};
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

    /// The k nearest training rows, nearest first, as (squared distance, row).
    fn nearest(&self, x: ArrayView1<f64>) -> Vec<(f64, usize)> {
        let k = self.k.min(self.x.nrows());
        let query: Vec<f64> = x.iter().copied().collect();
        let mut best: Vec<(f64, usize)> = Vec::with_capacity(k + 1);
        for (i, row) in self.x.rows().into_iter().enumerate() {
            let bound = if best.len() == k {
                best[k - 1].0
            } else {
                f64::INFINITY
            };
            let mut d = 0.0;
            let mut pruned = false;
            for (chunk_row, chunk_q) in row.as_slice().unwrap_or(&[]).chunks(8).zip(query.chunks(8))
            {
                d += chunk_row
                    .iter()
                    .zip(chunk_q)
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum::<f64>();
                if d >= bound {
                    pruned = true;
                    break;
                }
            }
            if pruned || row.len() != query.len() {
                continue;
            }
            let at = best.partition_point(|(bd, _)| *bd <= d);
            best.insert(at, (d, i));
            best.truncate(k);
        }
        best
    }

    /// The distance (Euclidean) from `x` to the nearest training row of each class; infinite
    /// for a class with no rows. One scan, each row pruned against its own class's best so far.
    pub fn class_distances(&self, x: ArrayView1<f64>) -> Vec<f64> {
        let query: Vec<f64> = x.iter().copied().collect();
        let mut best = vec![f64::INFINITY; self.n_classes];
        for (row, &y) in self.x.rows().into_iter().zip(&self.y) {
            let Some(bound) = best.get(y).copied() else {
                continue;
            };
            let Some(values) = row.as_slice() else {
                continue;
            };
            if values.len() != query.len() {
                continue;
            }
            let mut d = 0.0;
            let mut pruned = false;
            for (chunk_row, chunk_q) in values.chunks(8).zip(query.chunks(8)) {
                d += chunk_row
                    .iter()
                    .zip(chunk_q)
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum::<f64>();
                if d >= bound {
                    pruned = true;
                    break;
                }
            }
            if !pruned {
                best[y] = d;
            }
        }
        best.iter().map(|d| d.sqrt()).collect()
    }

    /// Vote fractions of the k nearest training rows.
    pub fn scores(&self, x: ArrayView1<f64>) -> Vec<f64> {
        let mut votes = vec![0.0; self.n_classes];
        let found = self.nearest(x);
        let k = found.len();
        // nearest first: a decreasing bonus breaks ties towards nearer neighbours
        for (rank, (_, i)) in found.iter().enumerate() {
            votes[self.y[*i]] += 1.0 + 1e-6 * (k - rank) as f64;
        }
        crate::classify::normalise(&mut votes);
        votes
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn class_distances_are_the_nearest_row_of_each_class() {
        let x =
            Array2::from_shape_vec((4, 2), vec![0.0, 0.0, 3.0, 4.0, 10.0, 0.0, 1.0, 0.0]).unwrap();
        let knn = Knn::new(x, vec![0, 1, 1, 0], 3, 1).unwrap();
        let d = knn.class_distances(ndarray::arr1(&[0.0, 0.0]).view());
        assert_eq!(d[0], 0.0);
        assert!((d[1] - 5.0).abs() < 1e-12, "{d:?}");
        assert!(d[2].is_infinite(), "a class with no rows: {d:?}");
    }

    #[test]
    fn nearest_rows_match_a_full_sort() {
        let rows: Vec<f64> = (0..200).map(|i| ((i * 37) % 101) as f64 / 7.0).collect();
        let x = Array2::from_shape_vec((20, 10), rows).unwrap();
        let y: Vec<usize> = (0..20).map(|i| i % 3).collect();
        let knn = Knn::new(x.clone(), y, 3, 4).unwrap();
        let q = ndarray::Array1::from_iter((0..10).map(|i| i as f64 / 3.0));
        let mut all: Vec<(f64, usize)> = x
            .rows()
            .into_iter()
            .enumerate()
            .map(|(i, r)| {
                (
                    r.iter().zip(q.iter()).map(|(a, b)| (a - b) * (a - b)).sum(),
                    i,
                )
            })
            .collect();
        all.sort_by(|a, b| a.0.total_cmp(&b.0));
        let got: Vec<usize> = knn.nearest(q.view()).iter().map(|p| p.1).collect();
        let want: Vec<usize> = all[..4].iter().map(|p| p.1).collect();
        assert_eq!(got, want);
    }
}
