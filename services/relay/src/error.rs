//! Why the relay refuses a teleoperation connection, as an HTTP answer with the error body.

use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use axum::Json;
use carebridge_proto::{ErrorBody, ErrorCode};

/// A refusal before the WebSocket upgrade.
#[derive(Debug, thiserror::Error)]
pub enum RelayError {
    /// No session token, or one that is unknown, expired or logged out (401).
    #[error("{0}")]
    Unauthorized(String),
    /// The page that opened the socket is from another site (403).
    #[error("{0}")]
    Forbidden(String),
    /// No such robot, or not one of the caller's persons' (404).
    #[error("{0}")]
    NotFound(String),
    /// The robot already has `max_viewers_per_robot` connections (429).
    #[error("robot {robot} already has {max} viewers")]
    TooManyViewers { robot: String, max: usize },
    /// A bug on our side (500).
    #[error("{0}")]
    Internal(String),
    /// The store failed (503).
    #[error("store: {0}")]
    Store(#[from] carebridge_store::StoreError),
}

impl IntoResponse for RelayError {
    fn into_response(self) -> Response {
        let (status, code) = match &self {
            Self::Unauthorized(_) => (StatusCode::UNAUTHORIZED, ErrorCode::Unauthorized),
            Self::Forbidden(_) => (StatusCode::FORBIDDEN, ErrorCode::Forbidden),
            Self::NotFound(_) => (StatusCode::NOT_FOUND, ErrorCode::NotFound),
            Self::TooManyViewers { .. } => {
                (StatusCode::TOO_MANY_REQUESTS, ErrorCode::TooManyRequests)
            }
            Self::Internal(_) => (StatusCode::INTERNAL_SERVER_ERROR, ErrorCode::Internal),
            Self::Store(e) => {
                tracing::warn!(error = %e, "teleop: store failed");
                (StatusCode::SERVICE_UNAVAILABLE, ErrorCode::Unavailable)
            }
        };
        (status, Json(ErrorBody::new(code, self.to_string()))).into_response()
    }
}
