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
mod viewer;

pub use config::RelayConfig;
pub use error::RelayError;
pub use hub::HUB_QUEUE;
pub use viewer::{parse as parse_client_message, CLOSE_LOGGED_OUT, CLOSE_SHUTDOWN};

use axum::extract::ws::WebSocketUpgrade;
use axum::extract::{Path, State};
use axum::http::HeaderMap;
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use carebridge_service_kit::{Metrics, Shutdown};
use carebridge_store::Store;
use hub::HubHandle;
use metrics::RelayMetrics;
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// The relay's shared state: cheap to clone, one per process.
#[derive(Clone)]
pub struct Relay {
    inner: Arc<Inner>,
}

struct Inner {
    store: Arc<dyn Store>,
    /// This relay process's name in the store's teleoperation leases (unique per process).
    relay_id: String,
    config: RelayConfig,
    metrics: RelayMetrics,
    shutdown: Shutdown,
    hubs: Mutex<HashMap<i64, HubEntry>>,
    next_viewer: AtomicU64,
}

struct HubEntry {
    handle: HubHandle,
    viewers: usize,
}

impl std::fmt::Debug for Relay {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Relay")
            .field("config", &self.inner.config)
            .finish_non_exhaustive()
    }
}

impl Relay {
    pub fn new(
        store: Arc<dyn Store>,
        config: RelayConfig,
        metrics: &Metrics,
        shutdown: Shutdown,
    ) -> Self {
        Self {
            inner: Arc::new(Inner {
                store,
                relay_id: format!(
                    "relay-{}",
                    &carebridge_service_kit::tokens::random_secret()[..16]
                ),
                config,
                metrics: RelayMetrics::register(metrics),
                shutdown,
                hubs: Mutex::default(),
                next_viewer: AtomicU64::new(1),
            }),
        }
    }

    /// `GET /v1/teleop/{robot}` (the robot's name).
    pub fn router(&self) -> Router {
        Router::new()
            .route("/v1/teleop/{robot}", get(teleop))
            .with_state(self.clone())
    }

    /// A viewer slot on the robot's hub (starting the hub if it is the first), or 429.
    fn join(
        &self,
        robot_id: i64,
        robot_name: &str,
        limits: carebridge_proto::rest::SpeedLimits,
    ) -> Result<(HubHandle, ViewerSlot), RelayError> {
        let i = &self.inner;
        let mut hubs = i.hubs.lock().map_err(|_| poisoned())?;
        let entry = hubs.entry(robot_id).or_insert_with(|| HubEntry {
            handle: hub::spawn(
                i.store.clone(),
                i.relay_id.clone(),
                robot_id,
                robot_name.to_string(),
                limits,
                i.config.clone(),
                i.metrics.robot(robot_name),
                i.shutdown.child_token(),
            ),
            viewers: 0,
        });
        if entry.viewers >= i.config.max_viewers_per_robot {
            return Err(RelayError::TooManyViewers {
                robot: robot_name.to_string(),
                max: i.config.max_viewers_per_robot,
            });
        }
        entry.viewers += 1;
        Ok((
            entry.handle.clone(),
            ViewerSlot {
                relay: self.clone(),
                robot_id,
            },
        ))
    }
}

fn poisoned() -> RelayError {
    RelayError::Internal("the relay's hub table is unusable after a panic; restart it".into())
}

/// A place among a robot's viewers; giving it back (drop) ends the hub after the last one,
/// which stops the robot.
pub struct ViewerSlot {
    relay: Relay,
    robot_id: i64,
}

impl std::fmt::Debug for ViewerSlot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ViewerSlot")
            .field("robot_id", &self.robot_id)
            .finish()
    }
}

impl Drop for ViewerSlot {
    fn drop(&mut self) {
        if let Ok(mut hubs) = self.relay.inner.hubs.lock() {
            if let Some(entry) = hubs.get_mut(&self.robot_id) {
                entry.viewers = entry.viewers.saturating_sub(1);
                if entry.viewers == 0 {
                    // Dropping the last sender ends the hub, which stops the robot first.
                    hubs.remove(&self.robot_id);
                }
            }
        }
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
