//! The relay's settings and limits.

use serde::{Deserialize, Serialize};

/// How the relay behaves; the binary loads it from `[relay]` in the settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RelayConfig {
    /// The lease holder's silence (no `cmd`, no `heartbeat`) after which the robot is sent zero
    /// velocity.
    pub command_timeout_ms: u64,
    /// The lease holder's silence after which the lease passes to the next in line (or is free).
    pub lease_timeout_ms: u64,
    /// Browser connections per robot (the holder included); more are refused with 429.
    pub max_viewers_per_robot: usize,
    /// The largest message a browser may send; a larger one closes its connection (1009).
    pub max_client_message_bytes: usize,
    /// Browser messages per second per connection (one second of burst); the excess is refused
    /// with `rate_limited`.
    pub max_client_messages_per_second: u32,
    /// Velocity commands per second from the holder (one second of burst); the excess is refused
    /// with `rate_limited`. A zero-velocity command is never refused.
    pub max_commands_per_second: u32,
    /// Video frames queued per viewer; when a viewer is behind, its oldest frames are dropped.
    pub video_queue_frames: usize,
    /// Error messages queued per viewer; more are dropped (the viewer is flooding us).
    pub error_queue: usize,
    /// The robot port whose tunnel leads to its rosbridge server.
    pub rosbridge_port: u16,
    /// Topics on the robot.
    pub cmd_vel_topic: String,
    pub camera_topic: String,
    pub odom_topic: String,
    /// The largest message accepted from the robot (a camera frame, base64).
    pub max_robot_message_bytes: usize,
    /// How long connecting to the robot's rosbridge may take, and the pause between attempts.
    pub robot_connect_timeout_ms: u64,
    pub robot_retry_ms: u64,
    /// How often the relay pings the robot (WebSocket ping) to measure the round trip.
    pub robot_ping_interval_ms: u64,
    /// How often a connection rechecks that its login session is live (logout ends driving).
    pub session_recheck_s: u64,
}

impl Default for RelayConfig {
    fn default() -> Self {
        Self {
            command_timeout_ms: 500,
            lease_timeout_ms: 5_000,
            max_viewers_per_robot: 16,
            max_client_message_bytes: 4_096,
            max_client_messages_per_second: 50,
            max_commands_per_second: 20,
            video_queue_frames: 2,
            error_queue: 16,
            rosbridge_port: 9090,
            cmd_vel_topic: carebridge_proto::rosbridge::CMD_VEL_TOPIC.into(),
            camera_topic: carebridge_proto::rosbridge::CAMERA_TOPIC.into(),
            odom_topic: carebridge_proto::rosbridge::ODOM_TOPIC.into(),
            max_robot_message_bytes: 4 << 20,
            robot_connect_timeout_ms: 2_000,
            robot_retry_ms: 1_000,
            robot_ping_interval_ms: 1_000,
            session_recheck_s: 30,
        }
    }
}
