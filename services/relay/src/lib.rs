//! The teleoperation relay: `GET /v1/teleop/{robot}` upgrades a caregiver's browser to a
//! WebSocket that drives the robot, through the robot's SSH tunnel, as a rosbridge v2 client.
//!
//! Per robot being watched there is one hub task ([`hub`]) that owns the lease and the velocity
//! the robot is told, and one link ([`link`]) to the robot's rosbridge server. Each browser
//! connection is a reader and a writer task ([`viewer`]). The lease lives in this process: with
//! several relay replicas, route `/v1/teleop/{robot}` by robot (ARCHITECTURE.md).

mod auth;
pub mod config;
mod error;
mod hub;
mod link;
mod metrics;
mod state;
mod viewer;

pub use config::RelayConfig;
pub use error::RelayError;
pub use hub::HUB_QUEUE;
pub use state::{Relay, ViewerSlot};
pub use viewer::{parse as parse_client_message, CLOSE_LOGGED_OUT, CLOSE_SHUTDOWN};

use axum::extract::ws::WebSocketUpgrade;
use axum::extract::{Path, State};
use axum::http::HeaderMap;
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use std::sync::atomic::Ordering;

impl Relay {
    /// `GET /v1/teleop/{robot}` (the robot's name).
    pub fn router(&self) -> Router {
        Router::new()
            .route("/v1/teleop/{robot}", get(teleop))
            .with_state(self.clone())
    }
}

async fn teleop(
    State(relay): State<Relay>,
    Path(robot): Path<String>,
    headers: HeaderMap,
    ws: Result<WebSocketUpgrade, axum::extract::ws::rejection::WebSocketUpgradeRejection>,
) -> Response {
    match accept(&relay, &robot, &headers, ws).await {
        Ok(r) => r,
        Err(e) => e.into_response(),
    }
}

/// The checks, in order: a live session (401), a page of this site (403), a robot of the
/// caller's persons (404), a WebSocket upgrade (400/426), a free viewer slot (429).
async fn accept(
    relay: &Relay,
    robot: &str,
    headers: &HeaderMap,
    ws: Result<WebSocketUpgrade, axum::extract::ws::rejection::WebSocketUpgradeRejection>,
) -> Result<Response, RelayError> {
    let store = relay.inner.store.as_ref();
    let (caregiver, token_hash) = auth::caregiver(store, headers).await?;
    let checked = match auth::same_origin(headers) {
        Ok(()) => auth::visible_robot(store, &caregiver, robot).await,
        Err(e) => Err(e),
    };
    let record = match checked {
        Ok(r) => r,
        Err(e) => {
            let entry = carebridge_store::AuditEntry::new(
                carebridge_service_kit::now_ms(),
                carebridge_store::AuditActor::Caregiver(caregiver.username.clone()),
                "teleop_refused",
                format!("robot:{robot}"),
                e.to_string(),
            );
            if let Err(a) = store.audit(&entry).await {
                tracing::warn!(error = %a, "cannot write the audit log");
            }
            return Err(e);
        }
    };
    let ws = match ws {
        Ok(ws) => ws,
        Err(rejection) => return Ok(rejection.into_response()),
    };
    let limits = record.robot.speed_limits;
    let (hub, slot) = relay.join(record.robot.id, &record.robot.name, limits)?;
    let i = &relay.inner;
    let cx = viewer::ViewerContext {
        id: i.next_viewer.fetch_add(1, Ordering::Relaxed),
        caregiver: caregiver.username,
        token_hash,
        limits,
        hub,
        config: i.config.clone(),
        metrics: i.metrics.robot(&record.robot.name),
        store: i.store.clone(),
        shutdown: i.shutdown.clone(),
        slot,
    };
    Ok(ws
        .max_message_size(i.config.max_client_message_bytes)
        .max_frame_size(i.config.max_client_message_bytes)
        .on_upgrade(move |socket| viewer::run(socket, cx)))
}
