//! The recognizer's settings (the binary fills them from its layered configuration).

use carebridge_har::fall::FallSettings;
use carebridge_har::posture::filter::FilterParams;
use carebridge_proto::stream::StreamLimits;
use serde::{Deserialize, Serialize};

/// How the recognizer runs. Every limit is named here and documented in `proto/README.md`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecognizerConfig {
    /// The per-session limits (sent to robots in `welcome`).
    pub limits: StreamLimits,
    /// Seconds of frames in one activity window (N = ⌈fps × window_s⌉ frames).
    pub window_s: f64,
    /// Seconds between activity windows.
    pub hop_s: f64,
    /// Seconds of frames in one interaction window (two-person interactions are short: SBU's
    /// recordings last 1.5 to 4 s).
    pub interaction_window_s: f64,
    /// Seconds of robot time after which a body that is no longer tracked is forgotten.
    pub body_timeout_s: f64,
    /// A body the camera has lost for `hop_s`, seen for at least this many seconds since its
    /// last activity window (a person who crossed the view, or a recording shorter than a
    /// window), gets one answer from the frames it was seen in; `frames` says how many.
    pub short_track_s: f64,
    /// Threads of the inference pool (0: one per core but one, at least one).
    pub inference_threads: usize,
    /// Run the per-frame posture net on a pool (threads of its own, at the async workers'
    /// priority, `inference_threads` of them) rather than in the session's task. Off by default:
    /// the net takes about a microsecond per body, less than the hand-off to a pool thread and
    /// back, which at 1,000 robots cost more than the inference and multiplied p99 by two to
    /// four (BENCHMARKS.md, "The robot stream"). Turn it on for a posture model heavy enough to
    /// stall a worker.
    pub posture_on_pool: bool,
    /// Inference jobs queued or running at once in each pool: activity and interaction windows
    /// beyond it are shed (`overload`); per-frame posture on its own pool waits for a place.
    pub inference_queue: usize,
    /// Seconds between WebSocket pings to each robot.
    pub ping_interval_s: f64,
    /// Seconds between checks that a connected robot's token is still valid (closed with 4003).
    pub revocation_check_s: f64,
    /// Seconds between checks of the registry for a newly activated model.
    pub model_poll_s: f64,
    /// Results are written to the store in batches of at most this many rows ...
    pub batch_max_rows: usize,
    /// ... or every this many milliseconds, whichever comes first.
    pub batch_interval_ms: u64,
    /// Result rows waiting for the store at most; beyond it new rows are dropped (and counted).
    pub max_pending_rows: usize,
    /// Seconds that shutdown waits for in-flight windows and writes.
    pub shutdown_grace_s: f64,
    /// Fall detection: the rule (`geometric`, the default, or `thesis`) and its thresholds
    /// (EVALUATION.md, "Fall detection").
    pub fall: FallSettings,
    /// The posture filter (HMM and hysteresis over frames; `har::posture::filter`).
    pub posture_filter: FilterParams,
    /// Seconds of tracking gap (or unknown posture) within which one posture episode goes on.
    pub posture_gap_s: f64,
}

impl Default for RecognizerConfig {
    fn default() -> Self {
        Self {
            limits: StreamLimits::default(),
            window_s: 4.0,
            hop_s: 1.0,
            interaction_window_s: 1.5,
            body_timeout_s: 5.0,
            short_track_s: 2.0,
            inference_threads: 0,
            posture_on_pool: false,
            inference_queue: 1024,
            ping_interval_s: 10.0,
            revocation_check_s: 30.0,
            model_poll_s: 2.0,
            batch_max_rows: 500,
            batch_interval_ms: 500,
            max_pending_rows: 100_000,
            shutdown_grace_s: 10.0,
            fall: FallSettings::default(),
            posture_filter: FilterParams::default(),
            posture_gap_s: 2.0,
        }
    }
}
