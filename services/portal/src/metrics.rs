//! The portal's Prometheus metrics (`carebridge_portal_*`).

use carebridge_service_kit::Metrics;
use prometheus_client::encoding::EncodeLabelSet;
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::Gauge;

/// A login's outcome.
#[derive(Debug, Clone, Hash, PartialEq, Eq, EncodeLabelSet)]
pub struct LoginLabels {
    /// `ok`, `refused` or `throttled`.
    pub outcome: &'static str,
}

#[derive(Debug, Clone)]
pub struct PortalMetrics {
    pub logins: Family<LoginLabels, Counter>,
    pub live_streams: Gauge,
    pub live_events_sent: Counter,
}

impl PortalMetrics {
    pub fn register(metrics: &Metrics) -> Self {
        let m = Self {
            logins: Family::default(),
            live_streams: Gauge::default(),
            live_events_sent: Counter::default(),
        };
        metrics.register(|r| {
            let r = r.sub_registry_with_prefix("portal");
            r.register("logins", "Login attempts by outcome", m.logins.clone());
            r.register(
                "live_streams",
                "Live alert streams (SSE) open now",
                m.live_streams.clone(),
            );
            r.register(
                "live_events_sent",
                "Alert changes sent to live streams",
                m.live_events_sent.clone(),
            );
        });
        m
    }
}
