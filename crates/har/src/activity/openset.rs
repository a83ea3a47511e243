//! Activities that can say "I don't know": the evidence behind a prediction, a confidence that
//! follows it, and an open-set limit beyond which a sample resembles no trained class.
//!
//! Each instance (a window of key poses) is compared with the training instances of every class:
//! `d_c` is its distance (min-max scaled space) to the nearest training instance of class `c`,
//! for the classes among its 16 nearest training instances; the others get the 16th nearest
//! distance, a lower bound of theirs, so the shortcut (which keeps the scan as cheap as a pruned
//! k-NN) can only understate the confidence, never overstate it.
//! - **Confidence**: the instance's class probabilities are `softmax(-d / T)`; a sample's are the
//!   weighted mean over its instances (the same weights as the votes). `T` is fitted on held-out
//!   subjects (the temperature minimising the negative log-likelihood of their true classes), so
//!   the probability of the voted class is a calibrated confidence rather than a vote share,
//!   which is 1.00 whenever all of a short window's few instances agree.
//! - **Novelty**: the weighted mean over instances of `min_c d_c`, how far the sample is from
//!   everything seen in training. Above the model's `novelty_limit` the answer is `unknown`. The
//!   limit is the largest novelty of held-out subjects' samples of the trained classes (people the
//!   model did not train on, doing what it knows), so it is chosen inside the training data.

use serde::{Deserialize, Serialize};

/// The label of a sample that resembles no trained class.
pub const UNKNOWN: &str = "unknown";

/// What one sample's instances say.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Evidence {
    /// Per instance: its weight and its distance to the nearest training instance of each class.
    pub instances: Vec<(f64, Vec<f64>)>,
}

impl Evidence {
    /// How far the sample is from all training instances (weighted mean nearest distance).
    pub fn novelty(&self) -> f64 {
        let (mut sum, mut total) = (0.0, 0.0);
        for (w, d) in &self.instances {
            let nearest = d.iter().copied().fold(f64::INFINITY, f64::min);
            if nearest.is_finite() {
                sum += w * nearest;
                total += w;
            }
        }
        if total > 0.0 {
            sum / total
        } else {
            f64::INFINITY
        }
    }

    /// Class probabilities at `temperature`: the weighted mean of each instance's
    /// `softmax(-d / temperature)` (sums to one; all zero when there are no instances).
    pub fn probabilities(&self, temperature: f64, classes: usize) -> Vec<f64> {
        let t = if temperature.is_finite() && temperature > 1e-9 {
            temperature
        } else {
            1.0
        };
        let mut out = vec![0.0; classes];
        let mut total = 0.0;
        for (w, d) in &self.instances {
            let nearest = d.iter().copied().fold(f64::INFINITY, f64::min);
            if !nearest.is_finite() {
                continue;
            }
            let e: Vec<f64> = d.iter().map(|&x| (-(x - nearest) / t).exp()).collect();
            let sum: f64 = e.iter().sum();
            for (o, v) in out.iter_mut().zip(&e) {
                *o += w * v / sum;
            }
            total += w;
        }
        if total > 0.0 {
            out.iter_mut().for_each(|o| *o /= total);
        }
        out
    }
}

/// The open-set part of a trained activity model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OpenSet {
    /// Softmax temperature over negated class distances.
    pub temperature: f64,
    /// A sample whose novelty is above this is `unknown`.
    pub novelty_limit: f64,
    /// Held-out samples the two were fitted on.
    pub fitted_on: usize,
}

impl OpenSet {
    /// Fit on held-out samples of the trained classes: each one's evidence and true class.
    /// `None` when there are none.
    pub fn fit(held_out: &[(Evidence, usize)], classes: usize) -> Option<Self> {
        let usable: Vec<&(Evidence, usize)> = held_out
            .iter()
            .filter(|(e, y)| *y < classes && e.novelty().is_finite())
            .collect();
        if usable.is_empty() {
            return None;
        }
        let nll = |t: f64| -> f64 {
            usable
                .iter()
                .map(|(e, y)| -e.probabilities(t, classes)[*y].max(1e-12).ln())
                .sum()
        };
        // golden-section search over ln T; distances in the scaled space are of order 0.1 to 10
        let (mut a, mut b) = ((1e-3f64).ln(), (1e2f64).ln());
        let g = (5f64.sqrt() - 1.0) / 2.0;
        for _ in 0..60 {
            let c = b - g * (b - a);
            let d = a + g * (b - a);
            if nll(c.exp()) < nll(d.exp()) {
                b = d;
            } else {
                a = c;
            }
        }
        let novelty_limit = usable.iter().map(|(e, _)| e.novelty()).fold(0.0, f64::max);
        Some(Self {
            temperature: ((a + b) / 2.0).exp(),
            novelty_limit,
            fitted_on: usable.len(),
        })
    }
}

/// The area under the ROC curve of `score` separating `positives` (should score high) from
/// `negatives`: the probability that a random positive scores above a random negative (ties
/// count half). `None` when either side is empty.
pub fn auroc(positives: &[f64], negatives: &[f64]) -> Option<f64> {
    if positives.is_empty() || negatives.is_empty() {
        return None;
    }
    let mut wins = 0.0;
    for p in positives {
        for n in negatives {
            wins += if p > n {
                1.0
            } else if p == n {
                0.5
            } else {
                0.0
            };
        }
    }
    Some(wins / (positives.len() * negatives.len()) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(d: &[&[f64]]) -> Evidence {
        Evidence {
            instances: d.iter().map(|x| (1.0, x.to_vec())).collect(),
        }
    }

    #[test]
    fn confidence_follows_the_evidence() {
        let clear = sample(&[&[0.1, 2.0], &[0.2, 2.5]]);
        let torn = sample(&[&[1.0, 1.1], &[1.2, 1.0]]);
        let p_clear = clear.probabilities(0.5, 2);
        let p_torn = torn.probabilities(0.5, 2);
        assert!((p_clear.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!(p_clear[0] > 0.95, "{p_clear:?}");
        assert!((p_torn[0] - 0.5).abs() < 0.1, "{p_torn:?}");
        assert!(clear.novelty() < torn.novelty());
    }

    #[test]
    fn the_fit_sharpens_what_is_right_and_limits_novelty_to_the_held_out_maximum() {
        // held-out samples nearly always nearest to their own class: a low temperature
        let mut held = Vec::new();
        for i in 0..20 {
            let near = 0.1 + 0.01 * i as f64;
            held.push((sample(&[&[near, 1.0]]), 0));
            held.push((sample(&[&[1.0, near]]), 1));
        }
        held.push((sample(&[&[0.6, 0.5]]), 0)); // one wrong
        let fit = OpenSet::fit(&held, 2).unwrap();
        assert_eq!(fit.fitted_on, 41);
        assert!((fit.novelty_limit - 0.5).abs() < 1e-12, "{fit:?}");
        let confident = sample(&[&[0.1, 1.0]]).probabilities(fit.temperature, 2)[0];
        assert!(confident > 0.9, "{fit:?}: {confident}");
        assert!(OpenSet::fit(&[], 2).is_none());
    }

    #[test]
    fn auroc_counts_ordered_pairs() {
        assert_eq!(auroc(&[3.0, 4.0], &[1.0, 2.0]), Some(1.0));
        assert_eq!(auroc(&[1.0], &[2.0]), Some(0.0));
        assert_eq!(auroc(&[2.0], &[2.0, 1.0]), Some(0.75));
        assert_eq!(auroc(&[], &[1.0]), None);
    }
}
