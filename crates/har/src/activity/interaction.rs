//! Two-person interactions (thesis ch. 4): three ways to combine the two persons.
//! - Independent: one activity model per person; their vote shares are added.
//! - Decision level: a k-NN trained on the two independent models' vote shares. Its training
//!   inputs come from an inner cross-validation over the training samples, so that it learns
//!   from outputs on unseen samples, as at test time.
//! - Feature level: one model on both persons' features joined frame by frame.

use super::model::{ActivityModel, Prediction, SampleRef};
use super::openset::OpenSet;
use super::pair_motion::{parting_rate, PairMotion};
use super::params::ActivityParams;
use crate::classify::Knn;
use crate::error::{HarError, Result};
use crate::skeleton::Skeleton;
use ndarray::{Array1, Array2};
use serde::{Deserialize, Serialize};

/// How the two persons are combined.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FusionScheme {
    /// One classifier per person.
    Independent,
    /// k-NN over the two classifiers' outputs.
    DecisionLevel,
    /// The two persons' features joined.
    FeatureLevel,
}

impl FusionScheme {
    /// All three.
    pub const ALL: [FusionScheme; 3] = [Self::Independent, Self::DecisionLevel, Self::FeatureLevel];

    /// A stable name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Independent => "independent",
            Self::DecisionLevel => "decision_level",
            Self::FeatureLevel => "feature_level",
        }
    }
}

/// Inner folds used to train the decision-level k-NN.
const INNER_FOLDS: usize = 4;

/// A trained two-person model.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct InteractionModel {
    /// The scheme.
    pub scheme: FusionScheme,
    /// Class names.
    pub classes: Vec<String>,
    persons: Vec<ActivityModel>,
    fusion: Option<Knn>,
    /// Which classes the two persons' parting or closing defines (approaching, departing), and
    /// how fast: an answer the window's motion contradicts gives way. Models saved before it
    /// have none.
    #[serde(default)]
    motion: Option<PairMotion>,
}

fn person_samples<'a>(samples: &[SampleRef<'a>], p: usize) -> Vec<SampleRef<'a>> {
    samples
        .iter()
        .map(|s| SampleRef {
            bodies: std::slice::from_ref(&s.bodies[p]),
            label: s.label,
        })
        .collect()
}

impl InteractionModel {
    /// Train on two-body samples.
    pub fn train(
        samples: &[SampleRef<'_>],
        classes: &[String],
        params: &ActivityParams,
        scheme: FusionScheme,
    ) -> Result<Self> {
        if samples.iter().any(|s| s.bodies.len() != 2) {
            return Err(HarError::InvalidParameter {
                name: "bodies",
                reason: "interactions need exactly two bodies per sample".into(),
            });
        }
        let independent = |set: &[SampleRef<'_>]| -> Result<Vec<ActivityModel>> {
            (0..2)
                .map(|p| ActivityModel::train(&person_samples(set, p), classes, params))
                .collect()
        };
        let (persons, fusion) = match scheme {
            FusionScheme::FeatureLevel => {
                (vec![ActivityModel::train(samples, classes, params)?], None)
            }
            FusionScheme::Independent => (independent(samples)?, None),
            FusionScheme::DecisionLevel => {
                let mut rows = Vec::new();
                let mut labels = Vec::new();
                for fold in 0..INNER_FOLDS {
                    let (inner_train, inner_test): (Vec<_>, Vec<_>) = samples
                        .iter()
                        .enumerate()
                        .partition(|(i, _)| i % INNER_FOLDS != fold);
                    let inner_train: Vec<SampleRef<'_>> =
                        inner_train.into_iter().map(|(_, s)| *s).collect();
                    if inner_train.is_empty() || inner_test.is_empty() {
                        continue;
                    }
                    let models = independent(&inner_train)?;
                    for (_, s) in inner_test {
                        rows.extend(joint_scores(&models, s.bodies)?);
                        labels.push(s.label);
                    }
                }
                let n = labels.len();
                let x = Array2::from_shape_vec((n, 2 * classes.len()), rows).map_err(|e| {
                    HarError::Numerical {
                        stage: "decision fusion",
                        reason: e.to_string(),
                    }
                })?;
                let knn = Knn::new(x, labels, classes.len(), 1)?;
                (independent(samples)?, Some(knn))
            }
        };
        let motion = params.pair_motion.then(|| {
            PairMotion::fit(
                samples
                    .iter()
                    .map(|s| (s.bodies[0].as_slice(), s.bodies[1].as_slice(), s.label)),
                classes.len(),
            )
        });
        Ok(Self {
            scheme,
            classes: classes.to_vec(),
            persons,
            fusion,
            motion,
        })
    }

    /// Give a feature-level model its open set (fitted on two-body samples as an activity
    /// model's is), so that a pair unlike every training pair is `unknown`; `None` removes it.
    pub fn set_open_set(&mut self, open_set: Option<OpenSet>) -> Result<()> {
        match (self.scheme, self.persons.first_mut()) {
            (FusionScheme::FeatureLevel, Some(model)) => {
                model.open_set = open_set;
                Ok(())
            }
            _ => Err(HarError::InvalidParameter {
                name: "open_set",
                reason: format!(
                    "only a feature-level interaction model has an open set, not {}",
                    self.scheme.name()
                ),
            }),
        }
    }

    /// Whether the model can answer `unknown`.
    pub fn has_open_set(&self) -> bool {
        self.scheme == FusionScheme::FeatureLevel
            && self.persons.first().is_some_and(|m| m.open_set.is_some())
    }

    /// Classify a two-body sample.
    pub fn classify(&self, bodies: &[Vec<Skeleton>]) -> Result<Prediction> {
        if bodies.len() != 2 {
            return Err(HarError::InvalidParameter {
                name: "bodies",
                reason: format!("interactions need two bodies, got {}", bodies.len()),
            });
        }
        let p = self.classify_poses(bodies)?;
        Ok(match &self.motion {
            Some(m) => m.apply(
                p,
                parting_rate(&bodies[0], &bodies[1]),
                &self.classes,
                self.has_open_set(),
            ),
            None => p,
        })
    }

    /// What the persons' poses say, before their motion is checked.
    fn classify_poses(&self, bodies: &[Vec<Skeleton>]) -> Result<Prediction> {
        let scores = match (self.scheme, &self.fusion) {
            (FusionScheme::FeatureLevel, _) => {
                let model = self
                    .persons
                    .first()
                    .ok_or_else(|| HarError::NotEnoughData("the model has no classifier".into()))?;
                return model.classify(bodies);
            }
            (FusionScheme::DecisionLevel, Some(knn)) => {
                let x = Array1::from(joint_scores(&self.persons, bodies)?);
                knn.scores(x.view())
            }
            _ => {
                let both = joint_scores(&self.persons, bodies)?;
                let n = self.classes.len();
                (0..n).map(|c| (both[c] + both[n + c]) / 2.0).collect()
            }
        };
        Ok(Prediction::from_scores(scores, &self.classes, 0))
    }
}

/// Both persons' vote shares, person 1's then person 2's.
fn joint_scores(models: &[ActivityModel], bodies: &[Vec<Skeleton>]) -> Result<Vec<f64>> {
    let mut out = Vec::new();
    for (p, m) in models.iter().enumerate() {
        let body = bodies.get(p).ok_or_else(|| HarError::InvalidParameter {
            name: "bodies",
            reason: "missing a person".into(),
        })?;
        out.extend(m.classify(std::slice::from_ref(body))?.scores);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::{Skeleton, SkeletonModel};

    /// A crude body at x, with its right hand raised by `raise`.
    fn body_at(x: f64, raise: f64) -> Skeleton {
        let m = SkeletonModel::Nite15;
        let joints = m
            .joints()
            .iter()
            .enumerate()
            .map(|(i, j)| {
                let y = 1.0 + 0.05 * i as f64;
                match j {
                    crate::Joint::RightHand => [x - 0.3, 1.0 + raise, 3.0],
                    _ => [x + 0.01 * i as f64, y, 3.0 + 0.01 * (i % 3) as f64],
                }
            })
            .collect();
        Skeleton::new(m, joints).unwrap()
    }

    /// Two persons: "approaching" brings them together, "waving" keeps them apart while the
    /// first waves.
    fn sample(class: usize, variant: usize) -> Vec<Vec<Skeleton>> {
        let n = 30;
        let jitter = 0.02 * variant as f64;
        let (a, b): (Vec<_>, Vec<_>) = (0..n)
            .map(|f| {
                let t = f as f64 / n as f64;
                match class {
                    0 => (
                        body_at(-1.5 + 1.0 * t + jitter, 0.0),
                        body_at(1.5 - 1.0 * t, 0.0),
                    ),
                    _ => (
                        body_at(-1.5 + jitter, 0.6 * ((t * 12.0).sin() + 1.0)),
                        body_at(1.5, 0.0),
                    ),
                }
            })
            .unzip();
        vec![a, b]
    }

    #[test]
    fn every_scheme_learns_two_interactions() {
        let data: Vec<(Vec<Vec<Skeleton>>, usize)> =
            (0..8).map(|i| (sample(i % 2, i / 2), i % 2)).collect();
        let samples: Vec<SampleRef<'_>> = data
            .iter()
            .map(|(b, l)| SampleRef {
                bodies: b,
                label: *l,
            })
            .collect();
        let classes = vec!["approaching".to_string(), "waving".to_string()];
        let params = ActivityParams {
            window: 3,
            ..ActivityParams::improved()
        };
        for scheme in FusionScheme::ALL {
            let m = InteractionModel::train(&samples, &classes, &params, scheme).unwrap();
            for class in 0..2 {
                let p = m.classify(&sample(class, 7)).unwrap();
                assert_eq!(p.class, class, "{scheme:?} on class {class}: {p:?}");
            }
            assert!(
                m.classify(&sample(0, 1)[..1]).is_err(),
                "one body is refused"
            );
        }
    }
}
