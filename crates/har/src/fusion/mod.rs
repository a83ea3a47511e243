//! Fusing modalities (thesis ch. 7): each modality gives a decision (a score per class) and the
//! decisions are combined with weights learned inside the training folds ([`combine`],
//! [`choose_weight`]); feature-level fusion instead joins the modalities' feature vectors and
//! trains one classifier on them ([`VectorModel`] over [`join_features`]); the room the person is
//! in weighs the decision by what was done there in training ([`location::LocationPrior`]).
//! [`MultimodalModel`] is the trained decision-level model the live recognizer runs.

pub mod location;
mod model;

pub use model::{skeleton_votes, FusedDecision, Modalities, MultimodalModel, SkeletonPart};

use crate::classify::{argmax, normalise, Classifier, ClassifierKind, MinMax};
use crate::error::{HarError, Result};
use ndarray::Array2;
use serde::{Deserialize, Serialize};

/// A classifier over fixed-length feature vectors (a whole sequence's, or a window's): min-max
/// scaling fitted on the training rows, then one of [`Classifier`]'s kinds.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct VectorModel {
    scaler: MinMax,
    classifier: Classifier,
}

impl VectorModel {
    /// Train on `rows` (all the same length) with labels in `0..n_classes`.
    pub fn train(
        rows: &[impl AsRef<[f64]>],
        labels: &[usize],
        n_classes: usize,
        kind: ClassifierKind,
        seed: u64,
    ) -> Result<Self> {
        let x = matrix(rows)?;
        let scaler = MinMax::fit(&x);
        let mut x = x;
        scaler.apply(&mut x);
        let classifier = Classifier::train(kind, &x, labels, n_classes, seed)?;
        Ok(Self { scaler, classifier })
    }

    /// A score per class (summing to 1) for one feature vector.
    pub fn scores(&self, row: &[f64]) -> Result<Vec<f64>> {
        let x = self.scaler.scaled_row(row)?;
        Ok(self.classifier.scores(x.view()))
    }
}

/// Rows of one length as a matrix (an error names what is wrong).
pub(crate) fn matrix(rows: &[impl AsRef<[f64]>]) -> Result<Array2<f64>> {
    let dim = rows.first().map_or(0, |r| r.as_ref().len());
    if rows.is_empty() || dim == 0 || rows.iter().any(|r| r.as_ref().len() != dim) {
        return Err(HarError::NotEnoughData(
            "training needs feature vectors, all of one length".into(),
        ));
    }
    let mut values = Vec::with_capacity(rows.len() * dim);
    for r in rows {
        values.extend_from_slice(r.as_ref());
    }
    Array2::from_shape_vec((rows.len(), dim), values).map_err(|e| HarError::Numerical {
        stage: "feature matrix",
        reason: e.to_string(),
    })
}

/// Feature-level fusion: the modalities' vectors side by side. A modality that is missing
/// (`None`) takes `fill`, its training mean, so that the classifier sees an uninformative value
/// rather than a zero it was never trained on.
pub fn join_features(parts: &[(Option<&[f64]>, &[f64])]) -> Vec<f64> {
    let mut out = Vec::new();
    for (value, fill) in parts {
        out.extend_from_slice(value.unwrap_or(fill));
    }
    out
}

/// The mean of each column of `rows` (the fill of a missing modality in [`join_features`]).
pub fn column_means(rows: &[Vec<f64>]) -> Vec<f64> {
    let dim = rows.first().map_or(0, Vec::len);
    let mut m = vec![0.0; dim];
    for r in rows {
        for (a, v) in m.iter_mut().zip(r) {
            *a += v;
        }
    }
    let n = rows.len().max(1) as f64;
    m.iter_mut().for_each(|a| *a /= n);
    m
}

/// One modality's decision: a probability per class and how much of the time being decided it
/// saw (0 to 1: a skeleton lost for half the window saw 0.5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Decision {
    /// Probability per class (calibrated, [`Calibration`]), summing to 1.
    pub probabilities: Vec<f64>,
    /// Share of the window the modality covered.
    pub coverage: f64,
}

/// The floor under a probability before its logarithm: a class one modality rules out entirely
/// can still win when the other is sure of it.
pub const PROBABILITY_FLOOR: f64 = 1e-4;

/// Decision-level fusion, log-linear pooling: each class's fused score is the product of the
/// decisions' probabilities, each raised to its weight (learned, see [`choose_weight`]) times its
/// coverage, normalised to sum to 1. A modality that saw nothing (coverage 0, or no decision)
/// does not count; when every decision left has weight 0, they count equally (a modality the
/// weights ignore still answers alone). With no decision at all the scores are all zero.
pub fn combine(decisions: &[(f64, Option<&Decision>)], n_classes: usize) -> Vec<f64> {
    let present: Vec<(f64, &Decision)> = decisions
        .iter()
        .filter_map(|(w, d)| d.map(|d| (*w, d)))
        .filter(|(_, d)| d.coverage > 0.0)
        .collect();
    if present.is_empty() {
        return vec![0.0; n_classes];
    }
    let effective: Vec<f64> = present
        .iter()
        .map(|(w, d)| w.max(0.0) * d.coverage.min(1.0))
        .collect();
    let total: f64 = effective.iter().sum();
    let weights: Vec<f64> = if total > 0.0 {
        effective.iter().map(|w| w / total).collect()
    } else {
        vec![1.0 / present.len() as f64; present.len()]
    };
    let mut log = vec![0.0; n_classes];
    for ((_, d), w) in present.iter().zip(&weights) {
        for (l, p) in log.iter_mut().zip(&d.probabilities) {
            *l += w * p.max(PROBABILITY_FLOOR).ln();
        }
    }
    softmax(&log, 1.0)
}

/// The sharpnesses [`fit_fused_sharpness`] tries on a fused decision's log-probabilities (1 is
/// log-linear pooling as it is).
pub const FUSED_SHARPNESS_GRID: [f64; 12] = [
    0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0, 2.5, 3.0, 3.5, 4.0, 5.0,
];

/// [`combine`]'s probabilities raised to `sharpness` and normalised, when more than one
/// decision counted (a single decision keeps its own calibration).
pub fn sharpen(probabilities: &[f64], sharpness: f64, decisions: usize) -> Vec<f64> {
    if decisions < 2 || sharpness == 1.0 {
        return probabilities.to_vec();
    }
    let log: Vec<f64> = probabilities
        .iter()
        .map(|p| p.max(f64::MIN_POSITIVE).ln())
        .collect();
    softmax(&log, sharpness)
}

/// The sharpness of fused decisions: log-linear pooling with weights summing to 1 is a geometric
/// mean, no surer than either modality, while two modalities that agree deserve more. Fitted,
/// as [`Calibration::fit`] is, on held-out samples' calibrated probabilities of both modalities
/// (`first`, `second`, pooled with weight `w`) by the highest mean log probability of their true
/// classes over [`FUSED_SHARPNESS_GRID`]; it never changes which class wins.
pub fn fit_fused_sharpness(
    first: &[Vec<f64>],
    second: &[Vec<f64>],
    labels: &[usize],
    w: f64,
) -> f64 {
    let pooled: Vec<Vec<f64>> = first
        .iter()
        .zip(second)
        .map(|(a, b)| {
            let (a, b) = (
                Decision {
                    probabilities: a.clone(),
                    coverage: 1.0,
                },
                Decision {
                    probabilities: b.clone(),
                    coverage: 1.0,
                },
            );
            combine(&[(w, Some(&a)), (1.0 - w, Some(&b))], a.probabilities.len())
        })
        .collect();
    most_likely(&FUSED_SHARPNESS_GRID, &pooled, labels, |p, t| {
        sharpen(p, t, 2)
    })
}

/// The value of `grid` under which `probabilities` (of a row and the value) give the rows' true
/// `labels` the highest total log probability; the first such on ties.
fn most_likely<T>(
    grid: &[f64],
    rows: &[T],
    labels: &[usize],
    probabilities: impl Fn(&T, f64) -> Vec<f64>,
) -> f64 {
    let mut best = (f64::NEG_INFINITY, 1.0);
    for &t in grid {
        let ll: f64 = rows
            .iter()
            .zip(labels)
            .map(|(r, &l)| {
                probabilities(r, t)
                    .get(l)
                    .copied()
                    .unwrap_or(0.0)
                    .max(PROBABILITY_FLOOR)
                    .ln()
            })
            .sum();
        if ll > best.0 {
            best = (ll, t);
        }
    }
    best.1
}

/// `exp(v * temperature)`, normalised (shifted by the maximum first, so nothing overflows).
pub fn softmax(v: &[f64], temperature: f64) -> Vec<f64> {
    let max = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !max.is_finite() {
        return vec![0.0; v.len()];
    }
    let mut out: Vec<f64> = v.iter().map(|x| ((x - max) * temperature).exp()).collect();
    normalise(&mut out);
    out
}

/// The sharpnesses [`Calibration::fit`] tries.
pub const SHARPNESS_GRID: [f64; 12] = [
    0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0, 1000.0, 2000.0,
];

/// Turns a classifier's scores (vote shares, whose scale differs between classifiers: 27 classes
/// one-vs-one spread the votes thin, a nearest neighbour is all or nothing) into probabilities
/// that can be compared and multiplied: a softmax of the scores with a sharpness fitted on
/// held-out training samples (the one that gives their true classes the highest mean log
/// probability).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// The softmax's sharpness.
    pub sharpness: f64,
}

impl Calibration {
    /// Fit on held-out samples' scores and classes.
    pub fn fit(scores: &[Vec<f64>], labels: &[usize]) -> Self {
        Self {
            sharpness: most_likely(&SHARPNESS_GRID, scores, labels, |s, t| softmax(s, t)),
        }
    }

    /// The probabilities of one sample's scores.
    pub fn apply(&self, scores: &[f64]) -> Vec<f64> {
        softmax(scores, self.sharpness)
    }
}

/// The weights tried by [`choose_weight`]: 0, 0.05, ..., 1.
pub fn weight_grid() -> Vec<f64> {
    (0..=20).map(|i| i as f64 / 20.0).collect()
}

/// The weight `w` of the first modality (the second gets `1 - w`) in [`combine`] that makes the
/// most correct fused decisions on held-out training samples: `first` and `second` are each
/// sample's out-of-fold probabilities per modality, `labels` their classes. Ties go to the
/// weight nearest 0.5 (an even split unless the data says otherwise).
pub fn choose_weight(first: &[Vec<f64>], second: &[Vec<f64>], labels: &[usize]) -> f64 {
    let mut best = (0usize, f64::INFINITY, 0.5);
    for w in weight_grid() {
        let correct = first
            .iter()
            .zip(second)
            .zip(labels)
            .filter(|((a, b), &l)| {
                let (a, b) = (
                    Decision {
                        probabilities: a.to_vec(),
                        coverage: 1.0,
                    },
                    Decision {
                        probabilities: b.to_vec(),
                        coverage: 1.0,
                    },
                );
                argmax(&combine(
                    &[(w, Some(&a)), (1.0 - w, Some(&b))],
                    a.probabilities.len(),
                )) == l
            })
            .count();
        let off_centre = (w - 0.5).abs();
        if correct > best.0 || (correct == best.0 && off_centre < best.1) {
            best = (correct, off_centre, w);
        }
    }
    best.2
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agreeing_modalities_make_a_fused_answer_surer_without_changing_it() {
        // two modalities right 70 % of the time each, wrong on different samples, each at a
        // calibrated 0.7: together they are right whenever they agree
        let (mut first, mut second, mut labels) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..100 {
            let label = i % 3;
            let answer = |right: bool| {
                let mut p = vec![0.15; 3];
                p[if right { label } else { (label + 1) % 3 }] = 0.7;
                p
            };
            first.push(answer(i % 10 < 7));
            second.push(answer(i % 10 >= 3));
            labels.push(label);
        }
        let s = fit_fused_sharpness(&first, &second, &labels, 0.5);
        assert!(s > 1.0, "{s}");
        let pooled = vec![0.5, 0.3, 0.2];
        let sharper = sharpen(&pooled, s, 2);
        assert_eq!(argmax(&sharper), 0);
        assert!(sharper[0] > pooled[0]);
        assert!((sharper.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        // one decision keeps its own calibration
        assert_eq!(sharpen(&pooled, s, 1), pooled);
    }

    #[test]
    fn combining_weighs_by_coverage_and_skips_what_is_missing() {
        let a = Decision {
            probabilities: vec![0.9, 0.1],
            coverage: 1.0,
        };
        let b = Decision {
            probabilities: vec![0.2, 0.8],
            coverage: 0.25,
        };
        // b covers a quarter of the window: a wins
        let f = combine(&[(0.5, Some(&a)), (0.5, Some(&b))], 2);
        assert!(f[0] > 0.5, "{f:?}");
        // fully covered, b's weight makes it win
        let b_full = Decision {
            coverage: 1.0,
            ..b.clone()
        };
        assert!(combine(&[(0.2, Some(&a)), (0.8, Some(&b_full))], 2)[1] > 0.5);
        // missing a: b alone, even with a weight of 0
        let alone = combine(&[(1.0, None), (0.0, Some(&b))], 2);
        assert!((alone[1] - 0.8).abs() < 1e-9, "{alone:?}");
        assert_eq!(combine(&[(0.5, None)], 2), vec![0.0, 0.0]);
    }

    #[test]
    fn calibration_sharpens_flat_scores_and_softens_sure_ones() {
        // flat vote shares whose top class is right: sharpened
        let flat = vec![vec![0.36, 0.32, 0.32]; 10];
        let labels = vec![0; 10];
        let c = Calibration::fit(&flat, &labels);
        assert!(c.apply(&flat[0])[0] > 0.9, "{c:?}");
        // sure but wrong half the time: kept soft
        let sure: Vec<Vec<f64>> = (0..10).map(|_| vec![1.0, 0.0, 0.0]).collect();
        let half: Vec<usize> = (0..10).map(|i| i % 2).collect();
        let c = Calibration::fit(&sure, &half);
        assert!(c.apply(&sure[0])[0] < 0.8, "{c:?}");
    }

    #[test]
    fn the_weight_follows_the_modality_that_is_right() {
        // the first modality is right on every sample, the second on none
        let labels = vec![0, 1, 0, 1];
        let right: Vec<Vec<f64>> = labels
            .iter()
            .map(|&l| {
                if l == 0 {
                    vec![0.6, 0.4]
                } else {
                    vec![0.4, 0.6]
                }
            })
            .collect();
        let wrong: Vec<Vec<f64>> = right.iter().map(|s| vec![s[1], s[0]]).collect();
        let w = choose_weight(&right, &wrong, &labels);
        assert!(w > 0.5, "{w}");
        assert!(choose_weight(&wrong, &right, &labels) < 0.5);
        // both right: an even split
        assert_eq!(choose_weight(&right, &right, &labels), 0.5);
    }

    #[test]
    fn a_vector_model_learns_and_checks_lengths() {
        let rows: Vec<Vec<f64>> = (0..20)
            .map(|i| vec![(i % 2) as f64 * 3.0 + (i as f64) * 0.01, 1.0])
            .collect();
        let labels: Vec<usize> = (0..20).map(|i| i % 2).collect();
        let m = VectorModel::train(&rows, &labels, 2, ClassifierKind::Svm { c: 1.0 }, 1).unwrap();
        assert_eq!(argmax(&m.scores(&[3.0, 1.0]).unwrap()), 1);
        assert_eq!(argmax(&m.scores(&[0.0, 1.0]).unwrap()), 0);
        assert!(m.scores(&[0.0]).is_err());
        assert_eq!(
            join_features(&[(None, &[0.5, 0.5]), (Some(&[1.0]), &[0.0])]),
            vec![0.5, 0.5, 1.0]
        );
    }
}
