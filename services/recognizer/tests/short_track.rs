//! A body seen for less than a window still gets an answer: a person the camera loses after 3 s
//! (a real CAD-60 recording's first 90 frames, then frames with nobody) gets one activity answer
//! from those 90 frames; a stream that ends after 3 s with `end` has its answer sent before the
//! server closes; and one that just closes has its answer stored.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use carebridge_datasets::readers::cad60;
use common::*;
use std::time::Duration;

const S: Duration = Duration::from_secs(20);

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_body_lost_before_its_first_window_is_answered_from_what_was_seen() {
    let d = cad60::read(&data().join("CAD-60")).unwrap();
    let r = d
        .recordings
        .iter()
        .find(|r| r.label == "brushing teeth")
        .unwrap();
    let seen = &r.bodies[0][..90];
    let h = start(false, fast()).await;
    let classes: Vec<&str> = d.recordings.iter().map(|r| r.label.as_str()).collect();

    // 3 s of the person, then 2 s of frames in which the camera sees nobody
    let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
    send(&mut ws, hello("nite15", 30.0)).await;
    until(&mut ws, "welcome", S).await;
    for (i, s) in seen.iter().enumerate() {
        send(&mut ws, frame(i as u64 + 1, i as f64 / 30.0, &[(1, s)])).await;
    }
    for i in 90..150 {
        send(&mut ws, frame(i + 1, i as f64 / 30.0, &[])).await;
    }
    let mut activities: Vec<serde_json::Value> = Vec::new();
    while let Some(m) = next(&mut ws, Duration::from_secs(3)).await {
        if m["type"] == "activity" {
            activities.push(m);
        }
    }
    assert_eq!(
        activities.len(),
        1,
        "one answer for the track: {activities:?}"
    );
    let a = &activities[0];
    assert_eq!(a["body"], 1, "{a}");
    assert_eq!(a["frames"], 90, "the frames the body was seen in: {a}");
    assert!(a["end_t"].as_f64().unwrap() < 3.0, "{a}");
    let label = a["label"].as_str().unwrap();
    assert!(label == "unknown" || classes.contains(&label), "{a}");
    drop(ws);

    // a stream that says `end` after 3 s: the robot hears the track's answer, then the close
    let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
    send(&mut ws, hello("nite15", 30.0)).await;
    until(&mut ws, "welcome", S).await;
    for (i, s) in seen.iter().enumerate() {
        send(&mut ws, frame(i as u64 + 1, i as f64 / 30.0, &[(1, s)])).await;
    }
    send(&mut ws, serde_json::json!({"type": "end"}).to_string()).await;
    let mut after_end = Vec::new();
    while let Some(m) = next(&mut ws, S).await {
        let closed = m.get("close").is_some();
        after_end.push(m);
        if closed {
            break;
        }
    }
    let answers: Vec<&serde_json::Value> = after_end
        .iter()
        .filter(|m| m["type"] == "activity")
        .collect();
    assert_eq!(answers.len(), 1, "{after_end:?}");
    assert_eq!(answers[0]["frames"], 90, "{after_end:?}");
    assert_eq!(
        after_end.last().unwrap()["close"],
        1000,
        "the answer, then a normal close: {after_end:?}"
    );
    drop(ws);

    // a stream that ends after 3 s: its track is answered at the end and stored
    stored(&h).await;
    let q = h.everything();
    let before = h.store.activity_episodes(&q).await.unwrap().len();
    let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
    send(&mut ws, hello("nite15", 30.0)).await;
    until(&mut ws, "welcome", S).await;
    for (i, s) in seen.iter().enumerate() {
        send(&mut ws, frame(i as u64 + 1, i as f64 / 30.0, &[(1, s)])).await;
    }
    send(
        &mut ws,
        serde_json::json!({"type": "ping", "nonce": 1}).to_string(),
    )
    .await;
    until(&mut ws, "pong", S).await;
    ws.close(None).await.unwrap();
    let mut episodes = Vec::new();
    for _ in 0..100 {
        episodes = h.store.activity_episodes(&q).await.unwrap();
        if episodes.len() > before {
            break;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    assert_eq!(episodes.len(), before + 1, "{episodes:?}");
}
