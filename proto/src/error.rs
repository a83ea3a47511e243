//! The one error body of every protocol: a stable machine-readable code and a human message.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Stable error codes. A client acts on the code; the message is for people and may change.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema, utoipa::ToSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum ErrorCode {
    // --- robot stream and teleoperation messages
    /// The text is not JSON, or not an object with a `type`.
    MalformedMessage,
    /// The `type` (or rosbridge `op`) is not one this protocol knows.
    UnknownType,
    /// A field is missing, has the wrong type or an impossible value.
    InvalidField,
    /// A `frame`, `imu`, `location` or `fall_check` came before `hello`.
    BeforeHello,
    /// A second `hello` on a session that already has one.
    DuplicateHello,
    /// A joint is NaN or infinite, or a confidence is outside 0..=1.
    InvalidJoint,
    /// A body's joint count does not match the skeleton model declared in `hello`.
    WrongJointCount,
    /// A timestamp is earlier than the previous one of the same stream.
    TimeBackwards,
    /// A sequence number did not increase.
    SeqNotIncreasing,
    /// More bodies in one frame than the limit.
    TooManyBodies,
    /// A message larger than the limit.
    MessageTooLarge,
    /// Messages faster than the rate limit; the excess is shed (see `dropped`).
    RateLimited,
    /// The resume session id belongs to another robot or does not exist.
    UnknownSession,
    /// A `fall_check` for an alert this session is not asking about.
    UnknownAlert,
    /// A binary WebSocket message where text was expected.
    BinaryNotSupported,
    /// An `imu` batch with more samples than `limits.max_imu_batch`.
    BatchTooLarge,
    /// A new wearable beyond `limits.max_wearables` in one session.
    TooManyWearables,
    /// An `imu` batch whose clock is further from the skeleton frames' than
    /// `limits.max_clock_skew_s` (both measured against the time the server received them).
    ClockSkew,
    // --- HTTP
    /// No credentials, or wrong ones (401).
    Unauthorized,
    /// The credentials were right once but have been revoked (401).
    Revoked,
    /// Authenticated, but not allowed (403).
    Forbidden,
    /// No such resource, or not one the caller may see (404).
    NotFound,
    /// The request body or query failed validation; `field` names the field (400 / 422).
    Validation,
    /// The request conflicts with the current state, e.g. a duplicate name (409).
    Conflict,
    /// The request body is larger than the limit (413).
    PayloadTooLarge,
    /// Too many requests or connections (429).
    TooManyRequests,
    /// The teleoperation lease is held by someone else.
    LeaseHeld,
    /// The robot is not reachable (no tunnel).
    RobotOffline,
    /// The store or a dependency is unavailable; retry later (503).
    Unavailable,
    /// A bug on our side (500).
    Internal,
}

impl ErrorCode {
    /// The code as it appears on the wire.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::MalformedMessage => "malformed_message",
            Self::UnknownType => "unknown_type",
            Self::InvalidField => "invalid_field",
            Self::BeforeHello => "before_hello",
            Self::DuplicateHello => "duplicate_hello",
            Self::InvalidJoint => "invalid_joint",
            Self::WrongJointCount => "wrong_joint_count",
            Self::TimeBackwards => "time_backwards",
            Self::SeqNotIncreasing => "seq_not_increasing",
            Self::TooManyBodies => "too_many_bodies",
            Self::MessageTooLarge => "message_too_large",
            Self::RateLimited => "rate_limited",
            Self::UnknownSession => "unknown_session",
            Self::UnknownAlert => "unknown_alert",
            Self::BinaryNotSupported => "binary_not_supported",
            Self::BatchTooLarge => "batch_too_large",
            Self::TooManyWearables => "too_many_wearables",
            Self::ClockSkew => "clock_skew",
            Self::Unauthorized => "unauthorized",
            Self::Revoked => "revoked",
            Self::Forbidden => "forbidden",
            Self::NotFound => "not_found",
            Self::Validation => "validation",
            Self::Conflict => "conflict",
            Self::PayloadTooLarge => "payload_too_large",
            Self::TooManyRequests => "too_many_requests",
            Self::LeaseHeld => "lease_held",
            Self::RobotOffline => "robot_offline",
            Self::Unavailable => "unavailable",
            Self::Internal => "internal",
        }
    }
}

/// The error body of every protocol (REST responses, stream and teleop `error` messages).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema, utoipa::ToSchema)]
pub struct ErrorBody {
    /// The stable code.
    pub code: ErrorCode,
    /// What went wrong, for people.
    pub message: String,
    /// The field that failed validation, when there is one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub field: Option<String>,
}

impl ErrorBody {
    /// An error body with no field.
    pub fn new(code: ErrorCode, message: impl Into<String>) -> Self {
        Self {
            code,
            message: message.into(),
            field: None,
        }
    }

    /// A validation error that names its field.
    pub fn validation(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            code: ErrorCode::Validation,
            message: message.into(),
            field: Some(field.into()),
        }
    }
}
