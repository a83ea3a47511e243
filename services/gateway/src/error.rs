//! The one error type of the gateway.

use crate::host_key::HostKeyError;

/// Why the gateway could not run.
#[derive(Debug, thiserror::Error)]
pub enum GatewayError {
    /// The host key file could not be read or written.
    #[error(transparent)]
    HostKey(#[from] HostKeyError),
    /// The store failed at start (clearing this instance's stale tunnels).
    #[error("store: {0}")]
    Store(#[from] carebridge_store::StoreError),
    /// Serving failed.
    #[error("serving SSH: {0}")]
    Io(#[from] std::io::Error),
}
