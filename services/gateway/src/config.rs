//! The gateway's settings and limits.

use serde::{Deserialize, Serialize};

/// How the gateway behaves; the binary loads it from `[gateway]` in the settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GatewayConfig {
    /// This instance's name in the store's tunnel rows (unique per gateway process).
    pub instance: String,
    /// Where forwarded ports listen: an internal address the relay can reach, never public.
    pub forward_bind: std::net::IpAddr,
    /// The host name the relay should dial for them, when it is not `forward_bind` (in
    /// containers: bind `0.0.0.0` on the internal network and advertise the service name).
    pub forward_host: Option<String>,
    /// Seconds of silence from a robot before a keepalive is sent ...
    pub keepalive_interval_s: f64,
    /// ... and unanswered keepalives before its connection is closed (and its tunnels removed).
    pub keepalive_max: usize,
    /// Failed logins from one source within `login_window_s` before it is locked out for
    /// `login_lockout_s`.
    pub login_max_failures: u32,
    pub login_window_s: u64,
    pub login_lockout_s: u64,
    /// Authentication attempts per connection.
    pub max_auth_attempts: usize,
    /// A refused login takes this long (constant time, and slows guessing).
    pub auth_rejection_ms: u64,
    /// Forwards one connection may hold.
    pub max_forwards_per_connection: usize,
    /// TCP connections open at once through one forward; more are refused.
    pub max_connections_per_forward: usize,
}

impl Default for GatewayConfig {
    fn default() -> Self {
        Self {
            instance: "gateway-1".into(),
            forward_bind: std::net::IpAddr::from([127, 0, 0, 1]),
            forward_host: None,
            keepalive_interval_s: 10.0,
            keepalive_max: 3,
            login_max_failures: 10,
            login_window_s: 300,
            login_lockout_s: 300,
            max_auth_attempts: 6,
            auth_rejection_ms: 300,
            max_forwards_per_connection: 8,
            max_connections_per_forward: 64,
        }
    }
}
