//! The key-pose activity model: cluster each sample's frames into key poses, window the
//! transitions into instances, classify each instance, vote (weighted by instance counts).
//! With a fixed K one classifier is trained; with a dynamic K one per K, and X-means picks the
//! K (and so the classifier) of each test sample. With a sequence head
//! ([`HeadChoice::Sequence`], [`HeadChoice::Fourier`]) a sample is instead one vector, its
//! whole-sequence descriptor (`super::sequence_head`), and one classifier answers it; with the
//! body's parts ([`HeadChoice::Parts`]) a one-vs-rest SVM of the whole body and one of each part
//! answer it, their decision values added.

use super::features::window_instances;
use super::openset::{Evidence, OpenSet, UNKNOWN};
use super::params::{ActivityParams, ClusterChoice, HeadChoice, OpenSetChoice, SEQUENCE_SVM_C};
use super::sequence_head::{
    part_head_vector, part_models, sequence_model, sequence_vector, PartModel,
};
use super::views::{key_poses, test_views, training_views, View};
use crate::classify::{argmax, Classifier, ClassifierKind, Knn, MinMax};
use crate::cluster::{ClusterMethod, Clustering};
use crate::error::{HarError, Result};
use crate::fusion::location::{room_key, RoomPrior};
use crate::fusion::VectorModel;
use crate::skeleton::Skeleton;
use ndarray::Array2;
use serde::{Deserialize, Serialize};

/// A sample to learn from or classify: one frame sequence per body (1 or 2 bodies) and its
/// class index.
#[derive(Debug, Clone, Copy)]
pub struct SampleRef<'a> {
    /// Per body, its frames (all bodies the same length).
    pub bodies: &'a [Vec<Skeleton>],
    /// Class index.
    pub label: usize,
}

/// What the model says about one sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Prediction {
    /// Class index.
    pub class: usize,
    /// Class name.
    pub label: String,
    /// The winning class's share of the weighted instance votes, or with an open set its
    /// calibrated probability; for an `unknown` sample, how far beyond the novelty limit it is
    /// (`1 - limit / novelty`: 0 at the limit, towards 1 far beyond; not a probability).
    pub confidence: f64,
    /// Weighted vote share per class.
    pub scores: Vec<f64>,
    /// Key poses used.
    pub k: usize,
    /// With an open set: how far the sample is from everything trained (see [`Evidence`]).
    #[serde(default)]
    pub novelty: Option<f64>,
    /// With an open set: the sample resembles no trained class (`label` is then the nearest).
    #[serde(default)]
    pub unknown: bool,
    /// The room that weighed the answer ([`ActivityModel::classify_in`]), as the model's room
    /// prior spells it; `None` when no room did.
    #[serde(default)]
    pub room: Option<String>,
}

impl Prediction {
    /// What to tell a caregiver: the label (`unknown` when the sample resembles no trained
    /// class) and its confidence.
    pub fn answer(&self) -> (String, f64) {
        if self.unknown {
            (UNKNOWN.to_string(), self.confidence)
        } else {
            (self.label.clone(), self.confidence)
        }
    }

    /// The winning class of a score vector (one score per class).
    pub fn from_scores(scores: Vec<f64>, classes: &[String], k: usize) -> Self {
        let class = argmax(&scores);
        Self {
            class,
            label: classes.get(class).cloned().unwrap_or_default(),
            confidence: scores.get(class).copied().unwrap_or(0.0),
            scores,
            k,
            novelty: None,
            unknown: false,
            room: None,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct Head {
    k: usize,
    scaler: MinMax,
    classifier: Classifier,
    /// The training instances for the open set's class distances, when the classifier does not
    /// keep them itself (a k-NN does).
    #[serde(default)]
    index: Option<Knn>,
}

impl Head {
    fn index(&self) -> Option<&Knn> {
        match &self.classifier {
            Classifier::Knn(k) => Some(k),
            _ => self.index.as_ref(),
        }
    }
}

/// A trained activity (or interaction, with two bodies) model.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ActivityModel {
    /// Its settings.
    pub params: ActivityParams,
    /// Class names, by index.
    pub classes: Vec<String>,
    /// Bodies per sample (1, or 2 for interactions).
    pub bodies: usize,
    heads: Vec<Head>,
    /// The sequence head's classifier ([`HeadChoice::Sequence`], when `heads` is empty, or
    /// [`HeadChoice::Both`]).
    #[serde(default)]
    sequence: Option<Box<VectorModel>>,
    /// The parts' head's models, the whole body's first, then each part's
    /// ([`HeadChoice::Parts`]; empty otherwise, and `sequence` is empty with them).
    #[serde(default)]
    parts: Vec<PartModel>,
    /// Calibrated confidence and the `unknown` limit, when fitted (see [`OpenSetChoice`]).
    #[serde(default)]
    pub open_set: Option<OpenSet>,
    /// What was done in which room in training, to weigh an answer by the room the person is in
    /// ([`Self::classify_in`]); fitted with the open set, when the training data has rooms.
    #[serde(default)]
    pub room: Option<RoomPrior>,
}

impl ActivityModel {
    /// Train on labelled samples.
    pub fn train(
        samples: &[SampleRef<'_>],
        classes: &[String],
        params: &ActivityParams,
    ) -> Result<Self> {
        params.validate()?;
        let bodies = samples.first().map(|s| s.bodies.len()).unwrap_or(0);
        if samples.is_empty() || bodies == 0 || samples.iter().any(|s| s.bodies.len() != bodies) {
            return Err(HarError::NotEnoughData(
                "training needs samples, all with the same number of bodies".into(),
            ));
        }
        let sequence = match params.head {
            // the parts' head has its own models of the whole body (`parts`)
            HeadChoice::KeyPoses | HeadChoice::Parts => None,
            HeadChoice::Sequence | HeadChoice::Fourier => Some(Box::new(sequence_model(
                samples.iter().map(|s| (s.bodies, s.label)),
                classes,
                params,
                params.classifier,
                bodies,
            )?)),
            HeadChoice::Both { .. } => Some(Box::new(sequence_model(
                samples.iter().map(|s| (s.bodies, s.label)),
                classes,
                params,
                ClassifierKind::Svm { c: SEQUENCE_SVM_C },
                bodies,
            )?)),
        };
        let parts = if params.head.parts() {
            part_models(
                samples.iter().map(|s| (s.bodies, s.label)),
                classes,
                params,
                bodies,
            )?
        } else {
            Vec::new()
        };
        let mut heads = Vec::new();
        for k in params.ks().into_iter().filter(|_| params.head.key_poses()) {
            let mut rows: Vec<f64> = Vec::new();
            let mut labels = Vec::new();
            let mut dim = 0;
            for s in samples {
                for view in training_views(params, bodies) {
                    let method = ClusterMethod::KMeans {
                        k,
                        seed: params.seed,
                    };
                    let Some(cl) = key_poses(s.bodies, params, view, method)? else {
                        continue;
                    };
                    for (x, _w) in
                        window_instances(&cl, params.window, params.min_run, params.dwell)
                    {
                        dim = x.len();
                        rows.extend(x);
                        labels.push(s.label);
                    }
                }
            }
            if labels.is_empty() {
                return Err(HarError::NotEnoughData(
                    "no frames in the training samples".into(),
                ));
            }
            let mut x = Array2::from_shape_vec((labels.len(), dim), rows).map_err(|e| {
                HarError::Numerical {
                    stage: "instances",
                    reason: e.to_string(),
                }
            })?;
            let scaler = MinMax::fit(&x);
            scaler.apply(&mut x);
            let classifier =
                Classifier::train(params.classifier, &x, &labels, classes.len(), params.seed)?;
            let index = match (&classifier, params.open_set) {
                (Classifier::Knn(_), _) | (_, OpenSetChoice::Off) => None,
                _ => Some(Knn::new(x, labels, classes.len(), 1)?),
            };
            heads.push(Head {
                k,
                scaler,
                classifier,
                index,
            });
        }
        Ok(Self {
            params: *params,
            classes: classes.to_vec(),
            bodies,
            heads,
            sequence,
            parts,
            open_set: None,
            room: None,
        })
    }

    /// What the instances of one sample say (per instance, its weight and its distance to the
    /// nearest training instance of each class), for fitting an [`OpenSet`]; and the vote's
    /// prediction without one.
    pub fn evidence(&self, bodies: &[Vec<Skeleton>]) -> Result<(Prediction, Evidence)> {
        self.run(bodies, true)
    }

    /// Classify one sample (per body, its frames). With an open set the confidence is the
    /// calibrated probability of the voted class and a sample beyond the novelty limit is
    /// `unknown`.
    pub fn classify(&self, bodies: &[Vec<Skeleton>]) -> Result<Prediction> {
        self.classify_in(bodies, None)
    }

    /// [`Self::classify`] in a room: with a room prior that knows the room, the probabilities
    /// (the open set's, or the calibrated votes) are weighed by what was done there in training,
    /// and the answer is the most probable class after that. Without one, or in a room training
    /// never saw, the answer is [`Self::classify`]'s. Whether the sample is `unknown` does not
    /// depend on the room.
    pub fn classify_in(&self, bodies: &[Vec<Skeleton>], room: Option<&str>) -> Result<Prediction> {
        let Some(open) = self.open_set else {
            let (mut p, _) = self.run(bodies, false)?;
            let votes = p.scores.clone();
            self.weigh_by_room(&mut p, votes, room);
            return Ok(p);
        };
        let (mut p, evidence) = self.run(bodies, true)?;
        let novelty = evidence.novelty();
        let probabilities = evidence.probabilities(open.temperature, self.classes.len());
        if let Some(&c) = probabilities.get(p.class) {
            p.confidence = c;
        }
        self.weigh_by_room(&mut p, probabilities, room);
        // NaN (no usable instance) is unknown too
        p.unknown = novelty.is_nan() || novelty > open.novelty_limit;
        if p.unknown {
            p.confidence = if novelty.is_finite() && novelty > 0.0 {
                (1.0 - open.novelty_limit / novelty).clamp(0.0, 1.0)
            } else {
                1.0
            };
        }
        p.novelty = Some(novelty);
        Ok(p)
    }

    /// Let the room prior, when there is one and it knows `room`, choose the class and its
    /// confidence from `probabilities`.
    fn weigh_by_room(&self, p: &mut Prediction, probabilities: Vec<f64>, room: Option<&str>) {
        let Some(weighed) = self
            .room
            .as_ref()
            .and_then(|r| r.weigh(&probabilities, room))
        else {
            return;
        };
        let class = argmax(&weighed);
        p.class = class;
        p.label = self.classes.get(class).cloned().unwrap_or_default();
        p.confidence = weighed.get(class).copied().unwrap_or(0.0);
        p.room = room.map(room_key);
    }

    /// The parts' head's answer ([`HeadChoice::Parts`]): its models' decision values added over
    /// the models and the test views, averaged, and their softmax (ranked as the sum; the scores
    /// are not calibrated).
    fn parts_scores(&self, bodies: &[Vec<Skeleton>]) -> Result<Vec<f64>> {
        let mut total = vec![0.0; self.classes.len()];
        let mut terms = 0usize;
        for view in test_views(&self.params, self.bodies) {
            for (head, model) in self.parts.iter().enumerate() {
                let row = part_head_vector(bodies, &self.params, view, head)?;
                for (t, d) in total.iter_mut().zip(model.decisions(&row)?) {
                    *t += d;
                }
                terms += 1;
            }
        }
        let mean: Vec<f64> = total.iter().map(|t| t / terms.max(1) as f64).collect();
        Ok(crate::fusion::softmax(&mean, 1.0))
    }

    /// The vote, and when asked the evidence: each instance's distances to the classes among
    /// its [`NEAR_ROWS`] nearest training instances.
    fn run(&self, bodies: &[Vec<Skeleton>], with_evidence: bool) -> Result<(Prediction, Evidence)> {
        if bodies.len() != self.bodies {
            return Err(HarError::InvalidParameter {
                name: "bodies",
                reason: format!(
                    "the model needs {} bodies, got {}",
                    self.bodies,
                    bodies.len()
                ),
            });
        }
        if !self.parts.is_empty() {
            if with_evidence {
                return Err(HarError::NotEnoughData(
                    "the body parts' head has no instances for an open set".into(),
                ));
            }
            return Ok((
                Prediction::from_scores(self.parts_scores(bodies)?, &self.classes, 0),
                Evidence::default(),
            ));
        }
        let sequence = match (&self.sequence, self.params.head.sequence_weight()) {
            (Some(model), Some(weight)) => {
                if with_evidence {
                    return Err(HarError::NotEnoughData(
                        "the sequence head has no instances for an open set".into(),
                    ));
                }
                let mut scores = vec![0.0; self.classes.len()];
                for view in test_views(&self.params, self.bodies) {
                    let v = model.scores(&sequence_vector(bodies, &self.params, view)?)?;
                    for (s, x) in scores.iter_mut().zip(v) {
                        *s += x;
                    }
                }
                crate::classify::normalise(&mut scores);
                if self.heads.is_empty() {
                    return Ok((
                        Prediction::from_scores(scores, &self.classes, 0),
                        Evidence::default(),
                    ));
                }
                Some((scores, weight))
            }
            _ => None,
        };
        let (p, e) = self.run_key_poses(bodies, with_evidence)?;
        let Some((seq, weight)) = sequence else {
            return Ok((p, e));
        };
        let fused = p
            .scores
            .iter()
            .zip(&seq)
            .map(|(a, b)| (1.0 - weight) * a + weight * b)
            .collect();
        Ok((Prediction::from_scores(fused, &self.classes, p.k), e))
    }

    /// The key-pose heads' vote.
    fn run_key_poses(
        &self,
        bodies: &[Vec<Skeleton>],
        with_evidence: bool,
    ) -> Result<(Prediction, Evidence)> {
        let mut scores = vec![0.0; self.classes.len()];
        let mut evidence = with_evidence.then(Evidence::default);
        let mut k = 0;
        for view in test_views(&self.params, self.bodies) {
            k = self.vote(bodies, view, &mut scores, evidence.as_mut())?;
        }
        crate::classify::normalise(&mut scores);
        Ok((
            Prediction::from_scores(scores, &self.classes, k),
            evidence.unwrap_or_default(),
        ))
    }

    /// Add one view's normalised, weighted instance votes to `scores` (and, when asked, each
    /// instance's class distances to `evidence`); the K used (the largest, with an ensemble).
    fn vote(
        &self,
        bodies: &[Vec<Skeleton>],
        view: View,
        scores: &mut [f64],
        mut evidence: Option<&mut Evidence>,
    ) -> Result<usize> {
        let clusterings = self.cluster_for_test(bodies, view)?;
        let heads = clusterings.len() as f64;
        let mut k_used = 0;
        for (cl, head) in clusterings {
            k_used = k_used.max(cl.k());
            let mut votes = vec![0.0; scores.len()];
            let first_instance = evidence.as_ref().map_or(0, |e| e.instances.len());
            for (x, w) in window_instances(
                &cl,
                self.params.window,
                self.params.min_run,
                self.params.dwell,
            ) {
                if x.len() != head.scaler.dim() {
                    return Err(HarError::InvalidParameter {
                        name: "features",
                        reason: format!(
                            "{} features, the model has {}",
                            x.len(),
                            head.scaler.dim()
                        ),
                    });
                }
                let mut row =
                    Array2::from_shape_vec((1, x.len()), x).map_err(|e| HarError::Numerical {
                        stage: "instances",
                        reason: e.to_string(),
                    })?;
                head.scaler.apply(&mut row);
                let c = match evidence.as_deref_mut() {
                    None => head.classifier.predict(row.row(0)),
                    Some(e) => {
                        let index = head.index().ok_or_else(|| {
                            HarError::NotEnoughData(
                                "the model keeps no training instances for an open set".into(),
                            )
                        })?;
                        let d = index.near_class_distances(row.row(0), NEAR_ROWS);
                        // a 1-NN votes for the nearest class: the scan above already found it
                        let c = match &head.classifier {
                            Classifier::Knn(k) if k.k() == 1 => argmin(&d),
                            other => other.predict(row.row(0)),
                        };
                        e.instances.push((w, d));
                        c
                    }
                };
                votes[c] += w;
            }
            let total: f64 = votes.iter().sum::<f64>().max(1e-12);
            for (s, v) in scores.iter_mut().zip(&votes) {
                *s += v / total / heads;
            }
            // each view weighs as much as the votes do: its instances' weights sum to one
            if let Some(e) = evidence.as_deref_mut() {
                for inst in &mut e.instances[first_instance..] {
                    inst.0 /= total * heads;
                }
            }
        }
        Ok(k_used)
    }

    /// The test sample's key poses and the classifier for them: one pair, or with an ensemble
    /// one per K.
    fn cluster_for_test(
        &self,
        bodies: &[Vec<Skeleton>],
        view: View,
    ) -> Result<Vec<(Clustering, &Head)>> {
        let first = self
            .heads
            .first()
            .ok_or_else(|| HarError::NotEnoughData("the model has no classifier".into()))?;
        let seed = self.params.seed;
        let cluster = |method| {
            key_poses(bodies, &self.params, view, method)?
                .ok_or_else(|| HarError::NotEnoughData("the sample has no frames".into()))
        };
        match self.params.clusters {
            ClusterChoice::Fixed { k } => {
                Ok(vec![(cluster(ClusterMethod::KMeans { k, seed })?, first)])
            }
            ClusterChoice::Ensemble { .. } => self
                .heads
                .iter()
                .map(|h| Ok((cluster(ClusterMethod::KMeans { k: h.k, seed })?, h)))
                .collect(),
            ClusterChoice::Dynamic { min_k, max_k } => {
                let cl = cluster(ClusterMethod::XMeans {
                    min_k,
                    max_k,
                    rounds: 1,
                    seed,
                })?;
                let head = self
                    .heads
                    .iter()
                    .find(|h| h.k == cl.k())
                    .or_else(|| self.heads.iter().min_by_key(|h| h.k.abs_diff(cl.k())))
                    .unwrap_or(first);
                Ok(vec![(cl, head)])
            }
        }
    }
}

/// Training instances nearest to an instance whose classes give its evidence: a class with none
/// of them is taken to be as near as the farthest of them (a lower bound of its distance), which
/// keeps the scan as cheap as a pruned k-NN and never overstates the confidence.
pub const NEAR_ROWS: usize = 16;

/// Index of the smallest value (the first one on ties).
fn argmin(v: &[f64]) -> usize {
    let mut best = 0;
    for (i, &d) in v.iter().enumerate() {
        if d < v[best] {
            best = i;
        }
    }
    best
}

#[cfg(test)]
mod tests;
