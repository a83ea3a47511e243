//! What every connection's handler shares: the store, the settings, the login throttle, the
//! counters and the shutdown signal.

use crate::config::GatewayConfig;
use carebridge_service_kit::throttle::LoginThrottle;
use carebridge_service_kit::Shutdown;
use carebridge_store::Store;
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::gauge::Gauge;
use std::sync::{Arc, Mutex};

/// The gateway's counters (`carebridge_gateway_*`).
#[derive(Debug, Clone, Default)]
pub(crate) struct GatewayMetrics {
    pub logins: Counter,
    pub refusals: Counter,
    pub tunnels_open: Gauge,
    pub forwarded_connections: Counter,
}

/// What every connection's handler shares.
pub(crate) struct Shared {
    pub store: Arc<dyn Store>,
    pub config: GatewayConfig,
    pub throttle: Mutex<LoginThrottle>,
    pub metrics: GatewayMetrics,
    pub shutdown: Shutdown,
}
