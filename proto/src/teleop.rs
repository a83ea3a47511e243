//! The teleoperation channel (`GET /v1/teleop/{robot}`) between a caregiver's browser and the relay.
//!
//! Text frames carry JSON tagged by `type`; video goes as binary frames: a [`VIDEO_HEADER_LEN`]-byte
//! header (see [`VideoHeader`]) followed by one JPEG image.

use crate::ErrorBody;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// The byte length of a video frame's header.
pub const VIDEO_HEADER_LEN: usize = 17;
/// The first byte of a video frame's header.
pub const VIDEO_KIND_JPEG: u8 = 1;

/// A message from the browser.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum ClientMessage {
    /// Take or release control of the robot.
    Lease { action: LeaseAction },
    /// A velocity command (at most 20 Hz); only the lease holder's are obeyed.
    Cmd(Command),
    /// "I am still here" from the lease holder when not commanding; `t` is echoed for the RTT.
    Heartbeat { t: f64 },
}

/// What to do with the lease.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum LeaseAction {
    Take,
    Release,
}

/// A velocity command: metres per second forward, radians per second counter-clockwise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Command {
    pub seq: u64,
    /// The browser's clock (ms), echoed in `state.echo_t` for the round-trip time.
    pub t: f64,
    pub linear_x: f64,
    pub angular_z: f64,
}

/// A message from the relay.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum ServerMessage {
    State(TeleopState),
    Odom(Odom),
    Error(ErrorBody),
}

/// Who holds the lease, whether the robot is reachable, and the latest round trip.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TeleopState {
    /// The caregiver holding the lease, if anyone.
    pub holder: Option<String>,
    /// True for the connection that holds the lease.
    pub you_hold: bool,
    pub robot_online: bool,
    /// The `t` of the last command or heartbeat the relay handled, for the browser's RTT.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub echo_t: Option<f64>,
    /// The relay ⇄ robot round trip, when measured (ms).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robot_rtt_ms: Option<f64>,
    /// The clamped velocity last sent to the robot.
    pub linear_x: f64,
    pub angular_z: f64,
    /// What commands are clamped to.
    pub speed_limits: crate::rest::SpeedLimits,
    /// Connections watching this robot, the holder included.
    pub viewers: u32,
    /// This connection's place in line for the lease (1 = next), when it asked while it was held.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub queued: Option<u32>,
}

/// The robot's pose as it reports it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Odom {
    pub x: f64,
    pub y: f64,
    pub theta: f64,
    pub t: f64,
}

/// The header of a binary video frame: kind (1 byte), sequence number and capture time in ms
/// since the epoch (8 bytes each, big-endian).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct VideoHeader {
    pub seq: u64,
    pub captured_ms: u64,
}

impl VideoHeader {
    /// The frame: header followed by the JPEG bytes.
    pub fn encode(&self, jpeg: &[u8]) -> Vec<u8> {
        let mut out = Vec::with_capacity(VIDEO_HEADER_LEN + jpeg.len());
        out.push(VIDEO_KIND_JPEG);
        out.extend_from_slice(&self.seq.to_be_bytes());
        out.extend_from_slice(&self.captured_ms.to_be_bytes());
        out.extend_from_slice(jpeg);
        out
    }

    /// Splits a frame into its header and JPEG bytes; `None` if it is not a video frame.
    pub fn decode(frame: &[u8]) -> Option<(Self, &[u8])> {
        if frame.len() < VIDEO_HEADER_LEN || frame[0] != VIDEO_KIND_JPEG {
            return None;
        }
        let seq = u64::from_be_bytes(frame[1..9].try_into().ok()?);
        let captured_ms = u64::from_be_bytes(frame[9..17].try_into().ok()?);
        Some((Self { seq, captured_ms }, &frame[VIDEO_HEADER_LEN..]))
    }
}
