//! Joints the tracker could not place, over a real socket. Kinect drivers and many exporters
//! send such a joint as 0, 0, 0: a head at the camera. Real people lying down on the sofa
//! (MSRDailyActivity3D's s07 and s09) whose head blinks out for two frames raised a fall warning
//! until session 33; now a joint without a position goes with its nearest joint, so the blink
//! is nothing. And a fall whose head and shoulders the tracker loses as the person goes down is
//! still warned at the same time: the body is neither refused nor taken for gone.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use carebridge_har::{Joint, Skeleton, SkeletonModel};
use common::*;
use serde_json::{json, Value};
use std::time::Duration;

const S: Duration = Duration::from_secs(20);

/// A frame of one body with the joints in `lost` sent as 0, 0, 0 at confidence 0.
fn frame_losing(seq: u64, t: f64, s: &Skeleton, lost: &[usize]) -> String {
    let mut v: Value = serde_json::from_str(&frame(seq, t, &[(1, s)])).unwrap();
    for &j in lost {
        v["bodies"][0]["joints"][j] = json!([0.0, 0.0, 0.0, 0.0]);
    }
    v.to_string()
}

/// Streams the frames, losing `lost` joints in the frames `lose` says, then pings: every message
/// heard until the pong.
async fn stream(
    frames: &[(f64, Skeleton)],
    lost: &[usize],
    lose: impl Fn(usize) -> bool,
) -> Vec<Value> {
    let h = start(false, fast()).await;
    let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
    send(&mut ws, hello("kinect_v1_20", 30.0)).await;
    until(&mut ws, "welcome", S).await;
    for (i, (t, s)) in frames.iter().enumerate() {
        let joints: &[usize] = if lose(i) { lost } else { &[] };
        send(&mut ws, frame_losing(1 + i as u64, *t, s, joints)).await;
    }
    send(&mut ws, json!({"type": "ping", "nonce": 1}).to_string()).await;
    let mut heard = until(&mut ws, "pong", S).await;
    // a warning is announced once stored, and can come just after the pong
    while let Some(m) = next(&mut ws, Duration::from_millis(500)).await {
        heard.push(m);
    }
    heard
}

fn head() -> usize {
    SkeletonModel::KinectV1_20.index_of(Joint::Head).unwrap()
}

/// The head, the shoulders' centre and both shoulders.
fn upper_body() -> Vec<usize> {
    [
        Joint::Head,
        Joint::Neck,
        Joint::LeftShoulder,
        Joint::RightShoulder,
    ]
    .map(|j| SkeletonModel::KinectV1_20.index_of(j).unwrap())
    .to_vec()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_head_that_blinks_out_while_lying_on_the_sofa_is_no_fall() {
    let d = carebridge_datasets::readers::msr::read(&data().join("MSRDailyActivity3D")).unwrap();
    for id in ["a12_s07_e01", "a12_s09_e01"] {
        let r = d.recordings.iter().find(|r| r.id.starts_with(id)).unwrap();
        let frames: Vec<(f64, Skeleton)> = r.bodies[0]
            .iter()
            .enumerate()
            .map(|(i, s)| (i as f64 / 30.0, s.clone()))
            .collect();
        // two frames in every second from the second on: the head at the camera
        let heard = stream(&frames, &[head()], |i| i >= 30 && i % 30 < 2).await;
        let falls: Vec<&Value> = heard.iter().filter(|m| m["type"] == "fall").collect();
        assert!(falls.is_empty(), "{id}: {falls:?}");
        let postures: Vec<&Value> = heard.iter().filter(|m| m["type"] == "posture").collect();
        assert!(!postures.is_empty(), "{id}: the body was seen");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_fall_whose_upper_body_the_tracker_loses_on_the_way_down_is_warned() {
    let frames = fall();
    let y = |s: &Skeleton| s.joints()[head()][1];
    let upright = y(&frames[0].1);
    let going_down = frames
        .iter()
        .position(|(_, s)| y(s) < upright - 0.3)
        .expect("the head goes down");
    let lost_from = going_down.saturating_sub(15);
    let heard = stream(frames, &upper_body(), |i| i >= lost_from).await;
    let warning = heard
        .iter()
        .find(|m| m["type"] == "fall")
        .unwrap_or_else(|| panic!("no warning: {heard:?}"));
    assert_eq!(warning["level"], "warning", "{warning}");
    let t = warning["t"].as_f64().unwrap();
    let down_t = frames[going_down].0;
    assert!(
        (down_t - 1.0..=down_t + 2.5).contains(&t),
        "warned at {t:.2} s; the head went down at {down_t:.2} s"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_body_sent_with_no_joint_placed_is_not_in_the_frame() {
    let frames = fall();
    let h = start(false, fast()).await;
    let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
    send(&mut ws, hello("kinect_v1_20", 30.0)).await;
    until(&mut ws, "welcome", S).await;
    for (i, (t, s)) in frames[..150].iter().enumerate() {
        let mut v: Value =
            serde_json::from_str(&frame(1 + i as u64, *t, &[(1, s), (2, s)])).unwrap();
        v["bodies"][1]["joints"] = json!(vec![[0.0, 0.0, 0.0, 0.0]; 20]);
        send(&mut ws, v.to_string()).await;
    }
    send(&mut ws, json!({"type": "ping", "nonce": 1}).to_string()).await;
    let heard = until(&mut ws, "pong", S).await;
    assert!(
        heard
            .iter()
            .any(|m| m["type"] == "posture" && m["body"] == 1),
        "{heard:?}"
    );
    // before session 33 the phantom at the camera was in view: an interaction with it
    let names_2 = |m: &Value| {
        m["body"] == 2
            || m["bodies"]
                .as_array()
                .is_some_and(|b| b.contains(&json!(2)))
    };
    assert!(
        heard.iter().all(|m| !names_2(m) && m["type"] != "error"),
        "body 2 was never placed: {heard:?}"
    );
}
