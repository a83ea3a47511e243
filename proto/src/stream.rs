//! The robot stream (`GET /v1/stream`): what a robot sends, what it gets back, and the limits.
//!
//! Every message is one JSON text frame, an object tagged by `type`.

use crate::{AlertLevel, ErrorBody, FallCause, PostureLabel, SkeletonModelName};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use uuid::Uuid;

/// The WebSocket subprotocol of the native stream.
pub const SUBPROTOCOL: &str = "carebridge.v1";

/// WebSocket close codes the server uses, with the reason text it sends.
pub mod close {
    /// Normal closure (the robot said goodbye, its `end` was answered, or a resumed session
    /// replaced this one).
    pub const NORMAL: u16 = 1000;
    /// The server is shutting down; reconnect to another replica or later.
    pub const GOING_AWAY: u16 = 1001;
    /// Repeated protocol violations after `error` warnings.
    pub const POLICY_VIOLATION: u16 = 1008;
    /// A message larger than `limits.max_message_bytes`.
    pub const MESSAGE_TOO_BIG: u16 = 1009;
    /// No message (not even a ping) within `limits.idle_timeout_s`.
    pub const IDLE_TIMEOUT: u16 = 4000;
    /// The robot's token was revoked while connected (checked every `revocation_check_s`).
    pub const REVOKED: u16 = 4003;
    /// The robot stayed behind reading its answers for longer than `limits.slow_peer_grace_s`.
    pub const SLOW_PEER: u16 = 4008;
}

/// A message from a robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum ClientMessage {
    Hello(Hello),
    Frame(Frame),
    Imu(Imu),
    Location(Location),
    Resident(Resident),
    Ping(Ping),
    FallCheck(FallCheck),
    End(EndOfStream),
}

/// The person's answer to the robot's "are you OK?" after a fall warning.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum FallAnswer {
    /// The person says they are fine: the alert is resolved, by the person.
    Ok,
    /// The person asks for help: the alert becomes an emergency at once.
    Help,
    /// The robot asked and nobody answered: the alert becomes an emergency.
    NoAnswer,
}

impl FallAnswer {
    /// The wire name.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Ok => "ok",
            Self::Help => "help",
            Self::NoAnswer => "no_answer",
        }
    }
}

/// What the robot heard when it asked the person after a `fall` warning with `ask`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct FallCheck {
    /// The alert of the `fall` message.
    pub alert: Uuid,
    pub answer: FallAnswer,
}

/// The first message of a session: what the robot's tracker produces.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Hello {
    /// The skeleton model of every body in every frame of this session.
    pub skeleton: SkeletonModelName,
    /// The tracker's nominal frame rate (frames per second).
    pub fps: f64,
    /// A session id from an earlier `welcome`, to resume it after a reconnect.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub resume: Option<Uuid>,
    /// Send `posture` on every frame, not only when it changes.
    #[serde(default)]
    pub posture_every_frame: bool,
    /// Where the floor is on the skeleton frame's up axis (y, metres), if the robot knows it
    /// from its own transforms (a camera 1.1 m above the floor, its frame at the lens: -1.1).
    /// Fall detection by height then works from the first frame, and after a resume, instead
    /// of once someone has been seen upright. Within ±10 m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub floor_y: Option<f64>,
}

/// One frame of the body tracker.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Frame {
    /// Strictly increasing per session.
    pub seq: u64,
    /// The robot's clock, in seconds; never decreasing.
    pub t: f64,
    /// The bodies tracked in this frame (possibly none).
    pub bodies: Vec<Body>,
    /// The camera's coordinate frame name, for the record.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_frame: Option<String>,
}

/// One tracked body: the tracker's id and its joints as `[x, y, z, confidence]` in metres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Body {
    pub id: u32,
    pub joints: Vec<[f64; 4]>,
}

/// Where on the body a wearable is worn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum WornAt {
    RightWrist,
    LeftWrist,
    RightThigh,
    LeftThigh,
    Waist,
    Chest,
}

impl WornAt {
    /// The wire name (as the datasets and model files name placements).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::RightWrist => "right_wrist",
            Self::LeftWrist => "left_wrist",
            Self::RightThigh => "right_thigh",
            Self::LeftThigh => "left_thigh",
            Self::Waist => "waist",
            Self::Chest => "chest",
        }
    }
}

/// A batch of one wearable's inertial samples, on the robot's clock (the clock of `frame.t`).
/// Units are those of ROS `sensor_msgs/Imu`: m/s² (gravity included) and rad/s.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Imu {
    /// The message's number, echoed in errors about it.
    pub seq: u64,
    /// The wearable's id, stable for the session (1 to 64 characters).
    pub sensor: String,
    /// Where it is worn.
    pub worn: WornAt,
    /// The tracked body (`frame.bodies[].id`) wearing it. Omitted: the body it was last assigned
    /// to, or else the only body in the latest frame; a wearable with no body is kept but not
    /// fused until one is known (`proto/README.md`, "Wearables").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub body: Option<u32>,
    /// The samples, times strictly increasing and after the sensor's previous batch
    /// (1 to `limits.max_imu_batch`).
    pub samples: Vec<ImuSample>,
}

/// One inertial sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ImuSample {
    /// Robot time, seconds.
    pub t: f64,
    /// Linear acceleration, m/s² (x, y, z of the sensor).
    pub accel: [f64; 3],
    /// Angular velocity, rad/s.
    pub gyro: [f64; 3],
}

/// The room the person is in, from the robot's map (the robot's own pose, optional, for the
/// record).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Location {
    /// Robot time, seconds.
    pub t: f64,
    /// The room's name on the map (1 to 64 characters), e.g. `kitchen`.
    pub room: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub y: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub theta: Option<f64>,
}

/// Which tracked body is the person the robot looks after (the robot may know: a face it
/// recognises, a voice, the wearable it paired with). `body` is a `frame.bodies[].id`, or null
/// when the robot no longer knows. The naming holds until the body is forgotten (out of view
/// for `recognizer.body_timeout_s`) or another is named; until then the server decides
/// (proto/README.md, "Who it was").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Resident {
    pub body: Option<u32>,
}

/// An application-level ping; answered by `pong` with the same nonce.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Ping {
    #[serde(default)]
    pub nonce: u64,
}

/// The robot has sent its last message (a replay or a recording is over): the server answers
/// what is still pending (the windows in flight, a body seen for less than a window), then
/// closes with 1000 once those answers are out. The robot reads on until the close.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct EndOfStream {}

/// A message to a robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum ServerMessage {
    Welcome(Welcome),
    Posture(PostureUpdate),
    Fall(FallAlert),
    Activity(ActivityResult),
    Interaction(InteractionResult),
    Error(StreamError),
    Dropped(Dropped),
    Pong(Pong),
    Levelled(Levelled),
}

/// The answer to `hello`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Welcome {
    /// The session id; present it in a later `hello` as `resume` after a reconnect.
    pub session: Uuid,
    /// True when this continues an earlier session.
    pub resumed: bool,
    /// The versions of the models answering this session.
    pub models: ModelVersions,
    /// The limits this session runs under.
    pub limits: StreamLimits,
}

/// The model versions in use (`kind@version`, as in the registry).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct ModelVersions {
    pub posture: String,
    pub activity: String,
    pub interaction: String,
    /// The skeleton-and-wearable model, when one is active: it answers the bodies that wear a
    /// wearable placed where it was trained.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub multimodal: Option<String>,
}

/// The limits of a stream session. Overflow policies are in `proto/README.md`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(default)]
pub struct StreamLimits {
    /// The largest message accepted; larger ones close the connection (1009).
    pub max_message_bytes: usize,
    /// Frames per second accepted per session (token bucket of one second's burst); excess is shed.
    pub max_frames_per_second: u32,
    /// Bodies per frame; a frame with more is refused with `too_many_bodies`.
    pub max_bodies: usize,
    /// Concurrent sessions per robot; one more is refused before the upgrade with 429.
    pub max_sessions_per_robot: usize,
    /// Seconds without any message before the session is closed (4000).
    pub idle_timeout_s: f64,
    /// Answers queued for a robot; when full the oldest non-alert answer is dropped.
    pub send_queue: usize,
    /// Seconds a robot may stay behind before it is closed (4008): behind from its first
    /// dropped answer until it has read its send queue down to half.
    pub slow_peer_grace_s: f64,
    /// Protocol errors tolerated per session before closing (1008).
    pub max_errors: u32,
    /// Samples in one `imu` batch; a larger batch is refused with `batch_too_large`.
    pub max_imu_batch: usize,
    /// Inertial samples per second accepted per session, every wearable together (token bucket
    /// of one second's burst); excess batches are shed and announced (`dropped`, `imu_samples`).
    pub max_imu_samples_per_second: u32,
    /// Wearables per session; a batch from one more sensor is refused with `too_many_wearables`.
    pub max_wearables: usize,
    /// Seconds the wearable's clock may be off the skeleton's: a batch whose last sample,
    /// against the time it arrived, is further than this from the latest frame (against the
    /// time that arrived) is refused with `clock_skew`.
    pub max_clock_skew_s: f64,
}

impl Default for StreamLimits {
    fn default() -> Self {
        Self {
            max_message_bytes: 64 * 1024,
            max_frames_per_second: 60,
            max_bodies: 6,
            max_sessions_per_robot: 4,
            idle_timeout_s: 30.0,
            send_queue: 256,
            slow_peer_grace_s: 10.0,
            max_errors: 100,
            max_imu_batch: 100,
            max_imu_samples_per_second: 400,
            max_wearables: 4,
            max_clock_skew_s: 1.0,
        }
    }
}

/// A body's posture (sent when it changes, or on every frame if asked in `hello`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct PostureUpdate {
    pub seq: u64,
    pub t: f64,
    pub body: u32,
    pub posture: PostureLabel,
    pub confidence: f64,
    pub model: String,
}

/// A fall alert, already stored when the robot hears of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct FallAlert {
    pub alert: Uuid,
    pub body: u32,
    pub level: AlertLevel,
    /// The robot time of the frame that raised it.
    pub t: f64,
    /// Ask the person whether they are OK and answer with `fall_check` (on a warning; without
    /// an answer within `fall.ask_timeout_s` the alert becomes an emergency).
    #[serde(default)]
    pub ask: bool,
    pub model: String,
    /// Why the warning was raised (on the emergency too); absent from servers before it was.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cause: Option<FallCause>,
}

/// The activity recognised over one window of a body's frames.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ActivityResult {
    pub body: u32,
    pub label: String,
    pub confidence: f64,
    pub start_t: f64,
    pub end_t: f64,
    /// How many of the body's frames the answer is based on (EVALUATION.md, "Frames needed",
    /// says how accuracy grows with them).
    #[serde(default)]
    pub frames: u32,
    pub model: String,
    /// Which streams the answer rests on: `skeleton`, `inertial` (the camera lost the person,
    /// the wearable did not) or `skeleton+inertial`.
    #[serde(default = "skeleton_only")]
    pub modalities: String,
    /// Inertial samples the answer is based on (0 without a wearable).
    #[serde(default)]
    pub samples: u32,
    /// The room the robot last reported (`location`) before the window started, when it did.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub room: Option<String>,
    /// Whether that room weighed the answer: the model carries a room prior (what was done in
    /// which room in training) that knows the room, and the label and confidence are the most
    /// probable class after weighing. Absent (false) when no room did.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub weighed_by_room: bool,
}

fn skeleton_only() -> String {
    "skeleton".into()
}

/// The interaction recognised between two bodies over one window.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct InteractionResult {
    pub bodies: [u32; 2],
    pub label: String,
    pub confidence: f64,
    pub start_t: f64,
    pub end_t: f64,
    /// How many frames of the two bodies the answer is based on.
    #[serde(default)]
    pub frames: u32,
    pub model: String,
}

/// An input the server refused; the connection stays up.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct StreamError {
    #[serde(flatten)]
    pub error: ErrorBody,
    /// The `seq` of the offending message, when it had one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seq: Option<u64>,
}

/// Why data was shed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum DropReason {
    /// Frames beyond `max_frames_per_second`, or samples beyond `max_imu_samples_per_second`.
    RateLimit,
    /// Answers dropped because the robot read too slowly (oldest first; never alerts).
    SlowPeer,
    /// Frames not analysed because inference was saturated.
    Overload,
}

/// Data the server shed, announced so that nothing is lost silently.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Dropped {
    /// `frames` or `imu_samples` (robot input), or `answers` (server output).
    pub what: String,
    pub count: u64,
    pub reason: DropReason,
    /// The first and last seq shed, when they are frames.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seqs: Option<[u64; 2]>,
}

/// The robot's frames were found off level, from the people its camera saw standing straight,
/// and the server levels every frame from this one on (`turned`); or, found off level earlier,
/// they are found level again (a robot that raised its head) and pass as sent (proto/README.md,
/// "Robot stream"). Send gravity-aligned frames instead: the server's estimate needs people
/// standing in view first, and until then heights above the floor are off.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Levelled {
    /// The frame on which it was decided.
    pub seq: u64,
    pub t: f64,
    /// How far the frames' up was from their y axis, in degrees (over 90: y pointed down).
    pub tilt_deg: f64,
    /// The up direction found, in the robot's frame (a unit vector).
    pub up: [f64; 3],
    /// Whether frames are turned level from now on (false: found within the margin of level,
    /// they pass as sent).
    pub turned: bool,
}

/// The answer to `ping`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Pong {
    pub nonce: u64,
}
