//! The `Store` trait, in parts by subject so that each backend's implementation stays readable.
//! `Store` is every part together; hold one as `Arc<dyn Store>`.

use crate::error::Result;
use crate::records::*;
use async_trait::async_trait;
use carebridge_proto::rest::{
    ActivityEpisode, Alert, Caregiver, InteractionEpisode, ModelInfo, Person, PostureEpisode,
    RobotCamera, SpeedLimits,
};
use carebridge_proto::AlertLevel;
use uuid::Uuid;

/// Connection, schema and migrations.
#[async_trait]
pub trait Schema: Send + Sync {
    /// Which database this is.
    fn backend(&self) -> Backend;
    /// One round trip to the database (readiness).
    async fn ping(&self) -> Result<()>;
    /// How far the schema is from this build's migrations.
    async fn schema_status(&self) -> Result<SchemaStatus>;
    /// Applies the missing migrations; returns how many were applied.
    async fn migrate(&self) -> Result<usize>;
    /// Fails with `SchemaBehind` / `SchemaAhead` unless the schema is exactly this build's.
    async fn require_current_schema(&self) -> Result<()> {
        let s = self.schema_status().await?;
        if s.applied < s.expected {
            Err(crate::StoreError::SchemaBehind {
                applied: s.applied,
                expected: s.expected,
            })
        } else if s.applied > s.expected {
            Err(crate::StoreError::SchemaAhead {
                applied: s.applied,
                expected: s.expected,
            })
        } else {
            Ok(())
        }
    }
}

/// Persons, caregivers, their assignments and login sessions.
#[async_trait]
pub trait People: Send + Sync {
    async fn create_person(&self, name: &str, at: i64) -> Result<Person>;
    async fn person(&self, id: i64) -> Result<Option<Person>>;
    async fn persons(&self) -> Result<Vec<Person>>;
    async fn create_caregiver(&self, new: &NewCaregiver, at: i64) -> Result<Caregiver>;
    async fn caregiver_by_username(&self, username: &str) -> Result<Option<CaregiverRecord>>;
    async fn caregivers(&self) -> Result<Vec<Caregiver>>;
    /// Assigns a person to a caregiver (idempotent).
    async fn assign(&self, caregiver_id: i64, person_id: i64) -> Result<()>;
    async fn unassign(&self, caregiver_id: i64, person_id: i64) -> Result<()>;
    /// The persons a caregiver looks after, by id.
    async fn persons_of(&self, caregiver_id: i64) -> Result<Vec<Person>>;
    /// The caregivers of a person.
    async fn caregivers_of(&self, person_id: i64) -> Result<Vec<Caregiver>>;
    async fn create_login_session(
        &self,
        token_hash: &str,
        caregiver_id: i64,
        at: i64,
        expires_at: i64,
    ) -> Result<()>;
    /// The caregiver of a live (unexpired, unrevoked) login session.
    async fn login_session(&self, token_hash: &str, now: i64) -> Result<Option<Caregiver>>;
    async fn revoke_login_session(&self, token_hash: &str, at: i64) -> Result<()>;
}

/// Robots, their SSH keys and their tunnels.
#[async_trait]
pub trait Robots: Send + Sync {
    async fn create_robot(&self, new: &NewRobot, at: i64) -> Result<RobotRecord>;
    async fn robot(&self, id: i64) -> Result<Option<RobotRecord>>;
    async fn robot_by_name(&self, name: &str) -> Result<Option<RobotRecord>>;
    async fn robots(&self) -> Result<Vec<RobotRecord>>;
    /// Replaces the token hash and clears a revocation.
    async fn set_robot_token(&self, robot_id: i64, token_hash: &str) -> Result<()>;
    async fn revoke_robot(&self, robot_id: i64) -> Result<()>;
    async fn set_allowed_ports(&self, robot_id: i64, ports: &[u16]) -> Result<()>;
    /// The speeds the teleoperation relay clamps commands to.
    async fn set_speed_limits(&self, robot_id: i64, limits: &SpeedLimits) -> Result<()>;
    async fn set_robot_person(&self, robot_id: i64, person_id: Option<i64>) -> Result<()>;
    /// What the recognizer last found of the robot's camera (its up direction).
    async fn set_robot_camera(&self, robot_id: i64, camera: &RobotCamera) -> Result<()>;
    async fn touch_robot(&self, robot_id: i64, at: i64) -> Result<()>;
    async fn add_robot_key(
        &self,
        robot_id: i64,
        public_key: &str,
        fingerprint: &str,
        at: i64,
    ) -> Result<RobotKey>;
    async fn robot_keys(&self, robot_id: i64) -> Result<Vec<RobotKey>>;
    async fn delete_robot_key(&self, key_id: i64) -> Result<()>;
    /// Records an open tunnel (replacing a stale one for the same robot and port).
    async fn open_tunnel(
        &self,
        robot_id: i64,
        port: u16,
        endpoint: &str,
        gateway: &str,
        at: i64,
    ) -> Result<Tunnel>;
    async fn close_tunnel(&self, tunnel_id: i64) -> Result<()>;
    /// Removes every tunnel a gateway instance recorded (at its start, after a crash).
    async fn close_tunnels_of_gateway(&self, gateway: &str) -> Result<u64>;
    async fn tunnels(&self, robot_id: i64) -> Result<Vec<Tunnel>>;
    /// Takes or renews the teleoperation lease of `robot_id` for `holder` (one relay process)
    /// until `expires_at`, on behalf of `caregiver`: granted when nobody holds it, `holder`
    /// already does, or the last holder's lease ran out before `now`. Otherwise the current
    /// holder's lease is returned and nothing changes. Atomic: two relays never both get it.
    async fn acquire_teleop_lease(
        &self,
        robot_id: i64,
        holder: &str,
        caregiver: &str,
        now: i64,
        expires_at: i64,
    ) -> Result<LeaseGrant>;
    /// Gives the lease up, if `holder` has it.
    async fn release_teleop_lease(&self, robot_id: i64, holder: &str) -> Result<()>;
    /// The robots that are online: a stream session open and seen at or after `seen_since`
    /// (the recognizer touches its robots while they stream), or a tunnel open.
    async fn online_robot_ids(&self, seen_since: i64) -> Result<Vec<i64>>;
    /// The key with this fingerprint, with its robot (gateway login).
    async fn robot_key_by_fingerprint(&self, fingerprint: &str) -> Result<Option<RobotKey>>;
}

/// The model registry.
#[async_trait]
pub trait Models: Send + Sync {
    /// Stores a model file; `Conflict` if that kind and version exist.
    async fn push_model(&self, new: &NewModel, at: i64) -> Result<ModelInfo>;
    async fn models(&self) -> Result<Vec<ModelInfo>>;
    /// Makes one version the active model of its kind (and no other).
    async fn activate_model(&self, kind: &str, version: &str) -> Result<ModelInfo>;
    async fn active_model(&self, kind: &str) -> Result<Option<ModelRecord>>;
    async fn model(&self, kind: &str, version: &str) -> Result<Option<ModelRecord>>;
}

/// Stream sessions and the episodes they produce.
#[async_trait]
pub trait Results: Send + Sync {
    async fn open_stream_session(
        &self,
        id: Uuid,
        robot_id: i64,
        skeleton: &str,
        at: i64,
    ) -> Result<StreamSession>;
    async fn stream_session(&self, id: Uuid) -> Result<Option<StreamSession>>;
    /// Marks a session ended (or open again, with `None`, when it is resumed).
    async fn end_stream_session(&self, id: Uuid, at: Option<i64>) -> Result<()>;
    /// Fixes each session's clock offset, in one transaction (per session the first value
    /// stored wins; later ones change nothing).
    async fn set_session_clocks(&self, clocks: &[(Uuid, i64)]) -> Result<()>;
    /// Inserts or extends episodes, in one transaction.
    async fn write_activity_episodes(&self, rows: &[ActivityEpisodeWrite]) -> Result<()>;
    async fn write_posture_episodes(&self, rows: &[PostureEpisodeWrite]) -> Result<()>;
    async fn write_interaction_episodes(&self, rows: &[InteractionEpisodeWrite]) -> Result<()>;
    async fn activity_episodes(&self, q: &RangeQuery) -> Result<Vec<ActivityEpisode>>;
    async fn posture_episodes(&self, q: &RangeQuery) -> Result<Vec<PostureEpisode>>;
    async fn interaction_episodes(&self, q: &RangeQuery) -> Result<Vec<InteractionEpisode>>;
}

/// Fall alerts and their lifecycle. Every change appends an [`AlertEvent`] in the same transaction.
#[async_trait]
pub trait Alerts: Send + Sync {
    /// Event ids of alert changes as they are committed (Postgres: by any process on the
    /// database, through LISTEN/NOTIFY; SQLite: in this process). A `0` means "you may have
    /// missed some". Ids are wake-ups: read [`Alerts::alert_events`] after your last id, which
    /// also covers a lagging receiver that lost some.
    fn subscribe_alert_events(&self) -> tokio::sync::broadcast::Receiver<i64>;
    /// Writes a new alert; writing the same id again changes nothing and says so.
    async fn raise_alert(&self, new: &NewAlert) -> Result<Written>;
    /// Raises an open or acknowledged alert's level (warning → emergency); idempotent.
    async fn escalate_alert(&self, id: Uuid, level: AlertLevel, at: i64) -> Result<Written>;
    /// Records on an open or acknowledged alert what the person answered the robot's check
    /// (its note), as an `answered` change; `AlreadyThere` if resolved or already so noted.
    async fn note_alert_answer(&self, id: Uuid, note: &str, at: i64) -> Result<Written>;
    async fn alert(&self, id: Uuid) -> Result<Option<Alert>>;
    async fn alerts(&self, filter: &AlertFilter) -> Result<Vec<Alert>>;
    /// One stream session's alerts that are open or acknowledged, oldest first.
    async fn session_open_alerts(&self, session_id: Uuid) -> Result<Vec<SessionAlert>>;
    /// Open → acknowledged; `InvalidState` if resolved; idempotent if already acknowledged.
    async fn acknowledge_alert(&self, id: Uuid, by: &str, at: i64) -> Result<Alert>;
    /// Open or acknowledged → resolved, with a note; `InvalidState` if already resolved.
    async fn resolve_alert(&self, id: Uuid, by: &str, note: &str, at: i64) -> Result<Alert>;
    /// The id of the latest alert change (0 when there is none): where a new live stream starts.
    async fn last_alert_event_id(&self) -> Result<i64>;
    /// Alert changes with an event id greater than `after`, oldest first.
    async fn alert_events(&self, after: i64, limit: i64) -> Result<Vec<AlertEvent>>;
}

/// The audit log.
#[async_trait]
pub trait Audit: Send + Sync {
    async fn audit(&self, entry: &AuditEntry) -> Result<()>;
    /// The latest entries, newest first.
    async fn audit_log(&self, limit: i64) -> Result<Vec<AuditEntry>>;
}

/// Everything a store does.
pub trait Store: Schema + People + Robots + Models + Results + Alerts + Audit {}

impl<T: Schema + People + Robots + Models + Results + Alerts + Audit> Store for T {}
