//! Each frame of an active session: checked and rate-limited, every body's posture read (in
//! the actor, or on the posture pool), the floor taught, each body's fall detector and posture
//! filter fed, posture episodes written, fall alerts raised or escalated through the alert
//! writer, lost bodies forgotten, then the windows that are due.

use super::Live;
use crate::models::LoadedModels;
use crate::session::alerts::AlertOp;
use crate::session::body::{posture_label, BodyState, OpenAlert, OpenEpisode};
use crate::session::frames::{check_frame, refusal, StreamPosition};
use crate::session::state::{body_in, FrameBodies};
use crate::writer::ResultWrite;
use carebridge_har::fall::{FallEvent, WarningCause};
use carebridge_har::posture::PostureReading;
use carebridge_har::Skeleton;
use carebridge_proto::stream::{FallAlert, Frame, PostureUpdate, ServerMessage, StreamError};
use carebridge_proto::{AlertLevel, ErrorCode, FallCause, PostureLabel};
use carebridge_store::{NewAlert, PostureEpisodeWrite};
use uuid::Uuid;

impl Live<'_> {
    /// One frame: checked, rate-limited, each body's posture read, the floor, the fall
    /// detectors and the posture episodes updated, then the windows that are due.
    pub(super) async fn on_frame(&mut self, frame: Frame) -> Result<(), StreamError> {
        let state = &mut self.session.state;
        let (kept, up) = (&state.frames, &state.up);
        let checked = check_frame(
            &frame,
            state.skeleton,
            self.conn.shared.config.limits.max_bodies,
            state.position,
            // kept poses are levelled once the frames are: back in the robot's frame
            |id| {
                let last = kept
                    .iter()
                    .rev()
                    .find_map(|(_, bodies)| body_in(bodies, id))?;
                Some(up.unlevel(last))
            },
        )?;
        let legs_tracked = checked.legs_tracked;
        let bodies = checked.bodies;
        let state = &mut self.session.state;
        state.position = StreamPosition {
            last_seq: Some(frame.seq),
            last_t: Some(frame.t),
        };
        if !self.conn.rate.take() {
            let shed = &mut self.conn.shed;
            if shed.count == 0 {
                shed.first_seq = frame.seq;
                shed.since = Some(tokio::time::Instant::now());
            }
            shed.count += 1;
            shed.last_seq = frame.seq;
            self.conn
                .shared
                .metrics
                .drops
                .get_or_create(&vec![("what", "frames"), ("reason", "rate_limit")])
                .inc();
            return Ok(());
        }
        self.conn.shared.metrics.frames_in.inc();
        let bodies = self.levelled(frame.seq, frame.t, bodies, &legs_tracked);
        let state = &mut self.session.state;
        state.wearables.lead.frames = Some(frame.t - state.now_s());
        if state.clock_offset_ms.is_none() {
            let offset = carebridge_service_kit::now_ms() - (frame.t * 1000.0).round() as i64;
            state.clock_offset_ms = Some(offset);
            let clock = ResultWrite::SessionClock {
                session: state.id,
                offset_ms: offset,
            };
            self.conn.shared.writer.write(clock).await;
        }
        // Posture of every body: in this task (about a microsecond per body, less than the
        // hop to the pool and back costs), or on the pool when `posture_on_pool` says so.
        let models = self.conn.shared.models.load_full();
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
        let postures = if let Some(pool) = &self.conn.shared.posture_pool {
            let (models, bodies) = (models.clone(), bodies.clone());
            self.conn.shared.metrics.posture_pool_jobs.inc();
            pool.run(move || classify(&models, &bodies))
                .await
                .map_err(|_| refusal(ErrorCode::Internal, "inference failed", Some(frame.seq)))?
        } else {
            classify(&models, &bodies)
        };
        self.conn
            .shared
            .metrics
            .posture_inference_seconds
            .observe(started.elapsed().as_secs_f64());
        let posture_model = models.posture.version.clone();
        for (i, (id, reading)) in postures.into_iter().enumerate() {
            let seen = BodySeen {
                skeleton: &bodies[i].1,
                frame: &bodies,
                legs_tracked: legs_tracked.get(i).copied().unwrap_or(false),
                reading,
            };
            self.on_body_posture(id, frame.seq, frame.t, seen, &posture_model)
                .await;
        }
        self.forget_lost_bodies(&bodies, frame.t).await;
        self.check_ask_deadlines(frame.t).await;
        let state = &mut self.session.state;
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
        let config = &self.conn.shared.config;
        let gap_ms = (config.posture_gap_s * 1000.0).round() as i64;
        let state = &mut self.session.state;
        let every = state.posture_every_frame;
        let session = state.id;
        let wall = state.wall_ms(t);
        let who = state.who(body, seen.frame);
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
            let (ep, ended) = OpenEpisode::merge_within(
                &mut entry.posture_episode,
                (label, filtered.confidence),
                (wall, wall),
                model,
                gap_ms,
                who,
            );
            // Write when a new episode starts (another posture, or someone else's), with the
            // last one's final extent, and about once per hop while one lasts.
            let started = ep.windows == 1;
            if started || entry.frames_since_window == 1 {
                episode_write = Some((ended, ep, posture_label(Some(p))));
            }
        }
        let alert_op = self.fall_op(body, t, event, session);
        if filtered.changed || every {
            self.conn.send(&ServerMessage::Posture(PostureUpdate {
                seq,
                t,
                body,
                posture: posture_label(filtered.posture),
                confidence: filtered.confidence,
                model: model.to_string(),
            }));
        }
        if let Some((ended, ep, label)) = episode_write {
            if let Some(last) = ended {
                if let Some(last_label) = PostureLabel::parse(&last.label) {
                    self.write_posture(body, &last, last_label).await;
                }
            }
            self.write_posture(body, &ep, label).await;
        }
        if let Some(op) = alert_op {
            let tx = &self.session.alerts;
            // Waits if this session has many alerts in flight: alerts are never dropped.
            let _ = tx.send(op.into()).await;
        }
    }

    fn fall_op(
        &mut self,
        body: u32,
        t: f64,
        event: Option<FallEvent>,
        session: Uuid,
    ) -> Option<AlertOp> {
        let ask_timeout = self.conn.shared.config.fall.ask_timeout_s;
        let state = &mut self.session.state;
        let wall = state.wall_ms(t);
        let model = self.conn.shared.models.load().posture.version.clone();
        let entry = state.bodies.get_mut(&body)?;
        match event? {
            FallEvent::Warning { t: onset, cause } => {
                let cause = fall_cause(cause);
                // The same fall (same session, body and onset) always gets the same id, so a
                // replayed or resumed stream rewrites the alert instead of raising a second one.
                let id = Uuid::new_v5(
                    &session,
                    format!("fall/{body}/{}", (onset * 1000.0).round() as i64).as_bytes(),
                );
                entry.alert = Some(OpenAlert {
                    id,
                    cause: Some(cause),
                });
                entry.ask_deadline_t = Some(t + ask_timeout);
                entry.checked = false;
                entry.escalated = false;
                let announce = self.conn.protocol.encode(&ServerMessage::Fall(FallAlert {
                    alert: id,
                    body,
                    level: AlertLevel::Warning,
                    t,
                    ask: true,
                    model: model.clone(),
                    cause: Some(cause),
                }))?;
                Some(AlertOp::Raise {
                    alert: NewAlert {
                        id,
                        person_id: self.conn.robot.person_id,
                        robot_id: self.conn.robot.id,
                        session_id: Some(session),
                        body,
                        level: AlertLevel::Warning,
                        raised_at: wall,
                        model,
                        cause: Some(cause),
                    },
                    announce,
                })
            }
            FallEvent::Emergency { .. } => {
                let OpenAlert { id, cause } = entry.alert?;
                if entry.checked || entry.escalated {
                    // the person's answer already resolved or escalated it
                    return None;
                }
                entry.ask_deadline_t = None;
                entry.escalated = true;
                let announce = self.conn.protocol.encode(&ServerMessage::Fall(FallAlert {
                    alert: id,
                    body,
                    level: AlertLevel::Emergency,
                    t,
                    ask: false,
                    model,
                    cause,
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

    async fn write_posture(&self, body: u32, ep: &OpenEpisode, posture: PostureLabel) {
        let state = &self.session.state;
        let row = PostureEpisodeWrite {
            session_id: state.id,
            person_id: self.conn.robot.person_id,
            body,
            posture,
            start_at: ep.start_at,
            end_at: ep.end_at,
            model: ep.model.clone(),
            who: ep.who,
        };
        self.conn
            .shared
            .writer
            .write(ResultWrite::Posture(row))
            .await;
    }

    /// Bodies missing from this frame: the detector hears "tracking lost"; long-gone ones are
    /// forgotten (their episodes already written).
    async fn forget_lost_bodies(&mut self, present: &[(u32, carebridge_har::Skeleton)], t: f64) {
        let timeout = self.conn.shared.config.body_timeout_s;
        let state = &mut self.session.state;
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
                // a body the camera lost but whose wearable still sends is still there
                let worn = state.wearables.still_sending_on(id, t, timeout);
                if t - b.last_seen_t > timeout && b.alert.is_none() && !worn {
                    gone.push(id);
                }
                ops.push((id, event));
            }
        }
        for (id, event) in ops {
            if let Some(op) = self.fall_op(id, t, event, session) {
                {
                    let tx = &self.session.alerts;
                    let _ = tx.send(op.into()).await;
                }
            }
        }
        {
            let state = &mut self.session.state;
            for id in gone {
                state.bodies.remove(&id);
                // the body the robot named the resident is gone: it no longer names anyone
                if state.resident == Some(id) {
                    state.resident = None;
                }
            }
        }
    }

    /// Writes every open episode's latest state (at the end of a session).
    pub(super) async fn write_open_episodes(&self) {
        let state = &self.session.state;
        for (id, b) in &state.bodies {
            if let (Some(ep), Some(p)) = (&b.posture_episode, b.filter.posture()) {
                self.write_posture(*id, ep, posture_label(Some(p))).await;
            }
        }
    }
}
/// One body as seen in one frame.
struct BodySeen<'a> {
    skeleton: &'a Skeleton,
    /// Every body of the frame, this one included.
    frame: &'a [(u32, Skeleton)],
    legs_tracked: bool,
    reading: PostureReading,
}

/// What the caregiver is told of why a warning was raised.
fn fall_cause(cause: WarningCause) -> FallCause {
    match cause {
        WarningCause::SuddenDescent => FallCause::SuddenDescent,
        WarningCause::SlowDescent => FallCause::SlowDescent,
        WarningCause::LostLow => FallCause::LostFromView,
        WarningCause::StillDown { .. } => FallCause::StillDown,
        WarningCause::AfterStanding { .. } => FallCause::LyingAfterStanding,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cause_is_told_by_the_name_the_detector_gives_it() {
        let causes = [
            WarningCause::AfterStanding { after_s: 1.0 },
            WarningCause::SuddenDescent,
            WarningCause::SlowDescent,
            WarningCause::LostLow,
            WarningCause::StillDown { down_s: 60.0 },
        ];
        for c in causes {
            assert_eq!(fall_cause(c).as_str(), c.name());
        }
        let told: std::collections::BTreeSet<_> = causes.iter().map(|c| c.name()).collect();
        assert_eq!(told.len(), causes.len());
    }
}
