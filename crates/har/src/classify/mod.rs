//! Instance classifiers: one-vs-one linear SVM (over linfa-svm), k-NN (ours, a pruned scan) and random
//! forest (linfa-ensemble), behind one enum, with min-max input scaling; and a one-vs-rest linear
//! SVM whose decision values add up across models (`ovr`).

mod forest;
mod gram;
mod knn;
mod ovr;
mod svm;

pub use forest::Forest;
pub use knn::Knn;
pub use ovr::OvrSvm;
pub use svm::OvoSvm;

use crate::error::{HarError, Result};
use ndarray::{Array1, Array2, ArrayView1};
use serde::{Deserialize, Serialize};

/// Which classifier, with its hyperparameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum ClassifierKind {
    /// Multiclass linear SVM, one-vs-one voting (the thesis: Weka SMO, C = 1).
    Svm {
        /// Soft-margin penalty.
        c: f64,
    },
    /// k nearest neighbours, Euclidean, majority vote.
    Knn {
        /// Neighbours.
        k: usize,
    },
    /// Random forest of decision trees.
    Forest {
        /// Trees.
        trees: usize,
    },
}

impl ClassifierKind {
    /// A short name such as `svm(c=1)`.
    pub fn label(&self) -> String {
        match self {
            Self::Svm { c } => format!("svm(c={c})"),
            Self::Knn { k } => format!("knn(k={k})"),
            Self::Forest { trees } => format!("forest(trees={trees})"),
        }
    }

    /// Parse `svm`, `svm:C`, `knn`, `knn:K`, `forest`, `forest:TREES`.
    pub fn parse(s: &str) -> Option<Self> {
        let (name, arg) = match s.split_once(':') {
            Some((n, a)) => (n, Some(a)),
            None => (s, None),
        };
        match name {
            "svm" => Some(Self::Svm {
                c: arg.map_or(Some(1.0), |a| a.parse().ok())?,
            }),
            "knn" => Some(Self::Knn {
                k: arg.map_or(Some(1), |a| a.parse().ok())?,
            }),
            "forest" => Some(Self::Forest {
                trees: arg.map_or(Some(100), |a| a.parse().ok())?,
            }),
            _ => None,
        }
    }
}

/// Per-attribute min-max scaling to [0, 1], fitted on training rows (Weka's default for SMO).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MinMax {
    lo: Vec<f64>,
    span: Vec<f64>,
}

impl MinMax {
    /// Fit on the rows of `x`.
    pub fn fit(x: &Array2<f64>) -> Self {
        let mut lo = vec![f64::INFINITY; x.ncols()];
        let mut hi = vec![f64::NEG_INFINITY; x.ncols()];
        for row in x.rows() {
            for (j, &v) in row.iter().enumerate() {
                lo[j] = lo[j].min(v);
                hi[j] = hi[j].max(v);
            }
        }
        let span = lo
            .iter()
            .zip(&hi)
            .map(|(l, h)| if h > l { h - l } else { 1.0 })
            .collect();
        let lo = lo
            .into_iter()
            .map(|l| if l.is_finite() { l } else { 0.0 })
            .collect();
        Self { lo, span }
    }

    /// Scale rows in place.
    pub fn apply(&self, x: &mut Array2<f64>) {
        for mut row in x.rows_mut() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = (*v - self.lo[j]) / self.span[j];
            }
        }
    }

    /// Number of attributes.
    pub fn dim(&self) -> usize {
        self.lo.len()
    }

    /// One row scaled, checked to have [`Self::dim`] values.
    pub fn scaled_row(&self, row: &[f64]) -> Result<Array1<f64>> {
        if row.len() != self.dim() {
            return Err(HarError::InvalidParameter {
                name: "feature vector",
                reason: format!("{} values, the model takes {}", row.len(), self.dim()),
            });
        }
        Ok(Array1::from_iter(
            row.iter()
                .zip(self.lo.iter().zip(&self.span))
                .map(|(v, (lo, span))| (v - lo) / span),
        ))
    }
}

/// A trained classifier over scaled instances.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Classifier {
    /// One-vs-one linear SVM.
    Svm(OvoSvm),
    /// k-NN.
    Knn(Knn),
    /// Random forest (stored as its training data and seed, refitted on load).
    Forest(Forest),
}

impl Classifier {
    /// Train on rows `x` with labels `y` in `0..n_classes`.
    pub fn train(
        kind: ClassifierKind,
        x: &Array2<f64>,
        y: &[usize],
        n_classes: usize,
        seed: u64,
    ) -> Result<Self> {
        if x.nrows() == 0 || x.nrows() != y.len() {
            return Err(HarError::NotEnoughData(format!(
                "{} rows and {} labels",
                x.nrows(),
                y.len()
            )));
        }
        if let Some(bad) = y.iter().find(|&&l| l >= n_classes) {
            return Err(HarError::InvalidParameter {
                name: "label",
                reason: format!("{bad} is not below the class count {n_classes}"),
            });
        }
        Ok(match kind {
            ClassifierKind::Svm { c } => Self::Svm(OvoSvm::train(x, y, n_classes, c)?),
            ClassifierKind::Knn { k } => Self::Knn(Knn::new(x.clone(), y.to_vec(), n_classes, k)?),
            ClassifierKind::Forest { trees } => Self::Forest(Forest::train(
                x.clone(),
                y.to_vec(),
                n_classes,
                trees,
                seed,
            )?),
        })
    }

    /// A score per class (votes, normalised to sum to 1).
    pub fn scores(&self, x: ArrayView1<f64>) -> Vec<f64> {
        match self {
            Self::Svm(m) => m.scores(x),
            Self::Knn(m) => m.scores(x),
            Self::Forest(m) => m.scores(x),
        }
    }

    /// The predicted class.
    pub fn predict(&self, x: ArrayView1<f64>) -> usize {
        argmax(&self.scores(x))
    }
}

/// Scale non-negative scores to sum to 1 (all zero stays all zero).
pub fn normalise(scores: &mut [f64]) {
    let total: f64 = scores.iter().sum();
    if total > 0.0 {
        scores.iter_mut().for_each(|v| *v /= total);
    }
}

/// Index of the largest value (the first one on ties).
pub fn argmax(v: &[f64]) -> usize {
    let mut best = 0;
    for (i, &s) in v.iter().enumerate() {
        if s > v[best] {
            best = i;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three separable classes in 2-D, and the middle of each.
    fn three_classes() -> (Array2<f64>, Vec<usize>) {
        let mut rows = vec![];
        let mut y = vec![];
        let centres = [[0.0, 0.0], [4.0, 0.0], [2.0, 4.0]];
        for (c, m) in centres.iter().enumerate() {
            for i in 0..15 {
                let a = i as f64 * 0.7;
                rows.extend([m[0] + 0.5 * a.sin(), m[1] + 0.5 * a.cos()]);
                y.push(c);
            }
        }
        (Array2::from_shape_vec((45, 2), rows).unwrap(), y)
    }

    #[test]
    fn every_classifier_separates_three_classes() {
        let (x, y) = three_classes();
        for kind in [
            ClassifierKind::Svm { c: 1.0 },
            ClassifierKind::Knn { k: 3 },
            ClassifierKind::Forest { trees: 20 },
        ] {
            let m = Classifier::train(kind, &x, &y, 3, 5).unwrap();
            for (row, &label) in x.rows().into_iter().zip(&y) {
                assert_eq!(m.predict(row), label, "{kind:?}");
            }
            let probe = ndarray::arr1(&[2.0, 3.9]);
            assert_eq!(m.predict(probe.view()), 2, "{kind:?}");
            let s = m.scores(probe.view());
            assert!((s.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        }
    }

    #[test]
    fn min_max_maps_training_range_to_unit_interval() {
        let (mut x, _) = three_classes();
        let mm = MinMax::fit(&x);
        mm.apply(&mut x);
        for col in x.columns() {
            let lo = col.iter().cloned().fold(f64::INFINITY, f64::min);
            let hi = col.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            assert!(lo.abs() < 1e-12 && (hi - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn kinds_parse() {
        assert_eq!(
            ClassifierKind::parse("svm"),
            Some(ClassifierKind::Svm { c: 1.0 })
        );
        assert_eq!(
            ClassifierKind::parse("knn:5"),
            Some(ClassifierKind::Knn { k: 5 })
        );
        assert_eq!(
            ClassifierKind::parse("forest:10"),
            Some(ClassifierKind::Forest { trees: 10 })
        );
        assert_eq!(ClassifierKind::parse("svm:x"), None);
        assert_eq!(ClassifierKind::parse("tree"), None);
    }
}
