//! The Postgres store: connection pool, migrations under `migrations/postgres`, and alert
//! notifications over LISTEN/NOTIFY so that every portal replica hears every alert.

use crate::api::*;
use crate::decode::*;
use crate::error::{from_sqlx, Result, StoreError};
use crate::records::*;
use async_trait::async_trait;
use carebridge_proto::rest::{
    ActivityEpisode, Alert, Caregiver, InteractionEpisode, ModelInfo, Person, PostureEpisode,
    RobotCamera, SpeedLimits,
};
use carebridge_proto::{AlertLevel, AlertState, FallCause};
use sqlx::postgres::{PgListener, PgPoolOptions};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::sync::broadcast;
use uuid::Uuid;

type Db = sqlx::Postgres;
/// The store the shared SQL in `sql/*.rs` is compiled into.
type ThisStore = PgStore;

/// The channel alert events are announced on; the payload is the event id.
pub const ALERT_CHANNEL: &str = "carebridge_alert_events";

static MIGRATOR: sqlx::migrate::Migrator = sqlx::migrate!("../../migrations/postgres");

/// A store on a Postgres server.
#[derive(Debug, Clone)]
pub struct PgStore {
    pool: sqlx::PgPool,
    events: broadcast::Sender<i64>,
    listener: Arc<Mutex<Option<tokio::task::JoinHandle<()>>>>,
}

impl PgStore {
    /// Connects (lazily: the first query opens the first connection) with at most
    /// `max_connections` connections.
    pub fn connect_lazy(url: &str, max_connections: u32) -> Result<Self> {
        let options = <sqlx::postgres::PgConnectOptions as std::str::FromStr>::from_str(url)
            .map_err(|e| StoreError::BadUrl {
                url: crate::redact_url(url),
                reason: e.to_string(),
            })?;
        let options = sqlx::ConnectOptions::log_slow_statements(
            options,
            crate::SLOW_STATEMENT_LOG_LEVEL,
            crate::SLOW_STATEMENT,
        );
        let pool = PgPoolOptions::new()
            .max_connections(max_connections)
            .acquire_timeout(Duration::from_secs(5))
            .connect_lazy_with(options);
        let (events, _) = broadcast::channel(1024);
        Ok(Self {
            pool,
            events,
            listener: Arc::new(Mutex::new(None)),
        })
    }

    async fn notify_alert_event(&self, tx: &mut sqlx::PgConnection, event: i64) -> Result<()> {
        sqlx::query("SELECT pg_notify($1, $2)")
            .bind(ALERT_CHANNEL)
            .bind(event.to_string())
            .execute(&mut *tx)
            .await
            .map_err(|e| from_sqlx("alert notification", e))?;
        Ok(())
    }

    /// Postgres delivers the NOTIFY to our own listener too, after commit.
    fn after_alert_commit(&self, _event: i64) {}

    /// Listens on [`ALERT_CHANNEL`] and forwards event ids to subscribers, reconnecting as needed.
    fn start_listener(&self) {
        let Ok(mut slot) = self.listener.lock() else {
            return;
        };
        if slot.as_ref().is_some_and(|h| !h.is_finished()) {
            return;
        }
        let pool = self.pool.clone();
        let events = self.events.clone();
        *slot = Some(tokio::spawn(async move {
            loop {
                match PgListener::connect_with(&pool).await {
                    Ok(mut listener) => {
                        if let Err(e) = listener.listen(ALERT_CHANNEL).await {
                            tracing::warn!(error = %e, "alert listener: LISTEN failed");
                        } else {
                            // A wake-up after (re)connecting: subscribers catch up from the table.
                            let _ = events.send(0);
                            while let Ok(n) = listener.recv().await {
                                let id = n.payload().parse().unwrap_or(0);
                                let _ = events.send(id);
                            }
                        }
                    }
                    Err(e) => tracing::warn!(error = %e, "alert listener: cannot connect"),
                }
                if events.receiver_count() == 0 {
                    return;
                }
                tokio::time::sleep(Duration::from_secs(1)).await;
            }
        }));
    }
}

#[async_trait]
impl Schema for PgStore {
    fn backend(&self) -> crate::Backend {
        crate::Backend::Postgres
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
        let (exists,): (bool,) =
            sqlx::query_as("SELECT to_regclass('_sqlx_migrations') IS NOT NULL")
                .fetch_one(&self.pool)
                .await
                .map_err(|e| from_sqlx("schema", e))?;
        let applied = if exists {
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

impl PgStore {
    /// Event ids of alert changes as they are committed, by any process on this database.
    /// A `0` means "you may have missed some: read the table". Receivers that lag lose the oldest
    /// ids and should read the table after their last id.
    fn subscribe_alert_events_impl(&self) -> broadcast::Receiver<i64> {
        let rx = self.events.subscribe();
        self.start_listener();
        rx
    }
}

include!("sql/people.rs");
include!("sql/robots.rs");
include!("sql/models.rs");
include!("sql/results.rs");
include!("sql/alerts.rs");
include!("sql/audit.rs");
