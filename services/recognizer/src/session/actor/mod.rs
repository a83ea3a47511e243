//! The session actor: one task per connection that owns the session's state. The socket reader
//! and finished inference jobs send it [`Event`]s over a bounded channel; it answers through
//! the outbox. A session has two phases: [`Phase::Greeting`] until `hello`, then
//! [`Phase::Active`], which holds the session's state and its alert writer; every handler past
//! `hello` works on a [`Live`] view of the active session, so none checks for the state again.
//!
//! `connection` is what every phase holds (outbox, rate limit, refusals); `hello` starts or
//! resumes the session; `frame` runs each frame (posture, floor, falls, posture episodes);
//! `fall_check` the robot's answers to fall checks; `wearable` the inertial batches and the
//! room; `windows` the activity and interaction windows on the pool (`fused` those of a body
//! that wears a wearable).

mod connection;
mod fall_check;
mod frame;
mod fused;
mod hello;
mod levelling;
mod order;
mod wearable;
mod windows;

use super::alerts::ToWriter;
use super::events::{End, Event, RobotInfo};
use super::frames::refusal;
use super::outbox::Outbox;
use super::state::SessionState;
use crate::protocol::Protocol;
use crate::shared::Shared;
use carebridge_proto::stream::{close, ClientMessage, ServerMessage, StreamError};
use carebridge_proto::ErrorCode;
use carebridge_service_kit::throttle::RateLimit;
use connection::Connection;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::mpsc;
use tokio_util::sync::CancellationToken;

/// Where a session is in its life.
#[derive(Debug)]
enum Phase {
    /// Connected; nothing but `hello` (and `ping`) is accepted yet.
    Greeting,
    /// Said hello: the session's state and its alert writer.
    Active(Box<ActiveSession>),
}

/// A session past `hello`.
#[derive(Debug)]
struct ActiveSession {
    state: SessionState,
    /// This session's alert writer (alerts are stored before the robot is told).
    alerts: mpsc::Sender<ToWriter>,
}

/// The active session together with its connection, for the handlers past `hello`.
struct Live<'a> {
    conn: &'a mut Connection,
    session: &'a mut ActiveSession,
}

/// The actor: the connection, and the phase of its session.
#[derive(Debug)]
pub struct Actor {
    conn: Connection,
    phase: Phase,
}

impl Actor {
    /// A new connection's actor, greeting.
    pub fn new(
        shared: Arc<Shared>,
        robot: RobotInfo,
        outbox: Arc<Outbox>,
        protocol: Protocol,
        events: mpsc::Sender<Event>,
    ) -> Self {
        let rate = RateLimit::new(shared.config.limits.max_frames_per_second);
        let imu_rate = RateLimit::new(shared.config.limits.max_imu_samples_per_second);
        Self {
            conn: Connection {
                shared,
                robot,
                outbox,
                protocol,
                events,
                rate,
                imu_rate,
                errors: 0,
                shed: Default::default(),
                imu_shed: Default::default(),
                pending_windows: 0,
                window_order: Default::default(),
                takeover: CancellationToken::new(),
            },
            phase: Phase::Greeting,
        }
    }

    /// The active session's view, if it said hello.
    fn live(&mut self) -> Option<Live<'_>> {
        match &mut self.phase {
            Phase::Greeting => None,
            Phase::Active(session) => Some(Live {
                conn: &mut self.conn,
                session: session.as_mut(),
            }),
        }
    }

    /// Runs the session until it ends, then shuts it down in order; the session's state, if it
    /// said hello, for parking or handing over.
    pub async fn run(mut self, mut rx: mpsc::Receiver<Event>) -> (End, Option<SessionState>) {
        let shared = self.conn.shared.clone();
        let limits = shared.config.limits.clone();
        let idle = Duration::from_secs_f64(limits.idle_timeout_s);
        let grace = Duration::from_secs_f64(limits.slow_peer_grace_s);
        let shutdown = shared.shutdown.clone();
        let takeover = self.conn.takeover.clone();
        let mut revocation =
            tokio::time::interval(Duration::from_secs_f64(shared.config.revocation_check_s));
        revocation.tick().await;
        let end = loop {
            // The robot is too slow once it has been behind (answers dropped, queue not yet read
            // down to half) for the grace. While it is behind, wake when the grace runs out even
            // if the robot sends nothing more.
            let slow_wait = match self.conn.outbox.behind_for() {
                Some(d) if d > grace => break End::SlowPeer,
                d => d.map(|d| grace - d + Duration::from_millis(1)),
            };
            let event = tokio::select! {
                biased;
                _ = shutdown.cancelled() => break End::Shutdown,
                _ = takeover.cancelled() => break End::TakenOver,
                _ = tokio::time::sleep(slow_wait.unwrap_or_default()), if slow_wait.is_some() => continue,
                _ = revocation.tick() => {
                    match shared.store.robot(self.conn.robot.id).await {
                        Ok(Some(r)) if !r.robot.revoked => {
                            // Still streaming: keeps the robot's online status true.
                            let now = carebridge_service_kit::now_ms();
                            let _ = shared.store.touch_robot(self.conn.robot.id, now).await;
                            continue;
                        }
                        Ok(_) => break End::Revoked,
                        // The store is down: keep serving; the next check decides.
                        Err(_) => continue,
                    }
                }
                e = tokio::time::timeout(idle, rx.recv()) => e,
            };
            let end = match event {
                Err(_) => Some(End::Idle),
                Ok(None) | Ok(Some(Event::Closed)) => Some(End::Closed),
                Ok(Some(Event::TooLarge)) => Some(End::TooLarge),
                Ok(Some(Event::Alive)) => None,
                Ok(Some(Event::Binary)) => self
                    .conn
                    .refuse(refusal(
                        ErrorCode::BinaryNotSupported,
                        "messages are JSON text frames",
                        None,
                    ))
                    .then_some(End::Violation),
                Ok(Some(Event::Text(text))) => self.on_text(text.as_str()).await,
                Ok(Some(Event::Window(done))) => {
                    self.on_window(done).await;
                    None
                }
            };
            if let Some(end) = end {
                break end;
            }
            self.conn.announce_drops();
        };
        self.finish(end, rx).await;
        let state = match self.phase {
            Phase::Greeting => None,
            Phase::Active(session) => Some(session.state),
        };
        (end, state)
    }

    async fn on_text(&mut self, text: &str) -> Option<End> {
        let messages = match self.conn.protocol.decode(text) {
            Ok(m) => m,
            Err(e) => return self.conn.refuse(e).then_some(End::Violation),
        };
        for msg in messages {
            let outcome = match msg {
                ClientMessage::Ping(p) => {
                    self.conn
                        .send(&ServerMessage::Pong(carebridge_proto::stream::Pong {
                            nonce: p.nonce,
                        }));
                    Ok(())
                }
                ClientMessage::Hello(h) => match self.phase {
                    Phase::Greeting => self.on_hello(h).await,
                    Phase::Active(_) => Err(refusal(
                        ErrorCode::DuplicateHello,
                        "this session already said hello",
                        None,
                    )),
                },
                ClientMessage::Frame(f) => match self.live() {
                    Some(mut live) => live.on_frame(f).await,
                    None => Err(before_hello(Some(f.seq))),
                },
                ClientMessage::FallCheck(c) => match self.live() {
                    Some(mut live) => live.on_fall_check(c).await,
                    None => Err(before_hello(None)),
                },
                ClientMessage::Imu(m) => match self.live() {
                    Some(mut live) => live.on_imu(m),
                    None => Err(before_hello(Some(m.seq))),
                },
                ClientMessage::Location(l) => match self.live() {
                    Some(mut live) => live.on_location(l),
                    None => Err(before_hello(None)),
                },
                ClientMessage::Resident(r) => match self.live() {
                    Some(mut live) => {
                        live.on_resident(r);
                        Ok(())
                    }
                    None => Err(before_hello(None)),
                },
                // what follows `end` in the same message (rosbridge batches none) is not read
                ClientMessage::End(_) => return Some(End::Ended),
            };
            if let Err(e) = outcome {
                if self.conn.refuse(e) {
                    return Some(End::Violation);
                }
            }
        }
        None
    }

    /// A window finished (windows only start once the session is active).
    async fn on_window(&mut self, done: super::events::WindowDone) {
        self.conn.pending_windows = self.conn.pending_windows.saturating_sub(1);
        let due = self.conn.window_order.finished(done);
        if let Some(mut live) = self.live() {
            for done in due {
                live.on_window(done).await;
            }
        }
    }

    async fn finish(&mut self, end: End, mut rx: mpsc::Receiver<Event>) {
        // the robot ended the stream: what it last saw is answered (and stored; after `end`,
        // sent too); a session taken over or shut down goes on elsewhere with its state
        if matches!(end, End::Ended | End::Closed | End::Idle) {
            if let Some(mut live) = self.live() {
                live.answer_short_tracks();
            }
        }
        self.conn.flush_shed();
        // Let in-flight windows finish, so their results are stored (and sent, if still possible).
        let deadline = tokio::time::Instant::now()
            + Duration::from_secs_f64(self.conn.shared.config.shutdown_grace_s);
        while self.conn.pending_windows > 0 {
            match tokio::time::timeout_at(deadline, rx.recv()).await {
                Ok(Some(Event::Window(done))) => self.on_window(done).await,
                Ok(Some(_)) => {}
                Ok(None) | Err(_) => break,
            }
        }
        let waiting = self.conn.window_order.drain();
        if let Some(mut live) = self.live() {
            for done in waiting {
                live.on_window(done).await;
            }
            live.write_open_episodes().await;
        }
        // After `end` the robot reads on until the close: the alerts its last frames raised are
        // stored and announced first (within the grace). Otherwise alerts still being written
        // finish on their own (announced if the socket is still up): the alert writer ends when
        // the active session, its last sender, is dropped.
        if end == End::Ended {
            if let Phase::Active(session) = &self.phase {
                let (done, flushed) = tokio::sync::oneshot::channel();
                if session.alerts.send(ToWriter::Flush(done)).await.is_ok() {
                    let _ = tokio::time::timeout_at(deadline, flushed).await;
                }
            }
        }
        let label = match end {
            End::Ended => "ended",
            End::Closed => "closed",
            End::Shutdown => "shutdown",
            End::TakenOver => "taken_over",
            End::Idle => "idle",
            End::SlowPeer => "slow_peer",
            End::Violation => "violation",
            End::TooLarge => "too_large",
            End::Revoked => "revoked",
        };
        self.conn
            .shared
            .metrics
            .session_ends
            .get_or_create(&vec![("reason", label)])
            .inc();
        let (code, reason) = match end {
            End::Ended => (close::NORMAL, "the robot ended the stream"),
            End::Closed => (close::NORMAL, "closed by the robot"),
            End::Shutdown => (
                close::GOING_AWAY,
                "server shutting down; reconnect with resume",
            ),
            End::TakenOver => (
                close::NORMAL,
                "this session was resumed on another connection",
            ),
            End::Idle => (close::IDLE_TIMEOUT, "idle timeout"),
            End::SlowPeer => (close::SLOW_PEER, "too slow reading answers"),
            End::Violation => (close::POLICY_VIOLATION, "too many refused messages"),
            End::TooLarge => (close::MESSAGE_TOO_BIG, "message over max_message_bytes"),
            End::Revoked => (close::REVOKED, "this robot's token was revoked"),
        };
        if end == End::Ended {
            // the robot reads on: every answer is out before the close
            self.conn.outbox.close_after_answers(code, reason);
        } else {
            self.conn.outbox.close(code, reason);
        }
    }
}

/// A message that needs a session, before `hello`.
fn before_hello(seq: Option<u64>) -> StreamError {
    refusal(ErrorCode::BeforeHello, "send hello first", seq)
}
