//! A robot with an Azure Kinect (or an Orbbec K4ABT-compatible camera), tilted down on its robot
//! as cameras usually are, over a real socket. Its 32-joint skeletons, in the SDK's millimetres
//! and camera frame, are put on the wire by `carebridge_robot::k4abt` and declared `k4abt_32`:
//! the service must answer them as it answers the same person from a Kinect v1 (the fall warned
//! at the same moment for the same cause, the same postures, activities from the same joints).
//! Sent unconverted, in millimetres, a skeleton is refused with an error that says so.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use carebridge_har::skeleton::vec3;
use carebridge_har::{Joint, Point, Skeleton, SkeletonModel};
use carebridge_robot::k4abt::{K4abtToWire, JOINTS};
use common::*;
use serde_json::{json, Value};
use std::time::Duration;

const S: Duration = Duration::from_secs(30);

/// The camera's pitch below the horizontal.
const TILT_DEG: f64 = 15.0;

/// The K4ABT joints of a Kinect v1 pose, in the wire's frame: the joints both have where they
/// are, the others where a body puts them (the chest between the navel and the neck, the
/// clavicles on the way to the shoulders, the hand's tip beyond the hand, the face in front of
/// the head, towards the camera).
fn k4abt_pose(s: &Skeleton) -> Vec<Point> {
    let j = |joint| s.joint(joint).unwrap();
    let lerp = |a: Point, b: Point, f: f64| [0, 1, 2].map(|k| a[k] + f * (b[k] - a[k]));
    let head = j(Joint::Head);
    let shoulders = vec3::sub(j(Joint::LeftShoulder), j(Joint::RightShoulder));
    let across = shoulders.map(|v| v / vec3::norm(shoulders).max(1e-6));
    let face = |side: f64, up: f64, towards_camera: f64| {
        [0, 1, 2].map(|k| head[k] + side * across[k] + [0.0, up, -towards_camera][k])
    };
    SkeletonModel::K4abt32
        .joints()
        .iter()
        .map(|&joint| match joint {
            Joint::SpineChest => lerp(j(Joint::Torso), j(Joint::Neck), 0.6),
            Joint::LeftClavicle => lerp(j(Joint::Neck), j(Joint::LeftShoulder), 0.3),
            Joint::RightClavicle => lerp(j(Joint::Neck), j(Joint::RightShoulder), 0.3),
            Joint::LeftHandTip => lerp(j(Joint::LeftWrist), j(Joint::LeftHand), 1.8),
            Joint::RightHandTip => lerp(j(Joint::RightWrist), j(Joint::RightHand), 1.8),
            Joint::LeftThumb => lerp(j(Joint::LeftWrist), j(Joint::LeftHand), 1.2),
            Joint::RightThumb => lerp(j(Joint::RightWrist), j(Joint::RightHand), 1.2),
            Joint::Nose => face(0.0, -0.02, 0.09),
            Joint::LeftEye => face(0.03, 0.02, 0.07),
            Joint::RightEye => face(-0.03, 0.02, 0.07),
            Joint::LeftEar => face(0.075, 0.0, 0.0),
            Joint::RightEar => face(-0.075, 0.0, 0.0),
            other => j(other),
        })
        .collect()
}

/// The direction of gravity in the frame of a depth camera pitched `TILT_DEG` down.
fn down() -> [f64; 3] {
    let tilt = TILT_DEG.to_radians();
    [0.0, tilt.cos(), tilt.sin()]
}

/// What the SDK reports for a pose: millimetres in the frame of a camera pitched `TILT_DEG`
/// down (x to the image's right, y to its bottom, z along the optical axis), every joint
/// observed (`MEDIUM`). The camera's axes, in the wire's frame (x towards the camera's left, y
/// up, z level and away):
fn as_the_sdk_reports(pose: &[Point]) -> [([f32; 3], u32); JOINTS] {
    let (sin, cos) = TILT_DEG.to_radians().sin_cos();
    let image_right = [-1.0, 0.0, 0.0];
    let image_down = [0.0, -cos, -sin];
    let optical_axis = [0.0, -sin, cos];
    let mut out = [([0.0f32; 3], 2u32); JOINTS];
    for (o, p) in out.iter_mut().zip(pose) {
        let along = |axis: Point| (1000.0 * (0..3).map(|k| axis[k] * p[k]).sum::<f64>()) as f32;
        o.0 = [along(image_right), along(image_down), along(optical_axis)];
    }
    out
}

/// Streams the bodies (joints already on the wire) under the declared model, says `end`, and
/// returns every answer until the server closes.
async fn answers(model: &str, frames: &[(f64, Vec<[f64; 4]>)]) -> Vec<Value> {
    let h = start(false, fast()).await;
    let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
    send(&mut ws, hello(model, 30.0)).await;
    until(&mut ws, "welcome", S).await;
    for (i, (t, joints)) in frames.iter().enumerate() {
        let frame = json!({"type": "frame", "seq": 1 + i, "t": t,
            "bodies": [{"id": 1, "joints": joints}]});
        send(&mut ws, frame.to_string()).await;
    }
    send(&mut ws, json!({"type": "end"}).to_string()).await;
    let heard = until(&mut ws, "close", S).await;
    assert!(
        heard.iter().all(|m| m["type"] != "error"),
        "{model}: {heard:?}"
    );
    heard
}

/// The postures and falls a caregiver sees, in time order, without what differs between
/// sessions (ids, model versions), each with its confidence; and the activities' labels. (An
/// activity window's start depends on the session's id, a phase that spreads sessions over the
/// hop, so activities are compared on what they read: `the_model_reads_the_same_joints`.)
fn summary(heard: &[Value]) -> (Vec<(String, f64)>, Vec<String>) {
    let mut out: Vec<(f64, String, f64)> = heard
        .iter()
        .filter_map(|m| {
            let (t, what) = match m["type"].as_str()? {
                "posture" => (m["t"].as_f64()?, format!("posture {}", m["posture"])),
                "fall" => (
                    m["t"].as_f64()?,
                    format!("fall {} {}", m["level"], m["cause"]),
                ),
                _ => return None,
            };
            Some((
                t,
                format!("{what} at {t:.3}"),
                m["confidence"].as_f64().unwrap_or(1.0),
            ))
        })
        .collect();
    out.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let activities = heard
        .iter()
        .filter(|m| m["type"] == "activity")
        .map(|m| m["label"].to_string())
        .collect();
    (
        out.into_iter().map(|(_, what, c)| (what, c)).collect(),
        activities,
    )
}

/// A recording's frames as the Kinect sent them, and as a tilted K4ABT camera's SDK reports
/// them, put on the wire by `carebridge_robot::k4abt`.
fn both_wires(frames: &[(f64, Skeleton)]) -> [Vec<(f64, Vec<[f64; 4]>)>; 2] {
    let levelled = K4abtToWire::with_down(down()).unwrap();
    [
        frames
            .iter()
            .map(|(t, s)| {
                (
                    *t,
                    s.joints().iter().map(|p| [p[0], p[1], p[2], 1.0]).collect(),
                )
            })
            .collect(),
        frames
            .iter()
            .map(|(t, s)| (*t, levelled.skeleton(&as_the_sdk_reports(&k4abt_pose(s)))))
            .collect(),
    ]
}

/// The same postures and falls, at confidences within a hundredth (the SDK's millimetres are
/// `f32`); what was answered, and the activities heard from each camera.
async fn assert_answered_alike(
    frames: &[(f64, Skeleton)],
) -> (Vec<(String, f64)>, [Vec<String>; 2]) {
    let [kinect, k4abt] = both_wires(frames);
    let (want, want_activities) = summary(&answers("kinect_v1_20", &kinect).await);
    let (got, got_activities) = summary(&answers("k4abt_32", &k4abt).await);
    let names = |a: &[(String, f64)]| a.iter().map(|(w, _)| w.clone()).collect::<Vec<_>>();
    assert_eq!(names(&got), names(&want));
    for ((what, c), (_, w)) in got.iter().zip(&want) {
        assert!((c - w).abs() < 0.01, "{what}: confidence {c} against {w}");
    }
    (want, [want_activities, got_activities])
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_fall_seen_by_a_tilted_azure_kinect_is_warned_as_on_a_kinect() {
    // (whether an activity window ends before the warning depends on the session's phase)
    let (answered, _) = assert_answered_alike(fall()).await;
    let warnings = answered
        .iter()
        .filter(|(w, _)| w.starts_with("fall \"warning\" \"sudden_descent\""))
        .count();
    assert_eq!(warnings, 1, "{answered:?}");
}

fn sitting_down() -> Vec<(f64, Skeleton)> {
    let d = carebridge_datasets::readers::msr::read(&data().join("MSRDailyActivity3D")).unwrap();
    let r = d
        .recordings
        .iter()
        .find(|r| r.id.starts_with("a16_s05_e01"))
        .unwrap();
    r.bodies[0]
        .iter()
        .enumerate()
        .map(|(i, s)| (i as f64 / 30.0, s.clone()))
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_person_sitting_down_seen_by_a_tilted_azure_kinect_is_answered_as_on_a_kinect() {
    let (answered, [on_kinect, on_k4abt]) = assert_answered_alike(&sitting_down()).await;
    assert!(
        !on_kinect.is_empty() && !on_k4abt.is_empty(),
        "{on_kinect:?} against {on_k4abt:?}"
    );
    let postures: Vec<&str> = answered.iter().map(|(w, _)| w.as_str()).collect();
    assert!(
        postures[0].starts_with("posture \"standing\"")
            && postures[1].starts_with("posture \"sitting\""),
        "{postures:?}"
    );
}

#[test]
fn the_model_reads_the_same_joints() {
    // every model converts a body to its own skeleton model (the shipped ones to Kinect v1's
    // joints or fewer): from the levelled K4ABT wire, each joint within a millimetre of the
    // Kinect's, so the activity and interaction models read the same person
    for frames in [fall().clone(), sitting_down()] {
        let [_, k4abt] = both_wires(&frames);
        for ((_, s), (_, wire)) in frames.iter().zip(&k4abt) {
            let points = wire.iter().map(|j| [j[0], j[1], j[2]]).collect();
            let seen = Skeleton::new(SkeletonModel::K4abt32, points).unwrap();
            let read = seen.convert(SkeletonModel::KinectV1_20);
            for (a, b) in read.joints().iter().zip(s.joints()) {
                assert!(vec3::dist(*a, *b) < 1e-3, "{a:?} against {b:?}");
            }
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_k4abt_skeleton_sent_in_millimetres_is_refused_saying_so() {
    let (t, s) = &fall()[0];
    let raw: Vec<[f64; 4]> = as_the_sdk_reports(&k4abt_pose(s))
        .iter()
        .map(|(p, _)| [f64::from(p[0]), f64::from(p[1]), f64::from(p[2]), 1.0])
        .collect();
    let h = start(false, fast()).await;
    let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
    send(&mut ws, hello("k4abt_32", 30.0)).await;
    until(&mut ws, "welcome", S).await;
    let frame = json!({"type": "frame", "seq": 1, "t": t, "bodies": [{"id": 1, "joints": raw}]});
    send(&mut ws, frame.to_string()).await;
    let heard = until(&mut ws, "error", S).await;
    let error = heard.last().unwrap();
    assert_eq!(error["code"], "invalid_joint", "{error}");
    let message = error["message"].as_str().unwrap();
    assert!(
        message.contains("in metres") && message.contains("carebridge_robot::k4abt"),
        "{message}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_body_sent_with_y_down_is_an_unknown_posture_not_lying() {
    // the SDK's frame taken for the wire's (millimetres converted, x and y not turned): until
    // session 34 the person standing before the fall was answered "lying" at 1.00 from the
    // first frame on. (Lying on the floor after it is lying whichever way y points.)
    let head = |s: &Skeleton| s.joint(Joint::Head).unwrap()[1];
    let upright = head(&fall()[0].1);
    let descent = fall()
        .iter()
        .find(|(_, s)| head(s) < upright - 0.3)
        .map(|(t, _)| *t)
        .unwrap();
    let frames: Vec<(f64, Vec<[f64; 4]>)> = fall()
        .iter()
        .map(|(t, s)| {
            let joints = s.joints().iter().map(|p| [-p[0], -p[1], p[2], 1.0]);
            (*t, joints.collect())
        })
        .collect();
    let heard = answers("kinect_v1_20", &frames).await;
    // no posture is claimed while the person stands (the filter's change lags by up to 1 s)
    let claimed: Vec<&Value> = heard
        .iter()
        .filter(|m| m["type"] == "posture" && m["posture"] != "unknown")
        .filter(|m| m["t"].as_f64().unwrap() < descent - 1.0)
        .collect();
    assert!(
        claimed.is_empty(),
        "the descent at {descent:.2} s: {claimed:?}"
    );
    assert!(heard.iter().all(|m| m["type"] != "error"), "{heard:?}");
}
