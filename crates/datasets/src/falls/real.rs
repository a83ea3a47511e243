//! Real recordings in which nobody falls, of every dataset, through the fall detectors: every
//! warning on them is a false alarm. Reported per dataset with the hours of recording, so the
//! rate per hour can be read.

use super::{CameraRun, Playback, PostureNet};
use crate::dataset::Dataset;
use carebridge_har::fall::{FallEvent, FallSettings};
use carebridge_har::level::UpDecision;
use serde::{Deserialize, Serialize};

/// What the cameras' up estimates decided on a dataset's recordings (one camera each).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct UpFound {
    /// Recordings long enough, with people standing straight, for the estimate to decide.
    pub decided: usize,
    /// Of those, the cameras it levelled.
    pub levelled: usize,
    /// The tilts it found (degrees): median, 95th percentile and largest of the decided.
    pub tilt_p50_deg: f64,
    pub tilt_p95_deg: f64,
    pub tilt_max_deg: f64,
}

impl UpFound {
    fn of(decisions: &[UpDecision]) -> Self {
        let mut tilts: Vec<f64> = decisions
            .iter()
            .filter_map(|d| d.found().map(|l| l.tilt_deg))
            .collect();
        tilts.sort_by(f64::total_cmp);
        let q = |f: f64| {
            tilts
                .get(((tilts.len() as f64 - 1.0) * f).round().max(0.0) as usize)
                .copied()
                .unwrap_or(0.0)
        };
        Self {
            decided: tilts.len(),
            levelled: decisions
                .iter()
                .filter(|d| matches!(d, UpDecision::Levelled(_)))
                .count(),
            tilt_p50_deg: q(0.5),
            tilt_p95_deg: q(0.95),
            tilt_max_deg: q(1.0),
        }
    }
}

/// One dataset's real recordings through a detector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RealNegatives {
    /// The dataset.
    pub dataset: String,
    /// Recordings played.
    pub recordings: usize,
    /// Bodies in them (two per SBU recording).
    pub bodies: usize,
    /// Hours of recording (frames at each recording's own rate).
    pub hours: f64,
    /// Warnings raised (false alarms: nobody falls in them).
    pub false_warnings: usize,
    /// The recordings that raised one, with their activity.
    pub warned: Vec<(String, String)>,
    /// The longest any body was read down on the floor (seconds), and in which recording: how
    /// far the real recordings are from `still_down_s`.
    #[serde(default)]
    pub longest_down_s: f64,
    /// (the recording and its activity)
    #[serde(default)]
    pub longest_down: Option<(String, String)>,
    /// What the up estimate decided on these recordings' cameras.
    #[serde(default)]
    pub up: UpFound,
}

impl RealNegatives {
    /// False warnings per hour of recording.
    pub fn per_hour(&self) -> f64 {
        if self.hours > 0.0 {
            self.false_warnings as f64 / self.hours
        } else {
            0.0
        }
    }
}

/// Play every recording of `ds` accepted by `keep` through one camera run each (its bodies
/// sharing the floor), at each recording's own frame rate, played as `playback` says (one frame
/// in N, each at its own time, as a tracker at a lower rate gives; from a tilted camera; to a
/// camera that has watched the dataset's people before: its up learnt from every recording in
/// turn, until it decides).
pub fn negatives(
    ds: &Dataset,
    net: PostureNet<'_>,
    settings: FallSettings,
    keep: impl Fn(&crate::Recording) -> bool,
    playback: Playback,
) -> RealNegatives {
    let mut out = RealNegatives {
        dataset: ds.name.clone(),
        recordings: 0,
        bodies: 0,
        hours: 0.0,
        false_warnings: 0,
        warned: Vec::new(),
        longest_down_s: 0.0,
        longest_down: None,
        up: UpFound::default(),
    };
    let mut decisions = Vec::new();
    let up = playback.starting_up(
        ds.recordings
            .iter()
            .filter(|r| keep(r))
            .flat_map(|r| r.bodies.iter().flatten()),
    );
    for r in ds.recordings.iter().filter(|r| keep(r)) {
        let fps = r.fps(ds.fps);
        let frames = r.frames();
        out.recordings += 1;
        out.bodies += r.bodies.len();
        out.hours += frames as f64 / fps / 3600.0;
        let mut run = CameraRun::new(net, settings, r.bodies.len()).with_up(up.clone());
        let mut warnings = 0;
        for f in (0..frames).step_by(playback.step()) {
            let t = f as f64 / fps;
            let viewed: Vec<_> = r.bodies.iter().map(|b| playback.view(&b[f])).collect();
            let bodies: Vec<_> = viewed.iter().map(|s| Some((s.as_ref(), true))).collect();
            warnings += run
                .step(t, &bodies)
                .iter()
                .filter(|(_, e)| matches!(e, FallEvent::Warning { .. }))
                .count();
            for i in 0..r.bodies.len() {
                if let Some(d) = run.down_for(i, t).filter(|&d| d > out.longest_down_s) {
                    out.longest_down_s = d;
                    out.longest_down = Some((r.id.clone(), r.label.clone()));
                }
            }
        }
        decisions.push(run.up_decision());
        if warnings > 0 {
            out.false_warnings += warnings;
            out.warned.push((r.id.clone(), r.label.clone()));
        }
    }
    out.up = UpFound::of(&decisions);
    out
}
