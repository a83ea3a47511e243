//! One test recording answered by every method of a fold's models, with the state of its
//! streams (the wearable there or not, the share of skeleton frames kept).

use super::fused_rows::kept_frames;
use super::inputs::Prepared;
use super::training::FoldModels;
use crate::error::Result;
use carebridge_har::activity::sequence;
use carebridge_har::classify::argmax;
use carebridge_har::fusion::{join_features, SkeletonPart};

/// One recording's answers by the first five of [`METHODS`](super::METHODS) (the sixth picks
/// from them), and the state of its streams.
pub(super) struct Answers {
    /// Key poses, sequence descriptor, inertial, decision-level, feature-level.
    pub(super) by_method: [Option<usize>; 5],
    /// The wearable was there.
    pub(super) inertial: bool,
    /// Share of its skeleton frames kept.
    pub(super) coverage: f64,
}

impl Answers {
    pub(super) fn decision(&self) -> Option<usize> {
        self.by_method[3]
    }

    pub(super) fn feature(&self) -> Option<usize> {
        self.by_method[4]
    }
}

/// One recording with the frames `lost` gone and its wearable there or not, answered by every
/// method of the fold's models.
pub(super) fn answer_recording(
    m: &FoldModels,
    p: &Prepared<'_>,
    lost: &[bool],
    with_inertial: bool,
) -> Result<Answers> {
    let n = p.recording.frames();
    let frames = kept_frames(&p.recording.bodies[0], lost);
    let coverage = frames.len() as f64 / n.max(1) as f64;
    let inertial = p.inertial.as_ref().filter(|_| with_inertial);
    let sd = m.decision.skeleton_decision(SkeletonPart {
        frames: &frames,
        coverage,
    })?;
    let descriptor = (frames.len() >= sequence::MIN_FRAMES)
        .then(|| sequence::descriptor(&frames, m.joints))
        .transpose()?;
    let id = descriptor
        .as_ref()
        .map(|d| m.descriptor.scores(d).map(|s| argmax(&s)))
        .transpose()?;
    let idec = inertial
        .map(|f| m.decision.inertial_decision(f))
        .transpose()?;
    let decision = m
        .decision
        .fuse(sd.as_ref(), idec.as_ref())
        .ok()
        .map(|f| f.class);
    let feature = if descriptor.is_none() && inertial.is_none() {
        None
    } else {
        let row = join_features(&[
            (descriptor.as_deref(), &m.descriptor_fill),
            (inertial.map(Vec::as_slice), &m.inertial_fill),
        ]);
        let whole = inertial.is_some() && frames.len() == n;
        let model = match &m.complete {
            Some(complete) if whole => complete,
            _ => &m.fused,
        };
        Some(argmax(&model.scores(&row)?))
    };
    Ok(Answers {
        by_method: [
            sd.as_ref().map(|d| argmax(&d.probabilities)),
            id,
            idec.as_ref().map(|d| argmax(&d.probabilities)),
            decision,
            feature,
        ],
        inertial: inertial.is_some(),
        coverage,
    })
}
