//! What goes into and comes out of the store, beyond the proto types it returns as they are.

use carebridge_proto::rest::{Caregiver, Robot, Role};
use carebridge_proto::{AlertLevel, FallCause, PostureLabel, Who};
use uuid::Uuid;

/// Which database a store runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Backend {
    Postgres,
    Sqlite,
}

/// How far the store's schema is from this build's migrations.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SchemaStatus {
    /// The highest migration version applied to the database (0 for none).
    pub applied: i64,
    /// The highest migration version this build carries.
    pub expected: i64,
}

impl SchemaStatus {
    /// True when the database has exactly this build's migrations.
    pub fn is_current(&self) -> bool {
        self.applied == self.expected
    }
}

/// A caregiver to create (the password already hashed by the caller).
#[derive(Debug, Clone)]
pub struct NewCaregiver {
    pub username: String,
    pub display_name: String,
    pub password_hash: String,
    pub role: Role,
}

/// A caregiver with the password hash, for login.
#[derive(Debug, Clone)]
pub struct CaregiverRecord {
    pub caregiver: Caregiver,
    pub password_hash: String,
}

/// A robot to create (the token already hashed by the caller).
#[derive(Debug, Clone)]
pub struct NewRobot {
    pub name: String,
    pub person_id: Option<i64>,
    pub token_hash: String,
    pub allowed_ports: Vec<u16>,
}

/// A robot with its token hash, for authentication. `robot.online` is false here: online status
/// is the caller's knowledge (live streams and tunnels), not the store's.
#[derive(Debug, Clone)]
pub struct RobotRecord {
    pub robot: Robot,
    pub token_hash: String,
}

/// An SSH public key registered for a robot.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RobotKey {
    pub id: i64,
    pub robot_id: i64,
    /// OpenSSH format, `ssh-ed25519 AAAA... comment`.
    pub public_key: String,
    /// `SHA256:...`, unique across robots.
    pub fingerprint: String,
    pub created_at: i64,
}

/// A model file to store in the registry.
#[derive(Debug, Clone)]
pub struct NewModel {
    /// `posture`, `activity` or `interaction`.
    pub kind: String,
    pub version: String,
    pub artifact: Vec<u8>,
    pub metrics: serde_json::Value,
}

/// A model with its file.
#[derive(Debug, Clone)]
pub struct ModelRecord {
    pub info: carebridge_proto::rest::ModelInfo,
    pub artifact: Vec<u8>,
}

/// A robot's stream session.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StreamSession {
    pub id: Uuid,
    pub robot_id: i64,
    pub skeleton: String,
    pub started_at: i64,
    pub ended_at: Option<i64>,
    /// Our time (ms) minus the robot's clock (ms), fixed at the first frame.
    pub clock_offset_ms: Option<i64>,
}

/// An activity episode to insert, or to extend if one with the same (session, body, start)
/// exists: the recognizer writes an episode again as it grows, and a resumed session rewrites
/// the same rows instead of duplicating them.
#[derive(Debug, Clone, PartialEq)]
pub struct ActivityEpisodeWrite {
    pub session_id: Uuid,
    pub person_id: i64,
    pub body: u32,
    pub label: String,
    pub confidence: f64,
    pub start_at: i64,
    pub end_at: i64,
    pub model: String,
    /// Which streams the answers came from: `skeleton`, `inertial` or `skeleton+inertial`.
    pub modalities: String,
    /// The room the robot last reported for the episode's latest window (1 to 64 characters),
    /// if it reported one.
    pub room: Option<String>,
    /// Whether that room weighed any of the episode's answers (the model's room prior knew it).
    pub weighed_by_room: bool,
    /// Whose episode it is.
    pub who: Who,
}

/// A posture episode to insert or extend (same rule as [`ActivityEpisodeWrite`]).
#[derive(Debug, Clone, PartialEq)]
pub struct PostureEpisodeWrite {
    pub session_id: Uuid,
    pub person_id: i64,
    pub body: u32,
    pub posture: PostureLabel,
    pub start_at: i64,
    pub end_at: i64,
    pub model: String,
    /// Whose episode it is.
    pub who: Who,
}

/// An interaction episode to insert or extend (same rule as [`ActivityEpisodeWrite`]).
#[derive(Debug, Clone, PartialEq)]
pub struct InteractionEpisodeWrite {
    pub session_id: Uuid,
    pub person_id: i64,
    pub bodies: [u32; 2],
    pub label: String,
    pub confidence: f64,
    pub start_at: i64,
    pub end_at: i64,
    pub model: String,
}

/// The answer to a relay asking for a robot's teleoperation lease.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LeaseGrant {
    /// It is this holder's until the expiry asked for.
    Granted,
    /// Another relay holds it, for this caregiver, until then.
    HeldElsewhere { caregiver: String, expires_at: i64 },
}

/// A stream session's alert that is not resolved: what a recognizer resuming the session on
/// another replica takes over (its detector state did not come with it).
#[derive(Debug, Clone, PartialEq)]
pub struct SessionAlert {
    pub id: Uuid,
    pub body: u32,
    pub level: carebridge_proto::AlertLevel,
    pub raised_at: i64,
    pub cause: Option<FallCause>,
}

/// A new fall alert. `id` is chosen by the writer, so a retried write never duplicates it.
#[derive(Debug, Clone, PartialEq)]
pub struct NewAlert {
    pub id: Uuid,
    pub person_id: i64,
    pub robot_id: i64,
    pub session_id: Option<Uuid>,
    pub body: u32,
    pub level: AlertLevel,
    pub raised_at: i64,
    pub model: String,
    /// Why the warning was raised (`None`: not known, as for alerts from before it was stored).
    pub cause: Option<FallCause>,
}

/// Whether an idempotent write created the row or found it there already.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Written {
    Created,
    AlreadyThere,
}

/// One change to an alert, in the order they happened; `id` is the live stream's event id.
#[derive(Debug, Clone, PartialEq)]
pub struct AlertEvent {
    pub id: i64,
    /// `raised`, `escalated`, `answered`, `acknowledged` or `resolved`.
    pub kind: String,
    pub at: i64,
    pub alert: carebridge_proto::rest::Alert,
}

/// Which alerts to list.
#[derive(Debug, Clone, Default)]
pub struct AlertFilter {
    /// Only these persons' alerts (`None`: everyone's).
    pub person_ids: Option<Vec<i64>>,
    pub state: Option<carebridge_proto::AlertState>,
    /// Only alerts raised at or after this time ...
    pub since: Option<i64>,
    /// ... and before this one.
    pub until: Option<i64>,
    /// The page cursor: only alerts after this one in the list's order (newest first), given
    /// as the last alert's `(raised_at, id)`.
    pub after: Option<(i64, Uuid)>,
    pub limit: i64,
}

/// A time range of one person's results, paginated by id.
#[derive(Debug, Clone, Copy)]
pub struct RangeQuery {
    pub person_id: i64,
    /// Episodes that end at or after `from` ...
    pub from: i64,
    /// ... and start before `to`.
    pub to: i64,
    /// Only ids greater than this (the page cursor).
    pub after_id: i64,
    pub limit: i64,
}

/// An open reverse tunnel.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Tunnel {
    pub id: i64,
    pub robot_id: i64,
    /// The port the robot asked to forward (a service name, e.g. 9090 for rosbridge).
    pub port: u16,
    /// Where the gateway listens for it, `host:port`.
    pub endpoint: String,
    /// Which gateway instance holds it.
    pub gateway: String,
    pub opened_at: i64,
}

/// Who did an audited thing; stored as `caregiver:NAME`, `robot:NAME`, `admin-cli` or
/// `anonymous`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum AuditActor {
    /// A caregiver (or admin) logged in to the portal or the relay, by username.
    Caregiver(String),
    /// A robot, by name (its stream, its SSH login, its answer to a fall check).
    Robot(String),
    /// An operator's `carebridge admin` command on the store.
    AdminCli,
    /// Someone not yet known (a refused login, an SSH connection before its login).
    Anonymous,
    /// A stored actor of no form above (kept as it was written).
    Other(String),
}

impl AuditActor {
    /// The stored form back as an actor.
    pub fn parse(stored: &str) -> Self {
        match stored.split_once(':') {
            Some(("caregiver", name)) => Self::Caregiver(name.to_string()),
            Some(("robot", name)) => Self::Robot(name.to_string()),
            _ if stored == "admin-cli" => Self::AdminCli,
            _ if stored == "anonymous" => Self::Anonymous,
            _ => Self::Other(stored.to_string()),
        }
    }
}

impl std::fmt::Display for AuditActor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Caregiver(name) => write!(f, "caregiver:{name}"),
            Self::Robot(name) => write!(f, "robot:{name}"),
            Self::AdminCli => f.write_str("admin-cli"),
            Self::Anonymous => f.write_str("anonymous"),
            Self::Other(s) => f.write_str(s),
        }
    }
}

/// One audit log entry.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AuditEntry {
    pub at: i64,
    /// Who.
    pub actor: AuditActor,
    /// What, e.g. `login`, `login_refused`, `alert_acknowledged`, `tunnel_opened`.
    pub action: String,
    /// On what, e.g. `alert:UUID`, `robot:NAME`.
    pub target: String,
    pub detail: String,
    /// Where from (a peer address), when known.
    pub source: Option<String>,
}

impl AuditEntry {
    /// An entry at `at` (ms since the epoch), with no source.
    pub fn new(
        at: i64,
        actor: AuditActor,
        action: &str,
        target: impl Into<String>,
        detail: impl Into<String>,
    ) -> Self {
        Self {
            at,
            actor,
            action: action.to_string(),
            target: target.into(),
            detail: detail.into(),
            source: None,
        }
    }

    /// The same entry, from this peer address.
    pub fn from_source(mut self, source: Option<String>) -> Self {
        self.source = source;
        self
    }
}
