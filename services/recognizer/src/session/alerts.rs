//! A session's alert writer: each fall alert is written to the store, retried until it is, and
//! only then announced to the robot (an alert is never dropped and never told before it is stored).

use super::outbox::Outbox;
use crate::metrics::RecognizerMetrics;
use carebridge_proto::AlertLevel;
use carebridge_store::{NewAlert, Store, StoreError};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::mpsc;
use uuid::Uuid;

/// Alert operations, in the order the detector produced them.
#[derive(Debug)]
pub enum AlertOp {
    Raise { alert: NewAlert, announce: String },
    Escalate { id: Uuid, at: i64, announce: String },
}

/// Alerts queued per session at most; the detector waits beyond it (alerts are never dropped).
pub const ALERT_QUEUE: usize = 64;

/// Writes alerts in order until the sender is dropped.
pub async fn run(
    store: Arc<dyn Store>,
    mut rx: mpsc::Receiver<AlertOp>,
    outbox: Arc<Outbox>,
    metrics: RecognizerMetrics,
) {
    while let Some(op) = rx.recv().await {
        let mut backoff = Duration::from_millis(50);
        loop {
            let result = match &op {
                AlertOp::Raise { alert, .. } => store.raise_alert(alert).await.map(|_| ()),
                AlertOp::Escalate { id, at, .. } => store
                    .escalate_alert(*id, AlertLevel::Emergency, *at)
                    .await
                    .map(|_| ()),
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
            AlertOp::Raise { announce, .. } => ("warning", announce),
            AlertOp::Escalate { announce, .. } => ("emergency", announce),
        };
        metrics.alerts.get_or_create(&vec![("level", level)]).inc();
        outbox.push_priority(announce);
    }
}
