//! The SSH gateway: robots behind home routers open a reverse tunnel (`ssh -N -R
//! 9090:127.0.0.1:9090 <robot>@gateway`) so that the relay can reach their local services.
//!
//! Public-key logins only, with the keys registered for the robot named as the SSH user; no
//! shell, exec, subsystem, pty, agent or X11 (each refused with a message). A `tcpip-forward`
//! is granted only for a port in the robot's allowed list: the gateway listens on an internal
//! address of its own choosing, records that endpoint in the store, and removes it when the
//! forward is cancelled or the connection ends (keepalives find a dead robot within
//! `keepalive_interval_s × (keepalive_max + 1)`). Failed logins are throttled per source; every
//! login, forward and refusal is in the audit log.

mod config;
mod error;
mod forward;
mod handler;
mod host_key;
mod shared;

pub use config::GatewayConfig;
pub use error::GatewayError;
pub use host_key::{load_or_create_host_key, HostKeyError};

use carebridge_service_kit::throttle::LoginThrottle;
use carebridge_service_kit::{Metrics, Shutdown};
use carebridge_store::Store;
use russh::keys::PrivateKey;
use russh::server::Server as _;
use shared::{GatewayMetrics, Shared};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::net::TcpListener;

/// An SSH gateway on a store.
#[derive(Clone)]
pub struct Gateway {
    shared: Arc<Shared>,
    host_key: PrivateKey,
}

impl std::fmt::Debug for Gateway {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Gateway")
            .field("config", &self.shared.config)
            .finish_non_exhaustive()
    }
}

impl Gateway {
    pub fn new(
        store: Arc<dyn Store>,
        config: GatewayConfig,
        host_key: PrivateKey,
        metrics: &Metrics,
        shutdown: Shutdown,
    ) -> Self {
        let m = GatewayMetrics::default();
        metrics.register(|r| {
            let r = r.sub_registry_with_prefix("gateway");
            r.register("logins", "Robots logged in over SSH", m.logins.clone());
            r.register(
                "refusals",
                "Refused logins and requests",
                m.refusals.clone(),
            );
            r.register(
                "tunnels_open",
                "Reverse tunnels open now",
                m.tunnels_open.clone(),
            );
            r.register(
                "forwarded_connections",
                "TCP connections carried through tunnels",
                m.forwarded_connections.clone(),
            );
        });
        let throttle = LoginThrottle::new(
            config.login_max_failures,
            Duration::from_secs(config.login_window_s),
            Duration::from_secs(config.login_lockout_s),
        );
        Self {
            shared: Arc::new(Shared {
                store,
                throttle: Mutex::new(throttle),
                metrics: m,
                shutdown,
                config,
            }),
            host_key,
        }
    }

    /// Serves SSH on a bound listener until shutdown. Tunnels this instance recorded before
    /// (a crash) are removed first.
    pub async fn serve(self, listener: TcpListener) -> Result<(), GatewayError> {
        let stale = self
            .shared
            .store
            .close_tunnels_of_gateway(&self.shared.config.instance)
            .await?;
        if stale > 0 {
            tracing::info!(stale, "removed tunnels left by this gateway's last run");
        }
        let c = &self.shared.config;
        let config = Arc::new(russh::server::Config {
            methods: russh::MethodSet::from(&[russh::MethodKind::PublicKey][..]),
            auth_rejection_time: Duration::from_millis(c.auth_rejection_ms),
            auth_rejection_time_initial: Some(Duration::from_millis(0)),
            keys: vec![self.host_key.clone()],
            max_auth_attempts: c.max_auth_attempts,
            inactivity_timeout: None,
            keepalive_interval: Some(Duration::from_secs_f64(c.keepalive_interval_s)),
            keepalive_max: c.keepalive_max,
            nodelay: true,
            ..Default::default()
        });
        let shutdown = self.shared.shutdown.clone();
        let mut server = handler::Acceptor {
            shared: self.shared.clone(),
        };
        let running = server.run_on_socket(config, &listener);
        let handle = running.handle();
        tokio::select! {
            r = running => r?,
            _ = shutdown.cancelled() => handle.shutdown("carebridge gateway shutting down".into()),
        }
        Ok(())
    }
}
