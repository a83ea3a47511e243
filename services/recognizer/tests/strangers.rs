//! Two people in one room who are not interacting get `no interaction`, not a made-up
//! interaction: two real CAD-60 people on a couch, a metre apart, streamed together over a real
//! socket to the shipped interaction model; and a real SBU hug, streamed the same way, is still
//! a hug. Before the `no interaction` class the couch pair was "exchanging object" at 0.50 in
//! every window.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use carebridge_datasets::readers::{cad60, sbu};
use carebridge_datasets::strangers::{floor, mean_torso};
use carebridge_har::Skeleton;
use common::*;
use serde_json::{json, Value};
use std::time::Duration;

const S: Duration = Duration::from_secs(20);

/// The interaction answers to `pair` (two bodies' frames, ids 1 and 2) streamed at `fps`, after
/// the robot says `end`.
async fn interactions(h: &Harness, pair: [&[Skeleton]; 2], fps: f64) -> Vec<Value> {
    let mut ws = connect(h, Some(&h.token), true).await.unwrap();
    send(&mut ws, hello("nite15", fps)).await;
    until(&mut ws, "welcome", S).await;
    for (i, (a, b)) in pair[0].iter().zip(pair[1]).enumerate() {
        send(
            &mut ws,
            frame(i as u64 + 1, i as f64 / fps, &[(1, a), (2, b)]),
        )
        .await;
    }
    send(&mut ws, json!({"type": "end"}).to_string()).await;
    let mut out = Vec::new();
    while let Some(m) = next(&mut ws, S).await {
        if m.get("close").is_some() {
            break;
        }
        if m["type"] == "interaction" {
            out.push(m);
        }
    }
    out
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_people_on_a_couch_are_not_interacting_and_a_hug_is_still_a_hug() {
    let cad = cad60::read(&data().join("CAD-60")).unwrap();
    let first = |label: &str, subject: &str| -> Vec<Skeleton> {
        let r = cad
            .recordings
            .iter()
            .find(|r| r.label == label && r.subject == subject)
            .unwrap();
        r.bodies[0][..300].to_vec()
    };
    let talking = first("talking on couch", "data2");
    let relaxing = first("relaxing on couch", "data3");
    // the second person a metre to the first's side, on the same floor
    let (a, b) = (mean_torso(&talking), mean_torso(&relaxing));
    let lift = floor(&talking) - floor(&relaxing);
    let beside: Vec<Skeleton> = relaxing
        .iter()
        .map(|s| s.map_points(|p| [p[0] - b[0] + a[0] + 1.0, p[1] + lift, p[2] - b[2] + a[2]]))
        .collect();
    let h = start(false, fast()).await;

    let answers = interactions(&h, [&talking, &beside], 30.0).await;
    assert!(answers.len() >= 8, "10 s of a pair: {answers:?}");
    let none = answers
        .iter()
        .filter(|a| a["label"] == "no interaction")
        .count();
    // measured: every window
    assert!(
        none * 10 >= answers.len() * 8,
        "{none} of {} windows no interaction: {answers:?}",
        answers.len()
    );
    for a in &answers {
        let label = a["label"].as_str().unwrap();
        if label != "no interaction" && label != "unknown" {
            assert!(a["confidence"].as_f64().unwrap() < 0.9, "sure of {a}");
        }
    }
    stored(&h).await;
    let episodes = h.store.interaction_episodes(&h.everything()).await.unwrap();
    assert!(
        episodes.iter().any(|e| e.label == "no interaction"),
        "{episodes:?}"
    );

    let d = sbu::read(&data().join("SBU-Kinect-Interaction")).unwrap();
    let hug = d.recordings.iter().find(|r| r.label == "hugging").unwrap();
    let answers = interactions(&h, [&hug.bodies[0], &hug.bodies[1]], 15.0).await;
    assert!(
        answers.iter().any(|a| a["label"] == "hugging"),
        "{answers:?}"
    );
}
