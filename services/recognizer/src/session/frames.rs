//! Checking a robot's messages: every refusal has a stable code and names the offending seq.

use carebridge_har::skeleton::untracked::is_no_position;
use carebridge_har::{Skeleton, SkeletonModel};
use carebridge_proto::stream::{Frame, StreamError};
use carebridge_proto::{ErrorBody, ErrorCode, SkeletonModelName};

/// The har skeleton model for a wire name.
pub fn skeleton_model(name: SkeletonModelName) -> SkeletonModel {
    match name {
        SkeletonModelName::Nite15 => SkeletonModel::Nite15,
        SkeletonModelName::KinectV1_20 => SkeletonModel::KinectV1_20,
        SkeletonModelName::KinectV2_25 => SkeletonModel::KinectV2_25,
        SkeletonModelName::K4abt32 => SkeletonModel::K4abt32,
    }
}

/// An `error` message body.
pub fn refusal(code: ErrorCode, message: impl Into<String>, seq: Option<u64>) -> StreamError {
    StreamError {
        error: ErrorBody::new(code, message),
        seq,
    }
}

/// Where the stream is: the last frame's seq and time.
#[derive(Debug, Clone, Copy, Default)]
pub struct StreamPosition {
    pub last_seq: Option<u64>,
    pub last_t: Option<f64>,
}

/// A joint reported with a confidence at least this is tracked (Kinect: 1 tracked, 0.5
/// inferred, 0 not tracked).
pub const TRACKED_CONFIDENCE: f64 = 0.5;

/// The legs' joints whose confidence says whether the legs are seen.
const LEG_JOINTS: [carebridge_har::Joint; 4] = [
    carebridge_har::Joint::LeftKnee,
    carebridge_har::Joint::RightKnee,
    carebridge_har::Joint::LeftFoot,
    carebridge_har::Joint::RightFoot,
];

/// A checked frame: its bodies as validated skeletons and, per body, whether its legs are
/// tracked (knees and feet at [`TRACKED_CONFIDENCE`] or more: the floor learns only from those).
#[derive(Debug)]
pub struct CheckedFrame {
    pub bodies: Vec<(u32, Skeleton)>,
    pub legs_tracked: Vec<bool>,
}

/// Checks a frame against the declared skeleton model, the limits and the stream so far, and
/// turns its bodies into validated skeletons. A joint sent without a position (a depth z of
/// exactly 0: the Kinect SDKs' and many drivers' 0, 0, 0 for a joint they could not place) goes
/// with its nearest joint, at the offset it had in the body's last pose (`last_pose`), so that a
/// tracker's blink neither moves it to the camera nor freezes it while the body moves; a body
/// with no joint placed at all is not in the frame.
pub fn check_frame<'a>(
    frame: &Frame,
    model: SkeletonModel,
    max_bodies: usize,
    position: StreamPosition,
    last_pose: impl Fn(u32) -> Option<std::borrow::Cow<'a, Skeleton>>,
) -> Result<CheckedFrame, StreamError> {
    let seq = Some(frame.seq);
    if let Some(last) = position.last_seq {
        if frame.seq <= last {
            return Err(refusal(
                ErrorCode::SeqNotIncreasing,
                format!("seq {} is not after the previous frame's {last}", frame.seq),
                seq,
            ));
        }
    }
    if !frame.t.is_finite() || frame.t < 0.0 {
        return Err(refusal(
            ErrorCode::InvalidField,
            format!(
                "t must be a finite, non-negative number of seconds, got {}",
                frame.t
            ),
            seq,
        ));
    }
    if let Some(last) = position.last_t {
        if frame.t < last {
            return Err(refusal(
                ErrorCode::TimeBackwards,
                format!("t {} is before the previous frame's {last}", frame.t),
                seq,
            ));
        }
    }
    if frame.bodies.len() > max_bodies {
        return Err(refusal(
            ErrorCode::TooManyBodies,
            format!(
                "{} bodies in one frame; the limit is {max_bodies}",
                frame.bodies.len()
            ),
            seq,
        ));
    }
    let mut out = Vec::with_capacity(frame.bodies.len());
    let mut legs_tracked = Vec::with_capacity(frame.bodies.len());
    for body in &frame.bodies {
        if out.iter().any(|(id, _)| *id == body.id) {
            return Err(refusal(
                ErrorCode::InvalidField,
                format!("body {} appears twice in one frame", body.id),
                seq,
            ));
        }
        if body.joints.len() != model.joint_count() {
            return Err(refusal(
                ErrorCode::WrongJointCount,
                format!(
                    "body {} has {} joints; {} has {}",
                    body.id,
                    body.joints.len(),
                    model.name(),
                    model.joint_count()
                ),
                seq,
            ));
        }
        let mut points = Vec::with_capacity(body.joints.len());
        for (i, [x, y, z, c]) in body.joints.iter().copied().enumerate() {
            let joint = model.joints()[i].name();
            if !(x.is_finite() && y.is_finite() && z.is_finite()) {
                return Err(refusal(
                    ErrorCode::InvalidJoint,
                    format!("body {} joint {i} ({joint}) is not finite", body.id),
                    seq,
                ));
            }
            if !(0.0..=1.0).contains(&c) {
                return Err(refusal(
                    ErrorCode::InvalidJoint,
                    format!(
                        "body {} joint {i} ({joint}) has confidence {c}, outside 0..1",
                        body.id
                    ),
                    seq,
                ));
            }
            if x.abs() > 100.0 || y.abs() > 100.0 || z.abs() > 100.0 {
                return Err(refusal(
                    ErrorCode::InvalidJoint,
                    format!(
                        "body {} joint {i} ({joint}) is more than 100 m away: joints are in \
                         metres (the Azure Kinect SDK reports millimetres: \
                         carebridge_robot::k4abt converts)",
                        body.id
                    ),
                    seq,
                ));
            }
            points.push((!is_no_position([x, y, z])).then_some([x, y, z]));
        }
        // the body's last pose is looked up only for a frame that lost a joint
        let previous = points
            .iter()
            .any(Option::is_none)
            .then(|| last_pose(body.id))
            .flatten();
        let skeleton = match Skeleton::from_partial(model, &points, previous.as_deref()) {
            Ok(Some(skeleton)) => skeleton,
            Ok(None) => continue,
            Err(e) => return Err(refusal(ErrorCode::InvalidJoint, e.to_string(), seq)),
        };
        legs_tracked.push(LEG_JOINTS.iter().all(|j| {
            model
                .index_of(*j)
                .is_some_and(|i| points[i].is_some() && body.joints[i][3] >= TRACKED_CONFIDENCE)
        }));
        out.push((body.id, skeleton));
    }
    Ok(CheckedFrame {
        bodies: out,
        legs_tracked,
    })
}
