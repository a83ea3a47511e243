//! The portal's REST bodies (`/v1/...`). Times are milliseconds since the Unix epoch (UTC).

use crate::{AlertLevel, AlertState, FallCause, PostureLabel, Who};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;
use uuid::Uuid;

/// `POST /v1/login`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct LoginRequest {
    pub username: String,
    pub password: String,
}

/// The answer to a login: a bearer token and when it expires.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema, ToSchema)]
pub struct LoginResponse {
    pub token: String,
    pub expires_at: i64,
    pub caregiver: Caregiver,
}

/// A caregiver's role.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    Caregiver,
    Admin,
}

/// A caregiver or admin account (never with its password hash).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema, ToSchema)]
pub struct Caregiver {
    pub id: i64,
    pub username: String,
    pub display_name: String,
    pub role: Role,
}

/// A person who lives with a robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema, ToSchema)]
pub struct Person {
    pub id: i64,
    pub name: String,
    pub created_at: i64,
}

/// A robot, with its truthful online status.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema, ToSchema)]
pub struct Robot {
    pub id: i64,
    /// The SSH user name and the name in URLs.
    pub name: String,
    pub person_id: Option<i64>,
    pub allowed_ports: Vec<u16>,
    pub revoked: bool,
    pub online: bool,
    pub last_seen_at: Option<i64>,
    /// What the teleoperation relay clamps commands to.
    pub speed_limits: SpeedLimits,
    /// Which way is up in the robot's camera frames, as the recognizer last found it from the
    /// people it saw standing straight; `null` until it has decided once. A session resumed
    /// after a restart starts from it (proto/README.md, "Robot stream").
    #[serde(default)]
    pub camera: Option<RobotCamera>,
}

/// What the recognizer found of a robot's camera: how far its frames' up is from their y axis,
/// and whether it turns them level (a camera within the margin passes as sent).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RobotCamera {
    /// Degrees between the frames' up and their y axis (over 90: y pointed down).
    pub tilt_deg: f64,
    /// The up direction found, in the robot's frame (a unit vector).
    pub up: [f64; 3],
    /// Whether the recognizer turns the frames level (the robot should send level frames).
    pub turned: bool,
    /// When it was found (ms since the epoch).
    pub found_at: i64,
}

/// A robot's teleoperation speed limits (`PUT /v1/admin/robots/{id}/speed-limits`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SpeedLimits {
    /// Largest forward or backward speed, m/s (0 to 5).
    pub linear_mps: f64,
    /// Largest turning rate, rad/s (0 to 10).
    pub angular_rps: f64,
}

impl SpeedLimits {
    /// The bounds an admin may set: a home robot never needs more.
    pub const MAX_LINEAR_MPS: f64 = 5.0;
    pub const MAX_ANGULAR_RPS: f64 = 10.0;

    /// Why these limits cannot be stored, if they cannot.
    pub fn problem(&self) -> Option<String> {
        let ok = |v: f64, max: f64| v.is_finite() && (0.0..=max).contains(&v);
        if !ok(self.linear_mps, Self::MAX_LINEAR_MPS) {
            Some(format!(
                "linear_mps must be 0 to {} m/s",
                Self::MAX_LINEAR_MPS
            ))
        } else if !ok(self.angular_rps, Self::MAX_ANGULAR_RPS) {
            Some(format!(
                "angular_rps must be 0 to {} rad/s",
                Self::MAX_ANGULAR_RPS
            ))
        } else {
            None
        }
    }
}

/// The answer to creating a robot or rotating its token: the token, shown this once.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema, ToSchema)]
pub struct RobotToken {
    pub robot: Robot,
    pub token: String,
}

/// A stored activity episode: consecutive windows with the same label, merged.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema, ToSchema)]
pub struct ActivityEpisode {
    pub id: i64,
    pub person_id: i64,
    pub label: String,
    pub confidence: f64,
    pub start_at: i64,
    pub end_at: i64,
    pub model: String,
    /// Which streams the answers came from: `skeleton`, `inertial` (the camera lost the person,
    /// the wearable did not) or `skeleton+inertial`.
    #[serde(default = "skeleton_only")]
    pub modalities: String,
    /// The room the robot last reported (`location`, from its map) for the episode's latest
    /// window; absent when it reported none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub room: Option<String>,
    /// Whether that room weighed any of the episode's answers: the model's room prior (what was
    /// done in which room in training) knew the room.
    #[serde(default)]
    pub weighed_by_room: bool,
    /// Whose episode it is (`resident` for those stored before it was recorded).
    #[serde(default)]
    pub who: Who,
}

fn skeleton_only() -> String {
    "skeleton".into()
}

/// A stored posture episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema, ToSchema)]
pub struct PostureEpisode {
    pub id: i64,
    pub person_id: i64,
    pub posture: PostureLabel,
    pub start_at: i64,
    pub end_at: i64,
    pub model: String,
    /// Whose episode it is (`resident` for those stored before it was recorded).
    #[serde(default)]
    pub who: Who,
}

/// A stored two-person interaction episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema, ToSchema)]
pub struct InteractionEpisode {
    pub id: i64,
    pub person_id: i64,
    pub label: String,
    pub confidence: f64,
    pub start_at: i64,
    pub end_at: i64,
    pub model: String,
}

/// A fall alert with its lifecycle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema, ToSchema)]
pub struct Alert {
    pub id: Uuid,
    pub person_id: i64,
    pub robot_id: i64,
    pub level: AlertLevel,
    pub state: AlertState,
    pub raised_at: i64,
    /// When the level last changed (warning → emergency).
    pub updated_at: i64,
    pub acknowledged_by: Option<String>,
    pub acknowledged_at: Option<i64>,
    pub resolved_by: Option<String>,
    pub resolved_at: Option<i64>,
    pub note: Option<String>,
    pub model: String,
    /// Why the warning was raised; `null` for alerts stored before it was recorded.
    #[serde(default)]
    pub cause: Option<FallCause>,
}

/// `POST /v1/alerts/{id}/resolve`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ResolveRequest {
    pub note: String,
}

/// Minutes per activity, per posture and per interaction over one day, the time spent with
/// someone, and the day's falls.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema, ToSchema)]
pub struct DailySummary {
    pub person_id: i64,
    /// The day, `YYYY-MM-DD`, in the zone the caller asked for (`utc_offset_minutes`, UTC
    /// by default).
    pub day: String,
    /// Minutes per activity label, of the resident's episodes alone (`who` = `resident`).
    pub activity_minutes: Vec<LabelMinutes>,
    /// Minutes per posture, of the resident's episodes alone.
    pub posture_minutes: Vec<LabelMinutes>,
    /// Activity minutes not counted above because several people were in view and none was
    /// identified (`who` = `unknown`): some of them may be the resident's.
    #[serde(default)]
    pub unidentified_minutes: f64,
    /// Activity minutes of someone identified as not the resident (`who` = `visitor`).
    #[serde(default)]
    pub visitor_minutes: f64,
    /// Minutes per two-person interaction label, `no interaction` and `unknown` included.
    pub interaction_minutes: Vec<LabelMinutes>,
    /// Minutes another person was with this one, whatever they did: the union of the day's
    /// interaction episodes (two at once count once).
    pub minutes_with_someone: f64,
    pub falls: u32,
}

/// One label's total minutes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema, ToSchema)]
pub struct LabelMinutes {
    pub label: String,
    pub minutes: f64,
}

/// A model in the registry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema, ToSchema)]
pub struct ModelInfo {
    /// `posture`, `activity` or `interaction`.
    pub kind: String,
    pub version: String,
    pub active: bool,
    pub size_bytes: i64,
    #[schema(value_type = Object)]
    pub metrics: serde_json::Value,
    pub created_at: i64,
}

/// One page of a list, with the cursor of the next page.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema, ToSchema)]
pub struct Page<T> {
    pub items: Vec<T>,
    /// Pass as `cursor` to get the next page; absent on the last page.
    pub next_cursor: Option<String>,
}

/// One change to an alert: the `data` of a live alert event (`GET /v1/alerts/stream`), whose SSE
/// `id` is `event_id`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema, ToSchema)]
pub struct AlertChange {
    /// Increases with every change; send the last one seen as `Last-Event-ID` to resume.
    pub event_id: i64,
    pub kind: AlertChangeKind,
    pub at: i64,
    /// The alert as it is after the change.
    pub alert: Alert,
}

/// What happened to an alert.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum AlertChangeKind {
    Raised,
    Escalated,
    /// The person answered the robot's check (`help` or no answer; the note says which).
    Answered,
    Acknowledged,
    Resolved,
}

impl AlertChangeKind {
    /// Parses the stored name.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "raised" => Some(Self::Raised),
            "escalated" => Some(Self::Escalated),
            "answered" => Some(Self::Answered),
            "acknowledged" => Some(Self::Acknowledged),
            "resolved" => Some(Self::Resolved),
            _ => None,
        }
    }
}

/// `POST /v1/admin/persons`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct NewPersonRequest {
    /// 1 to 200 characters.
    pub name: String,
}

/// `POST /v1/admin/caregivers`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct NewCaregiverRequest {
    /// 3 to 64 characters: letters, digits, `.`, `_`, `-`.
    pub username: String,
    /// 1 to 200 characters.
    pub display_name: String,
    /// At least 10 characters.
    pub password: String,
    pub role: Role,
}

/// `POST /v1/admin/robots`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct NewRobotRequest {
    /// The SSH user name: 1 to 64 characters, letters, digits, `_`, `-`.
    pub name: String,
    #[serde(default)]
    pub person_id: Option<i64>,
    /// The ports the robot may forward through the gateway (e.g. 9090 for rosbridge).
    #[serde(default)]
    pub allowed_ports: Vec<u16>,
}

/// `PUT /v1/admin/robots/{id}/ports`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct AllowedPortsRequest {
    /// At most 16 ports, each 1 to 65535.
    pub ports: Vec<u16>,
}

/// `PUT /v1/admin/robots/{id}/person`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RobotPersonRequest {
    /// The person the robot lives with, or `null` for none.
    pub person_id: Option<i64>,
}

/// `POST /v1/admin/robots/{id}/keys`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct NewRobotKeyRequest {
    /// One OpenSSH public key line, `ssh-ed25519 AAAA... comment`.
    pub public_key: String,
}

/// An SSH public key registered for a robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema, ToSchema)]
pub struct RobotKeyInfo {
    pub id: i64,
    pub robot_id: i64,
    pub public_key: String,
    /// `SHA256:...`, as `ssh-keygen -l` prints it.
    pub fingerprint: String,
    pub created_at: i64,
}

/// One audit log entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema, ToSchema)]
pub struct AuditRecord {
    pub at: i64,
    /// `caregiver:NAME`, `robot:NAME`, `admin-cli` or `anonymous`.
    pub actor: String,
    pub action: String,
    pub target: String,
    pub detail: String,
    pub source: Option<String>,
}

/// Every REST body, gathered so that one schema file (`rest.json`) covers them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema, ToSchema)]
pub struct RestBodies {
    pub login_request: LoginRequest,
    pub login_response: LoginResponse,
    pub person: Person,
    pub robot: Robot,
    pub robot_token: RobotToken,
    pub activity_episodes: Page<ActivityEpisode>,
    pub posture_episodes: Page<PostureEpisode>,
    pub interaction_episodes: Page<InteractionEpisode>,
    pub alerts: Page<Alert>,
    pub resolve_request: ResolveRequest,
    pub daily_summary: DailySummary,
    pub model: ModelInfo,
    pub alert_change: AlertChange,
    pub new_person: NewPersonRequest,
    pub new_caregiver: NewCaregiverRequest,
    pub new_robot: NewRobotRequest,
    pub allowed_ports: AllowedPortsRequest,
    pub speed_limits: SpeedLimits,
    pub robot_person: RobotPersonRequest,
    pub new_robot_key: NewRobotKeyRequest,
    pub robot_key: RobotKeyInfo,
    pub audit: AuditRecord,
    pub error: crate::ErrorBody,
}
