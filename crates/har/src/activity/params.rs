//! The activity model's settings: the thesis's configuration, ours, the candidates that model
//! selection tries, and the open-set choice.

use crate::classify::ClassifierKind;
use crate::error::{HarError, Result};
use crate::normalize::JointSubset;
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
    /// Several vocabularies at once: one classifier for every K from `min_k` to `max_k`, and
    /// every one of them votes (each K's vote shares weigh the same).
    Ensemble {
        /// Fewest clusters.
        min_k: usize,
        /// Most clusters.
        max_k: usize,
    },
}

/// What classifies a sample: its key poses (the thesis's method), or its whole-sequence
/// descriptor ([`super::sequence::spread_descriptor`], one vector per sample).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HeadChoice {
    /// Key poses, windows of their transitions, instance votes (thesis ch. 3).
    #[default]
    KeyPoses,
    /// The temporal pyramid of the frame features' mean, spread and displacement, one vector per
    /// sample, classified by `classifier` (the key-pose settings are unused). It has no
    /// instances, so it has no open set.
    Sequence,
    /// The sequence head with the Fourier temporal pyramid of the relative joint positions
    /// ([`super::sequence::fourier_descriptor`]) after the spread descriptor, classified by
    /// `classifier`; no open set either.
    Fourier,
    /// The Fourier head's vector of the whole body and the Fourier pyramid of each part of it
    /// ([`BODY_PARTS`](super::sequence::BODY_PARTS): each arm, the legs;
    /// [`super::sequence::fourier_part_descriptor`]), each classified by its own one-vs-rest
    /// linear SVM with `classifier`'s C, their decision values added: the parts vote together,
    /// after the actionlet idea. No open set either; `classifier` must be an SVM.
    Parts,
    /// Both: the key poses' vote shares and the sequence head's (a linear SVM with C =
    /// [`SEQUENCE_SVM_C`]), added with `weight` on the sequence head's and `1 − weight` on the
    /// key poses'. No open set either: its confidence would not be the sum's.
    Both {
        /// The sequence head's share, in (0, 1).
        weight: f64,
        /// The sequence head reads the Fourier pyramid too, as [`Self::Fourier`].
        #[serde(default)]
        fourier: bool,
    },
}

impl HeadChoice {
    /// Whether the model has key-pose heads.
    pub fn key_poses(self) -> bool {
        !matches!(self, Self::Sequence | Self::Fourier | Self::Parts)
    }

    /// Whether the model has a sequence head, and the share of its vote.
    pub fn sequence_weight(self) -> Option<f64> {
        match self {
            Self::KeyPoses => None,
            Self::Sequence | Self::Fourier | Self::Parts => Some(1.0),
            Self::Both { weight, .. } => Some(weight),
        }
    }

    /// Whether the sequence head reads the Fourier pyramid of the relative joint positions.
    pub fn fourier(self) -> bool {
        matches!(
            self,
            Self::Fourier | Self::Parts | Self::Both { fourier: true, .. }
        )
    }

    /// Whether the body's parts vote beside the whole body ([`Self::Parts`]).
    pub fn parts(self) -> bool {
        self == Self::Parts
    }
}

/// Whether (and on what) the trainer fits the model's open set ([`OpenSet`](super::OpenSet):
/// the calibrated confidence and the `unknown` limit).
/// [`ActivityModel::train`](super::ActivityModel::train) does not know the subjects, so
/// the fit is the trainer's: `carebridge_datasets::evaluate::train` holds each training subject
/// out in turn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum OpenSetChoice {
    /// No open set: the confidence is the vote share and nothing is `unknown`.
    #[default]
    Off,
    /// Fitted on the held-out subjects' whole samples (evaluation on whole recordings).
    Samples,
    /// Fitted on the held-out subjects' samples cut into segments of this many frames, half a
    /// segment apart (a live recognizer's windows).
    Segments {
        /// Frames per segment.
        frames: usize,
    },
}

/// The linear SVM's C values that selection tries for the sequence head.
pub const SEQUENCE_HEAD_C: [f64; 3] = [0.1, 1.0, 10.0];

/// How far the tilted training copies of [`ActivityParams::tilt_cut_copies`] are turned, each
/// way, in degrees.
pub const TILT_COPY_DEG: f64 = 10.0;

/// The share of a sample's frames that the cut training copies of
/// [`ActivityParams::tilt_cut_copies`] keep, from its start and from its end.
pub const CUT_COPY_SHARE: f64 = 0.8;

/// The sequence head's linear SVM C when it votes beside the key poses ([`HeadChoice::Both`]).
pub const SEQUENCE_SVM_C: f64 = 1.0;

/// Every setting of the activity model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ActivityParams {
    /// Joints in the posture feature.
    pub joints: JointSubset,
    /// Key poses per sample.
    pub clusters: ClusterChoice,
    /// Key poses per instance window (L).
    pub window: usize,
    /// Instance classifier (with the sequence head, the sequence descriptor's).
    pub classifier: ClassifierKind,
    /// Key poses or the whole-sequence descriptor.
    #[serde(default)]
    pub head: HeadChoice,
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
    /// Motion as well as pose in the frame feature (after the moving pose descriptor): each
    /// value's change over [`MOTION_SPAN_S`](super::features::MOTION_SPAN_S) before and after
    /// the frame, as the change over a third of a second.
    #[serde(default)]
    pub motion: bool,
    /// Two persons: add the distances between their main joints to the frame feature.
    #[serde(default)]
    pub pair_distances: bool,
    /// Two persons: train on both orders of the persons, and at test time add both orders' votes.
    #[serde(default)]
    pub swap_persons: bool,
    /// Two persons: an answer of a class every training sample of which parts (or closes) is
    /// given up when the window's two persons do not (`activity::pair_motion`).
    #[serde(default)]
    pub pair_motion: bool,
    /// At test time also classify the mirrored sample and add the two vote shares.
    #[serde(default)]
    pub test_mirror: bool,
    /// The open set (calibrated confidence and `unknown`), fitted by the trainer.
    #[serde(default)]
    pub open_set: OpenSetChoice,
    /// The sequence heads also train on copies of each sample tilted ±[`TILT_COPY_DEG`] about
    /// the camera's left-right axis and on copies of its first and of its last
    /// [`CUT_COPY_SHARE`] of frames (each also mirrored with `mirror_augment`): a camera pitched
    /// otherwise, an activity caught late or left early. Key-pose heads do not read it.
    #[serde(default)]
    pub tilt_cut_copies: bool,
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
            head: HeadChoice::KeyPoses,
            mirror_augment: false,
            align_heading: false,
            first_frames: None,
            smooth_frames: 0,
            min_run: 0,
            dwell: false,
            hand_to_head: false,
            motion: false,
            pair_distances: false,
            swap_persons: false,
            pair_motion: false,
            test_mirror: false,
            open_set: OpenSetChoice::Off,
            tilt_cut_copies: false,
            seed: 10,
        }
    }

    /// Our default (EVALUATION.md shows what each change adds): the thesis's features, plus
    /// mirrored training copies, key-pose runs shorter than 5 frames (1/6 s) absorbed, the
    /// hands' positions relative to the head in the feature, windows of L = 5 and a 1-NN
    /// instance classifier, with three vocabularies voting together (K = 4, 5 and 6); for two
    /// persons, the distances between their joints, both person orders, and approaching and
    /// departing only between persons who close or part (`pair_motion`). Heading
    /// alignment and the motion feature are available but off: they did not help on every
    /// dataset.
    pub fn improved() -> Self {
        Self {
            mirror_augment: true,
            min_run: 5,
            hand_to_head: true,
            pair_distances: true,
            swap_persons: true,
            pair_motion: true,
            window: 5,
            classifier: ClassifierKind::Knn { k: 1 },
            clusters: ClusterChoice::Ensemble { min_k: 4, max_k: 6 },
            ..Self::thesis()
        }
    }

    /// The candidates that model selection tries inside the training folds: the instance
    /// classifier (1-NN, or linear SVM with C = 1), K (4, 5 or 6 key poses), the window length L
    /// (3, 5, 8, 11), the key-pose run debouncing (none, or 5 frames) and the dwell classes,
    /// all else as `self`; and the sequence head, without and with the Fourier pyramid, with a
    /// linear SVM of C = 0.1, 1 or 10, and the body's parts voting ([`HeadChoice::Parts`]) with
    /// the same Cs, without and with the tilted and cut training copies
    /// ([`ActivityParams::tilt_cut_copies`]) (none with an open set, which these heads lack). Both heads together ([`HeadChoice::Both`])
    /// are not tried: with them, selection chose them for one CAD-60 person and lost 3 points
    /// there (EVALUATION.md, "The sequence head"). `self`'s own settings come first, so
    /// that ties keep them (with our defaults, that is the only candidate whose K-means
    /// vocabularies vote together).
    pub fn selection_grid(&self) -> Vec<ActivityParams> {
        let mut grid = vec![*self];
        let key_poses = ActivityParams {
            head: HeadChoice::KeyPoses,
            ..*self
        };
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
                                ..key_poses
                            };
                            if !grid.contains(&p) {
                                grid.push(p);
                            }
                        }
                    }
                }
            }
        }
        if self.open_set == OpenSetChoice::Off {
            let heads = [
                (HeadChoice::Sequence, false),
                (HeadChoice::Fourier, false),
                (HeadChoice::Parts, false),
                (HeadChoice::Parts, true),
            ];
            for (head, tilt_cut_copies) in heads {
                for c in SEQUENCE_HEAD_C {
                    let p = ActivityParams {
                        head,
                        classifier: ClassifierKind::Svm { c },
                        tilt_cut_copies,
                        ..*self
                    };
                    if !grid.contains(&p) {
                        grid.push(p);
                    }
                }
            }
        }
        grid
    }

    /// A short description of the settings that selection varies.
    pub fn label(&self) -> String {
        let copies = if self.tilt_cut_copies {
            " tilted+cut copies"
        } else {
            ""
        };
        match self.head {
            HeadChoice::Sequence => return format!("sequence {}{copies}", self.classifier.label()),
            HeadChoice::Fourier => return format!("fourier {}{copies}", self.classifier.label()),
            HeadChoice::Parts => return format!("parts {}{copies}", self.classifier.label()),
            HeadChoice::Both { weight, fourier } => {
                let head = if fourier { "fourier" } else { "sequence" };
                return format!("{} + {head}×{weight}", self.key_pose_label());
            }
            HeadChoice::KeyPoses => {}
        }
        self.key_pose_label()
    }

    fn key_pose_label(&self) -> String {
        let k = match self.clusters {
            ClusterChoice::Fixed { k } => format!("K={k}"),
            ClusterChoice::Dynamic { min_k, max_k } => format!("K={min_k}..{max_k}"),
            ClusterChoice::Ensemble { min_k, max_k } => format!("K={min_k}+..+{max_k}"),
        };
        format!(
            "{} {k} L={} min_run={}{}",
            self.classifier.label(),
            self.window,
            self.min_run,
            if self.dwell { " dwell" } else { "" }
        )
    }

    pub(super) fn ks(&self) -> Vec<usize> {
        match self.clusters {
            ClusterChoice::Fixed { k } => vec![k],
            ClusterChoice::Dynamic { min_k, max_k } | ClusterChoice::Ensemble { min_k, max_k } => {
                (min_k..=max_k).collect()
            }
        }
    }

    pub(super) fn validate(&self) -> Result<()> {
        let bad = |name, reason: &str| {
            Err(HarError::InvalidParameter {
                name,
                reason: reason.into(),
            })
        };
        if self.head.sequence_weight().is_some() && self.open_set != OpenSetChoice::Off {
            return bad(
                "open set",
                "the sequence head has no instances to fit an open set on",
            );
        }
        if let HeadChoice::Both { weight, .. } = self.head {
            if !(weight > 0.0 && weight < 1.0) {
                return bad("head weight", "the sequence head's share must be in (0, 1)");
            }
        }
        if self.head.parts() && !matches!(self.classifier, ClassifierKind::Svm { .. }) {
            return bad(
                "classifier",
                "the body parts' head adds linear SVMs' decision values: it needs svm[:C]",
            );
        }
        if self.tilt_cut_copies && self.head.key_poses() {
            return bad(
                "tilted and cut copies",
                "only the sequence heads (sequence, fourier, parts) train on them",
            );
        }
        if self.window == 0 {
            return bad("window", "L must be at least 1");
        }
        match self.clusters {
            ClusterChoice::Fixed { k: 0 } => bad("k", "must be at least 1"),
            ClusterChoice::Dynamic { min_k, max_k } | ClusterChoice::Ensemble { min_k, max_k }
                if min_k == 0 || max_k < min_k =>
            {
                bad("k range", "needs 1 ≤ min_k ≤ max_k")
            }
            _ => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests;
