//! What feature-level fusion is trained on: each training recording's sequence descriptor and
//! inertial features joined, whole and in modality-dropout copies (the skeleton lost for
//! stretches, or either stream missing, filled as at test time).

use super::inputs::{MultimodalSettings, Prepared};
use super::outage;
use crate::error::Result;
use carebridge_har::activity::sequence;
use carebridge_har::fusion::join_features;
use carebridge_har::timebase::MODEL_FPS;
use carebridge_har::Skeleton;

/// The shares of skeleton frames lost in feature-level fusion's training copies (set before
/// any test run, not chosen on results).
pub const AUGMENT_OUTAGES: [f64; 2] = [0.3, 0.6];

/// The outage runs' shortest and longest length in frames at the models' rate.
pub(super) fn outage_run(s: &MultimodalSettings) -> (usize, usize) {
    (
        (s.outage_seconds.0 * MODEL_FPS).round() as usize,
        (s.outage_seconds.1 * MODEL_FPS).round() as usize,
    )
}

/// The frames a mask keeps.
pub(super) fn kept_frames(frames: &[Skeleton], lost: &[bool]) -> Vec<Skeleton> {
    frames
        .iter()
        .zip(lost)
        .filter(|(_, l)| !**l)
        .map(|(f, _)| f.clone())
        .collect()
}

/// What feature-level fusion is trained on: the training recordings that have a wearable, each
/// one's sequence descriptor, inertial features and class, and the fills of a missing part.
pub(super) struct FusedParts<'a, 'p> {
    pub(super) items: &'a [&'a Prepared<'p>],
    pub(super) descriptors: &'a [Vec<f64>],
    pub(super) inertial: &'a [Vec<f64>],
    pub(super) labels: &'a [usize],
    pub(super) descriptor_fill: &'a [f64],
    pub(super) inertial_fill: &'a [f64],
}

impl FusedParts<'_, '_> {
    /// Each recording with both streams whole.
    pub(super) fn whole_rows(&self) -> Vec<Vec<f64>> {
        self.descriptors
            .iter()
            .zip(self.inertial)
            .map(|(d, f)| {
                join_features(&[
                    (Some(d), self.descriptor_fill),
                    (Some(f), self.inertial_fill),
                ])
            })
            .collect()
    }

    /// Modality dropout: beside each recording, copies with the skeleton lost for stretches
    /// (`AUGMENT_OUTAGES`), with no skeleton and with no wearable, the missing part filled as at
    /// test time. So the model learns what a missing stream looks like.
    pub(super) fn dropout_rows(
        &self,
        s: &MultimodalSettings,
    ) -> Result<(Vec<Vec<f64>>, Vec<usize>)> {
        let joints = s.skeleton.joints;
        let lengths: Vec<usize> = self.items.iter().map(|p| p.recording.frames()).collect();
        let run = outage_run(s);
        let masks: Vec<Vec<Vec<bool>>> = AUGMENT_OUTAGES
            .iter()
            .enumerate()
            .map(|(k, &share)| {
                outage::outage_masks(&lengths, share, run, s.seed ^ (0xA5A5 + k as u64))
            })
            .collect();
        let (dfill, ifill) = (self.descriptor_fill, self.inertial_fill);
        let mut rows = Vec::new();
        let mut labels = Vec::new();
        for (i, ((d, f), &l)) in self
            .descriptors
            .iter()
            .zip(self.inertial)
            .zip(self.labels)
            .enumerate()
        {
            let frames = &self.items[i].recording.bodies[0];
            rows.push(join_features(&[(Some(d), dfill), (Some(f), ifill)]));
            rows.push(join_features(&[(None, dfill), (Some(f), ifill)]));
            rows.push(join_features(&[(Some(d), dfill), (None, ifill)]));
            labels.extend([l, l, l]);
            for m in &masks {
                let kept = kept_frames(frames, &m[i]);
                let dd = (kept.len() >= sequence::MIN_FRAMES)
                    .then(|| sequence::descriptor(&kept, joints))
                    .transpose()?;
                rows.push(join_features(&[(dd.as_deref(), dfill), (Some(f), ifill)]));
                labels.push(l);
            }
        }
        Ok((rows, labels))
    }
}
