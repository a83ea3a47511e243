//! Small enums shared by several messages: skeleton models, postures, alert levels and states.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// The skeleton model a robot's body tracker produces, declared in `hello`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum SkeletonModelName {
    /// OpenNI/NiTE, 15 joints (CAD-60).
    Nite15,
    /// Kinect v1 SDK, 20 joints (MSRDailyActivity3D).
    KinectV1_20,
    /// Kinect v2, 25 joints.
    KinectV2_25,
    /// Azure Kinect Body Tracking SDK (and Orbbec's K4ABT-compatible trackers), 32 joints in
    /// `k4abt_joint_id_t` order, converted to the wire's metres with y up
    /// (`carebridge_robot::k4abt`).
    #[serde(rename = "k4abt_32")]
    K4abt32,
}

impl SkeletonModelName {
    /// The number of joints a frame of this model carries.
    pub fn joint_count(self) -> usize {
        match self {
            Self::Nite15 => 15,
            Self::KinectV1_20 => 20,
            Self::KinectV2_25 => 25,
            Self::K4abt32 => 32,
        }
    }

    /// The name on the wire (`nite15`, `kinect_v1_20`, `kinect_v2_25`, `k4abt_32`).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Nite15 => "nite15",
            Self::KinectV1_20 => "kinect_v1_20",
            Self::KinectV2_25 => "kinect_v2_25",
            Self::K4abt32 => "k4abt_32",
        }
    }
}

/// The three postures of the posture net.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema, utoipa::ToSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum PostureLabel {
    Standing,
    Sitting,
    Lying,
    /// The body is implausible or the net is unsure (never stored as an episode: a gap).
    Unknown,
}

impl PostureLabel {
    /// The name on the wire and in the store.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Standing => "standing",
            Self::Sitting => "sitting",
            Self::Lying => "lying",
            Self::Unknown => "unknown",
        }
    }

    /// The label of a name [`PostureLabel::as_str`] gives.
    pub fn parse(name: &str) -> Option<Self> {
        match name {
            "standing" => Some(Self::Standing),
            "sitting" => Some(Self::Sitting),
            "lying" => Some(Self::Lying),
            "unknown" => Some(Self::Unknown),
            _ => None,
        }
    }
}

/// Whose episode it is: the person the robot looks after, someone else, or either (several
/// people in view and none identified). The robot may name the resident's body (`resident`);
/// otherwise the body wearing the person's wearable is the resident, and a body alone in view is
/// taken to be (proto/README.md, "Who it was").
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Hash,
    Default,
    Serialize,
    Deserialize,
    JsonSchema,
    utoipa::ToSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum Who {
    /// The person the robot looks after (every episode stored before this field was).
    #[default]
    Resident,
    /// Someone else: the robot named another body the resident, or the wearable is on another.
    Visitor,
    /// Several people in view, none identified: it may be either.
    Unknown,
}

impl Who {
    /// The name on the wire and in the store.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Resident => "resident",
            Self::Visitor => "visitor",
            Self::Unknown => "unknown",
        }
    }

    /// The value of a stored name.
    pub fn parse(name: &str) -> Option<Self> {
        match name {
            "resident" => Some(Self::Resident),
            "visitor" => Some(Self::Visitor),
            "unknown" => Some(Self::Unknown),
            _ => None,
        }
    }
}

/// How serious a fall alert is: lying soon after standing (warning), or lying for long (emergency).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema, utoipa::ToSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum AlertLevel {
    Warning,
    Emergency,
}

impl AlertLevel {
    /// The name on the wire and in the store.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Warning => "warning",
            Self::Emergency => "emergency",
        }
    }

    /// Parses the stored name.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "warning" => Some(Self::Warning),
            "emergency" => Some(Self::Emergency),
            _ => None,
        }
    }
}

/// Why a fall warning was raised: what the fall detector saw (EVALUATION.md, "Fall detection").
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema, utoipa::ToSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum FallCause {
    /// Seen going down fast (the head or the pelvis), then on the floor.
    SuddenDescent,
    /// Seen going down slowly (a collapse), then lying on the floor.
    SlowDescent,
    /// Lost from view low while falling fast, and not seen again.
    LostFromView,
    /// On the floor a minute (`still_down_s`) with no fall seen: a slow slide off a chair, or
    /// found there; perhaps someone who sat on the floor on purpose.
    StillDown,
    /// The thesis's rule (before the camera's floor is known): lying soon after standing.
    LyingAfterStanding,
}

impl FallCause {
    /// The name on the wire and in the store.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::SuddenDescent => "sudden_descent",
            Self::SlowDescent => "slow_descent",
            Self::LostFromView => "lost_from_view",
            Self::StillDown => "still_down",
            Self::LyingAfterStanding => "lying_after_standing",
        }
    }

    /// The value of a stored name.
    pub fn parse(name: &str) -> Option<Self> {
        match name {
            "sudden_descent" => Some(Self::SuddenDescent),
            "slow_descent" => Some(Self::SlowDescent),
            "lost_from_view" => Some(Self::LostFromView),
            "still_down" => Some(Self::StillDown),
            "lying_after_standing" => Some(Self::LyingAfterStanding),
            _ => None,
        }
    }
}

/// An alert's lifecycle: open → acknowledged → resolved.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema, utoipa::ToSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum AlertState {
    Open,
    Acknowledged,
    Resolved,
}

impl AlertState {
    /// The name on the wire and in the store.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Open => "open",
            Self::Acknowledged => "acknowledged",
            Self::Resolved => "resolved",
        }
    }

    /// Parses the stored name.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "open" => Some(Self::Open),
            "acknowledged" => Some(Self::Acknowledged),
            "resolved" => Some(Self::Resolved),
            _ => None,
        }
    }
}
