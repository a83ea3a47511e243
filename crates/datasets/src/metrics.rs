//! Confusion matrices and the figures computed from them: per-class precision and recall,
//! accuracy, and their macro averages.

use serde::{Deserialize, Serialize};

/// A confusion matrix: `counts[actual][predicted]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Confusion {
    /// Class names.
    pub classes: Vec<String>,
    /// Rows: actual class; columns: predicted class.
    pub counts: Vec<Vec<usize>>,
}

/// Figures of one class.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassFigures {
    /// Class name.
    pub class: String,
    /// Of the samples predicted as this class, the share that were.
    pub precision: f64,
    /// Of the samples of this class, the share found.
    pub recall: f64,
    /// Samples of this class.
    pub support: usize,
}

/// Overall figures.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Share of samples correctly classified.
    pub accuracy: f64,
    /// Mean precision over the classes that have samples.
    pub macro_precision: f64,
    /// Mean recall over the classes that have samples.
    pub macro_recall: f64,
}

impl Confusion {
    /// An empty matrix over `classes`.
    pub fn new(classes: Vec<String>) -> Self {
        let n = classes.len();
        Self {
            classes,
            counts: vec![vec![0; n]; n],
        }
    }

    /// Count one prediction.
    pub fn add(&mut self, actual: usize, predicted: usize) {
        if let Some(row) = self.counts.get_mut(actual) {
            if let Some(c) = row.get_mut(predicted) {
                *c += 1;
            }
        }
    }

    /// Add another matrix over the same classes.
    pub fn merge(&mut self, other: &Confusion) {
        for (a, row) in other.counts.iter().enumerate() {
            for (p, &c) in row.iter().enumerate() {
                if let Some(x) = self.counts.get_mut(a).and_then(|r| r.get_mut(p)) {
                    *x += c;
                }
            }
        }
    }

    /// Samples counted.
    pub fn total(&self) -> usize {
        self.counts.iter().flatten().sum()
    }

    /// Per-class precision and recall. A class never predicted has precision 0.
    pub fn per_class(&self) -> Vec<ClassFigures> {
        let n = self.classes.len();
        (0..n)
            .map(|c| {
                let tp = self.counts[c][c] as f64;
                let actual: usize = self.counts[c].iter().sum();
                let predicted: usize = (0..n).map(|a| self.counts[a][c]).sum();
                ClassFigures {
                    class: self.classes[c].clone(),
                    precision: if predicted > 0 {
                        tp / predicted as f64
                    } else {
                        0.0
                    },
                    recall: if actual > 0 { tp / actual as f64 } else { 0.0 },
                    support: actual,
                }
            })
            .collect()
    }

    /// Accuracy and macro averages over the classes with samples.
    pub fn summary(&self) -> Summary {
        let per = self.per_class();
        let present: Vec<&ClassFigures> = per.iter().filter(|c| c.support > 0).collect();
        let n = present.len().max(1) as f64;
        let correct: usize = (0..self.classes.len()).map(|c| self.counts[c][c]).sum();
        Summary {
            accuracy: correct as f64 / self.total().max(1) as f64,
            macro_precision: present.iter().map(|c| c.precision).sum::<f64>() / n,
            macro_recall: present.iter().map(|c| c.recall).sum::<f64>() / n,
        }
    }
}

/// The mean of several summaries (the CAD-60 custom: average over environments).
pub fn mean_summary(parts: &[Summary]) -> Summary {
    let n = parts.len().max(1) as f64;
    Summary {
        accuracy: parts.iter().map(|s| s.accuracy).sum::<f64>() / n,
        macro_precision: parts.iter().map(|s| s.macro_precision).sum::<f64>() / n,
        macro_recall: parts.iter().map(|s| s.macro_recall).sum::<f64>() / n,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_follow_their_definitions() {
        let mut c = Confusion::new(vec!["a".into(), "b".into(), "c".into()]);
        // a: 3 right, 1 as b; b: 2 right; c: 1 as a
        for _ in 0..3 {
            c.add(0, 0);
        }
        c.add(0, 1);
        c.add(1, 1);
        c.add(1, 1);
        c.add(2, 0);
        let per = c.per_class();
        assert_eq!(per[0].precision, 0.75);
        assert_eq!(per[0].recall, 0.75);
        assert!((per[1].precision - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(per[1].recall, 1.0);
        assert_eq!(per[2].precision, 0.0);
        assert_eq!(per[2].recall, 0.0);
        let s = c.summary();
        assert!((s.accuracy - 5.0 / 7.0).abs() < 1e-12);
        assert!((s.macro_recall - (0.75 + 1.0) / 3.0).abs() < 1e-12);
    }
}
