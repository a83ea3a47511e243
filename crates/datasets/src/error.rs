//! The one error type of the dataset crate.

use thiserror::Error;

/// What can go wrong reading datasets, evaluating or writing reports.
#[derive(Debug, Error)]
pub enum DatasetError {
    /// A file or folder could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The path.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// A file's content is not in the expected format.
    #[error("{path}, line {line}: {reason}")]
    Format {
        /// The file.
        path: String,
        /// 1-based line (0 when not line-specific).
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// A dataset name or protocol that we do not know.
    #[error("{0}")]
    Unknown(String),
    /// A protocol that does not fit the dataset.
    #[error("protocol: {0}")]
    Protocol(String),
    /// A recording's annotation in the index (its `fall_t` mark) is not what the column holds.
    #[error("recording {recording}: {reason}")]
    Annotation {
        /// The recording.
        recording: String,
        /// What is wrong.
        reason: String,
    },
    /// The recognition core refused.
    #[error(transparent)]
    Har(#[from] carebridge_har::HarError),
    /// A model file is unreadable, of another version, or for another skeleton model.
    #[error("model file {path}: {reason}")]
    Model {
        /// The file.
        path: String,
        /// What is wrong.
        reason: String,
    },
}

/// Result alias of the dataset crate.
pub type Result<T> = std::result::Result<T, DatasetError>;

pub(crate) fn io_err(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> DatasetError + '_ {
    move |source| DatasetError::Io {
        path: path.display().to_string(),
        source,
    }
}

pub(crate) fn format_err(
    path: &std::path::Path,
    line: usize,
    reason: impl Into<String>,
) -> DatasetError {
    DatasetError::Format {
        path: path.display().to_string(),
        line,
        reason: reason.into(),
    }
}
