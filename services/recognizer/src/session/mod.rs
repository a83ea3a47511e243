//! One robot connection: a reader task (socket → [`Event`]s), the [`actor::Actor`] (owns the
//! session), and a writer task (outbox → socket, with pings). When the connection ends, the
//! session's state goes to the connection resuming it, or is parked.
//!
//! `events` is the closed event enum; `actor` the actor and its phases; `alerts` the alert
//! writer; `body` each body's detectors and open episodes; `frames` message checks; `outbox`
//! the bounded answer queue; `state` the session's recognition state; `wearables` the
//! wearables' samples and their checks; `who` whose episodes a body's are.

pub mod actor;
mod alerts;
mod body;
pub mod events;
pub mod frames;
mod outbox;
pub mod state;
pub mod wearables;
mod who;

pub use events::RobotInfo;

use crate::protocol::Protocol;
use crate::shared::{SessionGuard, Shared};
use actor::Actor;
use axum::extract::ws::{CloseFrame, Message, WebSocket};
use events::{End, Event};
use futures_util::{SinkExt, StreamExt};
use outbox::{Outbox, Outgoing};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::mpsc;

/// Events waiting for the actor at most; the socket reader waits beyond it (back-pressure).
pub const EVENT_QUEUE: usize = 64;

/// Runs one connection to its end.
pub async fn run(
    socket: WebSocket,
    shared: Arc<Shared>,
    robot: RobotInfo,
    protocol: Protocol,
    _guard: SessionGuard,
) {
    shared.metrics.sessions.inc();
    let (mut sink, mut stream) = socket.split();
    let outbox = Arc::new(Outbox::new(shared.config.limits.send_queue));
    let (tx, rx) = mpsc::channel(EVENT_QUEUE);

    let reader_tx = tx.clone();
    let reader = tokio::spawn(async move {
        loop {
            let event = match stream.next().await {
                Some(Ok(Message::Text(t))) => Event::Text(t),
                Some(Ok(Message::Binary(_))) => Event::Binary,
                Some(Ok(Message::Ping(_) | Message::Pong(_))) => Event::Alive,
                Some(Ok(Message::Close(_))) | None => Event::Closed,
                Some(Err(e)) => {
                    let text = e.to_string();
                    if text.contains("too long")
                        || text.contains("too big")
                        || text.contains("Space limit")
                    {
                        Event::TooLarge
                    } else {
                        Event::Closed
                    }
                }
            };
            let last = matches!(event, Event::Closed | Event::TooLarge);
            if reader_tx.send(event).await.is_err() || last {
                return;
            }
        }
    });

    let writer_outbox = outbox.clone();
    let ping_every = Duration::from_secs_f64(shared.config.ping_interval_s);
    let writer = tokio::spawn(async move {
        let mut ping = tokio::time::interval(ping_every);
        ping.tick().await;
        loop {
            tokio::select! {
                item = writer_outbox.next() => match item {
                    Outgoing::Text(text) => {
                        if sink.send(Message::Text(text.into())).await.is_err() {
                            return;
                        }
                    }
                    Outgoing::Close(code, reason) => {
                        let _ = sink.send(Message::Close(Some(CloseFrame { code, reason: reason.into() }))).await;
                        let _ = sink.close().await;
                        return;
                    }
                },
                _ = ping.tick() => {
                    if sink.send(Message::Ping(Default::default())).await.is_err() {
                        return;
                    }
                }
            }
        }
    });

    let actor = Actor::new(shared.clone(), robot, outbox, protocol, tx);
    let (end, state) = actor.run(rx).await;
    // The writer sends what is left (alerts first) and the close frame.
    if tokio::time::timeout(Duration::from_secs(5), writer)
        .await
        .is_err()
    {
        tracing::warn!("socket writer did not finish; dropping the connection");
    }
    reader.abort();
    if let Some(state) = state {
        // parked for a quick resume, except at shutdown and after the robot's `end` (the robot
        // said it is over; a resume would still find the session in the store)
        shared.end_live(state, !matches!(end, End::Shutdown | End::Ended));
    }
    shared.metrics.sessions.dec();
    tracing::debug!(?end, "session ended");
}
