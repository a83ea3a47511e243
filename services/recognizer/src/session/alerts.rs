//! A session's alert writer: each fall alert is written to the store, retried until it is, and
//! only then announced to the robot (an alert is never dropped and never told before it is stored).

use super::outbox::Outbox;
use crate::metrics::RecognizerMetrics;
use carebridge_proto::stream::FallAnswer;
use carebridge_proto::{AlertLevel, FallCause};
use carebridge_store::{AuditActor, AuditEntry, NewAlert, Store, StoreError};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::{mpsc, oneshot};
use uuid::Uuid;

/// Alert operations, in the order the detector produced them.
#[derive(Debug)]
pub enum AlertOp {
    Raise {
        alert: NewAlert,
        announce: String,
    },
    Escalate {
        id: Uuid,
        at: i64,
        announce: String,
    },
    /// The person's answer to the robot's check (`ok` resolves the alert, by the person;
    /// `help` and `no_answer` escalate it), stored and audited.
    Check {
        id: Uuid,
        answer: FallAnswer,
        at: i64,
        robot: String,
        announce: Option<String>,
    },
}

/// What a session sends its alert writer.
#[derive(Debug)]
pub enum ToWriter {
    /// An operation to store, then announce.
    Op(AlertOp),
    /// Answered once every operation before it is stored and announced: the robot said `end`,
    /// and hears every alert before the close.
    Flush(oneshot::Sender<()>),
}

impl From<AlertOp> for ToWriter {
    fn from(op: AlertOp) -> Self {
        Self::Op(op)
    }
}

/// Alerts queued per session at most; the detector waits beyond it (alerts are never dropped).
pub const ALERT_QUEUE: usize = 64;

/// Writes alerts in order until the sender is dropped.
pub async fn run(
    store: Arc<dyn Store>,
    mut rx: mpsc::Receiver<ToWriter>,
    outbox: Arc<Outbox>,
    metrics: RecognizerMetrics,
) {
    while let Some(message) = rx.recv().await {
        let op = match message {
            ToWriter::Op(op) => op,
            ToWriter::Flush(done) => {
                let _ = done.send(());
                continue;
            }
        };
        let mut backoff = Duration::from_millis(50);
        loop {
            let result = match &op {
                AlertOp::Raise { alert, .. } => store.raise_alert(alert).await.map(|_| ()),
                AlertOp::Escalate { id, at, .. } => store
                    .escalate_alert(*id, AlertLevel::Emergency, *at)
                    .await
                    .map(|_| ()),
                AlertOp::Check {
                    id,
                    answer,
                    at,
                    robot,
                    ..
                } => check(store.as_ref(), *id, *answer, *at, robot).await,
            };
            match result {
                Ok(()) => break,
                Err(StoreError::NotFound(what)) => {
                    tracing::error!(
                        what,
                        "alert escalation for an alert the store does not have"
                    );
                    break;
                }
                Err(e) => {
                    metrics.store_errors.inc();
                    tracing::warn!(error = %e, retry_in_ms = backoff.as_millis() as u64, "alert not stored yet; retrying");
                    tokio::time::sleep(backoff).await;
                    backoff = (backoff * 2).min(Duration::from_secs(5));
                }
            }
        }
        let (level, announce) = match op {
            AlertOp::Raise { alert, announce } => {
                let cause = alert.cause.map_or("unknown", FallCause::as_str);
                metrics
                    .fall_warnings
                    .get_or_create(&vec![("cause", cause)])
                    .inc();
                ("warning", Some(announce))
            }
            AlertOp::Escalate { announce, .. } => ("emergency", Some(announce)),
            AlertOp::Check {
                answer, announce, ..
            } => {
                metrics
                    .fall_checks
                    .get_or_create(&vec![("answer", answer.as_str())])
                    .inc();
                match answer {
                    FallAnswer::Ok => ("resolved_by_person", announce),
                    FallAnswer::Help | FallAnswer::NoAnswer => ("emergency", announce),
                }
            }
        };
        metrics.alerts.get_or_create(&vec![("level", level)]).inc();
        if let Some(announce) = announce {
            outbox.push_priority(announce);
        }
    }
}

/// The note an alert gets when the person's answer escalates it.
pub fn answer_note(answer: FallAnswer) -> &'static str {
    match answer {
        FallAnswer::Help => "the person asked the robot for help",
        FallAnswer::NoAnswer => "nobody answered the robot's check",
        FallAnswer::Ok => "the person answered the robot's check: ok",
    }
}

/// Who resolves an alert the person answered `ok` to.
pub fn resolved_by_person(robot: &str) -> String {
    format!("person (answered robot {robot})")
}

async fn check(
    store: &dyn Store,
    id: Uuid,
    answer: FallAnswer,
    at: i64,
    robot: &str,
) -> Result<(), StoreError> {
    let outcome = match answer {
        FallAnswer::Ok => match store
            .resolve_alert(
                id,
                &resolved_by_person(robot),
                answer_note(FallAnswer::Ok),
                at,
            )
            .await
        {
            // a caregiver resolved it first: the answer is still audited
            Ok(_) | Err(StoreError::InvalidState(_)) => "resolved",
            Err(e) => return Err(e),
        },
        FallAnswer::Help | FallAnswer::NoAnswer => {
            store.escalate_alert(id, AlertLevel::Emergency, at).await?;
            // what the person said, on the alert caregivers see (pushed as an `answered` change)
            match store.note_alert_answer(id, answer_note(answer), at).await {
                Ok(_) | Err(StoreError::InvalidState(_)) => {}
                Err(e) => return Err(e),
            }
            "escalated"
        }
    };
    store
        .audit(&AuditEntry::new(
            at,
            AuditActor::Robot(robot.to_string()),
            "fall_check",
            format!("alert:{id}"),
            format!("answer {}; alert {outcome}", answer.as_str()),
        ))
        .await
}

/// A session resumed from the store (its detector state stayed with a replica that is gone):
/// each open alert is put back on its body; a warning with a detector already at warning since
/// it was raised, so that a person still down is escalated on time, one who gets up clears it,
/// and the robot's answer still finds it. An emergency stays escalated.
pub fn take_over(
    state: &mut super::state::SessionState,
    open: &[carebridge_store::SessionAlert],
    config: &crate::RecognizerConfig,
) {
    for a in open {
        // the alert's robot time (the session's clock offset maps it back)
        let t = (a.raised_at - state.clock_offset_ms.unwrap_or(0)) as f64 / 1000.0;
        let mut body = super::body::BodyState::new(t, &config.fall, config.posture_filter);
        body.alert = Some(super::body::OpenAlert {
            id: a.id,
            cause: a.cause,
        });
        match a.level {
            AlertLevel::Warning => {
                body.fall = carebridge_har::fall::FallMonitor::resumed_warning(&config.fall, t);
                body.ask_deadline_t = Some(t + config.fall.ask_timeout_s);
            }
            AlertLevel::Emergency => body.escalated = true,
        }
        tracing::info!(session = %state.id, alert = %a.id, body = a.body, level = ?a.level, "took over an open alert");
        state.bodies.insert(a.body, body);
    }
}
