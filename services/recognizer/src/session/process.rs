//! The actor's handling of `hello` and `frame`: sessions, posture, falls, posture episodes.

use super::actor::Actor;
use super::alerts::AlertOp;
use super::body::{posture_label, BodyState, OpenEpisode};
use super::frames::{check_frame, refusal, skeleton_model, StreamPosition};
use super::state::{FrameBodies, SessionState};
use crate::models::LoadedModels;
use crate::writer::ResultWrite;
use carebridge_har::fall::FallEvent;
use carebridge_har::posture::{Posture, PostureReading};
use carebridge_har::Skeleton;
use carebridge_proto::stream::{
    FallAlert, FallAnswer, FallCheck, Frame, Hello, PostureUpdate, ServerMessage, StreamError,
    Welcome,
};
use carebridge_proto::{AlertLevel, ErrorCode};
use carebridge_store::{NewAlert, PostureEpisodeWrite};
use std::collections::{BTreeMap, VecDeque};
use uuid::Uuid;

impl Actor {
    pub async fn on_hello(&mut self, hello: Hello) -> Result<(), StreamError> {
        if self.state.is_some() {
            return Err(refusal(
                ErrorCode::DuplicateHello,
                "this session already said hello",
                None,
            ));
        }
        if !hello.fps.is_finite() || hello.fps <= 0.0 || hello.fps > 240.0 {
            return Err(StreamError {
                error: carebridge_proto::ErrorBody::validation(
                    "fps",
                    format!("fps must be in (0, 240], got {}", hello.fps),
                ),
                seq: None,
            });
        }
        let skeleton = skeleton_model(hello.skeleton);
        let now = carebridge_service_kit::now_ms();
        let store = self.shared.store.clone();
        let (state, resumed) = match hello.resume {
            Some(id) => {
                let session = store
                    .stream_session(id)
                    .await
                    .map_err(|e| unavailable(&e))?;
                match session {
                    Some(s) if s.robot_id == self.robot.id => {}
                    _ => {
                        return Err(refusal(
                            ErrorCode::UnknownSession,
                            format!("session {id} is not one of this robot's"),
                            None,
                        ))
                    }
                }
                let parked = self.shared.take_session(id).await;
                let state = match parked {
                    Some(state) if state.skeleton == skeleton => state,
                    _ => {
                        let stored = store
                            .stream_session(id)
                            .await
                            .map_err(|e| unavailable(&e))?;
                        let mut state = self.new_state(id, skeleton, &hello);
                        state.clock_offset_ms = stored.and_then(|s| s.clock_offset_ms);
                        // resumed on another replica: take over its open alerts
                        let open = store
                            .session_open_alerts(id)
                            .await
                            .map_err(|e| unavailable(&e))?;
                        super::alerts::take_over(&mut state, &open, &self.shared.config);
                        state
                    }
                };
                store
                    .end_stream_session(id, None)
                    .await
                    .map_err(|e| unavailable(&e))?;
                (state, true)
            }
            None => {
                let id = Uuid::now_v7();
                store
                    .open_stream_session(id, self.robot.id, skeleton.name(), now)
                    .await
                    .map_err(|e| unavailable(&e))?;
                (self.new_state(id, skeleton, &hello), false)
            }
        };
        let mut state = state;
        state.posture_every_frame = hello.posture_every_frame;
        let session = state.id;
        self.shared.register_live(session, self.takeover.clone());
        self.state = Some(state);
        self.start_alerts();
        let _ = store.touch_robot(self.robot.id, now).await;
        let models = self.shared.models.load();
        self.send(&ServerMessage::Welcome(Welcome {
            session,
            resumed,
            models: models.versions(),
            limits: self.shared.config.limits.clone(),
        }));
        Ok(())
    }

    fn new_state(
        &self,
        id: Uuid,
        skeleton: carebridge_har::SkeletonModel,
        hello: &Hello,
    ) -> SessionState {
        let c = &self.shared.config;
        let window_frames = (hello.fps * c.window_s).ceil().max(2.0) as usize;
        let hop_frames = (hello.fps * c.hop_s).ceil().max(1.0) as usize;
        let pair_window_frames = (hello.fps * c.interaction_window_s).ceil().max(2.0) as usize;
        SessionState {
            pair_window_frames,
            window_phase_frames: SessionState::window_phase(id, hop_frames),
            id,
            skeleton,
            posture_every_frame: hello.posture_every_frame,
            window_frames,
            hop_frames,
            position: StreamPosition::default(),
            clock_offset_ms: None,
            bodies: BTreeMap::new(),
            floor: Default::default(),
            frames: VecDeque::new(),
            pair_frames_since_window: 0,
            interaction_episode: None,
        }
    }

    pub async fn on_frame(&mut self, frame: Frame) -> Result<(), StreamError> {
        let Some(state) = self.state.as_mut() else {
            return Err(refusal(
                ErrorCode::BeforeHello,
                "send hello first",
                Some(frame.seq),
            ));
        };
        let checked = check_frame(
            &frame,
            state.skeleton,
            self.shared.config.limits.max_bodies,
            state.position,
        )?;
        let legs_tracked = checked.legs_tracked;
        let bodies = checked.bodies;
        state.position = StreamPosition {
            last_seq: Some(frame.seq),
            last_t: Some(frame.t),
        };
        if !self.rate.take() {
            let shed = &mut self.shed;
            if shed.count == 0 {
                shed.first_seq = frame.seq;
                shed.since = Some(tokio::time::Instant::now());
            }
            shed.count += 1;
            shed.last_seq = frame.seq;
            self.shared
                .metrics
                .drops
                .get_or_create(&vec![("what", "frames"), ("reason", "rate_limit")])
                .inc();
            return Ok(());
        }
        self.shared.metrics.frames_in.inc();
        if state.clock_offset_ms.is_none() {
            let offset = carebridge_service_kit::now_ms() - (frame.t * 1000.0).round() as i64;
            state.clock_offset_ms = Some(offset);
            let (store, id) = (self.shared.store.clone(), state.id);
            tokio::spawn(async move {
                if let Err(e) = store.set_session_clock(id, offset).await {
                    tracing::warn!(error = %e, session = %id, "cannot store the session's clock offset");
                }
            });
        }
        // Posture of every body: in this task (about a microsecond per body, less than the
        // hop to the pool and back costs), or on the pool when `posture_on_pool` says so.
        let models = self.shared.models.load_full();
        let bodies: FrameBodies = bodies.into();
        let started = std::time::Instant::now();
        let classify = |models: &LoadedModels, bodies: &[(u32, Skeleton)]| {
            let net = &models.posture;
            bodies
                .iter()
                .map(|(id, s)| {
                    let reading = if s.model() == net.skeleton {
                        net.model.read(s)
                    } else {
                        net.model.read(&s.convert(net.skeleton))
                    };
                    (*id, reading)
                })
                .collect::<Vec<_>>()
        };
        let postures = if let Some(pool) = &self.shared.posture_pool {
            let (models, bodies) = (models.clone(), bodies.clone());
            self.shared.metrics.posture_pool_jobs.inc();
            pool.run(move || classify(&models, &bodies))
                .await
                .map_err(|_| refusal(ErrorCode::Internal, "inference failed", Some(frame.seq)))?
        } else {
            classify(&models, &bodies)
        };
        self.shared
            .metrics
            .posture_inference_seconds
            .observe(started.elapsed().as_secs_f64());
        let posture_model = models.posture.version.clone();
        for (i, (id, reading)) in postures.into_iter().enumerate() {
            let seen = BodySeen {
                skeleton: &bodies[i].1,
                legs_tracked: legs_tracked.get(i).copied().unwrap_or(false),
                reading,
            };
            self.on_body_posture(id, frame.seq, frame.t, seen, &posture_model)
                .await;
        }
        self.forget_lost_bodies(&bodies, frame.t).await;
        self.check_ask_deadlines(frame.t).await;
        let Some(state) = self.state.as_mut() else {
            return Ok(());
        };
        state.frames.push_back((frame.t, bodies));
        while state.frames.len() > state.window_frames * 2 {
            state.frames.pop_front();
        }
        self.schedule_windows();
        Ok(())
    }

    async fn on_body_posture(
        &mut self,
        body: u32,
        seq: u64,
        t: f64,
        seen: BodySeen<'_>,
        model: &str,
    ) {
        let config = &self.shared.config;
        let gap_ms = (config.posture_gap_s * 1000.0).round() as i64;
        let Some(state) = self.state.as_mut() else {
            return;
        };
        let every = state.posture_every_frame;
        let session = state.id;
        let wall = state.wall_ms(t);
        let entry = state
            .bodies
            .entry(body)
            .or_insert_with(|| BodyState::new(t, &config.fall, config.posture_filter));
        entry.last_seen_t = t;
        entry.frames_seen += 1;
        entry.frames_since_window += 1;
        // the frame's own reading teaches the floor and feeds the fall detector; what the robot
        // hears and the episodes are the filtered posture
        let raw = seen.reading.posture;
        state.floor.observe(seen.skeleton, raw, seen.legs_tracked);
        let event = entry.fall.update(t, Some(seen.skeleton), raw, &state.floor);
        let filtered = entry
            .filter
            .update(t, raw.map(|_| seen.reading.probabilities));
        let mut episode_write = None;
        if let Some(p) = filtered.posture {
            let label = posture_label(Some(p)).as_str();
            let before = entry.posture_episode.as_ref().map(|e| e.label.clone());
            let ep = OpenEpisode::merge_within(
                &mut entry.posture_episode,
                label,
                filtered.confidence,
                wall,
                wall,
                model,
                gap_ms,
            );
            // Write when the posture changes, and about once per hop while it lasts.
            if before.as_deref() != Some(label) || entry.frames_since_window == 1 {
                episode_write = Some((ep, p));
            }
        }
        let alert_op = self.fall_op(body, t, event, session);
        if filtered.changed || every {
            self.send(&ServerMessage::Posture(PostureUpdate {
                seq,
                t,
                body,
                posture: posture_label(filtered.posture),
                confidence: filtered.confidence,
                model: model.to_string(),
            }));
        }
        if let Some((ep, p)) = episode_write {
            self.write_posture(body, &ep, p).await;
        }
        if let (Some(op), Some(tx)) = (alert_op, &self.alerts) {
            // Waits if this session has many alerts in flight: alerts are never dropped.
            let _ = tx.send(op).await;
        }
    }

    fn fall_op(
        &mut self,
        body: u32,
        t: f64,
        event: Option<FallEvent>,
        session: Uuid,
    ) -> Option<AlertOp> {
        let ask_timeout = self.shared.config.fall.ask_timeout_s;
        let state = self.state.as_mut()?;
        let wall = state.wall_ms(t);
        let model = self.shared.models.load().posture.version.clone();
        let entry = state.bodies.get_mut(&body)?;
        match event? {
            FallEvent::Warning { t: onset, .. } => {
                // The same fall (same session, body and onset) always gets the same id, so a
                // replayed or resumed stream rewrites the alert instead of raising a second one.
                let id = Uuid::new_v5(
                    &session,
                    format!("fall/{body}/{}", (onset * 1000.0).round() as i64).as_bytes(),
                );
                entry.alert = Some(id);
                entry.ask_deadline_t = Some(t + ask_timeout);
                entry.checked = false;
                entry.escalated = false;
                let announce = self.protocol.encode(&ServerMessage::Fall(FallAlert {
                    alert: id,
                    body,
                    level: AlertLevel::Warning,
                    t,
                    ask: true,
                    model: model.clone(),
                }))?;
                Some(AlertOp::Raise {
                    alert: NewAlert {
                        id,
                        person_id: self.robot.person_id,
                        robot_id: self.robot.id,
                        session_id: Some(session),
                        body,
                        level: AlertLevel::Warning,
                        raised_at: wall,
                        model,
                    },
                    announce,
                })
            }
            FallEvent::Emergency { .. } => {
                let id = entry.alert?;
                if entry.checked || entry.escalated {
                    // the person's answer already resolved or escalated it
                    return None;
                }
                entry.ask_deadline_t = None;
                entry.escalated = true;
                let announce = self.protocol.encode(&ServerMessage::Fall(FallAlert {
                    alert: id,
                    body,
                    level: AlertLevel::Emergency,
                    t,
                    ask: false,
                    model,
                }))?;
                Some(AlertOp::Escalate {
                    id,
                    at: wall,
                    announce,
                })
            }
            FallEvent::Cleared { .. } => {
                entry.alert = None;
                entry.ask_deadline_t = None;
                entry.checked = false;
                entry.escalated = false;
                None
            }
        }
    }

    async fn write_posture(&self, body: u32, ep: &OpenEpisode, posture: Posture) {
        let Some(state) = self.state.as_ref() else {
            return;
        };
        let row = PostureEpisodeWrite {
            session_id: state.id,
            person_id: self.robot.person_id,
            body,
            posture: posture_label(Some(posture)),
            start_at: ep.start_at,
            end_at: ep.end_at,
            model: ep.model.clone(),
        };
        self.shared.writer.write(ResultWrite::Posture(row)).await;
    }

    /// Bodies missing from this frame: the detector hears "tracking lost"; long-gone ones are
    /// forgotten (their episodes already written).
    async fn forget_lost_bodies(&mut self, present: &[(u32, carebridge_har::Skeleton)], t: f64) {
        let timeout = self.shared.config.body_timeout_s;
        let Some(state) = self.state.as_mut() else {
            return;
        };
        let session = state.id;
        let mut ops = Vec::new();
        let mut gone = Vec::new();
        let missing: Vec<u32> = state
            .bodies
            .keys()
            .copied()
            .filter(|id| !present.iter().any(|(p, _)| p == id))
            .collect();
        for id in missing {
            if let Some(b) = state.bodies.get_mut(&id) {
                let event = b.fall.update(t, None, None, &state.floor);
                if t - b.last_seen_t > timeout && b.alert.is_none() {
                    gone.push(id);
                }
                ops.push((id, event));
            }
        }
        for (id, event) in ops {
            if let Some(op) = self.fall_op(id, t, event, session) {
                if let Some(tx) = &self.alerts {
                    let _ = tx.send(op).await;
                }
            }
        }
        if let Some(state) = self.state.as_mut() {
            for id in gone {
                state.bodies.remove(&id);
            }
        }
    }

    /// Writes every open episode's latest state (at the end of a session).
    pub async fn write_open_episodes(&self) {
        let Some(state) = self.state.as_ref() else {
            return;
        };
        for (id, b) in &state.bodies {
            if let (Some(ep), Some(p)) = (&b.posture_episode, b.filter.posture()) {
                self.write_posture(*id, ep, p).await;
            }
        }
    }
}

impl Actor {
    /// The robot's answer to "are you OK?" for one of this session's alerts.
    pub async fn on_fall_check(&mut self, check: FallCheck) -> Result<(), StreamError> {
        let Some(state) = self.state.as_mut() else {
            return Err(refusal(ErrorCode::BeforeHello, "send hello first", None));
        };
        let last_t = state.position.last_t.unwrap_or(0.0);
        let Some((body, entry)) = state
            .bodies
            .iter_mut()
            .find(|(_, b)| b.alert == Some(check.alert))
        else {
            return Err(refusal(
                ErrorCode::UnknownAlert,
                format!("alert {} is not an open alert of this session", check.alert),
                None,
            ));
        };
        if entry.checked {
            return Err(refusal(
                ErrorCode::UnknownAlert,
                format!("alert {} was already answered", check.alert),
                None,
            ));
        }
        let body = *body;
        self.answer_check(body, check.alert, check.answer, last_t)
            .await;
        Ok(())
    }

    /// Alerts whose check went unanswered past `fall.ask_timeout_s` (robot time) escalate.
    async fn check_ask_deadlines(&mut self, t: f64) {
        let Some(state) = self.state.as_ref() else {
            return;
        };
        let due: Vec<(u32, Uuid)> = state
            .bodies
            .iter()
            .filter(|(_, b)| !b.checked && b.ask_deadline_t.is_some_and(|d| t >= d))
            .filter_map(|(id, b)| Some((*id, b.alert?)))
            .collect();
        for (body, alert) in due {
            self.answer_check(body, alert, FallAnswer::NoAnswer, t)
                .await;
        }
    }

    async fn answer_check(&mut self, body: u32, alert: Uuid, answer: FallAnswer, t: f64) {
        let model = self.shared.models.load().posture.version.clone();
        let Some(state) = self.state.as_mut() else {
            return;
        };
        let wall = state.wall_ms(t);
        let mut already_escalated = false;
        if let Some(entry) = state.bodies.get_mut(&body) {
            entry.checked = true;
            entry.ask_deadline_t = None;
            already_escalated = entry.escalated;
            entry.escalated |= answer != FallAnswer::Ok;
        }
        let announce = match answer {
            FallAnswer::Ok => None,
            // the robot has heard of the emergency already: stored and audited, not re-announced
            FallAnswer::Help | FallAnswer::NoAnswer if already_escalated => None,
            FallAnswer::Help | FallAnswer::NoAnswer => {
                self.protocol.encode(&ServerMessage::Fall(FallAlert {
                    alert,
                    body,
                    level: AlertLevel::Emergency,
                    t,
                    ask: false,
                    model,
                }))
            }
        };
        let op = AlertOp::Check {
            id: alert,
            answer,
            at: wall,
            robot: self.robot.name.clone(),
            announce,
        };
        if let Some(tx) = &self.alerts {
            let _ = tx.send(op).await;
        }
    }
}

/// One body as seen in one frame.
struct BodySeen<'a> {
    skeleton: &'a Skeleton,
    legs_tracked: bool,
    reading: PostureReading,
}

fn unavailable(e: &carebridge_store::StoreError) -> StreamError {
    tracing::warn!(error = %e, "store error during hello");
    refusal(
        ErrorCode::Unavailable,
        "the store is unavailable; retry hello shortly",
        None,
    )
}
