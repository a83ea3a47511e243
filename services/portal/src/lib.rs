//! The caregiver portal: REST under `/v1` (OpenAPI at `/v1/openapi.json`, Swagger UI at
//! `/docs`), live alerts over Server-Sent Events, the admin API, and the dashboard at `/`.
//!
//! [`Portal::new`] takes a store, a [`PortalConfig`], the process's metrics and a shutdown
//! signal; [`Portal::router`] is the axum router the binary serves (and tests call).

mod admin;
mod admin_robots;
mod alerts;
mod auth;
pub mod config;
mod dashboard;
pub mod error;
mod extract;
mod live;
mod metrics;
mod openapi;
pub mod ops;
mod results;
mod robots;
pub mod summary;

pub use config::PortalConfig;
pub use error::{ApiResult, PortalError};
pub use openapi::document as openapi_document;
pub use ops::ModelInspector;

use axum::extract::DefaultBodyLimit;
use axum::Router;
use carebridge_runtime::{Metrics, Shutdown};
use carebridge_store::Store;
use std::sync::atomic::AtomicUsize;
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// The name of the session cookie the dashboard uses (the API also takes `Authorization:
/// Bearer`).
pub use carebridge_runtime::tokens::SESSION_COOKIE;

/// The portal's shared state: cheap to clone, one per process.
#[derive(Clone)]
pub struct Portal {
    inner: Arc<Inner>,
}

struct Inner {
    store: Arc<dyn Store>,
    config: PortalConfig,
    throttle: Mutex<carebridge_runtime::throttle::LoginThrottle>,
    metrics: metrics::PortalMetrics,
    shutdown: Shutdown,
    live_streams: AtomicUsize,
    inspect_model: Option<ModelInspector>,
}

impl std::fmt::Debug for Portal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Portal")
            .field("config", &self.inner.config)
            .finish_non_exhaustive()
    }
}

impl Portal {
    /// A portal on a store. `inspect_model` checks uploaded model files (the binary passes the
    /// recognition core's parser); without it, model uploads are refused.
    pub fn new(
        store: Arc<dyn Store>,
        config: PortalConfig,
        metrics: &Metrics,
        shutdown: Shutdown,
        inspect_model: Option<ModelInspector>,
    ) -> Self {
        let throttle = carebridge_runtime::throttle::LoginThrottle::new(
            config.login_max_failures,
            Duration::from_secs(config.login_window_s),
            Duration::from_secs(config.login_lockout_s),
        );
        Self {
            inner: Arc::new(Inner {
                store,
                throttle: Mutex::new(throttle),
                metrics: metrics::PortalMetrics::register(metrics),
                shutdown,
                live_streams: AtomicUsize::new(0),
                inspect_model,
                config,
            }),
        }
    }

    /// Every portal route: the API, the OpenAPI document, Swagger UI and the dashboard.
    pub fn router(&self) -> Router {
        let api = Router::new()
            .merge(auth::routes())
            .merge(results::routes())
            .merge(alerts::routes())
            .merge(live::routes())
            .merge(robots::routes())
            .merge(admin::routes(self.inner.config.max_model_bytes))
            .layer(DefaultBodyLimit::max(self.inner.config.max_body_bytes))
            .with_state(self.clone());
        Router::new()
            .merge(api)
            .merge(openapi::routes())
            .merge(dashboard::routes())
            .fallback(|| async {
                PortalError::NotFound("no such endpoint (see /v1/openapi.json)".into())
            })
    }

    pub(crate) fn store(&self) -> &dyn Store {
        self.inner.store.as_ref()
    }

    pub(crate) fn config(&self) -> &PortalConfig {
        &self.inner.config
    }
}
