//! The real roslibpy 2.x client (PyPI) speaks rosbridge v2 to the stream endpoint: it advertises
//! and publishes skeleton messages and subscribes to the results.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use carebridge_datasets::readers::cad60;
use common::*;
use std::process::Command;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_unmodified_roslibpy_robot_publishes_skeletons_and_gets_results() {
    carebridge_testkit::provide(carebridge_testkit::Tool::Roslibpy);
    let d = cad60::read(&data().join("CAD-60")).unwrap();
    let r = d
        .recordings
        .iter()
        .find(|r| r.label == "drinking water")
        .unwrap();
    let frames: Vec<serde_json::Value> = r.bodies[0][..160]
        .iter()
        .enumerate()
        .map(|(i, s)| {
            serde_json::json!({
                "skeleton": "nite15", "fps": 30.0, "seq": i + 1, "t": i as f64 / 30.0,
                "bodies": [{ "id": 1, "joints": s.joints().iter().map(|p| [p[0], p[1], p[2], 1.0]).collect::<Vec<_>>() }],
            })
        })
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("frames.json");
    std::fs::write(&file, serde_json::to_string(&frames).unwrap()).unwrap();
    let h = start(false, carebridge_recognizer::RecognizerConfig::default()).await;
    let port = h.addr.rsplit(':').next().unwrap().to_string();
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/roslibpy_client.py");
    let token = h.token.clone();
    let out = tokio::task::spawn_blocking(move || {
        Command::new("python3")
            .args([script, &port, &token, file.to_str().unwrap()])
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
    let results: Vec<serde_json::Value> = stdout
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert!(results.iter().any(|m| m["type"] == "welcome"), "{stdout}");
    assert!(
        results
            .iter()
            .any(|m| m["type"] == "posture" && m["body"] == 1),
        "{stdout}"
    );
    let activity = results
        .iter()
        .find(|m| m["type"] == "activity")
        .unwrap_or_else(|| panic!("no activity in {stdout}"));
    assert!(
        activity["model"].as_str().unwrap().starts_with("activity-"),
        "{activity}"
    );
    // and the results were stored like any other robot's
    stored(&h).await;
    let q = carebridge_store::RangeQuery {
        person_id: h.person_id,
        from: 0,
        to: i64::MAX,
        after_id: 0,
        limit: 100,
    };
    assert!(!h.store.activity_episodes(&q).await.unwrap().is_empty());
}
