//! The models of one fold, all trained on its training recordings alone: the skeleton's
//! key-pose model, the vector classifiers (of the kinds `kinds` chose), feature-level fusion
//! with its modality-dropout copies, and decision-level fusion's calibrations and weight.

use super::inputs::{prepare, CalibrationData, MultimodalSettings, Prepared, TrainingData};
use super::kinds::FoldKinds;
use super::outage;
use super::streams::stream_windows;
use crate::error::Result;
use carebridge_har::activity::{sequence, ActivityModel, ActivityParams};
use carebridge_har::classify::ClassifierKind;
use carebridge_har::fusion::{
    choose_weight, column_means, fit_fused_sharpness, join_features, skeleton_votes, Calibration,
    MultimodalModel, VectorModel,
};
use carebridge_har::inertial::features::features_over;
use carebridge_har::inertial::sync;
use carebridge_har::timebase::MODEL_FPS;
use carebridge_har::Skeleton;

/// A held-out training recording's skeleton scores, inertial scores and class.
type HeldOut = (Vec<f64>, Vec<f64>, usize);

/// What decision-level fusion learned on a fold's training subjects.
#[derive(Debug, Clone, Copy)]
pub(super) struct FusionFit {
    pub(super) skeleton_weight: f64,
    pub(super) fused_sharpness: f64,
    pub(super) skeleton: Calibration,
    pub(super) inertial: Calibration,
}

fn train_skeleton(
    items: &[&Prepared<'_>],
    classes: &[String],
    params: &ActivityParams,
) -> Result<ActivityModel> {
    let recordings: Vec<&crate::dataset::Recording> = items.iter().map(|p| p.recording).collect();
    crate::evaluate::train_activity(params, &recordings, classes)
}

/// Decision-level fusion's two models on `items`: the skeleton's key-pose model and the
/// wearable's classifier, with `s.training`'s live windows of the items beside them when it asks.
fn train_decision_parts(
    items: &[&Prepared<'_>],
    classes: &[String],
    s: &MultimodalSettings,
    inertial_kind: ClassifierKind,
) -> Result<(ActivityModel, VectorModel)> {
    let windows: Vec<crate::dataset::Recording> = match s.training {
        TrainingData::Recordings => Vec::new(),
        TrainingData::WithLiveWindows { window_s, step_s } => {
            stream_windows(items, window_s, step_s)
                .iter()
                .enumerate()
                .map(|(i, w)| w.to_recording(classes, i))
                .collect()
        }
    };
    let extra: Vec<Prepared<'_>> = windows
        .iter()
        .map(|r| prepare(r, classes))
        .collect::<Result<_>>()?;
    let all: Vec<&Prepared<'_>> = items.iter().copied().chain(extra.iter()).collect();
    Ok((
        train_skeleton(&all, classes, &s.skeleton)?,
        train_inertial(&all, classes.len(), inertial_kind, s.seed)?,
    ))
}

fn train_inertial(
    items: &[&Prepared<'_>],
    n_classes: usize,
    kind: ClassifierKind,
    seed: u64,
) -> Result<VectorModel> {
    let (rows, labels): (Vec<Vec<f64>>, Vec<usize>) = items
        .iter()
        .filter_map(|p| p.inertial.clone().map(|f| (f, p.label)))
        .unzip();
    Ok(VectorModel::train(&rows, &labels, n_classes, kind, seed)?)
}

/// Decision-level fusion learned on `train` alone: each training subject is held out in turn,
/// both modalities are trained on the others, and the held-out recordings' scores (or, with
/// [`CalibrationData::LiveWindows`], their live windows' scores) fit each modality's calibration
/// ([`Calibration`]) and then the skeleton's weight ([`choose_weight`]).
pub(super) fn learn_fusion(
    train: &[&Prepared<'_>],
    classes: &[String],
    settings: &MultimodalSettings,
    inertial_kind: ClassifierKind,
) -> Result<FusionFit> {
    let mut subjects: Vec<&str> = train.iter().map(|p| p.recording.subject.as_str()).collect();
    subjects.sort();
    subjects.dedup();
    let held: Vec<Result<Vec<HeldOut>>> = crate::evaluate::par_map(
        &subjects,
        |s| {
            let (out, rest): (Vec<&Prepared<'_>>, Vec<&Prepared<'_>>) =
                train.iter().partition(|p| p.recording.subject == *s);
            let (skeleton, inertial) =
                train_decision_parts(&rest, classes, settings, inertial_kind)?;
            let mut rows = Vec::new();
            if let CalibrationData::LiveWindows { window_s, step_s } = settings.calibration {
                for w in stream_windows(&out, window_s, step_s) {
                    let Some(span) = sync::span(&w.samples) else {
                        continue;
                    };
                    let Some(sd) = skeleton_votes(&skeleton, &w.frames)? else {
                        continue;
                    };
                    let f = features_over(&w.samples, span)?;
                    rows.push((sd, inertial.scores(&f)?, w.label));
                }
                return Ok(rows);
            }
            for p in out {
                let Some(f) = &p.inertial else { continue };
                let frames = &p.recording.bodies[0];
                let Some(sd) = skeleton_votes(&skeleton, frames)? else {
                    continue;
                };
                rows.push((sd, inertial.scores(f)?, p.label));
            }
            Ok(rows)
        },
        |_, _| {},
    );
    let mut first = Vec::new();
    let mut second = Vec::new();
    let mut labels = Vec::new();
    for rows in held {
        for (a, b, l) in rows? {
            first.push(a);
            second.push(b);
            labels.push(l);
        }
    }
    let skeleton = Calibration::fit(&first, &labels);
    let inertial = Calibration::fit(&second, &labels);
    let first: Vec<Vec<f64>> = first.iter().map(|s| skeleton.apply(s)).collect();
    let second: Vec<Vec<f64>> = second.iter().map(|s| inertial.apply(s)).collect();
    let skeleton_weight = choose_weight(&first, &second, &labels);
    Ok(FusionFit {
        skeleton_weight,
        fused_sharpness: fit_fused_sharpness(&first, &second, &labels, skeleton_weight),
        skeleton,
        inertial,
    })
}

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

/// The decision-level model on `train`: the skeleton's key-pose model and the wearable's
/// classifier trained on all of it, with the calibrations and weight `fit` learned on its
/// held-out subjects ([`learn_fusion`]). `worn` is the most common placement among `train`.
pub(super) fn decision_model(
    train: &[&Prepared<'_>],
    classes: &[String],
    s: &MultimodalSettings,
    inertial_kind: ClassifierKind,
    fit: FusionFit,
) -> Result<MultimodalModel> {
    let mut worn: Vec<&str> = train
        .iter()
        .filter_map(|p| p.recording.wearables.first().map(|w| w.worn.as_str()))
        .collect();
    worn.sort();
    let most = worn
        .chunk_by(|a, b| a == b)
        .max_by_key(|c| c.len())
        .and_then(|c| c.first())
        .map_or(String::new(), |w| w.to_string());
    let (skeleton, inertial) = train_decision_parts(train, classes, s, inertial_kind)?;
    Ok(MultimodalModel {
        classes: classes.to_vec(),
        worn: most,
        skeleton,
        inertial,
        skeleton_calibration: fit.skeleton,
        inertial_calibration: fit.inertial,
        skeleton_weight: fit.skeleton_weight,
        fused_sharpness: fit.fused_sharpness,
    })
}

/// Every model of one fold, trained on its training recordings.
pub(super) struct FoldModels {
    /// Each stream's decision and their decision-level fusion, as the live recognizer runs it.
    pub(super) decision: MultimodalModel,
    pub(super) descriptor: VectorModel,
    /// Feature-level fusion trained with its modality-dropout copies: it answers whatever the
    /// test recording has.
    pub(super) fused: VectorModel,
    /// Feature-level fusion trained on whole recordings alone, when the fold chose it
    /// ([`FoldKinds::complete_expert`]): it answers the recordings whose two streams are whole.
    pub(super) complete: Option<VectorModel>,
    pub(super) descriptor_fill: Vec<f64>,
    pub(super) inertial_fill: Vec<f64>,
    pub(super) joints: carebridge_har::normalize::JointSubset,
}

impl FoldModels {
    pub(super) fn train(
        train: &[&Prepared<'_>],
        classes: &[String],
        s: &MultimodalSettings,
        kinds: FoldKinds,
        fit: FusionFit,
    ) -> Result<Self> {
        let joints = s.skeleton.joints;
        let decision = decision_model(train, classes, s, kinds.inertial, fit)?;
        let mut desc_rows = Vec::new();
        let mut iner_rows = Vec::new();
        let mut labels = Vec::new();
        for p in train {
            let d = sequence::descriptor(&p.recording.bodies[0], joints)?;
            if let Some(f) = &p.inertial {
                desc_rows.push(d);
                iner_rows.push(f.clone());
                labels.push(p.label);
            }
        }
        let descriptor =
            VectorModel::train(&desc_rows, &labels, classes.len(), kinds.descriptor, s.seed)?;
        let descriptor_fill = column_means(&desc_rows);
        let inertial_fill = column_means(&iner_rows);
        let with_wearable: Vec<&Prepared<'_>> = train
            .iter()
            .copied()
            .filter(|p| p.inertial.is_some())
            .collect();
        let parts = FusedParts {
            items: &with_wearable,
            descriptors: &desc_rows,
            inertial: &iner_rows,
            labels: &labels,
            descriptor_fill: &descriptor_fill,
            inertial_fill: &inertial_fill,
        };
        let (fused_rows, fused_labels) = parts.dropout_rows(s)?;
        let fused = VectorModel::train(
            &fused_rows,
            &fused_labels,
            classes.len(),
            kinds.fused,
            s.seed,
        )?;
        let complete = if kinds.complete_expert {
            Some(VectorModel::train(
                &parts.whole_rows(),
                &labels,
                classes.len(),
                kinds.fused,
                s.seed,
            )?)
        } else {
            None
        };
        Ok(Self {
            decision,
            descriptor,
            fused,
            complete,
            descriptor_fill,
            inertial_fill,
            joints,
        })
    }
}
