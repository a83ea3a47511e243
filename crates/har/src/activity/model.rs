//! The key-pose activity model: cluster each sample's frames into key poses, window the
//! transitions into instances, classify each instance, vote (weighted by instance counts).
//! With a fixed K one classifier is trained; with a dynamic K one per K, and X-means picks the
//! K (and so the classifier) of each test sample.

use super::features::{frame_features, window_instances};
use crate::classify::{argmax, Classifier, ClassifierKind, MinMax};
use crate::cluster::{kmeans, xmeans, Clustering, XMeansParams};
use crate::error::{HarError, Result};
use crate::normalize::JointSubset;
use crate::skeleton::Skeleton;
use ndarray::Array2;
use serde::{Deserialize, Serialize};

/// How many key poses per sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum ClusterChoice {
    /// K-means with this K (thesis ch. 3.1: K = 4).
    Fixed {
        /// Clusters per sample.
        k: usize,
    },
    /// X-means between `min_k` and `max_k` (thesis ch. 3.2), one classifier per K.
    Dynamic {
        /// Fewest clusters.
        min_k: usize,
        /// Most clusters.
        max_k: usize,
    },
}

/// Every setting of the activity model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ActivityParams {
    /// Joints in the posture feature.
    pub joints: JointSubset,
    /// Key poses per sample.
    pub clusters: ClusterChoice,
    /// Key poses per instance window (L).
    pub window: usize,
    /// Instance classifier.
    pub classifier: ClassifierKind,
    /// Train on mirrored copies too (left-handed people look like right-handed ones).
    pub mirror_augment: bool,
    /// Turn each sample to face the camera before the features.
    pub align_heading: bool,
    /// Use only the first N frames of each sample (the window split), or all.
    pub first_frames: Option<usize>,
    /// Moving average over this many frames before the features (0 or 1: none), against tracker
    /// jitter that would otherwise split one key pose into several.
    #[serde(default)]
    pub smooth_frames: usize,
    /// Key-pose runs shorter than this many frames are absorbed by the run before them (0 or 1:
    /// none), so that tracker jitter between nearby key poses makes no transitions.
    #[serde(default)]
    pub min_run: usize,
    /// Append each key pose's dwell class (⌊log2 of its run length in frames⌋) to the instance.
    #[serde(default)]
    pub dwell: bool,
    /// Append each hand's position relative to the head to the posture feature.
    #[serde(default)]
    pub hand_to_head: bool,
    /// Two persons: add the distances between their main joints to the frame feature.
    #[serde(default)]
    pub pair_distances: bool,
    /// Two persons: train on both orders of the persons, and at test time add both orders' votes.
    #[serde(default)]
    pub swap_persons: bool,
    /// At test time also classify the mirrored sample and add the two vote shares.
    #[serde(default)]
    pub test_mirror: bool,
    /// Seed of every random choice.
    pub seed: u64,
}

impl ActivityParams {
    /// The thesis's configuration (ch. 3.1): 15 joints, K = 4, L = 11, linear SVM with C = 1.
    pub fn thesis() -> Self {
        Self {
            joints: JointSubset::J15,
            clusters: ClusterChoice::Fixed { k: 4 },
            window: 11,
            classifier: ClassifierKind::Svm { c: 1.0 },
            mirror_augment: false,
            align_heading: false,
            first_frames: None,
            smooth_frames: 0,
            min_run: 0,
            dwell: false,
            hand_to_head: false,
            pair_distances: false,
            swap_persons: false,
            test_mirror: false,
            seed: 10,
        }
    }

    /// Our default (EVALUATION.md shows what each change adds): the thesis's features and K = 4,
    /// plus mirrored training copies, key-pose runs shorter than 5 frames absorbed, the hands'
    /// positions relative to the head in the feature, windows of L = 5 and a 1-NN instance
    /// classifier. Heading alignment is available but off: it did not help.
    pub fn improved() -> Self {
        Self {
            mirror_augment: true,
            min_run: 5,
            hand_to_head: true,
            pair_distances: true,
            swap_persons: true,
            window: 5,
            classifier: ClassifierKind::Knn { k: 1 },
            ..Self::thesis()
        }
    }

    /// The candidates that model selection tries inside the training folds: the instance
    /// classifier (1-NN, or linear SVM with C = 1), K (4, 5 or 6 key poses), the window length L
    /// (3, 5, 8, 11) and the key-pose run debouncing (none, or 5 frames), all else as `self`. `self`'s own settings
    /// come first, so that ties keep them.
    pub fn selection_grid(&self) -> Vec<ActivityParams> {
        let mut grid = vec![*self];
        for classifier in [ClassifierKind::Knn { k: 1 }, ClassifierKind::Svm { c: 1.0 }] {
            for k in [4, 5, 6] {
                for window in [3, 5, 8, 11] {
                    for min_run in [0, 5] {
                        for dwell in [false, true] {
                            let p = ActivityParams {
                                classifier,
                                clusters: ClusterChoice::Fixed { k },
                                window,
                                min_run,
                                dwell,
                                ..*self
                            };
                            if !grid.contains(&p) {
                                grid.push(p);
                            }
                        }
                    }
                }
            }
        }
        grid
    }

    /// A short description of the settings that selection varies.
    pub fn label(&self) -> String {
        let k = match self.clusters {
            ClusterChoice::Fixed { k } => format!("K={k}"),
            ClusterChoice::Dynamic { min_k, max_k } => format!("K={min_k}..{max_k}"),
        };
        format!(
            "{} {k} L={} min_run={}{}",
            self.classifier.label(),
            self.window,
            self.min_run,
            if self.dwell { " dwell" } else { "" }
        )
    }

    fn ks(&self) -> Vec<usize> {
        match self.clusters {
            ClusterChoice::Fixed { k } => vec![k],
            ClusterChoice::Dynamic { min_k, max_k } => (min_k..=max_k).collect(),
        }
    }

    fn validate(&self) -> Result<()> {
        let bad = |name, reason: &str| {
            Err(HarError::InvalidParameter {
                name,
                reason: reason.into(),
            })
        };
        if self.window == 0 {
            return bad("window", "L must be at least 1");
        }
        match self.clusters {
            ClusterChoice::Fixed { k: 0 } => bad("k", "must be at least 1"),
            ClusterChoice::Dynamic { min_k, max_k } if min_k == 0 || max_k < min_k => {
                bad("k range", "needs 1 ≤ min_k ≤ max_k")
            }
            _ => Ok(()),
        }
    }
}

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
    /// The winning class's share of the weighted instance votes.
    pub confidence: f64,
    /// Weighted vote share per class.
    pub scores: Vec<f64>,
    /// Key poses used.
    pub k: usize,
}

impl Prediction {
    /// The winning class of a score vector (one score per class).
    pub fn from_scores(scores: Vec<f64>, classes: &[String], k: usize) -> Self {
        let class = argmax(&scores);
        Self {
            class,
            label: classes.get(class).cloned().unwrap_or_default(),
            confidence: scores.get(class).copied().unwrap_or(0.0),
            scores,
            k,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct Head {
    k: usize,
    scaler: MinMax,
    classifier: Classifier,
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
        let mut heads = Vec::new();
        for k in params.ks() {
            let mut rows: Vec<f64> = Vec::new();
            let mut labels = Vec::new();
            let mut dim = 0;
            for s in samples {
                for view in training_views(params, bodies) {
                    let feats = sample_features(s.bodies, params, view);
                    if feats.nrows() == 0 {
                        continue;
                    }
                    let cl = kmeans(&feats, k, params.seed)?;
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
            heads.push(Head {
                k,
                scaler,
                classifier,
            });
        }
        Ok(Self {
            params: *params,
            classes: classes.to_vec(),
            bodies,
            heads,
        })
    }

    /// Classify one sample (per body, its frames).
    pub fn classify(&self, bodies: &[Vec<Skeleton>]) -> Result<Prediction> {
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
        // Every K-means run of this sample in one hand-off to the one-thread pool.
        crate::cluster::in_one_thread(|| {
            let mut scores = vec![0.0; self.classes.len()];
            let mut k = 0;
            for view in test_views(&self.params, self.bodies) {
                k = self.vote(bodies, view, &mut scores)?;
            }
            crate::classify::normalise(&mut scores);
            Ok(Prediction::from_scores(scores, &self.classes, k))
        })
    }

    /// Add one view's normalised, weighted instance votes to `scores`; the K used.
    fn vote(&self, bodies: &[Vec<Skeleton>], view: View, scores: &mut [f64]) -> Result<usize> {
        let feats = sample_features(bodies, &self.params, view);
        if feats.nrows() == 0 {
            return Err(HarError::NotEnoughData("the sample has no frames".into()));
        }
        let (cl, head) = self.cluster_for_test(&feats)?;
        let mut view = vec![0.0; scores.len()];
        for (x, w) in window_instances(
            &cl,
            self.params.window,
            self.params.min_run,
            self.params.dwell,
        ) {
            if x.len() != head.scaler.dim() {
                return Err(HarError::InvalidParameter {
                    name: "features",
                    reason: format!("{} features, the model has {}", x.len(), head.scaler.dim()),
                });
            }
            let mut row =
                Array2::from_shape_vec((1, x.len()), x).map_err(|e| HarError::Numerical {
                    stage: "instances",
                    reason: e.to_string(),
                })?;
            head.scaler.apply(&mut row);
            let c = head.classifier.predict(row.row(0));
            view[c] += w;
        }
        let total: f64 = view.iter().sum::<f64>().max(1e-12);
        for (s, v) in scores.iter_mut().zip(&view) {
            *s += v / total;
        }
        Ok(cl.k())
    }

    fn cluster_for_test(&self, feats: &Array2<f64>) -> Result<(Clustering, &Head)> {
        let first = self
            .heads
            .first()
            .ok_or_else(|| HarError::NotEnoughData("the model has no classifier".into()))?;
        match self.params.clusters {
            ClusterChoice::Fixed { k } => Ok((kmeans(feats, k, self.params.seed)?, first)),
            ClusterChoice::Dynamic { min_k, max_k } => {
                let cl = xmeans(
                    feats,
                    &XMeansParams {
                        min_k,
                        max_k,
                        rounds: 1,
                        seed: self.params.seed,
                    },
                )?;
                let head = self
                    .heads
                    .iter()
                    .find(|h| h.k == cl.k())
                    .or_else(|| self.heads.iter().min_by_key(|h| h.k.abs_diff(cl.k())))
                    .unwrap_or(first);
                Ok((cl, head))
            }
        }
    }
}

/// Frame features of a sample after the window split and (optionally) mirroring.
/// How a sample is looked at: mirrored or not, and (two persons) in swapped order or not.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct View {
    mirror: bool,
    swap: bool,
}

/// The views of a sample: mirrored too when `mirror`, and (two persons) in both orders when
/// `swap`. Training uses `mirror_augment` (each sample's mirrored copy is another training
/// sample); testing adds the votes of `test_mirror`'s views. Who is "first" of two persons in a
/// recording is arbitrary, so with `swap_persons` both train and test see both orders.
fn views(mirror: bool, swap: bool) -> Vec<View> {
    let mirrors: &[bool] = if mirror { &[false, true] } else { &[false] };
    let swaps: &[bool] = if swap { &[false, true] } else { &[false] };
    mirrors
        .iter()
        .flat_map(|&mirror| swaps.iter().map(move |&swap| View { mirror, swap }))
        .collect()
}

fn training_views(params: &ActivityParams, bodies: usize) -> Vec<View> {
    views(params.mirror_augment, params.swap_persons && bodies == 2)
}

fn test_views(params: &ActivityParams, bodies: usize) -> Vec<View> {
    views(params.test_mirror, params.swap_persons && bodies == 2)
}

fn sample_features(bodies: &[Vec<Skeleton>], params: &ActivityParams, view: View) -> Array2<f64> {
    let mirror = view.mirror;
    let ordered: Vec<&Vec<Skeleton>> = if view.swap {
        bodies.iter().rev().collect()
    } else {
        bodies.iter().collect()
    };
    let n = bodies.iter().map(Vec::len).min().unwrap_or(0);
    let n = params.first_frames.map_or(n, |f| f.min(n));
    let prepared: Vec<Vec<Skeleton>> = ordered
        .iter()
        .map(|b| {
            b[..n]
                .iter()
                .map(|s| if mirror { s.mirrored() } else { s.clone() })
                .collect()
        })
        .collect();
    let prepared: Vec<Vec<Skeleton>> = if params.smooth_frames > 1 {
        prepared
            .iter()
            .map(|b| smooth(b, params.smooth_frames))
            .collect()
    } else {
        prepared
    };
    let views: Vec<&[Skeleton]> = prepared.iter().map(Vec::as_slice).collect();
    frame_features(
        &views,
        params.joints,
        params.align_heading,
        params.hand_to_head,
        params.pair_distances,
    )
}

/// Centred moving average of every joint over `window` frames (shorter at the ends).
fn smooth(frames: &[Skeleton], window: usize) -> Vec<Skeleton> {
    let half = window / 2;
    (0..frames.len())
        .map(|i| {
            let lo = i.saturating_sub(half);
            let hi = (i + half + 1).min(frames.len());
            let n = (hi - lo) as f64;
            let mut k = 0;
            frames[i].map_points(|_| {
                let mut p = [0.0; 3];
                for f in &frames[lo..hi] {
                    let q = f.joints()[k];
                    for d in 0..3 {
                        p[d] += q[d] / n;
                    }
                }
                k += 1;
                p
            })
        })
        .collect()
}
