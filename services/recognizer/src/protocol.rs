//! The two dialects a robot may speak on `/v1/stream`: our native JSON messages (subprotocol
//! `carebridge.v1`), or rosbridge v2, so that an unmodified roslibpy/roslibjs robot can publish
//! `carebridge/Skeleton` messages (and `sensor_msgs/Imu`, `carebridge/Wearable`,
//! `carebridge/Room`, `carebridge/Resident`) and subscribe to the results.

use carebridge_proto::rosbridge::{
    ImuMsg, ResidentMsg, RoomMsg, RosbridgeMessage, SkeletonMsg, WearableMsg, END_TOPIC,
    FALL_CHECK_TOPIC, IMU_TOPIC_PREFIX, RESIDENT_TOPIC, RESULTS_TOPIC, ROOM_TOPIC, SKELETON_TOPIC,
    WEARABLE_TOPIC,
};
use carebridge_proto::stream::{
    ClientMessage, EndOfStream, Frame, Hello, Imu, ImuSample, Location, Resident, ServerMessage,
    StreamError, WornAt,
};
use carebridge_proto::{ErrorBody, ErrorCode};
use serde_json::Value;
use std::collections::BTreeMap;

/// A `frame` message read in one pass (the same fields as [`Frame`], plus its tag).
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct TaggedFrame {
    #[serde(rename = "type")]
    kind: String,
    seq: u64,
    t: f64,
    bodies: Vec<carebridge_proto::stream::Body>,
    #[serde(default)]
    camera_frame: Option<String>,
}

const CLIENT_TYPES: [&str; 7] = [
    "hello",
    "frame",
    "imu",
    "location",
    "ping",
    "fall_check",
    "end",
];

/// A session's dialect and, for rosbridge, what the robot subscribed to.
#[derive(Debug, Clone, PartialEq)]
pub enum Protocol {
    Native,
    Rosbridge(RosbridgeSession),
}

/// What a rosbridge session's decoder remembers.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RosbridgeSession {
    /// The robot subscribed to the results.
    pub subscribed: bool,
    /// The first skeleton's `hello` was made.
    pub hello_sent: bool,
    /// Numbers the `imu` batches (each `sensor_msgs/Imu` is one).
    pub imu_seq: u64,
    /// The body each sensor is worn by (`carebridge/Wearable`), at most [`MAX_ASSIGNMENTS`].
    pub wearers: BTreeMap<String, u32>,
    /// A room published before the first skeleton (rosbridge has no `hello` to wait for): sent
    /// right after the `hello` that skeleton stands for.
    pub early_room: Option<Location>,
    /// A resident named before the first skeleton, sent the same way.
    pub early_resident: Option<Resident>,
}

/// Sensors a rosbridge session may assign to bodies.
pub const MAX_ASSIGNMENTS: usize = 16;

impl Protocol {
    /// A new rosbridge session's decoder.
    pub fn rosbridge() -> Self {
        Self::Rosbridge(RosbridgeSession::default())
    }
}

/// A placement from its wire name.
fn worn_at(name: &str) -> Option<WornAt> {
    serde_json::from_value(Value::String(name.to_string())).ok()
}

fn error(code: ErrorCode, message: impl Into<String>, seq: Option<u64>) -> StreamError {
    StreamError {
        error: ErrorBody::new(code, message),
        seq,
    }
}

/// Parses one native message, with a specific code for each way it can be wrong.
pub fn parse_native(text: &str) -> Result<ClientMessage, StreamError> {
    // The fast path: a well-formed message parses straight into its type; only a refused one
    // is parsed again, generically, to say exactly what is wrong with it.
    // Frames, the bulk of the traffic, skip serde's buffering of internally tagged enums.
    if text.contains("\"frame\"") {
        if let Ok(f) = serde_json::from_str::<TaggedFrame>(text) {
            if f.kind == "frame" {
                return Ok(ClientMessage::Frame(Frame {
                    seq: f.seq,
                    t: f.t,
                    bodies: f.bodies,
                    camera_frame: f.camera_frame,
                }));
            }
        }
    }
    if let Ok(msg) = serde_json::from_str::<ClientMessage>(text) {
        return Ok(msg);
    }
    let value: Value = serde_json::from_str(text).map_err(|e| not_json(text, &e))?;
    let seq = value.get("seq").and_then(Value::as_u64);
    let Some(obj) = value.as_object() else {
        return Err(error(
            ErrorCode::MalformedMessage,
            "a message is a JSON object",
            None,
        ));
    };
    let Some(kind) = obj.get("type").and_then(Value::as_str).map(str::to_string) else {
        return Err(error(
            ErrorCode::MalformedMessage,
            "a message needs a string \"type\"",
            seq,
        ));
    };
    if !CLIENT_TYPES.contains(&kind.as_str()) {
        return Err(error(
            ErrorCode::UnknownType,
            format!("unknown message type {kind:?}; expected one of {CLIENT_TYPES:?}"),
            seq,
        ));
    }
    serde_json::from_value(value).map_err(|e| {
        let field = e.to_string();
        StreamError {
            error: ErrorBody {
                code: ErrorCode::InvalidField,
                message: format!("{kind}: {field}"),
                field: None,
            },
            seq,
        }
    })
}

/// A text that is not JSON; NaN and Infinity (which some JSON writers emit for lost joints)
/// get their own code.
fn not_json(text: &str, e: &serde_json::Error) -> StreamError {
    if text.contains("NaN") || text.contains("Infinity") {
        error(
            ErrorCode::InvalidJoint,
            "NaN and Infinity are not numbers in JSON: every joint must be finite",
            None,
        )
    } else {
        error(ErrorCode::MalformedMessage, format!("not JSON: {e}"), None)
    }
}

impl Protocol {
    /// The messages a text frame carries (rosbridge's first skeleton also stands for `hello`).
    pub fn decode(&mut self, text: &str) -> Result<Vec<ClientMessage>, StreamError> {
        let session = match self {
            Protocol::Native => return parse_native(text).map(|m| vec![m]),
            Protocol::Rosbridge(session) => session,
        };
        let (subscribed, hello_sent) = (&mut session.subscribed, &mut session.hello_sent);
        let value: Value = serde_json::from_str(text).map_err(|e| not_json(text, &e))?;
        let op = value
            .get("op")
            .and_then(Value::as_str)
            .unwrap_or_default()
            .to_string();
        let msg: RosbridgeMessage = serde_json::from_value(value).map_err(|e| {
            let known = [
                "advertise",
                "unadvertise",
                "publish",
                "subscribe",
                "unsubscribe",
                "status",
            ];
            let code = if known.contains(&op.as_str()) {
                ErrorCode::InvalidField
            } else {
                ErrorCode::UnknownType
            };
            error(code, format!("rosbridge op {op:?}: {e}"), None)
        })?;
        match msg {
            RosbridgeMessage::Subscribe { topic, .. } if topic == RESULTS_TOPIC => {
                *subscribed = true;
                Ok(vec![])
            }
            RosbridgeMessage::Unsubscribe { topic, .. } if topic == RESULTS_TOPIC => {
                *subscribed = false;
                Ok(vec![])
            }
            RosbridgeMessage::Publish { topic, msg, .. } if topic == SKELETON_TOPIC => {
                let s: SkeletonMsg = serde_json::from_value(msg).map_err(|e| {
                    error(
                        ErrorCode::InvalidField,
                        format!("carebridge/Skeleton: {e}"),
                        None,
                    )
                })?;
                let frame = ClientMessage::Frame(Frame {
                    seq: s.seq,
                    t: s.t,
                    bodies: s.bodies,
                    camera_frame: None,
                });
                if *hello_sent {
                    Ok(vec![frame])
                } else {
                    *hello_sent = true;
                    let hello = ClientMessage::Hello(Hello {
                        skeleton: s.skeleton,
                        fps: s.fps,
                        resume: None,
                        posture_every_frame: false,
                        floor_y: s.floor_y,
                    });
                    let mut out = vec![hello];
                    out.extend(session.early_room.take().map(ClientMessage::Location));
                    out.extend(session.early_resident.take().map(ClientMessage::Resident));
                    out.push(frame);
                    Ok(out)
                }
            }
            RosbridgeMessage::Publish { topic, msg, .. } if topic == FALL_CHECK_TOPIC => {
                let data = msg.get("data").and_then(Value::as_str).ok_or_else(|| {
                    error(
                        ErrorCode::InvalidField,
                        format!("{FALL_CHECK_TOPIC}: a std_msgs/String whose data is the fall_check JSON"),
                        None,
                    )
                })?;
                let check: carebridge_proto::stream::FallCheck = serde_json::from_str(data)
                    .map_err(|e| {
                        error(ErrorCode::InvalidField, format!("{FALL_CHECK_TOPIC}: {e}"), None)
                    })?;
                Ok(vec![ClientMessage::FallCheck(check)])
            }
            RosbridgeMessage::Publish { topic, msg, .. } if topic.starts_with(IMU_TOPIC_PREFIX) => {
                let place = &topic[IMU_TOPIC_PREFIX.len()..];
                let worn = worn_at(place).ok_or_else(|| {
                    error(
                        ErrorCode::InvalidField,
                        format!("{topic}: the topic ends with where the sensor is worn (right_wrist, left_wrist, right_thigh, left_thigh, waist or chest)"),
                        None,
                    )
                })?;
                let m: ImuMsg = serde_json::from_value(msg).map_err(|e| {
                    error(ErrorCode::InvalidField, format!("sensor_msgs/Imu: {e}"), None)
                })?;
                let t = m.header.stamp.seconds().ok_or_else(|| {
                    error(
                        ErrorCode::InvalidField,
                        "sensor_msgs/Imu: header.stamp needs secs/nsecs (ROS 1) or sec/nanosec (ROS 2)",
                        None,
                    )
                })?;
                let sensor = if m.header.frame_id.is_empty() {
                    place.to_string()
                } else {
                    m.header.frame_id
                };
                session.imu_seq += 1;
                let (a, g) = (m.linear_acceleration, m.angular_velocity);
                Ok(vec![ClientMessage::Imu(Imu {
                    seq: session.imu_seq,
                    body: session.wearers.get(&sensor).copied(),
                    sensor,
                    worn,
                    samples: vec![ImuSample {
                        t,
                        accel: [a.x, a.y, a.z],
                        gyro: [g.x, g.y, g.z],
                    }],
                })])
            }
            RosbridgeMessage::Publish { topic, msg, .. } if topic == WEARABLE_TOPIC => {
                let m: WearableMsg = serde_json::from_value(msg).map_err(|e| {
                    error(ErrorCode::InvalidField, format!("carebridge/Wearable: {e}"), None)
                })?;
                if !session.wearers.contains_key(&m.sensor) && session.wearers.len() >= MAX_ASSIGNMENTS {
                    return Err(error(
                        ErrorCode::TooManyWearables,
                        format!("carebridge/Wearable: at most {MAX_ASSIGNMENTS} sensors per session"),
                        None,
                    ));
                }
                session.wearers.insert(m.sensor, m.body);
                Ok(vec![])
            }
            RosbridgeMessage::Publish { topic, msg, .. } if topic == ROOM_TOPIC => {
                let m: RoomMsg = serde_json::from_value(msg).map_err(|e| {
                    error(ErrorCode::InvalidField, format!("carebridge/Room: {e}"), None)
                })?;
                let location = Location {
                    t: m.t,
                    room: m.room,
                    x: None,
                    y: None,
                    theta: None,
                };
                if session.hello_sent {
                    Ok(vec![ClientMessage::Location(location)])
                } else {
                    session.early_room = Some(location);
                    Ok(vec![])
                }
            }
            RosbridgeMessage::Publish { topic, msg, .. } if topic == RESIDENT_TOPIC => {
                let m: ResidentMsg = serde_json::from_value(msg).map_err(|e| {
                    error(ErrorCode::InvalidField, format!("carebridge/Resident: {e}"), None)
                })?;
                let body = match m.body {
                    b if b < 0 => None,
                    b => Some(u32::try_from(b).map_err(|_| {
                        error(ErrorCode::InvalidField, format!("carebridge/Resident: body {b} is not a body id"), None)
                    })?),
                };
                let resident = Resident { body };
                if session.hello_sent {
                    Ok(vec![ClientMessage::Resident(resident)])
                } else {
                    session.early_resident = Some(resident);
                    Ok(vec![])
                }
            }
            RosbridgeMessage::Publish { topic, .. } if topic == END_TOPIC => {
                Ok(vec![ClientMessage::End(EndOfStream {})])
            }
            RosbridgeMessage::Advertise { .. }
            | RosbridgeMessage::Unadvertise { .. }
            | RosbridgeMessage::Status { .. } => Ok(vec![]),
            RosbridgeMessage::Publish { topic, .. }
            | RosbridgeMessage::Subscribe { topic, .. }
            | RosbridgeMessage::Unsubscribe { topic, .. } => Err(error(
                ErrorCode::InvalidField,
                format!(
                    "topic {topic:?}: publish to {SKELETON_TOPIC}, {IMU_TOPIC_PREFIX}<worn>, {WEARABLE_TOPIC}, {ROOM_TOPIC}, {RESIDENT_TOPIC}, {FALL_CHECK_TOPIC} or {END_TOPIC}; subscribe to {RESULTS_TOPIC}"
                ),
                None,
            )),
        }
    }

    /// The text frame for an answer, or `None` when this robot did not ask for it.
    pub fn encode(&self, msg: &ServerMessage) -> Option<String> {
        let json = serde_json::to_string(msg).ok()?;
        match self {
            Protocol::Native => Some(json),
            Protocol::Rosbridge(RosbridgeSession { subscribed, .. }) => {
                if let ServerMessage::Error(e) = msg {
                    let status = RosbridgeMessage::Status {
                        id: None,
                        level: "error".into(),
                        msg: format!("{}: {}", e.error.code.as_str(), e.error.message),
                    };
                    return serde_json::to_string(&status).ok();
                }
                if !subscribed {
                    return None;
                }
                let publish = RosbridgeMessage::Publish {
                    id: None,
                    topic: RESULTS_TOPIC.into(),
                    msg: serde_json::json!({ "data": json }),
                };
                serde_json::to_string(&publish).ok()
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use serde_json::json;

    fn imu_publish(topic: &str, stamp: Value) -> String {
        json!({"op": "publish", "topic": topic, "msg": {
            "header": {"stamp": stamp, "frame_id": "w1"},
            "angular_velocity": {"x": 0.1, "y": 0.0, "z": 0.0},
            "linear_acceleration": {"x": 0.0, "y": 0.0, "z": 9.8}}})
        .to_string()
    }

    #[test]
    fn sensor_msgs_imu_becomes_a_one_sample_batch_for_the_assigned_body() {
        let mut p = Protocol::rosbridge();
        let assign =
            json!({"op": "publish", "topic": WEARABLE_TOPIC, "msg": {"sensor": "w1", "body": 4}});
        assert!(p.decode(&assign.to_string()).unwrap().is_empty());
        // ROS 1 and ROS 2 stamps
        for stamp in [
            json!({"secs": 12, "nsecs": 500_000_000}),
            json!({"sec": 12, "nanosec": 500_000_000}),
        ] {
            let msgs = p
                .decode(&imu_publish("/carebridge/imu/left_wrist", stamp))
                .unwrap();
            let [ClientMessage::Imu(m)] = msgs.as_slice() else {
                panic!("{msgs:?}")
            };
            assert_eq!(
                (m.sensor.as_str(), m.worn, m.body),
                ("w1", WornAt::LeftWrist, Some(4))
            );
            assert_eq!(m.samples.len(), 1);
            assert!((m.samples[0].t - 12.5).abs() < 1e-9);
            assert_eq!(m.samples[0].accel, [0.0, 0.0, 9.8]);
        }
        let Protocol::Rosbridge(s) = &p else { panic!() };
        assert_eq!(s.imu_seq, 2, "each message numbered");
    }

    #[test]
    fn a_bad_placement_or_stamp_is_refused_by_name_and_an_early_room_waits_for_hello() {
        let mut p = Protocol::rosbridge();
        let e = p
            .decode(&imu_publish("/carebridge/imu/elbow", json!({"secs": 1})))
            .unwrap_err();
        assert_eq!(e.error.code, ErrorCode::InvalidField);
        assert!(
            e.error.message.contains("right_wrist"),
            "{}",
            e.error.message
        );
        let e = p
            .decode(&imu_publish("/carebridge/imu/waist", json!({})))
            .unwrap_err();
        assert!(e.error.message.contains("stamp"), "{}", e.error.message);
        let room =
            json!({"op": "publish", "topic": ROOM_TOPIC, "msg": {"t": 0.0, "room": "kitchen"}});
        assert!(
            p.decode(&room.to_string()).unwrap().is_empty(),
            "held until hello"
        );
        let skeleton = json!({"op": "publish", "topic": SKELETON_TOPIC, "msg": {
            "skeleton": "nite15", "fps": 30.0, "seq": 1, "t": 0.0, "bodies": []}});
        let msgs = p.decode(&skeleton.to_string()).unwrap();
        assert!(
            matches!(msgs.as_slice(), [ClientMessage::Hello(_), ClientMessage::Location(l), ClientMessage::Frame(_)] if l.room == "kitchen"),
            "{msgs:?}"
        );
    }

    #[test]
    fn a_rosbridge_robot_says_its_floor_in_its_first_skeleton() {
        let hello_of = |msg: Value| {
            let mut p = Protocol::rosbridge();
            let skeleton = json!({"op": "publish", "topic": SKELETON_TOPIC, "msg": msg});
            match p.decode(&skeleton.to_string()).unwrap().as_slice() {
                [ClientMessage::Hello(h), ClientMessage::Frame(_)] => h.floor_y,
                other => panic!("{other:?}"),
            }
        };
        let msg = json!({"skeleton": "nite15", "fps": 30.0, "seq": 1, "t": 0.0, "bodies": []});
        assert_eq!(hello_of(msg.clone()), None);
        let mut with = msg.clone();
        with["floor_y"] = json!(-1.1);
        assert_eq!(hello_of(with), Some(-1.1));
    }

    #[test]
    fn the_resident_is_named_in_both_dialects_and_an_early_one_waits_for_hello() {
        let mut p = Protocol::rosbridge();
        let named = |body: i64| {
            json!({"op": "publish", "topic": RESIDENT_TOPIC, "msg": {"body": body}}).to_string()
        };
        assert!(p.decode(&named(3)).unwrap().is_empty(), "held until hello");
        let skeleton = json!({"op": "publish", "topic": SKELETON_TOPIC, "msg": {
            "skeleton": "nite15", "fps": 30.0, "seq": 1, "t": 0.0, "bodies": []}});
        let msgs = p.decode(&skeleton.to_string()).unwrap();
        assert!(
            matches!(
                msgs.as_slice(),
                [
                    ClientMessage::Hello(_),
                    ClientMessage::Resident(Resident { body: Some(3) }),
                    ClientMessage::Frame(_)
                ]
            ),
            "{msgs:?}"
        );
        // after hello at once; a negative body unnames
        assert_eq!(
            p.decode(&named(-1)).unwrap(),
            vec![ClientMessage::Resident(Resident { body: None })]
        );
        let e = p.decode(&named(1 << 40)).unwrap_err();
        assert_eq!(e.error.code, ErrorCode::InvalidField, "{}", e.error.message);
        assert_eq!(
            Protocol::Native
                .decode(r#"{"type":"resident","body":2}"#)
                .unwrap(),
            vec![ClientMessage::Resident(Resident { body: Some(2) })]
        );
        assert_eq!(
            Protocol::Native
                .decode(r#"{"type":"resident","body":null}"#)
                .unwrap(),
            vec![ClientMessage::Resident(Resident { body: None })]
        );
        assert!(Protocol::Native
            .decode(r#"{"type":"resident","body":-2}"#)
            .is_err());
    }

    #[test]
    fn the_end_of_a_stream_is_one_message_in_both_dialects() {
        let end = json!({"op": "publish", "topic": END_TOPIC, "msg": {}});
        assert_eq!(
            Protocol::rosbridge().decode(&end.to_string()).unwrap(),
            vec![ClientMessage::End(EndOfStream {})]
        );
        assert_eq!(
            Protocol::Native.decode(r#"{"type":"end"}"#).unwrap(),
            vec![ClientMessage::End(EndOfStream {})]
        );
        let e = Protocol::Native
            .decode(r#"{"type":"end","now":true}"#)
            .unwrap_err();
        assert!(e.error.message.contains("now"), "{}", e.error.message);
    }
}
