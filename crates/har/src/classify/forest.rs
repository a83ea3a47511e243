//! Random forest through linfa-ensemble. linfa's forest cannot be serialised, so the model keeps
//! its training data and seed and is refitted, identically, when it is read back.

use crate::error::{HarError, Result};
use linfa::traits::{Fit, Predict};
use linfa::Dataset;
use linfa_ensemble::{EnsembleLearnerParams, RandomForest};
use linfa_trees::DecisionTree;
use ndarray::{Array1, Array2, ArrayView1, Axis};
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

/// What a forest is made from (its serialised form).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ForestSpec {
    x: Array2<f64>,
    y: Vec<usize>,
    n_classes: usize,
    trees: usize,
    seed: u64,
}

/// A fitted random forest.
#[derive(Clone, Serialize, Deserialize)]
#[serde(try_from = "ForestSpec", into = "ForestSpec")]
pub struct Forest {
    spec: ForestSpec,
    model: std::sync::Arc<RandomForest<f64, usize>>,
}

impl std::fmt::Debug for Forest {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Forest")
            .field("trees", &self.spec.trees)
            .field("rows", &self.spec.x.nrows())
            .finish()
    }
}

impl Forest {
    /// Fit `trees` trees on bootstrap samples, each on √d of the features.
    pub fn train(
        x: Array2<f64>,
        y: Vec<usize>,
        n_classes: usize,
        trees: usize,
        seed: u64,
    ) -> Result<Self> {
        Self::try_from(ForestSpec {
            x,
            y,
            n_classes,
            trees,
            seed,
        })
        .map_err(|reason| HarError::Numerical {
            stage: "random forest",
            reason,
        })
    }

    /// Fraction of trees voting for each class.
    pub fn scores(&self, x: ArrayView1<f64>) -> Vec<f64> {
        let mut votes = vec![0.0; self.spec.n_classes];
        let row = x.insert_axis(Axis(0));
        for (tree, features) in self.model.models.iter().zip(&self.model.model_features) {
            let sub = row.select(Axis(1), features);
            let p: Array1<usize> = tree.predict(&sub);
            if let Some(&c) = p.first() {
                if c < votes.len() {
                    votes[c] += 1.0;
                }
            }
        }
        crate::classify::normalise(&mut votes);
        votes
    }
}

impl TryFrom<ForestSpec> for Forest {
    type Error = String;

    fn try_from(spec: ForestSpec) -> std::result::Result<Self, String> {
        if spec.trees == 0 || spec.x.nrows() == 0 || spec.x.nrows() != spec.y.len() {
            return Err("a forest needs trees and labelled rows".into());
        }
        let rng = Xoshiro256PlusPlus::seed_from_u64(spec.seed);
        let d = spec.x.ncols().max(1) as f64;
        let data = Dataset::new(spec.x.clone(), Array1::from(spec.y.clone()));
        let model = EnsembleLearnerParams::new_fixed_rng(DecisionTree::params(), rng)
            .ensemble_size(spec.trees)
            .bootstrap_proportion(1.0)
            .feature_proportion(d.sqrt() / d)
            .fit(&data)
            .map_err(|e| e.to_string())?;
        Ok(Self {
            spec,
            model: std::sync::Arc::new(model),
        })
    }
}

impl From<Forest> for ForestSpec {
    fn from(f: Forest) -> Self {
        f.spec
    }
}
