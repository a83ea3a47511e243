//! One browser's teleoperation connection: a reader task that turns its messages into
//! [`HubEvent`]s, and a writer that sends it errors, its state, odometry and video.
//!
//! The two directions are separate tasks so that a video frame being written to a slow
//! browser never delays that browser's next command. Video comes from the hub's broadcast, so a
//! viewer that falls behind loses its oldest frames (counted in `video_dropped`); state and
//! odometry come from `watch`es, so it always sees the latest.

use crate::config::RelayConfig;
use crate::hub::{initial_state, HubEvent, HubHandle};
use crate::metrics::RobotMetrics;
use crate::state::ViewerSlot;
use axum::extract::ws::{CloseFrame, Message, Utf8Bytes, WebSocket};
use bytes::Bytes;
use carebridge_proto::rest::SpeedLimits;
use carebridge_proto::teleop::{ClientMessage, ServerMessage};
use carebridge_proto::{ErrorBody, ErrorCode};
use carebridge_service_kit::now_ms;
use carebridge_service_kit::throttle::RateLimit;
use carebridge_store::Store;
use futures_util::stream::{SplitSink, SplitStream};
use futures_util::{SinkExt, StreamExt};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::broadcast::error::RecvError;
use tokio::sync::{broadcast, mpsc, watch};
use tokio::time::Instant;
use tokio_util::sync::CancellationToken;

/// Close codes.
pub const CLOSE_SHUTDOWN: u16 = 1001;
pub const CLOSE_LOGGED_OUT: u16 = 4003;

/// What one connection needs.
pub struct ViewerContext {
    pub id: u64,
    pub caregiver: String,
    pub token_hash: String,
    pub limits: SpeedLimits,
    pub hub: HubHandle,
    pub config: RelayConfig,
    pub metrics: RobotMetrics,
    pub store: Arc<dyn Store>,
    pub shutdown: CancellationToken,
    pub slot: ViewerSlot,
}

impl std::fmt::Debug for ViewerContext {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ViewerContext")
            .field("id", &self.id)
            .field("caregiver", &self.caregiver)
            .finish_non_exhaustive()
    }
}

/// Serves one upgraded connection until either side ends it.
pub async fn run(socket: WebSocket, cx: ViewerContext) {
    let (state_tx, state_rx) = watch::channel(initial_state(cx.limits));
    let (errors_tx, errors_rx) = mpsc::channel(cx.config.error_queue.max(1));
    let joined = cx
        .hub
        .events
        .send(HubEvent::Join {
            viewer: cx.id,
            caregiver: cx.caregiver.clone(),
            limits: cx.limits,
            state: state_tx,
            errors: errors_tx.clone(),
        })
        .await;
    if joined.is_err() {
        return;
    }
    cx.metrics.viewers.inc();
    let (sink, stream) = socket.split();
    let done = CancellationToken::new();
    let reader = tokio::spawn(read_loop(
        stream,
        cx.id,
        cx.hub.events.clone(),
        errors_tx,
        cx.config.max_client_messages_per_second,
        cx.metrics.clone(),
        done.clone(),
    ));
    write_loop(sink, &cx, state_rx, errors_rx, &done).await;
    done.cancel();
    reader.abort();
    let _ = reader.await;
    let _ = cx.hub.events.send(HubEvent::Leave { viewer: cx.id }).await;
    cx.metrics.viewers.dec();
    drop(cx.slot);
}

async fn read_loop(
    mut stream: SplitStream<WebSocket>,
    viewer: u64,
    hub: mpsc::Sender<HubEvent>,
    errors: mpsc::Sender<ErrorBody>,
    max_per_second: u32,
    metrics: RobotMetrics,
    done: CancellationToken,
) {
    let mut budget = RateLimit::new(max_per_second);
    let refuse = |code, message: String| {
        let _ = errors.try_send(ErrorBody::new(code, message));
    };
    while let Some(Ok(msg)) = stream.next().await {
        let received = Instant::now();
        let text = match msg {
            Message::Text(t) => t,
            Message::Binary(_) => {
                refuse(
                    ErrorCode::BinaryNotSupported,
                    "send JSON text messages".into(),
                );
                continue;
            }
            Message::Close(_) => break,
            Message::Ping(_) | Message::Pong(_) => continue,
        };
        metrics.control.record(text.len());
        if !budget.take() {
            refuse(
                ErrorCode::RateLimited,
                format!("more than {max_per_second} messages per second; this one was dropped"),
            );
            continue;
        }
        let event = match parse(text.as_str()) {
            Ok(ClientMessage::Lease { action }) => HubEvent::Lease { viewer, action },
            Ok(ClientMessage::Cmd(cmd)) => HubEvent::Cmd {
                viewer,
                cmd,
                received,
            },
            Ok(ClientMessage::Heartbeat { t }) => HubEvent::Heartbeat { viewer, t },
            Err(e) => {
                refuse(e.code, e.message);
                continue;
            }
        };
        if hub.send(event).await.is_err() {
            break;
        }
    }
    done.cancel();
}

/// A browser message, or why it is refused (`malformed_message`, `unknown_type`,
/// `invalid_field`).
pub fn parse(text: &str) -> Result<ClientMessage, ErrorBody> {
    let value: serde_json::Value = serde_json::from_str(text).map_err(|e| {
        ErrorBody::new(
            ErrorCode::MalformedMessage,
            format!("not a JSON object: {e}"),
        )
    })?;
    let kind = value
        .get("type")
        .and_then(|t| t.as_str())
        .ok_or_else(|| {
            ErrorBody::new(
                ErrorCode::MalformedMessage,
                "a message is a JSON object with a \"type\"",
            )
        })?
        .to_string();
    if !matches!(kind.as_str(), "lease" | "cmd" | "heartbeat") {
        return Err(ErrorBody::new(
            ErrorCode::UnknownType,
            format!("unknown message type {kind:?}; expected lease, cmd or heartbeat"),
        ));
    }
    serde_json::from_value(value)
        .map_err(|e| ErrorBody::new(ErrorCode::InvalidField, format!("{kind}: {e}")))
}

async fn write_loop(
    mut sink: SplitSink<WebSocket, Message>,
    cx: &ViewerContext,
    mut state: watch::Receiver<carebridge_proto::teleop::TeleopState>,
    mut errors: mpsc::Receiver<ErrorBody>,
    done: &CancellationToken,
) {
    let mut video = cx.hub.video.subscribe();
    let mut odom = cx.hub.odom.clone();
    let every = Duration::from_secs(cx.config.session_recheck_s.max(1));
    let mut recheck = tokio::time::interval_at(Instant::now() + every, every);
    let send_json = |m: &ServerMessage| match serde_json::to_string(m) {
        Ok(s) => Some(Message::Text(Utf8Bytes::from(s))),
        Err(_) => None,
    };
    loop {
        let out = tokio::select! {
            biased;
            _ = done.cancelled() => return,
            _ = cx.shutdown.cancelled() => {
                let _ = sink.send(close(CLOSE_SHUTDOWN, "the relay is shutting down")).await;
                return;
            }
            Some(e) = errors.recv() => send_json(&ServerMessage::Error(e)),
            Ok(()) = state.changed() => {
                let s = state.borrow_and_update().clone();
                send_json(&ServerMessage::State(s))
            }
            Ok(()) = odom.changed() => {
                let o = *odom.borrow_and_update();
                o.and_then(|o| send_json(&ServerMessage::Odom(o)))
            }
            frame = next_frame(&mut video, &cx.metrics.video_dropped) => match frame {
                Some(f) => f.map(Message::Binary),
                None => return,
            },
            _ = recheck.tick() => {
                match cx.store.login_session(&cx.token_hash, now_ms()).await {
                    Ok(None) => {
                        let _ = sink.send(close(CLOSE_LOGGED_OUT, "logged out or expired")).await;
                        return;
                    }
                    // A store hiccup does not end a drive; the next check decides.
                    Ok(Some(_)) | Err(_) => None,
                }
            }
        };
        if let Some(m) = out {
            if sink.send(m).await.is_err() {
                return;
            }
        }
    }
}

/// A viewer's next video frame: `Some(None)` when it had fallen behind and lost the oldest
/// frames (counted), `None` when the robot's hub is gone.
async fn next_frame(
    video: &mut broadcast::Receiver<Bytes>,
    dropped: &prometheus_client::metrics::counter::Counter,
) -> Option<Option<Bytes>> {
    match video.recv().await {
        Ok(f) => Some(Some(f)),
        Err(RecvError::Lagged(n)) => {
            dropped.inc_by(n);
            Some(None)
        }
        Err(RecvError::Closed) => None,
    }
}

fn close(code: u16, reason: &'static str) -> Message {
    Message::Close(Some(CloseFrame {
        code,
        reason: Utf8Bytes::from_static(reason),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn video_frames_are_dropped_oldest_first() {
        // The queue the hub makes, with the default depth of 2 frames per viewer.
        let depth = RelayConfig::default().video_queue_frames;
        let (tx, mut rx) = crate::hub::video_channel(depth);
        for i in 1..=5u8 {
            tx.send(Bytes::from(vec![i])).unwrap();
        }
        let dropped = prometheus_client::metrics::counter::Counter::default();
        assert_eq!(next_frame(&mut rx, &dropped).await, Some(None));
        assert_eq!(dropped.get(), 3, "frames 1 to 3 were dropped");
        assert_eq!(
            next_frame(&mut rx, &dropped).await,
            Some(Some(Bytes::from(vec![4])))
        );
        assert_eq!(
            next_frame(&mut rx, &dropped).await,
            Some(Some(Bytes::from(vec![5])))
        );
        drop(tx);
        assert_eq!(next_frame(&mut rx, &dropped).await, None);
    }

    #[test]
    fn each_kind_of_bad_message_gets_its_code() {
        let code = |t: &str| parse(t).err().map(|e| e.code);
        assert_eq!(code("not json"), Some(ErrorCode::MalformedMessage));
        assert_eq!(code("[1,2]"), Some(ErrorCode::MalformedMessage));
        assert_eq!(code(r#"{"type":"fly"}"#), Some(ErrorCode::UnknownType));
        assert_eq!(
            code(r#"{"type":"cmd","seq":1,"t":0}"#),
            Some(ErrorCode::InvalidField)
        );
        assert_eq!(
            code(r#"{"type":"lease","action":"steal"}"#),
            Some(ErrorCode::InvalidField)
        );
        assert!(matches!(
            parse(r#"{"type":"cmd","seq":1,"t":5,"linear_x":0.1,"angular_z":0}"#),
            Ok(ClientMessage::Cmd(_))
        ));
    }
}
