//! The result writer: one task per process that writes episodes to the store in batches.
//!
//! Sessions send episode writes (inserts, or the same episode again as it grows) and their clock
//! offset; the writer keeps the latest write per key, flushes every `batch_interval_ms` or `batch_max_rows`,
//! and keeps what failed for the next try (a store outage loses nothing until
//! `max_pending_rows`, beyond which new rows are dropped and counted). Alerts do not go through
//! here: each is written, with retries, before the robot is told (see `session::alerts`).

use crate::metrics::RecognizerMetrics;
use carebridge_store::{ActivityEpisodeWrite, InteractionEpisodeWrite, PostureEpisodeWrite, Store};
use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::{mpsc, oneshot};
use uuid::Uuid;

/// One result row to write.
#[derive(Debug, Clone)]
pub enum ResultWrite {
    Activity(ActivityEpisodeWrite),
    Posture(PostureEpisodeWrite),
    Interaction(InteractionEpisodeWrite),
    /// A session's clock: wall time minus robot time, in milliseconds.
    SessionClock {
        session: Uuid,
        offset_ms: i64,
    },
}

type Key = (u8, Uuid, String, i64);

impl ResultWrite {
    fn key(&self) -> Key {
        match self {
            Self::Activity(r) => (0, r.session_id, r.body.to_string(), r.start_at),
            Self::Posture(r) => (1, r.session_id, r.body.to_string(), r.start_at),
            Self::Interaction(r) => (
                2,
                r.session_id,
                format!("{},{}", r.bodies[0], r.bodies[1]),
                r.start_at,
            ),
            Self::SessionClock { session, .. } => (3, *session, String::new(), 0),
        }
    }
}

enum Op {
    Write(ResultWrite),
    Flush(oneshot::Sender<usize>),
}

/// The sending side, cloned into every session.
#[derive(Debug, Clone)]
pub struct ResultWriter {
    tx: mpsc::Sender<Op>,
}

impl std::fmt::Debug for Op {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Op::Write(w) => w.fmt(f),
            Op::Flush(_) => f.write_str("Flush"),
        }
    }
}

/// Asks the result writer to flush, without keeping it alive ([`ResultWriter::flush_handle`]).
#[derive(Debug, Clone)]
pub struct FlushHandle {
    tx: mpsc::WeakSender<Op>,
}

impl FlushHandle {
    /// [`ResultWriter::flush`], or 0 once the writer has ended (it flushed on its way out).
    pub async fn flush(&self) -> usize {
        match self.tx.upgrade() {
            Some(tx) => ResultWriter { tx }.flush().await,
            None => 0,
        }
    }
}

/// Settings of the writer.
#[derive(Debug, Clone, Copy)]
pub struct WriterLimits {
    pub batch_max_rows: usize,
    pub batch_interval: Duration,
    pub max_pending_rows: usize,
}

impl ResultWriter {
    /// Starts the writer task; it ends when every `ResultWriter` is dropped, after a last flush.
    pub fn start(
        store: Arc<dyn Store>,
        limits: WriterLimits,
        metrics: RecognizerMetrics,
    ) -> (Self, tokio::task::JoinHandle<()>) {
        let (tx, rx) = mpsc::channel(4096);
        let task = tokio::spawn(run(store, limits, metrics, rx));
        (Self { tx }, task)
    }

    /// Queues a row (waits if the writer's inbox is full).
    pub async fn write(&self, row: ResultWrite) {
        let _ = self.tx.send(Op::Write(row)).await;
    }

    /// A handle that can ask for a flush without keeping the writer alive (the writer still
    /// ends when every `ResultWriter` is dropped).
    pub fn flush_handle(&self) -> FlushHandle {
        FlushHandle {
            tx: self.tx.downgrade(),
        }
    }

    /// Writes everything queued so far; returns how many rows are still waiting (0 when all
    /// reached the store).
    pub async fn flush(&self) -> usize {
        let (tx, rx) = oneshot::channel();
        if self.tx.send(Op::Flush(tx)).await.is_err() {
            return 0;
        }
        rx.await.unwrap_or(0)
    }
}

async fn run(
    store: Arc<dyn Store>,
    limits: WriterLimits,
    metrics: RecognizerMetrics,
    mut rx: mpsc::Receiver<Op>,
) {
    let mut pending: BTreeMap<Key, ResultWrite> = BTreeMap::new();
    let mut tick = tokio::time::interval(limits.batch_interval);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tokio::select! {
            op = rx.recv() => match op {
                Some(Op::Write(row)) => {
                    let key = row.key();
                    if pending.len() >= limits.max_pending_rows && !pending.contains_key(&key) {
                        metrics.store_dropped_rows.inc();
                        continue;
                    }
                    pending.insert(key, row);
                    if pending.len() >= limits.batch_max_rows {
                        flush(store.as_ref(), &mut pending, limits.batch_max_rows, &metrics).await;
                    }
                }
                Some(Op::Flush(done)) => {
                    while !pending.is_empty() {
                        if !flush(store.as_ref(), &mut pending, limits.batch_max_rows, &metrics).await {
                            break;
                        }
                    }
                    let _ = done.send(pending.len());
                }
                None => {
                    while !pending.is_empty() {
                        if !flush(store.as_ref(), &mut pending, limits.batch_max_rows, &metrics).await {
                            tracing::error!(rows = pending.len(), "result writer stopping with rows the store did not take");
                            break;
                        }
                    }
                    return;
                }
            },
            _ = tick.tick() => {
                if !pending.is_empty() {
                    flush(store.as_ref(), &mut pending, limits.batch_max_rows, &metrics).await;
                }
            }
        }
    }
}

/// Writes up to `max` rows; the rows stay pending if the store refuses them. True on success.
async fn flush(
    store: &dyn Store,
    pending: &mut BTreeMap<Key, ResultWrite>,
    max: usize,
    metrics: &RecognizerMetrics,
) -> bool {
    let keys: Vec<Key> = pending.keys().take(max).cloned().collect();
    let (mut activity, mut posture, mut interaction) = (Vec::new(), Vec::new(), Vec::new());
    let mut clocks = Vec::new();
    for k in &keys {
        match &pending[k] {
            ResultWrite::Activity(r) => activity.push(r.clone()),
            ResultWrite::Posture(r) => posture.push(r.clone()),
            ResultWrite::Interaction(r) => interaction.push(r.clone()),
            ResultWrite::SessionClock { session, offset_ms } => clocks.push((*session, *offset_ms)),
        }
    }
    let result = async {
        if !activity.is_empty() {
            store.write_activity_episodes(&activity).await?;
        }
        if !posture.is_empty() {
            store.write_posture_episodes(&posture).await?;
        }
        if !interaction.is_empty() {
            store.write_interaction_episodes(&interaction).await?;
        }
        if !clocks.is_empty() {
            store.set_session_clocks(&clocks).await?;
        }
        Ok::<(), carebridge_store::StoreError>(())
    }
    .await;
    match result {
        Ok(()) => {
            for k in keys {
                pending.remove(&k);
            }
            true
        }
        Err(e) => {
            metrics.store_errors.inc();
            tracing::warn!(error = %e, rows = pending.len(), "result writer: store refused a batch; will retry");
            false
        }
    }
}
