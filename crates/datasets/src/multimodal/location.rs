//! What the room adds (thesis ch. 7): every activity pooled (no per-environment split), the
//! skeleton's key-pose decision without and with the location prior
//! ([`carebridge_har::fusion::location`]), as the model of each fold carries it
//! ([`crate::evaluate::rooms::train_with_rooms`]: the prior's strength, and the calibration of
//! the votes when the model has no open set, fitted inside the training fold on held-out
//! training subjects).
//!
//! CAD-60 lists some recordings under several environments (the same "drinking water" recording
//! under the bedroom, the kitchen, the living room and the office): the prior learns every
//! listed (room, activity) pair, and a test recording is tested once in each of its rooms.
//! Recordings with no room (CAD-60's "still" and "random") are left out, as the per-environment
//! protocol leaves them out.

use crate::dataset::{Dataset, Recording};
use crate::error::{DatasetError, Result};
use crate::evaluate::rooms::{rooms, train_with_rooms};
use crate::evaluate::segments;
use crate::metrics::{Confusion, Summary};
use crate::protocol::{folds, Protocol};
use carebridge_har::activity::{ActivityParams, OpenSetChoice};
use carebridge_har::cluster::KeyPoseMemo;
use serde::{Deserialize, Serialize};

/// A run of the location protocol.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LocationReport {
    /// Dataset name.
    pub dataset: String,
    /// Protocol name.
    pub protocol: String,
    /// The column that names the room.
    pub column: String,
    /// The skeleton model's settings.
    pub params: ActivityParams,
    /// Per fold, the prior's strength chosen on its training subjects.
    pub strengths: Vec<f64>,
    /// Per fold, the sharpness of the calibration that turns the votes into probabilities
    /// before the prior weighs them ([`carebridge_har::fusion::Calibration`], fitted on the
    /// same held-out training subjects); `None` with an open set, whose probabilities are
    /// already calibrated.
    pub sharpness: Vec<Option<f64>>,
    /// Test cases (a recording in each of its rooms).
    pub tested: usize,
    /// Without the prior.
    pub without: Summary,
    /// With it.
    pub with: Summary,
    /// Live windows: the test recordings cut as a robot's stream is ([`WINDOW_S`] every
    /// [`WINDOW_STEP_S`]), each window in each of its recording's rooms.
    #[serde(default)]
    pub windows_tested: usize,
    /// Over the live windows, without the prior.
    #[serde(default)]
    pub windows_without: Option<Summary>,
    /// Over the live windows, with it.
    #[serde(default)]
    pub windows_with: Option<Summary>,
    /// Confusion without the prior.
    pub confusion_without: Confusion,
    /// Confusion with it.
    pub confusion_with: Confusion,
    /// Seconds (reading excluded).
    pub seconds: f64,
}

/// A live window's length: the recognizer's default (`recognizer.window_s`), as the multimodal
/// protocol's live windows.
pub const WINDOW_S: f64 = super::LIVE_WINDOW_S;
/// How far apart the live windows of a test recording are cut: half a window.
pub const WINDOW_STEP_S: f64 = WINDOW_S / 2.0;

/// Run the protocol on the recordings of `dataset` that have a room in `column`.
pub fn evaluate(
    dataset: &Dataset,
    protocol: &Protocol,
    params: &ActivityParams,
    column: &str,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<LocationReport> {
    let started = std::time::Instant::now();
    let kept: Vec<Recording> = dataset
        .recordings
        .iter()
        .filter(|r| !rooms(r, column).is_empty())
        .cloned()
        .collect();
    if kept.is_empty() {
        return Err(DatasetError::Protocol(format!(
            "no recording of {} has a room in column '{column}'",
            dataset.name
        )));
    }
    let mut classes: Vec<String> = Vec::new();
    for r in &kept {
        if !classes.contains(&r.label) {
            classes.push(r.label.clone());
        }
    }
    let memo = KeyPoseMemo::default();
    memo.scope(|| {
        let fold_list = folds(&kept, protocol, params.seed)?;
        let mut without = Confusion::new(classes.clone());
        let mut with = Confusion::new(classes.clone());
        let mut windows_without = Confusion::new(classes.clone());
        let mut windows_with = Confusion::new(classes.clone());
        let mut strengths = Vec::new();
        let mut sharpness = Vec::new();
        for (fi, fold) in fold_list.iter().enumerate() {
            progress(&format!(
                "fold {}/{} ({}): training, the prior's strength chosen on the training subjects",
                fi + 1,
                fold_list.len(),
                fold.name
            ));
            let train_recs: Vec<&Recording> = fold.train.iter().map(|&i| &kept[i]).collect();
            let model = train_with_rooms(params, &train_recs, &classes, column)?;
            let room = model.room.as_ref().ok_or_else(|| {
                DatasetError::Protocol("a model trained with rooms has no room prior".into())
            })?;
            strengths.push(room.strength);
            sharpness.push(room.calibration.map(|c| c.sharpness));
            progress(&format!("  strength {}; testing", room.strength));
            for r in fold.test.iter().map(|&i| &kept[i]) {
                let label = classes.iter().position(|c| *c == r.label).unwrap_or(0);
                let alone = model.classify(&r.bodies)?;
                for room in rooms(r, column) {
                    without.add(label, alone.class);
                    with.add(label, model.classify_in(&r.bodies, Some(&room))?.class);
                }
                // half a window apart, as the open set's segments are cut
                let frames = (WINDOW_S * r.fps(dataset.fps)).round() as usize;
                for window in segments(r, OpenSetChoice::Segments { frames }) {
                    let alone = model.classify(&window)?;
                    for room in rooms(r, column) {
                        windows_without.add(label, alone.class);
                        windows_with.add(label, model.classify_in(&window, Some(&room))?.class);
                    }
                }
            }
        }
        Ok(LocationReport {
            dataset: dataset.name.clone(),
            protocol: protocol.name(),
            column: column.to_string(),
            params: *params,
            strengths,
            sharpness,
            tested: without.total(),
            without: without.summary(),
            with: with.summary(),
            windows_tested: windows_without.total(),
            windows_without: Some(windows_without.summary()),
            windows_with: Some(windows_with.summary()),
            confusion_without: without,
            confusion_with: with,
            seconds: started.elapsed().as_secs_f64(),
        })
    })
}
