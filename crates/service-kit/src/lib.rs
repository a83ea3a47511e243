//! The service kit: what every carebridge role shares. `ops` serves `/healthz`, `/readyz`
//! (`readiness`) and `/metrics` (`metrics`, the process's one Prometheus registry); `http`
//! serves a router on a bound listener until a shutdown signal; `tokens` are robot and session
//! tokens and passwords; `sessions` turns a request's session token into its caregiver (the
//! portal and the relay); `throttle` holds the failed-login budget and the token bucket.
//!
//! Roles register their metrics in the one [`Metrics`] registry of the process and their
//! readiness conditions in [`Readiness`]; the binary mounts [`ops_router`] next to the roles'
//! routers.

mod error;
pub mod http;
pub mod metrics;
pub mod ops;
pub mod readiness;
pub mod sessions;
pub mod throttle;
pub mod tokens;

pub use error::ServiceKitError;
pub use http::serve_http;
pub use metrics::Metrics;
pub use ops::ops_router;
pub use readiness::{Readiness, ReadyFlag};
pub use sessions::session_caregiver;
pub use tokio_util::sync::CancellationToken as Shutdown;

/// Milliseconds since the Unix epoch, now.
pub fn now_ms() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| i64::try_from(d.as_millis()).unwrap_or(i64::MAX))
        .unwrap_or(0)
}
