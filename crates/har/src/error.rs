//! The one error type of the recognition core: each variant is something a caller acts on.

use thiserror::Error;

/// What can go wrong in the recognition core.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum HarError {
    /// A frame did not have the number of joints its skeleton model has.
    #[error("wrong joint count for {model}: expected {expected}, got {got}")]
    WrongJointCount {
        model: &'static str,
        expected: usize,
        got: usize,
    },
    /// A joint coordinate was NaN or infinite.
    #[error("joint {index} ({joint}) has a non-finite coordinate")]
    NonFiniteJoint { index: usize, joint: &'static str },
    /// A joint was not tracked (absent) where the operation needs every joint.
    #[error("joint {index} ({joint}) is missing")]
    MissingJoint { index: usize, joint: &'static str },
    /// A skeleton model name that is not one of ours.
    #[error(
        "unknown skeleton model '{0}' (expected nite15, kinect_v1_20, kinect_v2_25 or k4abt_32)"
    )]
    UnknownSkeletonModel(String),
    /// A model or sequence was made for another skeleton model.
    #[error("skeleton model mismatch: expected {expected}, got {got}")]
    SkeletonModelMismatch {
        expected: &'static str,
        got: &'static str,
    },
    /// Training was asked to run on data that cannot train anything.
    #[error("not enough training data: {0}")]
    NotEnoughData(String),
    /// A parameter is outside its valid range.
    #[error("invalid parameter {name}: {reason}")]
    InvalidParameter { name: &'static str, reason: String },
    /// A numerical library failed (clustering or SVM).
    #[error("{stage} failed: {reason}")]
    Numerical { stage: &'static str, reason: String },
}

/// Result alias of the recognition core.
pub type Result<T> = std::result::Result<T, HarError>;
