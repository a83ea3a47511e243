//! carebridge's store: the only crate with SQL.
//!
//! One [`Store`] trait (in parts: [`Schema`], [`People`], [`Robots`], [`Models`], [`Results`],
//! [`Alerts`], [`Audit`]) and two implementations, [`PgStore`] and [`SqliteStore`], each with its own
//! append-only migrations under `migrations/postgres` and `migrations/sqlite` at the repository root.
//! Both run the same SQL text (written once, in `src/sql/`, and compiled for each driver).
//! Times are milliseconds since the Unix epoch, chosen by the caller.

mod api;
mod decode;
mod error;
mod postgres;
mod records;
mod sqlite;
#[cfg(feature = "testing")]
pub mod testing;

pub use api::{Alerts, Audit, Models, People, Results, Robots, Schema, Store};
pub use error::{Result, StoreError};
pub use postgres::{PgStore, ALERT_CHANNEL};
pub use records::*;
pub use sqlite::SqliteStore;
use std::sync::Arc;

/// Opens the store a URL names: `postgres://...` / `postgresql://...`, or `sqlite://PATH`
/// (created if missing; `sqlite::memory:` for a throwaway one). Connections open lazily, so this
/// fails only on a URL it cannot understand; use [`Schema::ping`] to check the database is there.
pub fn open(url: &str, max_connections: u32) -> Result<Arc<dyn Store>> {
    let scheme = url.split(':').next().unwrap_or_default();
    match scheme {
        "postgres" | "postgresql" => Ok(Arc::new(PgStore::connect_lazy(url, max_connections)?)),
        "sqlite" => Ok(Arc::new(SqliteStore::connect_lazy(url, max_connections)?)),
        _ => Err(StoreError::BadUrl {
            url: redact_url(url),
            reason: "expected postgres://... or sqlite://PATH".to_string(),
        }),
    }
}

/// The URL with its password replaced by `***`, fit for logs and error messages.
pub fn redact_url(url: &str) -> String {
    let Some((scheme, rest)) = url.split_once("://") else {
        return url.to_string();
    };
    let (authority, tail) = match rest.find('/') {
        Some(i) => rest.split_at(i),
        None => (rest, ""),
    };
    match authority.rsplit_once('@') {
        Some((userinfo, host)) => match userinfo.split_once(':') {
            Some((user, _password)) => format!("{scheme}://{user}:***@{host}{tail}"),
            None => url.to_string(),
        },
        None => url.to_string(),
    }
}

fn expected_version(migrator: &sqlx::migrate::Migrator) -> i64 {
    migrator.iter().map(|m| m.version).max().unwrap_or(0)
}

/// Statements slower than this are logged by the driver ...
pub const SLOW_STATEMENT: std::time::Duration = std::time::Duration::from_secs(1);
/// ... at this level: `info`, not sqlx's default `warn`, because a slow statement is not by
/// itself a fault (a busy machine at start), and an operator's `warn` log stays for faults.
pub const SLOW_STATEMENT_LOG_LEVEL: log::LevelFilter = log::LevelFilter::Info;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn passwords_are_redacted_and_nothing_else_changes() {
        assert_eq!(
            redact_url("postgres://cb:s3cret@db:5432/cb"),
            "postgres://cb:***@db:5432/cb"
        );
        assert_eq!(redact_url("postgres://cb@db/cb"), "postgres://cb@db/cb");
        assert_eq!(
            redact_url("sqlite://carebridge.db"),
            "sqlite://carebridge.db"
        );
        assert_eq!(redact_url("postgres://u:p@ss@h/x"), "postgres://u:***@h/x");
    }

    #[test]
    fn unknown_schemes_are_refused_with_the_url() {
        let err = open("mysql://x", 1).err().unwrap();
        assert!(err.to_string().contains("mysql://x"), "{err}");
    }
}
