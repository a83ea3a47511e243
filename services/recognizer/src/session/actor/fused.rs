//! The windows of a body that wears a wearable (thesis ch. 7). While the active multimodal
//! model is loaded and the body's wearable is worn where that model's was, and has sent
//! samples within `body_timeout_s`, the body's windows are answered by decision-level fusion
//! of its frames and the wearable's samples over the window, each stream weighted by the share
//! of the window it saw. The skeleton leads: its windows come every hop while the camera sees
//! the body; once the camera has not seen it for a hop, the wearable's batches start the
//! windows, so the answers keep coming while the person is out of view.

use super::Live;
use crate::models::LoadedModels;
use crate::session::body::BodyState;
use crate::session::events::{WindowAnswer, WindowKind};
use crate::session::state::{body_in, KeptFrame};
use carebridge_har::fusion::SkeletonPart;
use carebridge_har::inertial::ImuSample;
use carebridge_har::timebase::{resample_at, MODEL_FPS};
use carebridge_har::Skeleton;

impl Live<'_> {
    /// The sensor fused into `body`'s windows ending at `end_t`, if there is one: a multimodal
    /// model is active, the body wears a wearable placed where the model's was, and it is still
    /// sending.
    pub(super) fn fused_sensor(&self, body: u32, end_t: f64) -> Option<String> {
        let models = self.conn.shared.models.load();
        let model = models.multimodal.as_ref()?;
        let timeout = self.conn.shared.config.body_timeout_s;
        self.session
            .state
            .wearables
            .by_sensor
            .iter()
            .find(|(_, w)| {
                w.body == Some(body)
                    && w.worn.as_str() == model.model.worn
                    && w.last_t().is_some_and(|t| (end_t - t).abs() <= timeout)
            })
            .map(|(id, _)| id.clone())
    }

    /// Starts the fused window of `body` ending at `end_t`, over its frames and `sensor`'s
    /// samples in the window.
    pub(super) fn start_fused(
        &mut self,
        body: u32,
        sensor: &str,
        frames: &[KeptFrame],
        end_t: f64,
    ) {
        let window_s = self.conn.shared.config.window_s;
        let from = end_t - window_s;
        let state = &mut self.session.state;
        let Some(w) = state.wearables.by_sensor.get_mut(sensor) else {
            return;
        };
        w.last_window_t = end_t;
        let samples = w.between(from, end_t);
        let frames: Vec<(f64, Skeleton)> = frames
            .iter()
            .filter(|(t, _)| *t >= from && *t <= end_t)
            .filter_map(|(t, bodies)| Some((*t, body_in(bodies, body)?.clone())))
            .collect();
        let expected = state.window_frames.max(1);
        let room = state.room.clone();
        let who = state.who_now(body);
        let start_t = [frames.first().map(|f| f.0), samples.first().map(|s| s.t)]
            .into_iter()
            .flatten()
            .fold(end_t, f64::min);
        self.start_window(
            WindowKind::Activity { body, who },
            (start_t, end_t),
            move |models| fused_answer(models, &frames, &samples, expected, room),
        );
    }

    /// After a batch from `sensor`: while the camera has not seen the body wearing it for a hop,
    /// the wearable starts that body's window itself, every hop.
    pub(super) fn schedule_wearable_window(&mut self, sensor: &str) {
        let shared = self.conn.shared.clone();
        let config = &shared.config;
        let (window_s, hop_s) = (config.window_s, config.hop_s);
        let state = &mut self.session.state;
        let Some(w) = state.wearables.by_sensor.get(sensor) else {
            return;
        };
        let (Some(body), Some(t), Some(first)) = (w.body, w.last_t(), w.samples.front()) else {
            return;
        };
        // half a window of samples at least, and a hop since the last window
        if t - first.t < window_s / 2.0 || t - w.last_window_t < hop_s {
            return;
        }
        let b = state.bodies.entry(body).or_insert_with(|| {
            // a body only the wearable knows: never seen by the camera
            let mut b = BodyState::new(t, &config.fall, config.posture_filter);
            b.last_seen_t = f64::NEG_INFINITY;
            b
        });
        // the skeleton leads while it sees the body; no daily activity while a fall is open
        if t - b.last_seen_t < hop_s || !b.may_do_activity() {
            return;
        }
        if self.fused_sensor(body, t).as_deref() != Some(sensor) {
            return;
        }
        let frames = self
            .session
            .state
            .last_frames_with(&[body], self.session.state.window_frames);
        self.start_fused(body, sensor, &frames, t);
    }
}

/// The fused answer of one window: the frames (any rate, converted to the model's skeleton and
/// resampled to its rate) and the samples; `expected` is the frames of a full window. The room
/// is reported, not weighed: the multimodal model has no room prior (UTD-MHAD has no rooms).
fn fused_answer(
    models: &LoadedModels,
    frames: &[(f64, Skeleton)],
    samples: &[ImuSample],
    expected: usize,
    room: Option<String>,
) -> (String, Result<WindowAnswer, String>) {
    let Some(m) = &models.multimodal else {
        return (String::new(), Err("no multimodal model is loaded".into()));
    };
    let (times, seq): (Vec<f64>, Vec<Skeleton>) = frames
        .iter()
        .map(|(t, s)| (*t, s.convert(m.skeleton)))
        .unzip();
    let seen = u32::try_from(seq.len()).unwrap_or(u32::MAX);
    let seq = resample_at(&times, &seq, MODEL_FPS);
    let skeleton = (!seq.is_empty()).then(|| SkeletonPart {
        frames: &seq,
        coverage: (frames.len() as f64 / expected as f64).min(1.0),
    });
    let inertial = (samples.len() >= 2).then_some(samples);
    let answer = m.model.decide(skeleton, inertial).map(|d| WindowAnswer {
        label: m.model.classes.get(d.class).cloned().unwrap_or_default(),
        confidence: d.probabilities.get(d.class).copied().unwrap_or(0.0),
        frames: if d.modalities.skeleton { seen } else { 0 },
        samples: if d.modalities.inertial {
            u32::try_from(samples.len()).unwrap_or(u32::MAX)
        } else {
            0
        },
        modalities: d.modalities,
        room,
        weighed_by_room: false,
    });
    (m.version.clone(), answer.map_err(|e| e.to_string()))
}
