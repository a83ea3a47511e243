//! The connection side of a session: the outbox the actor answers through, the frame and
//! inertial-sample rate limits, the refusal count and what was shed, and the in-flight windows.

use crate::protocol::Protocol;
use crate::session::alerts::{self, ToWriter};
use crate::session::events::{Event, RobotInfo};
use crate::session::outbox::Outbox;
use crate::shared::Shared;
use carebridge_proto::stream::{DropReason, Dropped, ServerMessage, StreamError};
use carebridge_service_kit::throttle::RateLimit;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::mpsc;
use tokio_util::sync::CancellationToken;

/// Frames shed by the rate limit, announced once per second.
#[derive(Debug, Default)]
pub(super) struct Shed {
    pub(super) count: u64,
    pub(super) first_seq: u64,
    pub(super) last_seq: u64,
    pub(super) since: Option<tokio::time::Instant>,
}

/// What a session's actor holds in every phase.
#[derive(Debug)]
pub(super) struct Connection {
    pub(super) shared: Arc<Shared>,
    pub(super) robot: RobotInfo,
    pub(super) outbox: Arc<Outbox>,
    pub(super) protocol: Protocol,
    /// The actor's own event queue (finished windows come back on it).
    pub(super) events: mpsc::Sender<Event>,
    pub(super) rate: RateLimit,
    /// Inertial samples per second, every wearable together.
    pub(super) imu_rate: RateLimit,
    pub(super) errors: u32,
    pub(super) shed: Shed,
    /// Inertial samples shed by `imu_rate`, announced with the frames (once a second).
    pub(super) imu_shed: Shed,
    pub(super) pending_windows: usize,
    /// Finished windows handed on in the order they were started.
    pub(super) window_order: super::order::WindowOrder,
    /// Cancelled when a resume on another connection takes this session over.
    pub(super) takeover: CancellationToken,
}

impl Connection {
    /// Sends an answer: alerts, errors and protocol messages first and never dropped; the rest
    /// in the bounded queue.
    pub(super) fn send(&self, msg: &ServerMessage) {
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
            ServerMessage::Levelled(_) => "levelled",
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
            | ServerMessage::Dropped(_)
            | ServerMessage::Levelled(_) => self.outbox.push_priority(text),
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
    pub(super) fn refuse(&mut self, error: StreamError) -> bool {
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

    /// Tells the robot of answers dropped for a slow reader, and of frames shed (once a second).
    pub(super) fn announce_drops(&mut self) {
        let answers = self.outbox.take_unannounced_drops();
        if answers > 0 {
            self.send(&ServerMessage::Dropped(Dropped {
                what: "answers".into(),
                count: answers,
                reason: DropReason::SlowPeer,
                seqs: None,
            }));
        }
        let due = |shed: &Shed| {
            shed.since
                .is_some_and(|s| s.elapsed() >= Duration::from_secs(1))
        };
        if due(&self.shed) || due(&self.imu_shed) {
            self.flush_shed();
        }
    }

    /// Announces the frames and inertial samples shed by the rate limits so far.
    pub(super) fn flush_shed(&mut self) {
        for (what, shed) in [
            ("frames", std::mem::take(&mut self.shed)),
            ("imu_samples", std::mem::take(&mut self.imu_shed)),
        ] {
            if shed.count == 0 {
                continue;
            }
            self.send(&ServerMessage::Dropped(Dropped {
                what: what.into(),
                count: shed.count,
                reason: DropReason::RateLimit,
                // frames: the first and last seq shed; samples: the first and last batch's
                seqs: Some([shed.first_seq, shed.last_seq]),
            }));
        }
    }

    /// Starts this session's alert writer; its sender goes to the active session.
    pub(super) fn start_alerts(&self) -> mpsc::Sender<ToWriter> {
        let (tx, rx) = mpsc::channel(alerts::ALERT_QUEUE);
        let shared = &self.shared;
        shared.tracker.spawn(alerts::run(
            shared.store.clone(),
            rx,
            self.outbox.clone(),
            shared.metrics.clone(),
        ));
        tx
    }
}
