//! The store's one error type: what a caller can act on.

/// Why a store operation failed.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// The database URL is not one we understand.
    #[error("bad database URL {url:?}: {reason}")]
    BadUrl { url: String, reason: String },
    /// The database cannot be reached (or the connection broke); retrying may help.
    #[error("store unavailable: {0}")]
    Unavailable(#[source] sqlx::Error),
    /// The schema is older than this build expects: run `carebridge migrate`.
    #[error("the store's schema is behind (applied {applied}, this build needs {expected}): run `carebridge migrate`")]
    SchemaBehind { applied: i64, expected: i64 },
    /// The schema is newer than this build knows: upgrade carebridge.
    #[error("the store's schema is ahead of this build (applied {applied}, this build knows {expected}): upgrade carebridge")]
    SchemaAhead { applied: i64, expected: i64 },
    /// Applying migrations failed.
    #[error("migration failed: {0}")]
    Migrate(#[from] sqlx::migrate::MigrateError),
    /// A row with the same unique key exists.
    #[error("{0} already exists")]
    Conflict(String),
    /// No such row.
    #[error("{0} not found")]
    NotFound(String),
    /// The operation is not allowed in the row's current state (e.g. acknowledging a resolved alert).
    #[error("{0}")]
    InvalidState(String),
    /// A stored value could not be decoded (a bug, or a hand-edited database).
    #[error("corrupt stored value: {0}")]
    Corrupt(String),
    /// Any other database error.
    #[error("database error: {0}")]
    Database(#[source] sqlx::Error),
}

impl StoreError {
    /// Whether retrying the same operation later may succeed.
    pub fn is_transient(&self) -> bool {
        matches!(self, Self::Unavailable(_))
    }
}

/// Maps a driver error: connection problems are `Unavailable`, unique violations `Conflict`.
pub(crate) fn from_sqlx(what: &str, e: sqlx::Error) -> StoreError {
    match &e {
        sqlx::Error::Io(_)
        | sqlx::Error::PoolTimedOut
        | sqlx::Error::PoolClosed
        | sqlx::Error::WorkerCrashed
        | sqlx::Error::Tls(_) => StoreError::Unavailable(e),
        sqlx::Error::Database(d) if d.is_unique_violation() => {
            StoreError::Conflict(what.to_string())
        }
        _ => StoreError::Database(e),
    }
}

/// The store's result type.
pub type Result<T, E = StoreError> = std::result::Result<T, E>;
