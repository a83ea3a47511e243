//! The in-memory form of every dataset: recordings of one or two bodies with a label, a subject
//! and optional extra columns (environment, split, ...), and
//! the wearable sensors recorded beside the skeleton.

use carebridge_har::inertial::ImuSample;
use carebridge_har::{Skeleton, SkeletonModel};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A wearable inertial sensor recorded beside the skeleton (thesis ch. 7). Its sample times are
/// on the recording's clock: the skeleton's frame `i` is at `i / fps` seconds (the recording's
/// own rate, [`Recording::fps`]), both from 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Wearable {
    /// Where it is worn (`right_wrist`, `right_thigh`, ...).
    pub worn: String,
    /// Its samples, in increasing time.
    pub samples: Vec<ImuSample>,
}

/// One recorded sequence.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Recording {
    /// Identifier (file name without extension, or a path inside the dataset).
    pub id: String,
    /// Class name.
    pub label: String,
    /// Who performed it (or, for two-person sets, the pair).
    pub subject: String,
    /// Extra columns, such as `environment` (which may list several, separated by `;`) or `split`.
    pub extra: BTreeMap<String, String>,
    /// Per body, its frames.
    pub bodies: Vec<Vec<Skeleton>>,
    /// Wearable sensors recorded with it (none for a skeleton-only dataset).
    pub wearables: Vec<Wearable>,
}

impl Recording {
    /// Number of frames (the shortest body's).
    pub fn frames(&self) -> usize {
        self.bodies.iter().map(Vec::len).min().unwrap_or(0)
    }

    /// The recording's own frame rate (its extra column `fps`, as UTD-MHAD's real rate), else
    /// the dataset's.
    pub fn fps(&self, dataset_fps: f64) -> f64 {
        self.extra
            .get("fps")
            .and_then(|v| v.parse::<f64>().ok())
            .filter(|f| f.is_finite() && *f > 0.0)
            .unwrap_or(dataset_fps)
    }
}

/// A whole dataset.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Dataset {
    /// Name.
    pub name: String,
    /// Skeleton model of every frame.
    pub skeleton_model: SkeletonModel,
    /// Nominal frame rate.
    pub fps: f64,
    /// Bodies per recording (1, or 2 for interactions).
    pub bodies: usize,
    /// The recordings.
    pub recordings: Vec<Recording>,
}

impl Dataset {
    /// Class names in first-seen order.
    pub fn classes(&self) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for r in &self.recordings {
            if !out.contains(&r.label) {
                out.push(r.label.clone());
            }
        }
        out
    }

    /// Subjects, sorted.
    pub fn subjects(&self) -> Vec<String> {
        let mut s: Vec<String> = self.recordings.iter().map(|r| r.subject.clone()).collect();
        s.sort();
        s.dedup();
        s
    }

    /// Total frames.
    pub fn total_frames(&self) -> usize {
        self.recordings.iter().map(Recording::frames).sum()
    }

    /// Every recording at `fps` (its own rate, [`Recording::fps`], resampled by
    /// [`carebridge_har::timebase::resample`]; a recording already at `fps` is unchanged), and
    /// the dataset's nominal rate set to it. Activity models train and answer at
    /// [`MODEL_FPS`](carebridge_har::timebase::MODEL_FPS), so evaluation and training bring every
    /// dataset to it first.
    pub fn at_rate(mut self, fps: f64) -> Self {
        let nominal = self.fps;
        for r in &mut self.recordings {
            let own = r.fps(nominal);
            if own != fps {
                for b in &mut r.bodies {
                    *b = carebridge_har::timebase::resample(b, own, fps);
                }
                r.extra.insert("recorded_fps".into(), own.to_string());
            }
            r.extra.remove("fps");
        }
        self.fps = fps;
        self
    }
}
