//! The real roslibpy 2.x client (PyPI) speaks rosbridge v2 to the stream endpoint: it advertises
//! and publishes skeleton messages (and the wearable, the room, the resident and the end of the
//! stream) and subscribes to the results.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use carebridge_datasets::readers::cad60;
use common::*;
use std::process::Command;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_unmodified_roslibpy_robot_publishes_skeletons_and_gets_results() {
    carebridge_testkit::provide(carebridge_testkit::Tool::Roslibpy);
    let frames = cad60_skeletons("drinking water", 160);
    let h = start(false, carebridge_recognizer::RecognizerConfig::default()).await;
    // wait for an activity answer (the welcome names the activity model too)
    let results = roslibpy(&h, &frames, ACTIVITY).await;
    assert!(
        results.iter().any(|m| m["type"] == "welcome"),
        "{results:?}"
    );
    assert!(
        results
            .iter()
            .any(|m| m["type"] == "posture" && m["body"] == 1),
        "{results:?}"
    );
    let activity = results
        .iter()
        .find(|m| m["type"] == "activity")
        .unwrap_or_else(|| panic!("no activity in {results:?}"));
    assert!(
        activity["model"].as_str().unwrap().starts_with("activity-"),
        "{activity}"
    );
    // and the results were stored like any other robot's
    stored(&h).await;
    let q = h.everything();
    assert!(!h.store.activity_episodes(&q).await.unwrap().is_empty());
}

/// The first `frames` frames of CAD-60's first recording of `label`, as `carebridge/Skeleton`
/// messages at 30 fps.
fn cad60_skeletons(label: &str, frames: usize) -> Vec<serde_json::Value> {
    let d = cad60::read(&data().join("CAD-60")).unwrap();
    let r = d.recordings.iter().find(|r| r.label == label).unwrap();
    r.bodies[0][..frames]
        .iter()
        .enumerate()
        .map(|(i, s)| {
            serde_json::json!({
                "skeleton": "nite15", "fps": 30.0, "seq": i + 1, "t": i as f64 / 30.0,
                "bodies": [{ "id": 1, "joints": s.joints().iter().map(|p| [p[0], p[1], p[2], 1.0]).collect::<Vec<_>>() }],
            })
        })
        .collect()
}

/// What an activity answer's JSON contains, and no other message's.
const ACTIVITY: &str = "\"type\":\"activity\"";

/// Runs the roslibpy client on `items` until a result contains `wait_for`; its results.
async fn roslibpy(
    h: &Harness,
    items: &[serde_json::Value],
    wait_for: &str,
) -> Vec<serde_json::Value> {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("messages.json");
    std::fs::write(&file, serde_json::to_string(items).unwrap()).unwrap();
    let port = h.addr.rsplit(':').next().unwrap().to_string();
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/roslibpy_client.py");
    let (token, wait_for) = (h.token.clone(), wait_for.to_string());
    let out = tokio::task::spawn_blocking(move || {
        Command::new("python3")
            .args([script, &port, &token, file.to_str().unwrap(), &wait_for])
            .output()
            .unwrap()
    })
    .await
    .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_roslibpy_robot_publishes_sensor_msgs_imu_and_gets_fused_answers() {
    carebridge_testkit::provide(carebridge_testkit::Tool::Roslibpy);
    let d = carebridge_datasets::DatasetSpec::parse("utd", &data())
        .unwrap()
        .read()
        .unwrap();
    let mut trials: Vec<&carebridge_datasets::Recording> = d
        .recordings
        .iter()
        .filter(|r| r.subject == "s2" && r.label == "right hand wave")
        .collect();
    trials.sort_by_key(|r| r.id.clone());
    let mut items = vec![
        serde_json::json!({"topic": "/carebridge/wearable", "type": "carebridge/Wearable",
            "msg": {"sensor": "wrist-1", "body": 1}, "at": 0.0}),
        serde_json::json!({"topic": "/carebridge/room", "type": "carebridge/Room",
            "msg": {"t": 0.0, "room": "kitchen"}, "at": 0.0}),
    ];
    let (mut offset, mut seq) = (0.0, 0);
    for r in &trials[..2] {
        let fps = r.fps(d.fps);
        for (i, s) in r.bodies[0].iter().enumerate() {
            seq += 1;
            let t = offset + i as f64 / fps;
            items.push(serde_json::json!({"topic": "/carebridge/skeleton", "type": "carebridge/Skeleton", "at": t,
                "msg": {"skeleton": "kinect_v1_20", "fps": 20.0, "seq": seq, "t": t,
                    "bodies": [{ "id": 1, "joints": s.joints().iter().map(|p| [p[0], p[1], p[2], 1.0]).collect::<Vec<_>>() }]}}));
        }
        for s in &r.wearables[0].samples {
            let t = offset + s.t;
            let (secs, nsecs) = (t.floor() as i64, ((t - t.floor()) * 1e9) as i64);
            items.push(serde_json::json!({"topic": "/carebridge/imu/right_wrist", "type": "sensor_msgs/Imu", "at": t,
                "msg": {"header": {"stamp": {"secs": secs, "nsecs": nsecs}, "frame_id": "wrist-1"},
                    "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
                    "orientation_covariance": [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                    "angular_velocity": {"x": s.gyro[0].to_radians(), "y": s.gyro[1].to_radians(), "z": s.gyro[2].to_radians()},
                    "linear_acceleration": {"x": s.acc[0] * 9.80665, "y": s.acc[1] * 9.80665, "z": s.acc[2] * 9.80665}}}));
        }
        offset += r.frames() as f64 / fps + 0.05;
    }
    items.sort_by(|a, b| {
        a["at"]
            .as_f64()
            .unwrap()
            .total_cmp(&b["at"].as_f64().unwrap())
    });
    let config = carebridge_recognizer::RecognizerConfig {
        window_s: 3.0,
        hop_s: 0.5,
        ..Default::default()
    };
    let h = start_with(false, config, true).await;
    let results = roslibpy(&h, &items, "skeleton+inertial").await;
    let errors: Vec<&serde_json::Value> = results.iter().filter(|m| m["type"] == "error").collect();
    assert!(errors.is_empty(), "{errors:?}");
    let fused: Vec<&serde_json::Value> = results
        .iter()
        .filter(|m| m["type"] == "activity" && m["modalities"] == "skeleton+inertial")
        .collect();
    assert!(fused.len() >= 4, "fused answers all along: {results:?}");
    for a in &fused {
        assert!(
            a["model"].as_str().unwrap().starts_with("multimodal-"),
            "{a}"
        );
        assert_eq!(a["room"], "kitchen", "{a}");
        assert!(a["samples"].as_u64().unwrap() > 100, "{a}");
    }
    // No single window decides: which comes first depends on the session's random window
    // phase, and the first, starting at 0.06 s, was once answered "draw circle (counter
    // clockwise)" at 0.65 (a CI run). Over both trials 6 or 7 of 8 were right when measured;
    // at least half must be. (Streamed four trials long, 15 of 21 were right over this path
    // and 15 or 16 of 21 natively, the wrong ones "draw circle" at about 0.63 on both:
    // EVALUATION.md, "Live windows".)
    let right = fused
        .iter()
        .filter(|a| a["label"] == "right hand wave")
        .count();
    assert!(
        right * 2 >= fused.len(),
        "most fused answers are right: {right} of {}: {fused:?}",
        fused.len()
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_roslibpy_robot_that_publishes_the_end_hears_its_short_tracks_answer() {
    carebridge_testkit::provide(carebridge_testkit::Tool::Roslibpy);
    // 3 s of the person (less than a window), then the end of the stream
    let mut items = cad60_skeletons("brushing teeth", 90);
    items.push(
        serde_json::json!({"topic": "/carebridge/end", "type": "std_msgs/Empty",
        "msg": {}, "at": 0.0}),
    );
    let h = start(false, carebridge_recognizer::RecognizerConfig::default()).await;
    let results = roslibpy(&h, &items, ACTIVITY).await;
    let activities: Vec<&serde_json::Value> =
        results.iter().filter(|m| m["type"] == "activity").collect();
    assert_eq!(activities.len(), 1, "{results:?}");
    assert_eq!(activities[0]["frames"], 90, "{results:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_roslibpy_robot_names_the_resident_before_its_first_skeleton() {
    carebridge_testkit::provide(carebridge_testkit::Tool::Roslibpy);
    // two real people in view for 5 s; before any skeleton the robot says body 2 is the resident
    let d = cad60::read(&data().join("CAD-60")).unwrap();
    let (a, b) = (&d.recordings[0], &d.recordings[d.recordings.len() - 1]);
    assert_ne!(a.subject, b.subject);
    let joints = |s: &carebridge_har::Skeleton| {
        s.joints()
            .iter()
            .map(|p| [p[0], p[1], p[2], 1.0])
            .collect::<Vec<_>>()
    };
    let mut items = vec![serde_json::json!({"topic": "/carebridge/resident",
        "type": "carebridge/Resident", "msg": {"body": 2}, "at": 0.0})];
    for i in 0..150 {
        items.push(
            serde_json::json!({"topic": "/carebridge/skeleton", "type": "carebridge/Skeleton",
            "at": i as f64 / 30.0, "msg": {"skeleton": "nite15", "fps": 30.0, "seq": i + 1,
            "t": i as f64 / 30.0, "bodies": [
                {"id": 1, "joints": joints(&a.bodies[0][i])},
                {"id": 2, "joints": joints(&b.bodies[0][i])}]}}),
        );
    }
    items.push(
        serde_json::json!({"topic": "/carebridge/end", "type": "std_msgs/Empty",
        "msg": {}, "at": 5.0}),
    );
    let h = start(false, carebridge_recognizer::RecognizerConfig::default()).await;
    let results = roslibpy(&h, &items, ACTIVITY).await;
    let errors: Vec<&serde_json::Value> = results.iter().filter(|m| m["type"] == "error").collect();
    assert!(errors.is_empty(), "{errors:?}");
    stored(&h).await;
    let postures = h.store.posture_episodes(&h.everything()).await.unwrap();
    let mut whos: Vec<carebridge_proto::Who> = postures.iter().map(|e| e.who).collect();
    whos.sort_by_key(|w| w.as_str());
    whos.dedup();
    // without the naming, two people in view would be nobody's: `unknown`
    assert_eq!(
        whos,
        [
            carebridge_proto::Who::Resident,
            carebridge_proto::Who::Visitor
        ],
        "{postures:?}"
    );
}
