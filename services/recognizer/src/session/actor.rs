//! The session actor: one task per connection that owns the session's state. The socket reader
//! and finished inference jobs send it [`Event`]s over a bounded channel; it answers through the
//! [`Outbox`].

use super::alerts::{self, AlertOp};
use super::frames::refusal;
use super::outbox::Outbox;
use super::state::SessionState;
use crate::protocol::Protocol;
use crate::Shared;
use carebridge_proto::stream::{
    close, ClientMessage, DropReason, Dropped, ServerMessage, StreamError,
};
use carebridge_proto::ErrorCode;
use carebridge_service_kit::throttle::RateLimit;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::mpsc;
use tokio_util::sync::CancellationToken;

/// Everything that reaches the actor.
#[derive(Debug)]
pub enum Event {
    /// A text message from the robot (the socket's buffer, not a copy).
    Text(axum::extract::ws::Utf8Bytes),
    /// A binary message (refused: the protocol is JSON text).
    Binary,
    /// A message over the size limit (the connection must close).
    TooLarge,
    /// Ping or pong traffic: the robot is alive.
    Alive,
    /// The robot closed the connection, or it broke.
    Closed,
    /// An activity or interaction window finished.
    Window(super::windows::WindowDone),
}

/// The robot a session belongs to.
#[derive(Debug, Clone)]
pub struct RobotInfo {
    pub id: i64,
    pub name: String,
    pub person_id: i64,
}

/// Why a session ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum End {
    Closed,
    Shutdown,
    TakenOver,
    Idle,
    SlowPeer,
    Violation,
    TooLarge,
    Revoked,
}

/// Frames shed by the rate limit, announced once per second.
#[derive(Debug, Default)]
pub struct Shed {
    pub count: u64,
    pub first_seq: u64,
    pub last_seq: u64,
    pub since: Option<tokio::time::Instant>,
}

/// The actor's state.
#[derive(Debug)]
pub struct Actor {
    pub shared: Arc<Shared>,
    pub robot: RobotInfo,
    pub outbox: Arc<Outbox>,
    pub protocol: Protocol,
    pub state: Option<SessionState>,
    pub events: mpsc::Sender<Event>,
    pub rate: RateLimit,
    pub errors: u32,
    pub shed: Shed,
    pub pending_windows: usize,
    pub alerts: Option<mpsc::Sender<AlertOp>>,
    pub takeover: CancellationToken,
}

impl Actor {
    /// Sends an answer: alerts, errors and protocol messages first and never dropped; the rest
    /// in the bounded queue.
    pub fn send(&self, msg: &ServerMessage) {
        let Some(text) = self.protocol.encode(msg) else {
            return;
        };
        let kind = match msg {
            ServerMessage::Welcome(_) => "welcome",
            ServerMessage::Posture(_) => "posture",
            ServerMessage::Fall(_) => "fall",
            ServerMessage::Activity(_) => "activity",
            ServerMessage::Interaction(_) => "interaction",
            ServerMessage::Error(_) => "error",
            ServerMessage::Dropped(_) => "dropped",
            ServerMessage::Pong(_) => "pong",
        };
        if kind == "posture" {
            self.shared.metrics.posture_answers.inc();
        } else {
            self.shared
                .metrics
                .answers_out
                .get_or_create(&vec![("type", kind)])
                .inc();
        }
        match msg {
            ServerMessage::Welcome(_)
            | ServerMessage::Fall(_)
            | ServerMessage::Error(_)
            | ServerMessage::Dropped(_) => self.outbox.push_priority(text),
            _ => {
                let dropped = self.outbox.push(text);
                if dropped > 0 {
                    self.shared
                        .metrics
                        .drops
                        .get_or_create(&vec![("what", "answers"), ("reason", "slow_peer")])
                        .inc_by(dropped);
                }
            }
        }
    }

    /// Refuses a message; returns true when the session has seen too many refusals.
    pub fn refuse(&mut self, error: StreamError) -> bool {
        let code = error.error.code.as_str();
        self.shared
            .metrics
            .errors_sent
            .get_or_create(&vec![("code", code)])
            .inc();
        self.send(&ServerMessage::Error(error));
        self.errors += 1;
        self.errors > self.shared.config.limits.max_errors
    }

    /// Runs the session until it ends, then shuts it down in order.
    pub async fn run(mut self, mut rx: mpsc::Receiver<Event>) -> (End, Option<SessionState>) {
        let limits = self.shared.config.limits.clone();
        let idle = Duration::from_secs_f64(limits.idle_timeout_s);
        let grace = Duration::from_secs_f64(limits.slow_peer_grace_s);
        let shutdown = self.shared.shutdown.clone();
        let takeover = self.takeover.clone();
        let mut revocation = tokio::time::interval(Duration::from_secs_f64(
            self.shared.config.revocation_check_s,
        ));
        revocation.tick().await;
        let end = loop {
            // The robot is too slow once it has been behind (answers dropped, queue not yet read
            // down to half) for the grace. While it is behind, wake when the grace runs out even
            // if the robot sends nothing more.
            let slow_wait = match self.outbox.behind_for() {
                Some(d) if d > grace => break End::SlowPeer,
                d => d.map(|d| grace - d + Duration::from_millis(1)),
            };
            let event = tokio::select! {
                biased;
                _ = shutdown.cancelled() => break End::Shutdown,
                _ = takeover.cancelled() => break End::TakenOver,
                _ = tokio::time::sleep(slow_wait.unwrap_or_default()), if slow_wait.is_some() => continue,
                _ = revocation.tick() => {
                    match self.shared.store.robot(self.robot.id).await {
                        Ok(Some(r)) if !r.robot.revoked => {
                            // Still streaming: keeps the robot's online status true.
                            let now = carebridge_service_kit::now_ms();
                            let _ = self.shared.store.touch_robot(self.robot.id, now).await;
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
            self.announce_drops();
        };
        self.finish(end, rx).await;
        (end, self.state.take())
    }

    async fn on_text(&mut self, text: &str) -> Option<End> {
        let messages = match self.protocol.decode(text) {
            Ok(m) => m,
            Err(e) => return self.refuse(e).then_some(End::Violation),
        };
        for msg in messages {
            let outcome = match msg {
                ClientMessage::Hello(h) => self.on_hello(h).await,
                ClientMessage::Frame(f) => self.on_frame(f).await,
                ClientMessage::Imu(m) => self.needs_hello(Some(m.seq)),
                ClientMessage::Location(_) => self.needs_hello(None),
                ClientMessage::FallCheck(c) => self.on_fall_check(c).await,
                ClientMessage::Ping(p) => {
                    self.send(&ServerMessage::Pong(carebridge_proto::stream::Pong {
                        nonce: p.nonce,
                    }));
                    Ok(())
                }
            };
            if let Err(e) = outcome {
                if self.refuse(e) {
                    return Some(End::Violation);
                }
            }
        }
        None
    }

    fn needs_hello(&self, seq: Option<u64>) -> Result<(), StreamError> {
        match self.state {
            Some(_) => Ok(()),
            None => Err(refusal(ErrorCode::BeforeHello, "send hello first", seq)),
        }
    }

    fn announce_drops(&mut self) {
        let answers = self.outbox.take_unannounced_drops();
        if answers > 0 {
            self.send(&ServerMessage::Dropped(Dropped {
                what: "answers".into(),
                count: answers,
                reason: DropReason::SlowPeer,
                seqs: None,
            }));
        }
        if let Some(since) = self.shed.since {
            if since.elapsed() >= Duration::from_secs(1) {
                self.flush_shed();
            }
        }
    }

    /// Announces the frames shed by the rate limit so far.
    pub fn flush_shed(&mut self) {
        if self.shed.count == 0 {
            return;
        }
        let shed = std::mem::take(&mut self.shed);
        self.send(&ServerMessage::Dropped(Dropped {
            what: "frames".into(),
            count: shed.count,
            reason: DropReason::RateLimit,
            seqs: Some([shed.first_seq, shed.last_seq]),
        }));
    }

    async fn finish(&mut self, end: End, mut rx: mpsc::Receiver<Event>) {
        self.flush_shed();
        // Let in-flight windows finish, so their results are stored (and sent, if still possible).
        let deadline = tokio::time::Instant::now()
            + Duration::from_secs_f64(self.shared.config.shutdown_grace_s);
        while self.pending_windows > 0 {
            match tokio::time::timeout_at(deadline, rx.recv()).await {
                Ok(Some(Event::Window(done))) => self.on_window(done).await,
                Ok(Some(_)) => {}
                Ok(None) | Err(_) => break,
            }
        }
        self.write_open_episodes().await;
        // Alerts still being written: wait for them (they are announced if the socket is still up).
        if let Some(tx) = self.alerts.take() {
            drop(tx);
        }
        let label = match end {
            End::Closed => "closed",
            End::Shutdown => "shutdown",
            End::TakenOver => "taken_over",
            End::Idle => "idle",
            End::SlowPeer => "slow_peer",
            End::Violation => "violation",
            End::TooLarge => "too_large",
            End::Revoked => "revoked",
        };
        self.shared
            .metrics
            .session_ends
            .get_or_create(&vec![("reason", label)])
            .inc();
        let (code, reason) = match end {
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
        self.outbox.close(code, reason);
    }

    /// Starts the alert writer for this session.
    pub fn start_alerts(&mut self) {
        let (tx, rx) = mpsc::channel(alerts::ALERT_QUEUE);
        let shared = &self.shared;
        shared.tracker.spawn(alerts::run(
            shared.store.clone(),
            rx,
            self.outbox.clone(),
            shared.metrics.clone(),
        ));
        self.alerts = Some(tx);
    }
}
