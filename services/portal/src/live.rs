//! `GET /v1/alerts/stream`: every new or changed alert of the caller's persons as Server-Sent
//! Events, read from the store (so an alert is only ever shown after it is stored).
//!
//! Each stream is a small actor: one task owns the cursor (the last alert event id), wakes on
//! the store's alert notifications (Postgres LISTEN/NOTIFY: from any recognizer, to every
//! portal replica), reads the events after its cursor, and sends those of its caller's persons
//! into a bounded channel that the HTTP response drains. A client that reconnects with
//! `Last-Event-ID` gets what it missed; one that connects without starts at "now".

use crate::auth::Caller;
use crate::error::{ApiResult, PortalError};
use crate::Portal;
use axum::extract::State;
use axum::http::HeaderMap;
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::IntoResponse;
use carebridge_proto::rest::{AlertChange, AlertChangeKind};
use carebridge_store::AlertEvent;
use std::convert::Infallible;
use std::sync::atomic::Ordering;
use std::time::Duration;
use tokio::sync::{broadcast, mpsc};
use tokio_stream::wrappers::ReceiverStream;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

pub fn routes() -> OpenApiRouter<Portal> {
    OpenApiRouter::new().routes(routes!(stream))
}

/// Events buffered per stream before the reader waits for the client (the events stay in the
/// store, so a slow client delays, never loses, them).
pub const LIVE_QUEUE: usize = 64;

/// Events read from the store per round trip.
const READ_BATCH: i64 = 200;

/// Live alerts: `event: alert`, `id: <event id>`, `data: <AlertChange JSON>`. Send
/// `Last-Event-ID` to resume after an event; without it the stream starts now.
#[utoipa::path(get, path = "/v1/alerts/stream", tag = "alerts",
    params(("Last-Event-ID" = Option<String>, Header, description = "Resume after this event id")),
    responses((status = 200, description = "An event stream of AlertChange", content_type = "text/event-stream", body = AlertChange)))]
pub async fn stream(
    State(portal): State<Portal>,
    caller: Caller,
    headers: HeaderMap,
) -> ApiResult<impl IntoResponse> {
    let resume = match headers.get("last-event-id") {
        None => None,
        Some(v) => Some(
            v.to_str()
                .ok()
                .and_then(|s| s.trim().parse::<i64>().ok())
                .filter(|id| *id >= 0)
                .ok_or_else(|| {
                    PortalError::validation("Last-Event-ID", "an event id is a whole number")
                })?,
        ),
    };
    let open = &portal.inner.live_streams;
    let max = portal.config().max_live_streams;
    if open.fetch_add(1, Ordering::SeqCst) >= max {
        open.fetch_sub(1, Ordering::SeqCst);
        return Err(PortalError::TooManyRequests {
            message: format!("{max} live streams are open, the limit; retry later"),
            retry_after_s: 5,
        });
    }
    let guard = StreamGuard(portal.clone());
    portal.inner.metrics.live_streams.inc();
    // Subscribe before reading the start, so nothing committed in between is missed.
    let wakeups = portal.store().subscribe_alert_events();
    let cursor = match resume {
        Some(id) => id,
        None => portal.store().last_alert_event_id().await?,
    };
    let (tx, rx) = mpsc::channel(LIVE_QUEUE);
    tokio::spawn(run(portal.clone(), caller, cursor, wakeups, tx, guard));
    let keepalive = Duration::from_secs(portal.config().live_keepalive_s.max(1));
    Ok(Sse::new(ReceiverStream::new(rx)).keep_alive(KeepAlive::new().interval(keepalive)))
}

/// Counts the stream open until its task ends.
struct StreamGuard(Portal);

impl Drop for StreamGuard {
    fn drop(&mut self) {
        self.0.inner.live_streams.fetch_sub(1, Ordering::SeqCst);
        self.0.inner.metrics.live_streams.dec();
    }
}

async fn run(
    portal: Portal,
    caller: Caller,
    mut cursor: i64,
    mut wakeups: broadcast::Receiver<i64>,
    tx: mpsc::Sender<Result<Event, Infallible>>,
    _guard: StreamGuard,
) {
    let poll = Duration::from_secs(portal.config().live_poll_s.max(1));
    let shutdown = portal.inner.shutdown.clone();
    loop {
        match catch_up(&portal, &caller, &mut cursor, &tx).await {
            Ok(true) => {}
            Ok(false) => return, // the client left
            Err(e) => tracing::debug!(error = %e, "live stream: store read failed; retrying"),
        }
        tokio::select! {
            _ = shutdown.cancelled() => return,
            _ = tx.closed() => return,
            w = wakeups.recv() => {
                if let Err(broadcast::error::RecvError::Closed) = w {
                    wakeups = portal.store().subscribe_alert_events();
                }
            }
            _ = tokio::time::sleep(poll) => {}
        }
    }
}

/// Sends every stored event after the cursor that concerns the caller's persons. `Ok(false)`
/// when the client has gone.
async fn catch_up(
    portal: &Portal,
    caller: &Caller,
    cursor: &mut i64,
    tx: &mpsc::Sender<Result<Event, Infallible>>,
) -> ApiResult<bool> {
    let mut persons: Option<Vec<i64>> = None;
    loop {
        let events = portal.store().alert_events(*cursor, READ_BATCH).await?;
        if events.is_empty() {
            return Ok(true);
        }
        // Assignments can change while a stream is open: read them once per catch-up.
        if persons.is_none() {
            persons = Some(caller.person_ids(portal).await?);
        }
        let mine = persons.as_deref().unwrap_or_default();
        let full = events.len() as i64 == READ_BATCH;
        for e in events {
            *cursor = e.id;
            if !mine.contains(&e.alert.person_id) {
                continue;
            }
            let Some(event) = to_sse(e) else { continue };
            if tx.send(Ok(event)).await.is_err() {
                return Ok(false);
            }
            portal.inner.metrics.live_events_sent.inc();
        }
        if !full {
            return Ok(true);
        }
    }
}

fn to_sse(e: AlertEvent) -> Option<Event> {
    let kind = AlertChangeKind::parse(&e.kind)?;
    let change = AlertChange {
        event_id: e.id,
        kind,
        at: e.at,
        alert: e.alert,
    };
    let data = serde_json::to_string(&change).ok()?;
    Some(
        Event::default()
            .event("alert")
            .id(e.id.to_string())
            .data(data),
    )
}
