//! Activity and interaction windows: every hop, the last N frames of a body (or of a pair of
//! bodies) go to the inference pool; results come back to the actor as events, are sent to the
//! robot and merged into episodes, in the order they were started (`order`). When the pool is
//! full, the window is shed and announced. A body that wears a wearable has its windows fused
//! instead (`fused`). A body the camera loses before a window answered what it was seen doing
//! (`short_track_s` of frames or more) gets one window of those frames.

use super::Live;
use crate::models::LoadedModels;
use crate::session::body::OpenEpisode;
use crate::session::events::{Event, WindowAnswer, WindowDone, WindowKind};
use crate::session::state::{body_in, KeptFrame};
use crate::writer::ResultWrite;
use carebridge_har::fusion::Modalities;
use carebridge_har::timebase::{resample_at, MODEL_FPS};
use carebridge_har::Skeleton;
use carebridge_proto::stream::{
    ActivityResult, DropReason, Dropped, InteractionResult, ServerMessage,
};
use carebridge_store::{ActivityEpisodeWrite, InteractionEpisodeWrite};

impl Live<'_> {
    /// Starts the windows that are due after this frame.
    pub(super) fn schedule_windows(&mut self) {
        let (hop_s, body_timeout_s) = (
            self.conn.shared.config.hop_s,
            self.conn.shared.config.body_timeout_s,
        );
        let state = &mut self.session.state;
        let (n, hop, short) = (
            state.window_frames,
            state.hop_frames,
            state.short_track_frames,
        );
        let first = n + state.window_phase_frames;
        let now = state.frames.back().map(|f| f.0);
        let mut due: Vec<u32> = Vec::new();
        let wearables = &state.wearables;
        for (id, b) in state.bodies.iter_mut() {
            let regular = b.frames_since_window >= hop && b.frames_seen >= first;
            // lost for a hop after a stretch that no window answered (a body whose wearable
            // still sends is answered by the wearable's own windows then: `fused`)
            let short_track = now.is_some_and(|t| {
                b.frames_since_window >= short
                    && t - b.last_seen_t >= hop_s
                    && !wearables.still_sending_on(*id, t, body_timeout_s)
            });
            if regular || short_track {
                b.frames_since_window = 0;
                if b.may_do_activity() {
                    due.push(*id);
                }
            }
        }
        let mut pair = None;
        if let Some((_, last)) = state.frames.back() {
            if last.len() >= 2 {
                let mut ids: Vec<u32> = last.iter().map(|(id, _)| *id).collect();
                ids.sort_unstable();
                state.pair_frames_since_window += 1;
                if state.pair_frames_since_window >= hop {
                    let pn = state.pair_window_frames;
                    let frames = state.last_frames_with(&ids[..2], pn);
                    if frames.len() >= pn {
                        state.pair_frames_since_window = 0;
                        pair = Some(([ids[0], ids[1]], frames));
                    }
                }
            }
        }
        self.start_activities(due);
        if let Some((bodies, frames)) = pair {
            self.start_interaction(bodies, frames);
        }
    }

    /// At the end of a session: every body seen for a short track since its last window (a
    /// recording shorter than a window, say) gets that window, so that it is stored.
    pub(super) fn answer_short_tracks(&mut self) {
        let state = &mut self.session.state;
        let short = state.short_track_frames;
        let mut due = Vec::new();
        for (id, b) in state.bodies.iter_mut() {
            if b.frames_since_window >= short && b.may_do_activity() {
                b.frames_since_window = 0;
                due.push(*id);
            }
        }
        self.start_activities(due);
    }

    /// Starts an activity window of each body's last N frames.
    fn start_activities(&mut self, bodies: Vec<u32>) {
        let state = &self.session.state;
        let jobs: Vec<(u32, Vec<KeptFrame>)> = bodies
            .into_iter()
            .map(|id| (id, state.last_frames_with(&[id], state.window_frames)))
            .collect();
        for (body, frames) in jobs {
            self.start_activity(body, frames);
        }
    }

    fn shed_window(&self, what: &'static str) {
        self.conn
            .shared
            .metrics
            .drops
            .get_or_create(&vec![("what", what), ("reason", "overload")])
            .inc();
        self.conn.send(&ServerMessage::Dropped(Dropped {
            what: what.into(),
            count: 1,
            reason: DropReason::Overload,
            seqs: None,
        }));
    }

    fn start_activity(&mut self, body: u32, frames: Vec<KeptFrame>) {
        let (Some(first), Some(last)) = (frames.first().map(|f| f.0), frames.last().map(|f| f.0))
        else {
            return;
        };
        if let Some(sensor) = self.fused_sensor(body, last) {
            self.start_fused(body, &sensor, &frames, last);
            return;
        }
        let room = self.session.state.room.clone();
        let who = self.session.state.who_now(body);
        self.start_window(
            WindowKind::Activity { body, who },
            (first, last),
            move |models| {
                let m = &models.activity;
                let (times, seq): (Vec<f64>, Vec<Skeleton>) = frames
                    .iter()
                    .filter_map(|(t, bodies)| Some((*t, body_in(bodies, body)?)))
                    .map(|(t, s)| (t, s.convert(m.skeleton)))
                    .unzip();
                let frames = u32::try_from(seq.len()).unwrap_or(u32::MAX);
                // the model's frame rate, from the frames' own times (gaps and jitter included)
                let seq = resample_at(&times, &seq, MODEL_FPS);
                (
                    m.version.clone(),
                    m.model
                        .classify_in(&[seq], room.as_deref())
                        .map(|p| WindowAnswer::from_skeleton(&p, frames, room))
                        .map_err(|e| e.to_string()),
                )
            },
        );
    }

    fn start_interaction(&mut self, bodies: [u32; 2], frames: Vec<KeptFrame>) {
        let (Some(first), Some(last)) = (frames.first().map(|f| f.0), frames.last().map(|f| f.0))
        else {
            return;
        };
        self.start_window(
            WindowKind::Interaction { bodies },
            (first, last),
            move |models| {
                let m = &models.interaction;
                let mut times = Vec::new();
                let (mut a, mut b) = (Vec::new(), Vec::new());
                for (t, kept) in &frames {
                    if let (Some(x), Some(y)) = (body_in(kept, bodies[0]), body_in(kept, bodies[1]))
                    {
                        times.push(*t);
                        a.push(x.convert(m.skeleton));
                        b.push(y.convert(m.skeleton));
                    }
                }
                let frames = u32::try_from(times.len()).unwrap_or(u32::MAX);
                let (a, b) = (
                    resample_at(&times, &a, MODEL_FPS),
                    resample_at(&times, &b, MODEL_FPS),
                );
                (
                    m.version.clone(),
                    m.model
                        .classify(&[a, b])
                        // interactions are answered without a room
                        .map(|p| WindowAnswer::from_skeleton(&p, frames, None))
                        .map_err(|e| e.to_string()),
                )
            },
        );
    }

    /// Runs a window's classification on the pool (or sheds it when the pool is full); the
    /// result comes back to the actor as an event. `classify` returns the model version it used
    /// and its answer.
    pub(super) fn start_window<F>(
        &mut self,
        kind: WindowKind,
        (start_t, end_t): (f64, f64),
        classify: F,
    ) where
        F: FnOnce(&LoadedModels) -> (String, Result<WindowAnswer, String>) + Send + 'static,
    {
        let (what, metric) = match kind {
            WindowKind::Activity { .. } => ("windows", "activity"),
            WindowKind::Interaction { .. } => ("interaction_windows", "interaction"),
        };
        let Ok(slot) = self.conn.shared.pool.try_reserve() else {
            self.shed_window(what);
            return;
        };
        self.conn
            .shared
            .metrics
            .pool_jobs
            .get_or_create(&vec![("kind", metric)])
            .inc();
        let models = self.conn.shared.models.load_full();
        let events = self.conn.events.clone();
        let metrics = self.conn.shared.metrics.clone();
        self.conn.pending_windows += 1;
        let seq = self.conn.window_order.start();
        tokio::spawn(async move {
            let started = std::time::Instant::now();
            let (model, result) = slot
                .run(move || classify(&models))
                .await
                .unwrap_or_else(|_| (String::new(), Err("inference failed".into())));
            metrics
                .inference_seconds
                .get_or_create(&vec![("kind", metric)])
                .observe(started.elapsed().as_secs_f64());
            let done = WindowDone {
                seq,
                kind,
                start_t,
                end_t,
                result,
                model,
            };
            let _ = events.send(Event::Window(done)).await;
        });
    }

    /// A window finished: answer the robot and merge the result into an episode.
    pub(super) async fn on_window(&mut self, done: WindowDone) {
        let WindowAnswer {
            label,
            confidence,
            frames,
            samples,
            modalities,
            room,
            weighed_by_room,
        } = match done.result {
            Ok(r) => r,
            Err(e) => {
                tracing::warn!(error = e, "window classification failed");
                return;
            }
        };
        let person = self.conn.robot.person_id;
        let state = &mut self.session.state;
        let (start_at, end_at) = (state.wall_ms(done.start_t), state.wall_ms(done.end_t));
        let session = state.id;
        let write = match done.kind {
            WindowKind::Activity { body, who } => {
                let Some(b) = state.bodies.get_mut(&body) else {
                    return;
                };
                // an episode is one activity in one room, of one person: another room (or a
                // visitor identified) starts the next one
                let ep = OpenEpisode::merge_in_room(
                    &mut b.activity_episode,
                    (&label, confidence),
                    (start_at, end_at),
                    &done.model,
                    (room.as_deref(), who),
                );
                // the episode's streams and whether a room weighed it: this window's, and those
                // of the windows it extends
                let extends = ep.windows > 1;
                b.activity_modalities = Modalities {
                    skeleton: modalities.skeleton || (extends && b.activity_modalities.skeleton),
                    inertial: modalities.inertial || (extends && b.activity_modalities.inertial),
                };
                b.activity_weighed_by_room =
                    weighed_by_room || (extends && b.activity_weighed_by_room);
                let episode_modalities = b.activity_modalities.name().to_string();
                self.conn.send(&ServerMessage::Activity(ActivityResult {
                    body,
                    label,
                    confidence,
                    start_t: done.start_t,
                    end_t: done.end_t,
                    frames,
                    model: done.model,
                    modalities: modalities.name().to_string(),
                    samples,
                    room,
                    weighed_by_room,
                }));
                ResultWrite::Activity(ActivityEpisodeWrite {
                    session_id: session,
                    person_id: person,
                    body,
                    label: ep.label,
                    confidence: ep.confidence,
                    start_at: ep.start_at,
                    end_at: ep.end_at,
                    model: ep.model,
                    modalities: episode_modalities,
                    room: ep.room,
                    weighed_by_room: b.activity_weighed_by_room,
                    who: ep.who,
                })
            }
            WindowKind::Interaction { bodies } => {
                let _ = (samples, modalities, room, weighed_by_room); // interactions: the skeletons only
                let mut current = match state.interaction_episode.take() {
                    Some((a, b, ep)) if [a, b] == bodies => Some(ep),
                    _ => None,
                };
                let ep = OpenEpisode::merge(
                    &mut current,
                    &label,
                    confidence,
                    start_at,
                    end_at,
                    &done.model,
                );
                state.interaction_episode = current.map(|e| (bodies[0], bodies[1], e));
                self.conn
                    .send(&ServerMessage::Interaction(InteractionResult {
                        bodies,
                        label,
                        confidence,
                        start_t: done.start_t,
                        end_t: done.end_t,
                        frames,
                        model: done.model,
                    }));
                ResultWrite::Interaction(InteractionEpisodeWrite {
                    session_id: session,
                    person_id: person,
                    bodies,
                    label: ep.label,
                    confidence: ep.confidence,
                    start_at: ep.start_at,
                    end_at: ep.end_at,
                    model: ep.model,
                })
            }
        };
        self.conn.shared.writer.write(write).await;
    }
}
