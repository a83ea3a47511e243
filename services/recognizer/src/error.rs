//! The one error type of the recognizer.

/// What can go wrong starting or running the recognizer.
#[derive(Debug, thiserror::Error)]
pub enum RecognizerError {
    #[error(transparent)]
    Store(#[from] carebridge_store::StoreError),
    #[error("no active {0} model in the registry: push one with `carebridge admin model push FILE --activate`")]
    NoActiveModel(&'static str),
    #[error("the {kind} model {version} cannot be loaded: {reason}")]
    BadModel {
        kind: String,
        version: String,
        reason: String,
    },
    #[error("cannot start the inference pool: {0}")]
    Pool(#[from] std::io::Error),
}
