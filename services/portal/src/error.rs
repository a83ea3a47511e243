//! The portal's one error type: each variant is an HTTP status and a proto error body.

use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use carebridge_proto::{ErrorBody, ErrorCode};
use carebridge_store::StoreError;

/// Why a request failed. Every variant becomes a proto [`ErrorBody`] with a stable code.
#[derive(Debug, thiserror::Error)]
pub enum PortalError {
    /// No credentials, or wrong or expired ones.
    #[error("{0}")]
    Unauthorized(String),
    /// Authenticated, but not an admin.
    #[error("{0}")]
    Forbidden(String),
    /// No such resource, or not one the caller may see.
    #[error("{0}")]
    NotFound(String),
    /// A field failed validation.
    #[error("{field}: {message}")]
    Validation { field: String, message: String },
    /// The body is not JSON at all.
    #[error("{0}")]
    MalformedJson(String),
    /// The body is not `application/json` (or `application/octet-stream` for model files).
    #[error("{0}")]
    UnsupportedMediaType(String),
    /// A duplicate, or a change the current state does not allow.
    #[error("{0}")]
    Conflict(String),
    /// The body is larger than the limit.
    #[error("{0}")]
    PayloadTooLarge(String),
    /// Throttled: retry after this many seconds.
    #[error("{message}")]
    TooManyRequests { message: String, retry_after_s: u64 },
    /// The store is unavailable.
    #[error("{0}")]
    Unavailable(String),
    /// A bug on our side.
    #[error("{0}")]
    Internal(String),
}

/// The portal's results.
pub type ApiResult<T> = Result<T, PortalError>;

impl PortalError {
    /// A validation error naming its field.
    pub fn validation(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Validation {
            field: field.into(),
            message: message.into(),
        }
    }

    /// The HTTP status.
    pub fn status(&self) -> StatusCode {
        match self {
            Self::Unauthorized(_) => StatusCode::UNAUTHORIZED,
            Self::Forbidden(_) => StatusCode::FORBIDDEN,
            Self::NotFound(_) => StatusCode::NOT_FOUND,
            Self::Validation { .. } => StatusCode::UNPROCESSABLE_ENTITY,
            Self::MalformedJson(_) => StatusCode::BAD_REQUEST,
            Self::UnsupportedMediaType(_) => StatusCode::UNSUPPORTED_MEDIA_TYPE,
            Self::Conflict(_) => StatusCode::CONFLICT,
            Self::PayloadTooLarge(_) => StatusCode::PAYLOAD_TOO_LARGE,
            Self::TooManyRequests { .. } => StatusCode::TOO_MANY_REQUESTS,
            Self::Unavailable(_) => StatusCode::SERVICE_UNAVAILABLE,
            Self::Internal(_) => StatusCode::INTERNAL_SERVER_ERROR,
        }
    }

    /// The proto error body.
    pub fn body(&self) -> ErrorBody {
        let code = match self {
            Self::Unauthorized(_) => ErrorCode::Unauthorized,
            Self::Forbidden(_) => ErrorCode::Forbidden,
            Self::NotFound(_) => ErrorCode::NotFound,
            Self::Validation { field, message } => {
                return ErrorBody::validation(field.clone(), message.clone())
            }
            Self::MalformedJson(_) => ErrorCode::MalformedMessage,
            Self::UnsupportedMediaType(_) => ErrorCode::Validation,
            Self::Conflict(_) => ErrorCode::Conflict,
            Self::PayloadTooLarge(_) => ErrorCode::PayloadTooLarge,
            Self::TooManyRequests { .. } => ErrorCode::TooManyRequests,
            Self::Unavailable(_) => ErrorCode::Unavailable,
            Self::Internal(_) => ErrorCode::Internal,
        };
        ErrorBody::new(code, self.to_string())
    }
}

impl From<carebridge_service_kit::ServiceKitError> for PortalError {
    fn from(e: carebridge_service_kit::ServiceKitError) -> Self {
        use carebridge_service_kit::ServiceKitError as E;
        match e {
            E::NotLoggedIn | E::SessionEnded => Self::Unauthorized(e.to_string()),
            E::Store(e) => e.into(),
            E::Serve { .. } => Self::Internal(e.to_string()),
        }
    }
}

impl From<StoreError> for PortalError {
    fn from(e: StoreError) -> Self {
        match e {
            StoreError::NotFound(what) => Self::NotFound(format!("no {what}")),
            StoreError::Conflict(what) => Self::Conflict(format!("{what} already exists")),
            StoreError::InvalidState(why) => Self::Conflict(why),
            e if e.is_transient() => {
                tracing::warn!(error = %e, "store unavailable");
                Self::Unavailable("the store is unavailable; retry shortly".into())
            }
            e => {
                tracing::error!(error = %e, "store error");
                Self::Internal("internal error (logged)".into())
            }
        }
    }
}

impl IntoResponse for PortalError {
    fn into_response(self) -> Response {
        let mut response = (self.status(), Json(self.body())).into_response();
        if let Self::TooManyRequests { retry_after_s, .. } = &self {
            if let Ok(v) = HeaderValue::from_str(&retry_after_s.to_string()) {
                response.headers_mut().insert(header::RETRY_AFTER, v);
            }
        }
        response
    }
}
