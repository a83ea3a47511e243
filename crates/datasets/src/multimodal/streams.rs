//! Live windows from segmented recordings: a subject's trials of one action played back to back
//! (both streams, on one clock) and cut into windows of the live recognizer's length at every
//! step, as a robot streaming that subject would see them. Most windows straddle two trials,
//! or a trial and the rest around it, which whole segmented recordings never show a model. The
//! calibrations fitted on such windows ([`CalibrationData::LiveWindows`]) make the confidence of
//! a live answer honest; [`confidence`] measures it.

use super::inputs::{CalibrationData, Prepared};
use crate::dataset::{Recording, Wearable};
use crate::error::Result;
use carebridge_har::fusion::{MultimodalModel, SkeletonPart};
use carebridge_har::inertial::ImuSample;
use carebridge_har::timebase::MODEL_FPS;
use carebridge_har::Skeleton;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// One live window: its skeleton frames (at [`MODEL_FPS`]), the wearable's samples over it (times
/// from the window's start) and the class of the action streamed.
#[derive(Debug, Clone)]
pub struct StreamWindow {
    /// Frames in the window.
    pub frames: Vec<Skeleton>,
    /// Inertial samples in the window.
    pub samples: Vec<ImuSample>,
    /// The action's class.
    pub label: usize,
    /// Who performed it.
    pub subject: String,
    /// Where the wearable was worn.
    pub worn: String,
}

impl StreamWindow {
    /// The window as a recording of class `classes[label]` (for training on live windows).
    pub fn to_recording(&self, classes: &[String], index: usize) -> Recording {
        Recording {
            id: format!("{}-window-{index}", self.subject),
            label: classes.get(self.label).cloned().unwrap_or_default(),
            subject: self.subject.clone(),
            extra: Default::default(),
            bodies: vec![self.frames.clone()],
            wearables: vec![Wearable {
                worn: self.worn.clone(),
                samples: self.samples.clone(),
            }],
        }
    }
}

/// One (subject, action)'s trials back to back: frames and the wearable's samples on one clock,
/// and where the first trial's wearable was worn.
type Stream = (Vec<Skeleton>, Vec<ImuSample>, String);

/// Every window of `window_s` seconds, `step_s` apart, over each (subject, action)'s recordings
/// with a wearable played back to back in dataset order. The wearable's clock is the
/// recording's: frame `i` at `i / MODEL_FPS` seconds, so each recording is shifted by the
/// length of those before it. A stream shorter than one window gives none.
pub(super) fn stream_windows(
    items: &[&Prepared<'_>],
    window_s: f64,
    step_s: f64,
) -> Vec<StreamWindow> {
    let mut streams: BTreeMap<(&str, usize), Stream> = BTreeMap::new();
    for p in items {
        let Some(w) = p.recording.wearables.first() else {
            continue;
        };
        let (frames, samples, _) = streams
            .entry((p.recording.subject.as_str(), p.label))
            .or_insert_with(|| (Vec::new(), Vec::new(), w.worn.clone()));
        let shift = frames.len() as f64 / MODEL_FPS;
        let n = p.recording.frames();
        frames.extend_from_slice(&p.recording.bodies[0][..n]);
        let end = n as f64 / MODEL_FPS;
        samples.extend(
            w.samples
                .iter()
                .filter(|s| s.t >= 0.0 && s.t < end)
                .map(|s| ImuSample {
                    t: s.t + shift,
                    ..*s
                }),
        );
    }
    let per_window = (window_s * MODEL_FPS).round() as usize;
    let step = ((step_s * MODEL_FPS).round() as usize).max(1);
    let mut out = Vec::new();
    for ((subject, label), (frames, samples, worn)) in streams {
        let mut start = 0;
        while per_window > 0 && start + per_window <= frames.len() {
            let (t0, t1) = (
                start as f64 / MODEL_FPS,
                (start + per_window) as f64 / MODEL_FPS,
            );
            out.push(StreamWindow {
                frames: frames[start..start + per_window].to_vec(),
                samples: samples
                    .iter()
                    .filter(|s| s.t >= t0 && s.t < t1)
                    .map(|s| ImuSample { t: s.t - t0, ..*s })
                    .collect(),
                label,
                subject: subject.to_string(),
                worn: worn.clone(),
            });
            start += step;
        }
    }
    out
}

/// How honest a model's confidence is on live windows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Confidence {
    /// What the calibrations were fitted on.
    pub calibrated_on: CalibrationData,
    /// The skeleton's weight that came with them.
    pub skeleton_weight: f64,
    /// The fused decisions' sharpness that came with them.
    #[serde(default)]
    pub fused_sharpness: f64,
    /// Windows answered.
    pub windows: usize,
    /// Share answered right.
    pub accuracy: f64,
    /// Mean probability of the answer.
    pub mean_confidence: f64,
    /// Mean probability of the answer when it was wrong.
    pub mean_confidence_wrong: f64,
    /// Wrong answers given with a probability of 0.9 or more.
    pub wrong_above_0_9: usize,
    /// Expected calibration error over 10 bins of the answer's probability.
    pub ece: f64,
    /// Share of the windows the wearable alone answers right (the camera has lost the person).
    #[serde(default)]
    pub wearable_alone_accuracy: f64,
}

/// Bins of the expected calibration error.
pub const ECE_BINS: usize = 10;

/// The fused answers of `model` on `windows` (both streams), and how honest their probabilities
/// are.
pub fn confidence(
    model: &MultimodalModel,
    windows: &[StreamWindow],
    calibrated_on: CalibrationData,
) -> Result<Confidence> {
    let mut answers: Vec<(f64, bool)> = Vec::new();
    let mut alone_right = 0usize;
    for w in windows {
        let skeleton = SkeletonPart {
            frames: &w.frames,
            coverage: 1.0,
        };
        let inertial = (!w.samples.is_empty()).then_some(w.samples.as_slice());
        if let Ok(d) = model.decide(None, inertial) {
            alone_right += usize::from(d.class == w.label);
        }
        let Ok(d) = model.decide(Some(skeleton), inertial) else {
            continue;
        };
        let p = d.probabilities.get(d.class).copied().unwrap_or(0.0);
        answers.push((p, d.class == w.label));
    }
    let n = answers.len().max(1) as f64;
    let wrong: Vec<f64> = answers.iter().filter(|a| !a.1).map(|a| a.0).collect();
    let mut ece = 0.0;
    for b in 0..ECE_BINS {
        let (lo, hi) = (b as f64 / ECE_BINS as f64, (b + 1) as f64 / ECE_BINS as f64);
        let bin: Vec<&(f64, bool)> = answers
            .iter()
            .filter(|(p, _)| *p >= lo && (*p < hi || (b + 1 == ECE_BINS && *p <= hi)))
            .collect();
        if bin.is_empty() {
            continue;
        }
        let m = bin.len() as f64;
        let conf = bin.iter().map(|a| a.0).sum::<f64>() / m;
        let acc = bin.iter().filter(|a| a.1).count() as f64 / m;
        ece += m / n * (conf - acc).abs();
    }
    Ok(Confidence {
        calibrated_on,
        skeleton_weight: model.skeleton_weight,
        fused_sharpness: model.fused_sharpness,
        windows: answers.len(),
        accuracy: answers.iter().filter(|a| a.1).count() as f64 / n,
        mean_confidence: answers.iter().map(|a| a.0).sum::<f64>() / n,
        mean_confidence_wrong: wrong.iter().sum::<f64>() / wrong.len().max(1) as f64,
        wrong_above_0_9: wrong.iter().filter(|p| **p >= 0.9).count(),
        ece,
        wearable_alone_accuracy: alone_right as f64 / windows.len().max(1) as f64,
    })
}

#[cfg(test)]
mod tests {
    use super::super::inputs::prepare;
    use super::*;
    use carebridge_har::SkeletonModel;

    /// A recording of `frames` frames at the models' rate with a 50 Hz wearable whose x
    /// acceleration is the recording's number.
    fn recording(id: &str, subject: &str, label: &str, frames: usize, mark: f64) -> Recording {
        let m = SkeletonModel::Nite15;
        let body = (0..frames)
            .map(|i| {
                let joints = (0..m.joint_count())
                    .map(|j| [j as f64 * 0.01, 1.0 + i as f64 * 0.001, 2.0])
                    .collect();
                Skeleton::new(m, joints).unwrap()
            })
            .collect();
        let seconds = frames as f64 / MODEL_FPS;
        let samples = (0..(seconds * 50.0) as usize)
            .map(|k| ImuSample {
                t: k as f64 / 50.0,
                acc: [mark, 0.0, 1.0],
                gyro: [0.0; 3],
            })
            .collect();
        Recording {
            id: id.into(),
            label: label.into(),
            subject: subject.into(),
            extra: Default::default(),
            bodies: vec![body],
            wearables: vec![Wearable {
                worn: "right_wrist".into(),
                samples,
            }],
        }
    }

    #[test]
    fn trials_play_back_to_back_and_windows_straddle_them() {
        let classes = vec!["wave".to_string(), "clap".to_string()];
        // subject 1 waves twice (2 s and 3 s), claps once (2 s: shorter than a window)
        let recs = [
            recording("a", "s1", "wave", 60, 1.0),
            recording("b", "s1", "clap", 60, 5.0),
            recording("c", "s1", "wave", 90, 2.0),
        ];
        let prepared: Vec<_> = recs.iter().map(|r| prepare(r, &classes).unwrap()).collect();
        let items: Vec<_> = prepared.iter().collect();
        let windows = stream_windows(&items, 4.0, 0.5);
        // the waves make one 5 s stream: windows start at 0, 0.5 and 1 s; the clap makes none
        assert_eq!(windows.len(), 3);
        for (i, w) in windows.iter().enumerate() {
            assert_eq!(w.label, 0);
            assert_eq!(w.frames.len(), 120);
            assert!(w.samples.iter().all(|s| s.t >= 0.0 && s.t < 4.0));
            assert!(w.samples.windows(2).all(|p| p[0].t < p[1].t));
            // 50 Hz over 4 s, from both trials: the first trial's samples until 2 s in the
            // stream, the second's after
            assert_eq!(w.samples.len(), 200, "window {i}");
            let from_first = w.samples.iter().filter(|s| s.acc[0] == 1.0).count();
            assert_eq!(from_first, 100 - 25 * i, "window {i}");
            assert!(w.samples.iter().all(|s| s.acc[0] != 5.0));
        }
    }
}
