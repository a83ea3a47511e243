//! k nearest neighbours (Euclidean), majority vote, ties to the nearer neighbour's class.
//! Our own linear scan rather than linfa-nn's: with partial-distance pruning (a row is dropped
//! as soon as its running sum exceeds the k-th best) it is several times faster for the small
//! k and high dimensions of key-pose windows, and needs no index built per query. The scan runs
//! over blocks of [`LANES`] rows at once, their values interleaved, so that the compiler can use
//! vector instructions across rows while each row's sum keeps the order (and the bits) of a
//! row-by-row scan.

use crate::error::{HarError, Result};
use ndarray::{Array2, ArrayView1};
use serde::{Deserialize, Serialize};
use std::cmp::Ordering;

/// A k-NN classifier: its training rows and labels.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Knn {
    x: Array2<f64>,
    y: Vec<usize>,
    n_classes: usize,
    k: usize,
    /// Derived from `y` (see [`Knn::classes_with_rows`]), not stored.
    #[serde(skip)]
    with_rows: std::sync::OnceLock<Vec<bool>>,
    /// Derived from `x` (see [`Knn::blocks`]), not stored.
    #[serde(skip)]
    blocks: std::sync::OnceLock<Vec<[f64; LANES]>>,
}

/// Rows scanned at once.
const LANES: usize = 4;

/// Values per partial sum before the pruning check.
const CHUNK: usize = 8;

impl Knn {
    /// Keep the training data.
    pub fn new(x: Array2<f64>, y: Vec<usize>, n_classes: usize, k: usize) -> Result<Self> {
        if k == 0 {
            return Err(HarError::InvalidParameter {
                name: "knn k",
                reason: "must be at least 1".into(),
            });
        }
        Ok(Self {
            x,
            y,
            n_classes,
            k,
            with_rows: std::sync::OnceLock::new(),
            blocks: std::sync::OnceLock::new(),
        })
    }

    /// The k nearest training rows, nearest first, as (squared distance, row).
    fn nearest(&self, x: ArrayView1<f64>) -> Vec<(f64, usize)> {
        self.nearest_n(x, self.k)
    }

    /// The training rows in blocks of [`LANES`]: block b, value j holds value j of rows
    /// `LANES·b ..`; missing rows of the last block are NaN (never nearer than anything).
    fn blocks(&self) -> &[[f64; LANES]] {
        self.blocks.get_or_init(|| {
            let (rows, dim) = self.x.dim();
            let mut out = vec![[f64::NAN; LANES]; rows.div_ceil(LANES) * dim];
            for (i, row) in self.x.rows().into_iter().enumerate() {
                let (b, lane) = (i / LANES, i % LANES);
                for (j, v) in row.iter().enumerate() {
                    out[b * dim + j][lane] = *v;
                }
            }
            out
        })
    }

    /// The `n` nearest training rows, nearest first, as (squared distance, row). Each row's
    /// squared distance is summed in chunks of [`CHUNK`] values and the row is dropped once the
    /// running sum reaches the n-th best distance so far (ties go to the earlier row).
    fn nearest_n(&self, x: ArrayView1<f64>, n: usize) -> Vec<(f64, usize)> {
        let (rows, dim) = self.x.dim();
        let k = n.min(rows);
        let mut best: Vec<(f64, usize)> = Vec::with_capacity(k + 1);
        if x.len() != dim || k == 0 {
            return best;
        }
        let query: Vec<f64> = x.iter().copied().collect();
        for (b, block) in self.blocks().chunks(dim.max(1)).enumerate() {
            let bound = if best.len() == k {
                best[k - 1].0
            } else {
                f64::INFINITY
            };
            let mut d = [0.0; LANES];
            for (values, q) in block.chunks(CHUNK).zip(query.chunks(CHUNK)) {
                let mut part = [0.0; LANES];
                for (v, q) in values.iter().zip(q) {
                    for lane in 0..LANES {
                        let t = v[lane] - q;
                        part[lane] += t * t;
                    }
                }
                for lane in 0..LANES {
                    d[lane] += part[lane];
                }
                // not below the bound: a NaN lane (no row) counts as dropped
                if d.iter()
                    .all(|v| v.partial_cmp(&bound) != Some(Ordering::Less))
                {
                    break;
                }
            }
            // in row order, against the bound as the rows before them left it
            for (lane, &dist) in d.iter().enumerate() {
                let i = b * LANES + lane;
                let bound = if best.len() == k {
                    best[k - 1].0
                } else {
                    f64::INFINITY
                };
                if i >= rows || dist.partial_cmp(&bound) != Some(Ordering::Less) {
                    continue;
                }
                let at = best.partition_point(|(bd, _)| *bd <= dist);
                best.insert(at, (dist, i));
                best.truncate(k);
            }
        }
        best
    }

    /// Per class, whether it has training rows (worked out once, on first use).
    fn classes_with_rows(&self) -> &[bool] {
        self.with_rows.get_or_init(|| {
            let mut present = vec![false; self.n_classes];
            for &y in &self.y {
                if let Some(p) = present.get_mut(y) {
                    *p = true;
                }
            }
            present
        })
    }

    /// Neighbours that vote.
    pub fn k(&self) -> usize {
        self.k
    }

    /// Per class, the distance to its nearest row among the `n` rows nearest to `x`; a class
    /// with none of them gets the `n`-th nearest distance, a lower bound of its own (so that a
    /// softmax over negated distances never overstates the near classes); infinite for a class
    /// with no rows at all. The near classes' exact distances at about the cost of one pruned
    /// scan.
    pub fn near_class_distances(&self, x: ArrayView1<f64>, n: usize) -> Vec<f64> {
        let near = self.nearest_n(x, n.max(1));
        let floor = if near.len() < n.max(1) {
            f64::INFINITY // every row is among them: the others have no rows
        } else {
            near.last().map_or(f64::INFINITY, |l| l.0.sqrt())
        };
        let mut out: Vec<f64> = self
            .classes_with_rows()
            .iter()
            .map(|&p| if p { floor } else { f64::INFINITY })
            .collect();
        for (d, i) in near {
            if let Some(o) = self.y.get(i).and_then(|&y| out.get_mut(y)) {
                if d.sqrt() < *o {
                    *o = d.sqrt();
                }
            }
        }
        out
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
    fn near_class_distances_are_exact_for_near_classes_and_bounded_for_the_rest() {
        let x =
            Array2::from_shape_vec((4, 2), vec![0.0, 0.0, 3.0, 4.0, 10.0, 0.0, 1.0, 0.0]).unwrap();
        let knn = Knn::new(x, vec![0, 1, 1, 0], 3, 1).unwrap();
        let q = ndarray::arr1(&[0.0, 0.0]);
        let all = knn.near_class_distances(q.view(), 4);
        assert_eq!(all[0], 0.0);
        assert!((all[1] - 5.0).abs() < 1e-12, "{all:?}");
        assert!(all[2].is_infinite(), "a class with no rows: {all:?}");
        let two = knn.near_class_distances(q.view(), 2);
        assert_eq!(
            two[0], 0.0,
            "rows 0 and 3 are the two nearest, both class 0: {two:?}"
        );
        assert_eq!(
            two[1], 1.0,
            "class 1 is at least as far as the 2nd nearest: {two:?}"
        );
        assert!(two[2].is_infinite(), "{two:?}");
        assert_eq!(knn.near_class_distances(q.view(), 3), all);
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
