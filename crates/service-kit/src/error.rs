//! The one error type of the service kit.

/// What went wrong serving or checking a caller.
#[derive(Debug, thiserror::Error)]
pub enum ServiceKitError {
    /// The listener failed while serving.
    #[error("serving on {addr}: {source}")]
    Serve {
        /// The listener's address.
        addr: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The request carries no login session token (401).
    #[error("log in first: POST /v1/login, then send Authorization: Bearer <token>")]
    NotLoggedIn,
    /// The session token is unknown, expired or was logged out (401).
    #[error("the session token is unknown, expired or logged out; log in again")]
    SessionEnded,
    /// The store could not be asked.
    #[error(transparent)]
    Store(#[from] carebridge_store::StoreError),
}
