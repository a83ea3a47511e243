//! The portal's shared state: the store, the settings, the login throttle, the metrics and the
//! live-stream count, cheap to clone, one per process.

use crate::admin::actions::ModelInspector;
use crate::config::PortalConfig;
use crate::metrics;
use carebridge_service_kit::{Metrics, Shutdown};
use carebridge_store::Store;
use std::sync::atomic::AtomicUsize;
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// The portal's shared state: cheap to clone, one per process.
#[derive(Clone)]
pub struct Portal {
    pub(crate) inner: Arc<Inner>,
}

pub(crate) struct Inner {
    pub(crate) store: Arc<dyn Store>,
    pub(crate) config: PortalConfig,
    pub(crate) throttle: Mutex<carebridge_service_kit::throttle::LoginThrottle>,
    pub(crate) metrics: metrics::PortalMetrics,
    pub(crate) shutdown: Shutdown,
    pub(crate) live_streams: AtomicUsize,
    pub(crate) inspect_model: Option<ModelInspector>,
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
        let throttle = carebridge_service_kit::throttle::LoginThrottle::new(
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

    pub(crate) fn store(&self) -> &dyn Store {
        self.inner.store.as_ref()
    }

    pub(crate) fn config(&self) -> &PortalConfig {
        &self.inner.config
    }
}
