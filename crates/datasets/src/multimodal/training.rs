//! The models of one fold, all trained on its training recordings alone: the skeleton's
//! key-pose model, the vector classifiers (of the kinds `kinds` chose), feature-level fusion
//! with its modality-dropout copies, and decision-level fusion's calibrations and weight.

use super::fused_rows::FusedParts;
use super::inputs::{prepare, CalibrationData, MultimodalSettings, Prepared, TrainingData};
use super::kinds::FoldKinds;
use super::streams::stream_windows;
use crate::error::Result;
use carebridge_har::activity::{sequence, ActivityModel, ActivityParams};
use carebridge_har::classify::ClassifierKind;
use carebridge_har::fusion::{
    choose_weight, column_means, fit_fused_sharpness, skeleton_votes, Calibration, MultimodalModel,
    VectorModel,
};
use carebridge_har::inertial::features::features_over;
use carebridge_har::inertial::sync;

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
