//! Real recordings in which nobody falls, of every dataset, through the fall detectors: every
//! warning on them is a false alarm. Reported per dataset with the hours of recording, so the
//! rate per hour can be read.

use super::{CameraRun, Playback, PostureNet};
use crate::dataset::Dataset;
use carebridge_har::fall::{FallEvent, FallSettings};
use serde::{Deserialize, Serialize};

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
/// in N, each at its own time, as a tracker at a lower rate gives; from a tilted camera).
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
    };
    for r in ds.recordings.iter().filter(|r| keep(r)) {
        let fps = r.fps(ds.fps);
        let frames = r.frames();
        out.recordings += 1;
        out.bodies += r.bodies.len();
        out.hours += frames as f64 / fps / 3600.0;
        let mut run = CameraRun::new(net, settings, r.bodies.len());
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
        if warnings > 0 {
            out.false_warnings += warnings;
            out.warned.push((r.id.clone(), r.label.clone()));
        }
    }
    out
}
