//! The SQLite store: one file, WAL journal, migrations under `migrations/sqlite`; alert
//! notifications stay in the process (an embedded store has one process).

use crate::api::*;
use crate::decode::*;
use crate::error::{from_sqlx, Result, StoreError};
use crate::records::*;
use crate::{SLOW_STATEMENT, SLOW_STATEMENT_LOG_LEVEL};
use async_trait::async_trait;
use carebridge_proto::rest::{
    ActivityEpisode, Alert, Caregiver, InteractionEpisode, ModelInfo, Person, PostureEpisode,
    RobotCamera, SpeedLimits,
};
use carebridge_proto::{AlertLevel, AlertState, FallCause};
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};
use sqlx::ConnectOptions;
use std::str::FromStr;
use std::time::Duration;
use tokio::sync::broadcast;
use uuid::Uuid;

type Db = sqlx::Sqlite;
/// The store the shared SQL in `sql/*.rs` is compiled into.
type ThisStore = SqliteStore;

static MIGRATOR: sqlx::migrate::Migrator = sqlx::migrate!("../../migrations/sqlite");

/// A store in a SQLite file.
#[derive(Debug, Clone)]
pub struct SqliteStore {
    pool: sqlx::SqlitePool,
    events: broadcast::Sender<i64>,
}

impl SqliteStore {
    /// Opens (creating if needed) the file a `sqlite://PATH` URL names.
    pub fn connect_lazy(url: &str, max_connections: u32) -> Result<Self> {
        let options = SqliteConnectOptions::from_str(url)
            .map_err(|e| StoreError::BadUrl {
                url: url.to_string(),
                reason: e.to_string(),
            })?
            .create_if_missing(true)
            .journal_mode(SqliteJournalMode::Wal)
            .synchronous(SqliteSynchronous::Normal)
            .foreign_keys(true)
            .busy_timeout(Duration::from_secs(5))
            .log_slow_statements(SLOW_STATEMENT_LOG_LEVEL, SLOW_STATEMENT);
        let pool = SqlitePoolOptions::new()
            .max_connections(max_connections)
            .acquire_timeout(Duration::from_secs(5))
            .connect_lazy_with(options);
        let (events, _) = broadcast::channel(1024);
        Ok(Self { pool, events })
    }

    async fn notify_alert_event(
        &self,
        _tx: &mut sqlx::SqliteConnection,
        _event: i64,
    ) -> Result<()> {
        Ok(())
    }

    fn after_alert_commit(&self, event: i64) {
        let _ = self.events.send(event);
    }

    /// Event ids of alert changes as they are committed in this process (see
    /// [`crate::PgStore::subscribe_alert_events`] for the contract).
    fn subscribe_alert_events_impl(&self) -> broadcast::Receiver<i64> {
        self.events.subscribe()
    }
}

#[async_trait]
impl Schema for SqliteStore {
    fn backend(&self) -> crate::Backend {
        crate::Backend::Sqlite
    }

    async fn ping(&self) -> Result<()> {
        sqlx::query("SELECT 1")
            .execute(&self.pool)
            .await
            .map_err(|e| from_sqlx("ping", e))?;
        Ok(())
    }

    async fn schema_status(&self) -> Result<SchemaStatus> {
        let expected = crate::expected_version(&MIGRATOR);
        let exists: Option<(String,)> = sqlx::query_as(
            "SELECT name FROM sqlite_master WHERE type = 'table' AND name = '_sqlx_migrations'",
        )
        .fetch_optional(&self.pool)
        .await
        .map_err(|e| from_sqlx("schema", e))?;
        let applied = if exists.is_some() {
            let (v,): (Option<i64>,) =
                sqlx::query_as("SELECT MAX(version) FROM _sqlx_migrations WHERE success")
                    .fetch_one(&self.pool)
                    .await
                    .map_err(|e| from_sqlx("schema", e))?;
            v.unwrap_or(0)
        } else {
            0
        };
        Ok(SchemaStatus { applied, expected })
    }

    async fn migrate(&self) -> Result<usize> {
        let before = self.schema_status().await?.applied;
        MIGRATOR.run(&self.pool).await?;
        Ok(MIGRATOR.iter().filter(|m| m.version > before).count())
    }
}

include!("sql/people.rs");
include!("sql/robots.rs");
include!("sql/models.rs");
include!("sql/results.rs");
include!("sql/alerts.rs");
include!("sql/audit.rs");
