//! What every part of the multimodal protocol shares: its settings, the methods and conditions
//! it reports, and each recording made ready (its class and its inertial window over the span
//! both streams cover).

use crate::dataset::Recording;
use crate::error::{DatasetError, Result};
use crate::metrics::{Confusion, Summary};
use carebridge_har::activity::ActivityParams;
use carebridge_har::classify::ClassifierKind;
use carebridge_har::inertial::features::features_over;
use carebridge_har::inertial::sync::{self, Span};
use carebridge_har::timebase::MODEL_FPS;
use serde::{Deserialize, Serialize};

/// What decision-level fusion's calibrations and weight are fitted on.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum CalibrationData {
    /// The held-out training subjects' whole recordings (the protocol's unit).
    #[default]
    Recordings,
    /// Their live windows (the `streams` module).
    LiveWindows {
        /// Window length, seconds.
        window_s: f64,
        /// Step between window starts, seconds.
        step_s: f64,
    },
}

/// What decision-level fusion's two models (the skeleton's key poses, the wearable's classifier)
/// are trained on.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum TrainingData {
    /// The training subjects' whole recordings.
    #[default]
    Recordings,
    /// Their whole recordings and their live windows (the `streams` module), as a robot's stream
    /// cuts them.
    WithLiveWindows {
        /// Window length, seconds.
        window_s: f64,
        /// Step between window starts, seconds.
        step_s: f64,
    },
}

/// The live recognizer's default activity window, seconds (services/recognizer: 4 s).
pub const LIVE_WINDOW_S: f64 = 4.0;

/// The step between live windows, seconds: half the recognizer's default hop, for more windows
/// to fit on.
pub const LIVE_STEP_S: f64 = 0.5;

/// Calibration on live windows of [`LIVE_WINDOW_S`] every [`LIVE_STEP_S`].
pub const LIVE_WINDOWS: CalibrationData = CalibrationData::LiveWindows {
    window_s: LIVE_WINDOW_S,
    step_s: LIVE_STEP_S,
};

/// The settings of a multimodal run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MultimodalSettings {
    /// The skeleton's key-pose activity model.
    pub skeleton: ActivityParams,
    /// The inertial classifier.
    pub inertial: ClassifierKind,
    /// The classifier of the skeleton sequence descriptor and of feature-level fusion.
    pub descriptor: ClassifierKind,
    /// Shares of skeleton frames lost in the outage runs.
    pub outages: Vec<f64>,
    /// Shortest and longest outage, seconds.
    pub outage_seconds: (f64, f64),
    /// Seed of the outages.
    pub seed: u64,
    /// What decision-level fusion's calibrations and weight are fitted on.
    #[serde(default)]
    pub calibration: CalibrationData,
    /// What decision-level fusion's two models are trained on.
    #[serde(default)]
    pub training: TrainingData,
    /// Whether feature-level fusion may answer recordings with both streams whole from a model
    /// trained on whole recordings alone. Reports made before it read as `never`.
    #[serde(default)]
    pub complete_expert: CompleteExpert,
}

/// Whether feature-level fusion keeps an expert for complete data beside its dropout-trained
/// model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CompleteExpert {
    /// One dropout-trained model answers every recording.
    #[default]
    Never,
    /// Each fold chooses on its training subjects (holding each out in turn) whether a model
    /// trained on whole recordings answers the test recordings whose two streams are whole.
    Chosen,
}

impl Default for MultimodalSettings {
    fn default() -> Self {
        Self {
            skeleton: ActivityParams::improved(),
            inertial: ClassifierKind::Svm { c: 1.0 },
            descriptor: ClassifierKind::Svm { c: 1.0 },
            outages: vec![0.3, 0.6],
            outage_seconds: (1.0, 3.0),
            seed: 10,
            calibration: CalibrationData::Recordings,
            training: TrainingData::Recordings,
            complete_expert: CompleteExpert::Chosen,
        }
    }
}

/// The methods compared, in report order.
pub const METHODS: [&str; 6] = [
    "skeleton (key poses)",
    "skeleton (sequence descriptor)",
    "inertial",
    "decision-level fusion",
    "feature-level fusion",
    "fusion chosen per case",
];

/// What the test recordings were given.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Condition {
    /// A short name (`both`, `skeleton lost 30 %`, `no wearable`).
    pub name: String,
    /// Share of skeleton frames lost (measured).
    pub skeleton_lost: f64,
    /// The wearable was there.
    pub inertial: bool,
}

/// One condition's figures, per method (in [`METHODS`] order).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ConditionResult {
    /// The condition.
    pub condition: Condition,
    /// Per method: accuracy and macro figures over every test recording (a method with nothing
    /// to go on counts as wrong).
    pub methods: Vec<Summary>,
    /// Per method: test recordings it could answer.
    pub answered: Vec<usize>,
    /// Per method: the confusion matrix.
    pub confusions: Vec<Confusion>,
}

/// One recording, ready: its class, its frames at the models' rate and its inertial window.
pub(super) struct Prepared<'a> {
    pub(super) recording: &'a Recording,
    pub(super) label: usize,
    /// Inertial features over the span both streams cover; `None` without a wearable.
    pub(super) inertial: Option<Vec<f64>>,
}

pub(super) fn prepare<'a>(r: &'a Recording, classes: &[String]) -> Result<Prepared<'a>> {
    let label = classes
        .iter()
        .position(|c| *c == r.label)
        .ok_or_else(|| DatasetError::Protocol(format!("class '{}' not listed", r.label)))?;
    let frames = r.frames();
    let skeleton_span = Span {
        start: 0.0,
        end: frames.saturating_sub(1) as f64 / MODEL_FPS,
    };
    let inertial = match r.wearables.first() {
        Some(w) => {
            let span = sync::span(&w.samples)
                .and_then(|s| s.overlap(&skeleton_span))
                .ok_or_else(|| {
                    DatasetError::Protocol(format!(
                        "{}: the wearable and the skeleton share no time",
                        r.id
                    ))
                })?;
            Some(features_over(&w.samples, span)?)
        }
        None => None,
    };
    Ok(Prepared {
        recording: r,
        label,
        inertial,
    })
}
