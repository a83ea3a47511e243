//! Decoding query results: the row types both backends return (sqlx `FromRow`), and their
//! conversion to the proto and record types.

use crate::error::{Result, StoreError};
use crate::records::*;
use carebridge_proto::rest::{
    ActivityEpisode, Alert, Caregiver, InteractionEpisode, ModelInfo, Person, PostureEpisode,
    Robot, RobotCamera, Role, SpeedLimits,
};
use carebridge_proto::{AlertLevel, AlertState, FallCause, PostureLabel, Who};
use uuid::Uuid;

#[derive(Debug, sqlx::FromRow)]
pub(crate) struct PersonRow {
    pub id: i64,
    pub name: String,
    pub created_at: i64,
}

impl From<PersonRow> for Person {
    fn from(r: PersonRow) -> Self {
        Person {
            id: r.id,
            name: r.name,
            created_at: r.created_at,
        }
    }
}

#[derive(Debug, sqlx::FromRow)]
pub(crate) struct CaregiverRow {
    pub id: i64,
    pub username: String,
    pub display_name: String,
    pub password_hash: String,
    pub role: String,
}

impl CaregiverRow {
    pub fn into_record(self) -> Result<CaregiverRecord> {
        let role = match self.role.as_str() {
            "caregiver" => Role::Caregiver,
            "admin" => Role::Admin,
            other => return Err(StoreError::Corrupt(format!("caregiver role {other:?}"))),
        };
        Ok(CaregiverRecord {
            caregiver: Caregiver {
                id: self.id,
                username: self.username,
                display_name: self.display_name,
                role,
            },
            password_hash: self.password_hash,
        })
    }
}

pub(crate) fn role_name(role: Role) -> &'static str {
    match role {
        Role::Caregiver => "caregiver",
        Role::Admin => "admin",
    }
}

#[derive(Debug, sqlx::FromRow)]
pub(crate) struct RobotRow {
    pub id: i64,
    pub name: String,
    pub person_id: Option<i64>,
    pub token_hash: String,
    pub revoked: bool,
    pub allowed_ports: String,
    pub last_seen_at: Option<i64>,
    pub max_linear_mps: f64,
    pub max_angular_rps: f64,
    pub camera: Option<String>,
}

impl RobotRow {
    pub fn into_record(self) -> Result<RobotRecord> {
        let allowed_ports: Vec<u16> = serde_json::from_str(&self.allowed_ports)
            .map_err(|e| StoreError::Corrupt(format!("robot {} allowed_ports: {e}", self.name)))?;
        let camera: Option<RobotCamera> = self
            .camera
            .as_deref()
            .map(serde_json::from_str)
            .transpose()
            .map_err(|e| StoreError::Corrupt(format!("robot {} camera: {e}", self.name)))?;
        Ok(RobotRecord {
            robot: Robot {
                id: self.id,
                name: self.name,
                person_id: self.person_id,
                allowed_ports,
                revoked: self.revoked,
                online: false,
                last_seen_at: self.last_seen_at,
                speed_limits: SpeedLimits {
                    linear_mps: self.max_linear_mps,
                    angular_rps: self.max_angular_rps,
                },
                camera,
            },
            token_hash: self.token_hash,
        })
    }
}

pub(crate) fn ports_json(ports: &[u16]) -> String {
    let mut sorted = ports.to_vec();
    sorted.sort_unstable();
    sorted.dedup();
    serde_json::Value::from(sorted).to_string()
}

#[derive(Debug, sqlx::FromRow)]
pub(crate) struct RobotKeyRow {
    pub id: i64,
    pub robot_id: i64,
    pub public_key: String,
    pub fingerprint: String,
    pub created_at: i64,
}

impl From<RobotKeyRow> for RobotKey {
    fn from(r: RobotKeyRow) -> Self {
        RobotKey {
            id: r.id,
            robot_id: r.robot_id,
            public_key: r.public_key,
            fingerprint: r.fingerprint,
            created_at: r.created_at,
        }
    }
}

#[derive(Debug, sqlx::FromRow)]
pub(crate) struct TunnelRow {
    pub id: i64,
    pub robot_id: i64,
    pub port: i64,
    pub endpoint: String,
    pub gateway: String,
    pub opened_at: i64,
}

impl TunnelRow {
    pub fn into_tunnel(self) -> Result<Tunnel> {
        let port = u16::try_from(self.port)
            .map_err(|_| StoreError::Corrupt(format!("tunnel port {}", self.port)))?;
        Ok(Tunnel {
            id: self.id,
            robot_id: self.robot_id,
            port,
            endpoint: self.endpoint,
            gateway: self.gateway,
            opened_at: self.opened_at,
        })
    }
}

#[derive(Debug, sqlx::FromRow)]
pub(crate) struct ModelRow {
    pub kind: String,
    pub version: String,
    pub active: bool,
    pub size_bytes: i64,
    pub metrics: String,
    pub created_at: i64,
}

impl ModelRow {
    pub fn into_info(self) -> Result<ModelInfo> {
        let metrics = serde_json::from_str(&self.metrics)
            .map_err(|e| StoreError::Corrupt(format!("model {} metrics: {e}", self.version)))?;
        Ok(ModelInfo {
            kind: self.kind,
            version: self.version,
            active: self.active,
            size_bytes: self.size_bytes,
            metrics,
            created_at: self.created_at,
        })
    }
}

#[derive(Debug, sqlx::FromRow)]
pub(crate) struct ModelWithArtifactRow {
    #[sqlx(flatten)]
    pub info: ModelRow,
    pub artifact: Vec<u8>,
}

impl ModelWithArtifactRow {
    pub fn into_record(self) -> Result<ModelRecord> {
        Ok(ModelRecord {
            info: self.info.into_info()?,
            artifact: self.artifact,
        })
    }
}

pub(crate) fn parse_uuid(what: &str, s: &str) -> Result<Uuid> {
    Uuid::parse_str(s).map_err(|e| StoreError::Corrupt(format!("{what} id {s:?}: {e}")))
}

#[derive(Debug, sqlx::FromRow)]
pub(crate) struct SessionRow {
    pub id: String,
    pub robot_id: i64,
    pub skeleton: String,
    pub started_at: i64,
    pub ended_at: Option<i64>,
    pub clock_offset_ms: Option<i64>,
}

impl SessionRow {
    pub fn into_session(self) -> Result<StreamSession> {
        Ok(StreamSession {
            id: parse_uuid("session", &self.id)?,
            robot_id: self.robot_id,
            skeleton: self.skeleton,
            started_at: self.started_at,
            ended_at: self.ended_at,
            clock_offset_ms: self.clock_offset_ms,
        })
    }
}

#[derive(Debug, sqlx::FromRow)]
pub(crate) struct ActivityRow {
    pub id: i64,
    pub person_id: i64,
    pub label: String,
    pub confidence: f64,
    pub start_at: i64,
    pub end_at: i64,
    pub model: String,
    /// Which streams the answers came from (interactions: always `skeleton`).
    pub modalities: String,
    /// The episode's room (interactions: none stored).
    pub room: Option<String>,
    pub weighed_by_room: bool,
    /// Whose episode it is (interactions: `resident`, unused).
    pub who: String,
}

/// A stored `who`.
fn who(name: &str) -> Result<Who> {
    Who::parse(name).ok_or_else(|| StoreError::Corrupt(format!("who {name:?}")))
}

impl ActivityRow {
    pub fn into_activity(self) -> Result<ActivityEpisode> {
        Ok(ActivityEpisode {
            who: who(&self.who)?,
            id: self.id,
            person_id: self.person_id,
            label: self.label,
            confidence: self.confidence,
            start_at: self.start_at,
            end_at: self.end_at,
            model: self.model,
            modalities: self.modalities,
            room: self.room,
            weighed_by_room: self.weighed_by_room,
        })
    }
}

impl From<ActivityRow> for InteractionEpisode {
    fn from(r: ActivityRow) -> Self {
        InteractionEpisode {
            id: r.id,
            person_id: r.person_id,
            label: r.label,
            confidence: r.confidence,
            start_at: r.start_at,
            end_at: r.end_at,
            model: r.model,
        }
    }
}

#[derive(Debug, sqlx::FromRow)]
pub(crate) struct PostureRow {
    pub id: i64,
    pub person_id: i64,
    pub posture: String,
    pub start_at: i64,
    pub end_at: i64,
    pub model: String,
    pub who: String,
}

impl PostureRow {
    pub fn into_episode(self) -> Result<PostureEpisode> {
        // `unknown` is never stored as an episode (it is a gap)
        let posture = PostureLabel::parse(&self.posture)
            .filter(|p| *p != PostureLabel::Unknown)
            .ok_or_else(|| StoreError::Corrupt(format!("posture {:?}", self.posture)))?;
        Ok(PostureEpisode {
            id: self.id,
            person_id: self.person_id,
            posture,
            start_at: self.start_at,
            end_at: self.end_at,
            model: self.model,
            who: who(&self.who)?,
        })
    }
}

/// The columns of `alerts`, in the order [`AlertRow`] reads them.
pub(crate) const ALERT_COLUMNS: &str =
    "a.id, a.person_id, a.robot_id, a.level, a.state, a.raised_at, a.updated_at, \
     a.acknowledged_by, a.acknowledged_at, a.resolved_by, a.resolved_at, a.note, a.model, a.cause";

#[derive(Debug, sqlx::FromRow)]
pub(crate) struct AlertRow {
    pub id: String,
    pub person_id: i64,
    pub robot_id: i64,
    pub level: String,
    pub state: String,
    pub raised_at: i64,
    pub updated_at: i64,
    pub acknowledged_by: Option<String>,
    pub acknowledged_at: Option<i64>,
    pub resolved_by: Option<String>,
    pub resolved_at: Option<i64>,
    pub note: Option<String>,
    pub model: String,
    pub cause: Option<String>,
}

/// A stored alert's `cause` (none for alerts stored before it was).
pub(crate) fn fall_cause(stored: Option<String>) -> Result<Option<FallCause>> {
    stored
        .map(|c| {
            FallCause::parse(&c).ok_or_else(|| StoreError::Corrupt(format!("alert cause {c:?}")))
        })
        .transpose()
}

impl AlertRow {
    pub fn into_alert(self) -> Result<Alert> {
        Ok(Alert {
            id: parse_uuid("alert", &self.id)?,
            person_id: self.person_id,
            robot_id: self.robot_id,
            level: AlertLevel::parse(&self.level)
                .ok_or_else(|| StoreError::Corrupt(format!("alert level {:?}", self.level)))?,
            state: AlertState::parse(&self.state)
                .ok_or_else(|| StoreError::Corrupt(format!("alert state {:?}", self.state)))?,
            raised_at: self.raised_at,
            updated_at: self.updated_at,
            acknowledged_by: self.acknowledged_by,
            acknowledged_at: self.acknowledged_at,
            resolved_by: self.resolved_by,
            resolved_at: self.resolved_at,
            note: self.note,
            model: self.model,
            cause: fall_cause(self.cause)?,
        })
    }
}

#[derive(Debug, sqlx::FromRow)]
pub(crate) struct AlertEventRow {
    pub event_id: i64,
    pub event_kind: String,
    pub event_at: i64,
    #[sqlx(flatten)]
    pub alert: AlertRow,
}

impl AlertEventRow {
    pub fn into_event(self) -> Result<AlertEvent> {
        Ok(AlertEvent {
            id: self.event_id,
            kind: self.event_kind,
            at: self.event_at,
            alert: self.alert.into_alert()?,
        })
    }
}

#[derive(Debug, sqlx::FromRow)]
pub(crate) struct AuditRow {
    pub at: i64,
    pub actor: String,
    pub action: String,
    pub target: String,
    pub detail: String,
    pub source: Option<String>,
}

impl From<AuditRow> for AuditEntry {
    fn from(r: AuditRow) -> Self {
        AuditEntry {
            at: r.at,
            actor: crate::AuditActor::parse(&r.actor),
            action: r.action,
            target: r.target,
            detail: r.detail,
            source: r.source,
        }
    }
}
