//! A trained skeleton-and-wearable model, as the live recognizer runs it: the skeleton's key-pose
//! model and the wearable's classifier, each decision calibrated, pooled by decision-level fusion
//! with the weight learned in training ([`super::combine`]). Either stream may be missing or
//! partial: a window the camera lost for half its length counts for half, a window with no
//! wearable is the skeleton's answer, one with no skeleton the wearable's.

use super::{combine, sharpen, Calibration, Decision, VectorModel};
use crate::activity::{sequence, ActivityModel};
use crate::error::{HarError, Result};
use crate::inertial::features::features_over;
use crate::inertial::sync;
use crate::inertial::ImuSample;
use crate::skeleton::Skeleton;
use serde::{Deserialize, Serialize};

/// Which streams an answer rests on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Modalities {
    /// The skeleton counted.
    pub skeleton: bool,
    /// The wearable counted.
    pub inertial: bool,
}

impl Modalities {
    /// `skeleton`, `inertial` or `skeleton+inertial` (empty for neither).
    pub fn name(&self) -> &'static str {
        match (self.skeleton, self.inertial) {
            (true, true) => "skeleton+inertial",
            (true, false) => "skeleton",
            (false, true) => "inertial",
            (false, false) => "",
        }
    }
}

/// A fused answer: a probability per class and what it rests on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FusedDecision {
    /// Probability per class.
    pub probabilities: Vec<f64>,
    /// The winning class.
    pub class: usize,
    /// Which streams counted.
    pub modalities: Modalities,
}

/// The skeleton's part of a window: its frames (at the model's rate) and the share of the
/// window they cover.
#[derive(Debug, Clone, Copy)]
pub struct SkeletonPart<'a> {
    /// The frames seen.
    pub frames: &'a [Skeleton],
    /// Share of the window they cover (0 to 1).
    pub coverage: f64,
}

/// The trained model.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MultimodalModel {
    /// Class names.
    pub classes: Vec<String>,
    /// Where the wearable it was trained with is worn (`right_wrist`, ...).
    pub worn: String,
    /// The skeleton's key-pose model.
    pub skeleton: ActivityModel,
    /// The wearable's classifier over [`crate::inertial::features::window_features`].
    pub inertial: VectorModel,
    /// The skeleton's vote shares made into probabilities.
    pub skeleton_calibration: Calibration,
    /// The wearable's.
    pub inertial_calibration: Calibration,
    /// The skeleton's weight in [`combine`] (the wearable's is 1 minus it).
    pub skeleton_weight: f64,
    /// The sharpness of a decision both streams made ([`sharpen`]; 1 in model files from before
    /// it was fitted).
    #[serde(default = "one")]
    pub fused_sharpness: f64,
}

fn one() -> f64 {
    1.0
}

/// The key-pose model's vote shares on a window's frames; `None` when there are too few frames
/// ([`sequence::MIN_FRAMES`]) or no instance voted.
pub fn skeleton_votes(model: &ActivityModel, frames: &[Skeleton]) -> Result<Option<Vec<f64>>> {
    if frames.len() < sequence::MIN_FRAMES {
        return Ok(None);
    }
    let p = model.classify(&[frames.to_vec()])?;
    Ok((p.scores.iter().sum::<f64>() > 0.0).then_some(p.scores))
}

impl MultimodalModel {
    /// The skeleton's calibrated decision on its part of a window (`None` when it saw nothing
    /// usable).
    pub fn skeleton_decision(&self, part: SkeletonPart<'_>) -> Result<Option<Decision>> {
        if part.coverage <= 0.0 {
            return Ok(None);
        }
        Ok(
            skeleton_votes(&self.skeleton, part.frames)?.map(|votes| Decision {
                probabilities: self.skeleton_calibration.apply(&votes),
                coverage: part.coverage.min(1.0),
            }),
        )
    }

    /// The wearable's calibrated decision on a window's [`crate::inertial::features::window_features`].
    pub fn inertial_decision(&self, features: &[f64]) -> Result<Decision> {
        Ok(Decision {
            probabilities: self
                .inertial_calibration
                .apply(&self.inertial.scores(features)?),
            coverage: 1.0,
        })
    }

    /// The two decisions pooled ([`combine`], with the learned weight); an error when there is
    /// neither.
    pub fn fuse(
        &self,
        skeleton: Option<&Decision>,
        inertial: Option<&Decision>,
    ) -> Result<FusedDecision> {
        let modalities = Modalities {
            skeleton: skeleton.is_some(),
            inertial: inertial.is_some(),
        };
        if !modalities.skeleton && !modalities.inertial {
            return Err(HarError::NotEnoughData(
                "a fused decision needs skeleton frames or inertial samples".into(),
            ));
        }
        let pooled = combine(
            &[
                (self.skeleton_weight, skeleton),
                (1.0 - self.skeleton_weight, inertial),
            ],
            self.classes.len(),
        );
        let both = [skeleton, inertial]
            .iter()
            .filter(|d| d.is_some_and(|d| d.coverage > 0.0))
            .count();
        let probabilities = sharpen(&pooled, self.fused_sharpness, both);
        Ok(FusedDecision {
            class: crate::classify::argmax(&probabilities),
            probabilities,
            modalities,
        })
    }

    /// The fused decision of one window. `skeleton` is `None` (or too short to use) when the
    /// camera lost the person; `inertial` is the wearable's samples over the window (any rate,
    /// times increasing), `None` without a wearable. An error when neither stream can be used.
    pub fn decide(
        &self,
        skeleton: Option<SkeletonPart<'_>>,
        inertial: Option<&[ImuSample]>,
    ) -> Result<FusedDecision> {
        let skeleton_decision = match skeleton {
            Some(part) => self.skeleton_decision(part)?,
            None => None,
        };
        let inertial_decision = match inertial.and_then(|s| Some((s, sync::span(s)?))) {
            Some((samples, span)) => Some(self.inertial_decision(&features_over(samples, span)?)?),
            None => None,
        };
        self.fuse(skeleton_decision.as_ref(), inertial_decision.as_ref())
    }
}
