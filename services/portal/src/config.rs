//! The portal's settings and limits, every one named here and documented in README.md.

use serde::{Deserialize, Serialize};

/// How the portal behaves; the binary loads it from `[portal]` in the settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PortalConfig {
    /// How long a login session lasts (seconds).
    pub session_ttl_s: u64,
    /// Failed logins from one source (or for one username) within `login_window_s` before
    /// further attempts are refused with 429 for `login_lockout_s`.
    pub login_max_failures: u32,
    pub login_window_s: u64,
    pub login_lockout_s: u64,
    /// The largest JSON request body (bytes); larger ones get 413.
    pub max_body_bytes: usize,
    /// The largest model file an admin may upload (bytes).
    pub max_model_bytes: usize,
    /// The largest page of a list (`limit`).
    pub max_page: i64,
    /// The longest time range one query may cover (days).
    pub max_range_days: i64,
    /// Live alert streams open at once, over all callers; more get 429.
    pub max_live_streams: usize,
    /// Seconds between SSE keep-alive comments.
    pub live_keepalive_s: u64,
    /// Seconds between live streams' store re-reads when no wake-up came (a safety net for
    /// a notification lost while the store's listener reconnected).
    pub live_poll_s: u64,
    /// A streaming robot counts as online while the recognizer touched it within this many
    /// seconds (it touches every `recognizer.revocation_check_s`, 30 by default).
    pub online_window_s: u64,
    /// Mark the session cookie `Secure` (set it behind TLS).
    pub secure_cookie: bool,
}

impl Default for PortalConfig {
    fn default() -> Self {
        Self {
            session_ttl_s: 12 * 3600,
            login_max_failures: 5,
            login_window_s: 900,
            login_lockout_s: 900,
            max_body_bytes: 64 * 1024,
            max_model_bytes: 64 * 1024 * 1024,
            max_page: 1000,
            max_range_days: 31,
            max_live_streams: 1000,
            live_keepalive_s: 15,
            live_poll_s: 5,
            online_window_s: 75,
            secure_cookie: false,
        }
    }
}
