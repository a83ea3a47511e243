//! What every carebridge role shares: `/healthz`, `/readyz` and `/metrics`, and serving an axum
//! router on a bound listener until a shutdown signal.
//!
//! Roles register their metrics in the one [`Metrics`] registry of the process and their
//! readiness conditions in [`Readiness`]; the binary mounts [`ops_router`] next to the roles'
//! routers.

pub mod throttle;
pub mod tokens;

use axum::extract::State;
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::{Json, Router};
use carebridge_store::Store;
use prometheus_client::registry::Registry;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::net::TcpListener;
use tokio_util::sync::CancellationToken;

pub use tokio_util::sync::CancellationToken as Shutdown;

/// Why serving failed.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    /// The listener failed while serving.
    #[error("serving on {addr}: {source}")]
    Serve {
        addr: String,
        source: std::io::Error,
    },
}

/// The process's Prometheus registry, shared by every role in it.
#[derive(Debug, Clone, Default)]
pub struct Metrics {
    registry: Arc<Mutex<Registry>>,
}

impl Metrics {
    /// Registers metrics under a prefix (`carebridge_<prefix>_...`).
    pub fn register(&self, f: impl FnOnce(&mut Registry)) {
        if let Ok(mut registry) = self.registry.lock() {
            f(registry.sub_registry_with_prefix("carebridge"));
        }
    }

    /// The registry in Prometheus's text exposition format.
    pub fn render(&self) -> String {
        let mut out = String::new();
        if let Ok(registry) = self.registry.lock() {
            // Encoding into a String cannot fail (fmt::Write on String is infallible).
            let _ = prometheus_client::encoding::text::encode(&mut out, &registry);
        }
        out
    }
}

/// A condition a role must meet before it takes traffic, e.g. "models loaded".
#[derive(Debug, Clone)]
pub struct ReadyFlag {
    name: &'static str,
    ready: Arc<AtomicBool>,
}

impl ReadyFlag {
    /// Marks the condition met (or not).
    pub fn set(&self, ready: bool) {
        self.ready.store(ready, Ordering::SeqCst);
    }
}

/// What `/readyz` checks: the store answers, and every registered flag is set.
#[derive(Clone)]
pub struct Readiness {
    store: Arc<dyn Store>,
    flags: Arc<Mutex<Vec<ReadyFlag>>>,
}

impl std::fmt::Debug for Readiness {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Readiness")
            .field("flags", &self.flags)
            .finish_non_exhaustive()
    }
}

impl Readiness {
    /// Readiness on this store, with no flags yet.
    pub fn new(store: Arc<dyn Store>) -> Self {
        Self {
            store,
            flags: Arc::default(),
        }
    }

    /// A new condition, initially unmet.
    pub fn flag(&self, name: &'static str) -> ReadyFlag {
        let flag = ReadyFlag {
            name,
            ready: Arc::new(AtomicBool::new(false)),
        };
        if let Ok(mut flags) = self.flags.lock() {
            flags.push(flag.clone());
        }
        flag
    }

    /// Each check and whether it passes.
    pub async fn check(&self) -> Vec<(&'static str, bool)> {
        let store_ok = matches!(
            tokio::time::timeout(Duration::from_secs(2), self.store.ping()).await,
            Ok(Ok(()))
        );
        let mut checks = vec![("store", store_ok)];
        if let Ok(flags) = self.flags.lock() {
            checks.extend(
                flags
                    .iter()
                    .map(|f| (f.name, f.ready.load(Ordering::SeqCst))),
            );
        }
        checks
    }
}

#[derive(Clone, Debug)]
struct OpsState {
    readiness: Readiness,
    metrics: Metrics,
}

/// `/healthz` (the process is alive), `/readyz` (it can serve: 200 or 503 with each check) and
/// `/metrics` (Prometheus text format).
pub fn ops_router(readiness: Readiness, metrics: Metrics) -> Router {
    Router::new()
        .route(
            "/healthz",
            get(|| async { Json(serde_json::json!({ "status": "ok" })) }),
        )
        .route("/readyz", get(readyz))
        .route("/metrics", get(metrics_text))
        .with_state(OpsState { readiness, metrics })
}

async fn readyz(State(state): State<OpsState>) -> Response {
    let checks = state.readiness.check().await;
    let ready = checks.iter().all(|(_, ok)| *ok);
    let body = serde_json::json!({
        "ready": ready,
        "checks": checks.iter().map(|(n, ok)| (n.to_string(), serde_json::Value::from(if *ok { "ok" } else { "failing" }))).collect::<serde_json::Map<_, _>>(),
    });
    let status = if ready {
        StatusCode::OK
    } else {
        StatusCode::SERVICE_UNAVAILABLE
    };
    (status, Json(body)).into_response()
}

async fn metrics_text(State(state): State<OpsState>) -> Response {
    (
        [(
            header::CONTENT_TYPE,
            "application/openmetrics-text; version=1.0.0; charset=utf-8",
        )],
        state.metrics.render(),
    )
        .into_response()
}

/// Serves a router on a bound listener until `shutdown` fires, then lets in-flight requests
/// finish (long-lived connections watch `shutdown` themselves).
pub async fn serve_http(
    listener: TcpListener,
    router: Router,
    shutdown: CancellationToken,
) -> Result<(), RuntimeError> {
    let addr = listener
        .local_addr()
        .map(|a| a.to_string())
        .unwrap_or_default();
    tracing::info!(%addr, "listening");
    // Small messages (robot frames and their answers) must not wait for Nagle's algorithm.
    let listener = axum::serve::ListenerExt::tap_io(listener, |tcp| {
        if let Err(e) = tcp.set_nodelay(true) {
            tracing::debug!(error = %e, "cannot set TCP_NODELAY");
        }
    });
    axum::serve(
        listener,
        router.into_make_service_with_connect_info::<std::net::SocketAddr>(),
    )
    .with_graceful_shutdown(async move { shutdown.cancelled().await })
    .await
    .map_err(|source| RuntimeError::Serve { addr, source })
}

/// Milliseconds since the Unix epoch, now.
pub fn now_ms() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| i64::try_from(d.as_millis()).unwrap_or(i64::MAX))
        .unwrap_or(0)
}
