//! The process's one Prometheus registry, which every role registers its metrics in.

use prometheus_client::registry::Registry;
use std::sync::{Arc, Mutex};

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
