//! Skeleton and wearable together (thesis ch. 7), evaluated offline: each recording's skeleton
//! decision (the key-pose activity model), its inertial decision (the window features of
//! [`carebridge_har::inertial::features`] and a classifier), their decision-level fusion with the
//! weight learned inside the training folds, feature-level fusion (the skeleton sequence
//! descriptor beside the inertial features, one classifier), and the two chosen per state of the
//! streams ([`StreamRoutes`]). Every method is also tested with the skeleton lost for stretches
//! ([`outage`]) and with the wearable missing. `location` is the room prior on CAD-60.

mod answers;
mod conditions;
mod fused_rows;
mod inputs;
mod kinds;
pub mod location;
pub mod outage;
pub mod report;
mod routes;
pub mod streams;
mod training;

pub use fused_rows::AUGMENT_OUTAGES;
pub use kinds::{FoldKinds, C_GRID};
pub use routes::{FusionLevel, RouteChoice, StreamRoutes};
pub use streams::Confidence;

pub use inputs::{
    CalibrationData, CompleteExpert, Condition, ConditionResult, MultimodalSettings, TrainingData,
    LIVE_STEP_S, LIVE_WINDOWS, LIVE_WINDOW_S, METHODS,
};

use crate::dataset::Dataset;
use crate::error::{DatasetError, Result};
use crate::metrics::Confusion;
use crate::protocol::{folds, Protocol};
use carebridge_har::cluster::KeyPoseMemo;
use carebridge_har::timebase::MODEL_FPS;
use conditions::run_conditions;
use inputs::{prepare, Prepared};
use kinds::choose_kinds;
use routes::choose_routes;
use serde::{Deserialize, Serialize};
use training::{learn_fusion, FoldModels};

/// A whole multimodal run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MultimodalReport {
    /// Dataset name.
    pub dataset: String,
    /// Protocol name.
    pub protocol: String,
    /// Its settings.
    pub settings: MultimodalSettings,
    /// Per fold, the skeleton's weight in decision-level fusion (the wearable's is 1 minus it),
    /// chosen on the fold's training subjects alone.
    pub skeleton_weights: Vec<f64>,
    /// Per fold, the vector classifiers chosen on its training subjects.
    pub classifiers: Vec<FoldKinds>,
    /// Per fold, which fusion answers each state of the streams, chosen on its training subjects
    /// (none with fewer than three; reports made before it have none).
    #[serde(default)]
    pub routes: Vec<Option<StreamRoutes>>,
    /// Test recordings.
    pub tested: usize,
    /// Per condition, the figures.
    pub conditions: Vec<ConditionResult>,
    /// Per fold, decision-level fusion on the test subjects' live windows ([`streams`]: their
    /// trials of each action back to back, cut as the live recognizer cuts them), once with the
    /// calibrations fitted on whole recordings and once on live windows.
    #[serde(default)]
    pub live_windows: Vec<Vec<Confidence>>,
    /// Seconds the protocol took (reading excluded).
    pub seconds: f64,
}

/// Run the multimodal protocol on a dataset whose recordings carry a wearable (at the models'
/// frame rate: call [`Dataset::at_rate`] first). `progress` hears of each step.
pub fn evaluate(
    dataset: &Dataset,
    protocol: &Protocol,
    settings: &MultimodalSettings,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<MultimodalReport> {
    let started = std::time::Instant::now();
    check_ready(dataset)?;
    let classes = dataset.classes();
    let memo = KeyPoseMemo::default();
    memo.scope(|| {
        let prepared: Vec<Prepared<'_>> = dataset
            .recordings
            .iter()
            .map(|r| prepare(r, &classes))
            .collect::<Result<_>>()?;
        let fold_list = folds(&dataset.recordings, protocol, settings.seed)?;
        let mut weights = Vec::new();
        let mut fold_kinds = Vec::new();
        let mut routes = Vec::new();
        let mut results: Vec<ConditionResult> = Vec::new();
        let mut tested = 0;
        let mut live_windows = Vec::new();
        for (fi, fold) in fold_list.iter().enumerate() {
            let train: Vec<&Prepared<'_>> = fold.train.iter().map(|&i| &prepared[i]).collect();
            let test: Vec<&Prepared<'_>> = fold.test.iter().map(|&i| &prepared[i]).collect();
            progress(&format!(
                "fold {}/{} ({}): choosing the classifiers on the training subjects",
                fi + 1,
                fold_list.len(),
                fold.name
            ));
            let kinds = choose_kinds(&train, classes.len(), settings)?;
            progress(&format!(
                "  classifiers chosen: {kinds:?}; learning the fusion weight"
            ));
            let fit = learn_fusion(&train, &classes, settings, kinds.inertial)?;
            fold_kinds.push(kinds);
            weights.push(fit.skeleton_weight);
            progress(&format!(
                "  skeleton weight {:.2}; training the models",
                fit.skeleton_weight
            ));
            let models = FoldModels::train(&train, &classes, settings, kinds, fit)?;
            progress(
                "  choosing the fusion for each state of the streams on the training subjects",
            );
            let fold_routes = choose_routes(&train, &classes, settings)?;
            let fold_results = run_conditions(
                &models,
                &test,
                &classes,
                settings,
                fold_routes.as_ref(),
                progress,
            )?;
            routes.push(fold_routes);
            progress("  the test subjects' live windows, with each calibration");
            let windows = streams::stream_windows(&test, LIVE_WINDOW_S, LIVE_STEP_S);
            let mut live = Vec::new();
            for data in [CalibrationData::Recordings, LIVE_WINDOWS] {
                let model = if data == settings.calibration {
                    models.decision.clone()
                } else {
                    let other = MultimodalSettings {
                        calibration: data,
                        ..settings.clone()
                    };
                    let fit = learn_fusion(&train, &classes, &other, kinds.inertial)?;
                    training::decision_model(&train, &classes, &other, kinds.inertial, fit)?
                };
                live.push(streams::confidence(&model, &windows, data)?);
            }
            live_windows.push(live);
            tested += test.len();
            if results.is_empty() {
                results = fold_results;
            } else {
                for (into, from) in results.iter_mut().zip(fold_results) {
                    for (c, f) in into.confusions.iter_mut().zip(&from.confusions) {
                        c.merge(f);
                    }
                    for (a, b) in into.answered.iter_mut().zip(&from.answered) {
                        *a += b;
                    }
                }
            }
        }
        for r in &mut results {
            r.methods = r.confusions.iter().map(Confusion::summary).collect();
        }
        Ok(MultimodalReport {
            dataset: dataset.name.clone(),
            protocol: protocol.name(),
            settings: settings.clone(),
            skeleton_weights: weights,
            classifiers: fold_kinds,
            routes,
            tested,
            conditions: results,
            live_windows,
            seconds: started.elapsed().as_secs_f64(),
        })
    })
}

/// What both [`evaluate`] and [`train_model`] need: one body, the models' frame rate, and a
/// wearable on some recording.
fn check_ready(dataset: &Dataset) -> Result<()> {
    if dataset.bodies != 1 {
        return Err(DatasetError::Protocol(
            "multimodal evaluation is for one-body datasets".into(),
        ));
    }
    if dataset.fps != MODEL_FPS {
        return Err(DatasetError::Protocol(format!(
            "bring the dataset to {MODEL_FPS} fps first (it is at {})",
            dataset.fps
        )));
    }
    if dataset.recordings.iter().all(|r| r.wearables.is_empty()) {
        return Err(DatasetError::Protocol(format!(
            "{} has no wearable data",
            dataset.name
        )));
    }
    Ok(())
}

/// Train the decision-level model the live recognizer runs ([`MultimodalModel`]) on every
/// recording of `dataset` that has a wearable (at the models' frame rate): the skeleton's
/// key-pose model and the wearable's classifier on all of them, the classifier's C, the
/// calibrations and the skeleton's weight by holding each subject out in turn, as inside a
/// fold of [`evaluate`]. The model's `worn` is the most common placement in the data.
///
/// [`MultimodalModel`]: carebridge_har::fusion::MultimodalModel
pub fn train_model(
    dataset: &Dataset,
    settings: &MultimodalSettings,
) -> Result<carebridge_har::fusion::MultimodalModel> {
    check_ready(dataset)?;
    let classes = dataset.classes();
    let memo = KeyPoseMemo::default();
    memo.scope(|| {
        let prepared: Vec<Prepared<'_>> = dataset
            .recordings
            .iter()
            .filter(|r| !r.wearables.is_empty())
            .map(|r| prepare(r, &classes))
            .collect::<Result<_>>()?;
        let all: Vec<&Prepared<'_>> = prepared.iter().collect();
        // the live model is decision-level fusion: feature-level fusion's expert is not needed
        let decision_only = MultimodalSettings {
            complete_expert: CompleteExpert::Never,
            ..settings.clone()
        };
        let kinds = choose_kinds(&all, classes.len(), &decision_only)?;
        let fit = learn_fusion(&all, &classes, settings, kinds.inertial)?;
        training::decision_model(&all, &classes, settings, kinds.inertial, fit)
    })
}
