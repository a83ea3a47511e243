//! The subset of the rosbridge v2 protocol carebridge speaks (`op`-tagged JSON objects).
//!
//! The robot stream accepts it so that an unmodified roslibpy/roslibjs robot can publish
//! `carebridge/Skeleton` messages; the relay speaks it to a robot's rosbridge server.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// The ROS message type of a skeleton frame published over rosbridge.
pub const SKELETON_TYPE: &str = "carebridge/Skeleton";
/// The topic robots publish skeleton frames on.
pub const SKELETON_TOPIC: &str = "/carebridge/skeleton";
/// The topic the service publishes results on (each a `carebridge/Result`, the JSON of a stream
/// `ServerMessage` in its `data` field).
pub const RESULTS_TOPIC: &str = "/carebridge/results";
/// The topic a robot publishes the person's answer on after a fall warning
/// (`std_msgs/String`, `data` is the native `fall_check` JSON without its `type`).
pub const FALL_CHECK_TOPIC: &str = "/carebridge/fall_check";
/// Inertial samples are published on this prefix followed by where the sensor is worn
/// (`/carebridge/imu/right_wrist`), as `sensor_msgs/Imu`; the sensor's id is the header's
/// `frame_id`.
pub const IMU_TOPIC_PREFIX: &str = "/carebridge/imu/";
pub const IMU_TYPE: &str = "sensor_msgs/Imu";
/// The topic that says which tracked body wears a sensor (`carebridge/Wearable`).
pub const WEARABLE_TOPIC: &str = "/carebridge/wearable";
pub const WEARABLE_TYPE: &str = "carebridge/Wearable";
/// The topic of the person's room (`carebridge/Room`).
pub const ROOM_TOPIC: &str = "/carebridge/room";
pub const ROOM_TYPE: &str = "carebridge/Room";
/// The topic that names the tracked body of the person the robot looks after
/// (`carebridge/Resident`).
pub const RESIDENT_TOPIC: &str = "/carebridge/resident";
pub const RESIDENT_TYPE: &str = "carebridge/Resident";
/// The topic a robot publishes on (`std_msgs/Empty`) when it has sent its last skeleton: the
/// native `end` (the pending answers come on the results, then the server closes).
pub const END_TOPIC: &str = "/carebridge/end";
/// The topic velocity commands go to.
pub const CMD_VEL_TOPIC: &str = "/cmd_vel";
/// The camera topic the relay subscribes to.
pub const CAMERA_TOPIC: &str = "/camera/image/compressed";
/// The odometry topic the relay subscribes to.
pub const ODOM_TOPIC: &str = "/odom";
/// ROS message types the relay names.
pub const TWIST_TYPE: &str = "geometry_msgs/Twist";
pub const COMPRESSED_IMAGE_TYPE: &str = "sensor_msgs/CompressedImage";
pub const ODOMETRY_TYPE: &str = "nav_msgs/Odometry";

/// One rosbridge v2 message.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "op", rename_all = "snake_case")]
pub enum RosbridgeMessage {
    Advertise {
        #[serde(default, skip_serializing_if = "Option::is_none")]
        id: Option<String>,
        topic: String,
        #[serde(rename = "type")]
        msg_type: String,
    },
    Unadvertise {
        #[serde(default, skip_serializing_if = "Option::is_none")]
        id: Option<String>,
        topic: String,
    },
    Publish {
        #[serde(default, skip_serializing_if = "Option::is_none")]
        id: Option<String>,
        topic: String,
        msg: serde_json::Value,
    },
    Subscribe {
        #[serde(default, skip_serializing_if = "Option::is_none")]
        id: Option<String>,
        topic: String,
        #[serde(default, rename = "type", skip_serializing_if = "Option::is_none")]
        msg_type: Option<String>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        throttle_rate: Option<u64>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        queue_length: Option<u64>,
    },
    Unsubscribe {
        #[serde(default, skip_serializing_if = "Option::is_none")]
        id: Option<String>,
        topic: String,
    },
    Status {
        #[serde(default, skip_serializing_if = "Option::is_none")]
        id: Option<String>,
        level: String,
        msg: String,
    },
}

/// `geometry_msgs/Vector3`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `geometry_msgs/Twist`: what `/cmd_vel` carries.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct Twist {
    pub linear: Vector3,
    pub angular: Vector3,
}

/// `sensor_msgs/CompressedImage` as rosbridge sends it (`data` is base64 JPEG).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct CompressedImage {
    #[serde(default)]
    pub header: serde_json::Value,
    pub format: String,
    pub data: String,
}

/// `geometry_msgs/Point`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `geometry_msgs/Quaternion`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Quaternion {
    /// A turn of `yaw` radians about the vertical axis.
    pub fn from_yaw(yaw: f64) -> Self {
        Self {
            x: 0.0,
            y: 0.0,
            z: (yaw / 2.0).sin(),
            w: (yaw / 2.0).cos(),
        }
    }

    /// The heading about the vertical axis (radians, -π to π).
    pub fn yaw(&self) -> f64 {
        let siny = 2.0 * (self.w * self.z + self.x * self.y);
        let cosy = 1.0 - 2.0 * (self.y * self.y + self.z * self.z);
        siny.atan2(cosy)
    }
}

impl Default for Quaternion {
    fn default() -> Self {
        Self::from_yaw(0.0)
    }
}

/// `geometry_msgs/Pose`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct Pose {
    pub position: Point,
    pub orientation: Quaternion,
}

/// `geometry_msgs/PoseWithCovariance` (the covariance is not read).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct PoseWithCovariance {
    pub pose: Pose,
}

/// `geometry_msgs/TwistWithCovariance` (the covariance is not read).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct TwistWithCovariance {
    pub twist: Twist,
}

/// `nav_msgs/Odometry`: the fields the relay reads (others are ignored).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct Odometry {
    #[serde(default)]
    pub header: serde_json::Value,
    pub pose: PoseWithCovariance,
    #[serde(default)]
    pub twist: TwistWithCovariance,
}

/// `carebridge/Skeleton`: one frame, as the native `frame` message but with the skeleton model
/// inline (rosbridge has no `hello`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SkeletonMsg {
    pub skeleton: crate::SkeletonModelName,
    pub fps: f64,
    /// As `hello.floor_y`, read from the first message; absent when not known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub floor_y: Option<f64>,
    pub seq: u64,
    pub t: f64,
    pub bodies: Vec<crate::stream::Body>,
}

/// `std_msgs/Header`'s stamp, as ROS 1 (`secs`, `nsecs`) or ROS 2 (`sec`, `nanosec`) writes it.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct Stamp {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub secs: Option<i64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nsecs: Option<i64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sec: Option<i64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nanosec: Option<i64>,
}

impl Stamp {
    /// Seconds, or `None` when neither form is there.
    pub fn seconds(&self) -> Option<f64> {
        let secs = self.secs.or(self.sec)?;
        let nanos = self.nsecs.or(self.nanosec).unwrap_or(0);
        Some(secs as f64 + nanos as f64 * 1e-9)
    }
}

/// `std_msgs/Header` (its `seq`, ROS 1 only, is not read).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct Header {
    #[serde(default)]
    pub stamp: Stamp,
    #[serde(default)]
    pub frame_id: String,
}

/// `sensor_msgs/Imu`: the fields read (the orientation and the covariances are not).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ImuMsg {
    pub header: Header,
    /// rad/s.
    pub angular_velocity: Vector3,
    /// m/s², gravity included.
    pub linear_acceleration: Vector3,
}

/// `carebridge/Wearable`: the tracked body (`carebridge/Skeleton`'s body id) that wears the
/// sensor whose `frame_id` is `sensor`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct WearableMsg {
    pub sensor: String,
    pub body: u32,
}

/// `carebridge/Room`: the room the person is in, from the robot's map, at robot time `t`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RoomMsg {
    pub t: f64,
    pub room: String,
}

/// `carebridge/Resident`: the tracked body (`carebridge/Skeleton`'s body id) of the person the
/// robot looks after; a negative `body` means the robot no longer knows (the native `resident`
/// with `body: null`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ResidentMsg {
    pub body: i64,
}
