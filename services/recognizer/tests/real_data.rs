//! Real recordings streamed through the recognizer: postures, activities and episodes; a
//! synthesised fall stored before the robot hears of it; resuming a session; shutdown; models
//! activated while running. On SQLite and on Postgres.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use carebridge_datasets::readers::cad60;
use carebridge_har::Skeleton;
use carebridge_recognizer::RecognizerConfig;
use common::*;
use serde_json::{json, Value};
use std::sync::OnceLock;
use std::time::Duration;

const S: Duration = Duration::from_secs(20);

async fn stream_fall(ws: &mut Ws, frames: &[(f64, Skeleton)], first_seq: u64) {
    for (i, (t, s)) in frames.iter().enumerate() {
        send(ws, frame(first_seq + i as u64, *t, &[(1, s)])).await;
    }
}

/// Reads messages until a `fall` of `level`, checking the store has the alert when it arrives.
async fn expect_fall(h: &Harness, ws: &mut Ws, level: &str) -> Value {
    let seen = until(ws, "fall", S).await;
    let fall = seen.last().unwrap().clone();
    assert_eq!(fall["level"], level, "{fall}");
    let id: uuid::Uuid = fall["alert"].as_str().unwrap().parse().unwrap();
    let stored = h
        .store
        .alert(id)
        .await
        .unwrap()
        .expect("stored before the robot was told");
    // The store may already hold the escalation that the robot is about to hear of next, never
    // less than what the robot was told.
    let told_emergency = level == "emergency";
    assert!(
        !told_emergency || stored.level == carebridge_proto::AlertLevel::Emergency,
        "told {level}, stored {:?}",
        stored.level
    );
    assert_eq!(stored.person_id, h.person_id);
    assert!(stored.model.starts_with("posture-"), "{}", stored.model);
    fall
}

async fn a_fall_is_stored_before_the_robot_hears_of_it(postgres: bool) {
    let h = start(postgres, fast()).await;
    let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
    send(&mut ws, hello("kinect_v1_20", 30.0)).await;
    until(&mut ws, "welcome", S).await;
    stream_fall(&mut ws, fall(), 1).await;
    let warning = expect_fall(&h, &mut ws, "warning").await;
    // between the warning and the emergency the person is on the floor: no daily activity is
    // answered for a window that begins after the warning
    let warned_t = warning["t"].as_f64().unwrap();
    let between = until(&mut ws, "fall", S).await;
    let emergency = between.last().unwrap().clone();
    assert_eq!(emergency["level"], "emergency", "{emergency}");
    let late: Vec<&Value> = between
        .iter()
        .filter(|m| m["type"] == "activity" && m["start_t"].as_f64().unwrap() > warned_t - 1.0)
        .collect();
    assert!(late.is_empty(), "activities of a fallen person: {late:?}");
    assert_eq!(
        warning["alert"], emergency["alert"],
        "the emergency escalates the same alert"
    );
    let all = all_alerts(&h).await;
    assert_eq!(all.len(), 1, "one fall, one alert");
}

async fn a_resumed_session_continues_without_duplicates(postgres: bool) {
    let h = start(postgres, fast()).await;
    let frames = fall();
    let cut = frames
        .iter()
        .position(|(t, _)| *t > frames[0].0 + 6.0)
        .unwrap();
    let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
    send(&mut ws, hello("kinect_v1_20", 30.0)).await;
    let welcome = until(&mut ws, "welcome", S).await.pop().unwrap();
    let session = welcome["session"].as_str().unwrap().to_string();
    stream_fall(&mut ws, &frames[..cut], 1).await;
    let warning = expect_fall(&h, &mut ws, "warning").await;
    drop(ws); // the connection breaks
    tokio::time::sleep(Duration::from_millis(300)).await;
    let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
    send(
        &mut ws,
        json!({"type":"hello","skeleton":"kinect_v1_20","fps":30,"resume":session}).to_string(),
    )
    .await;
    let welcome = until(&mut ws, "welcome", S).await.pop().unwrap();
    assert_eq!(
        (welcome["session"].as_str(), welcome["resumed"].as_bool()),
        (Some(session.as_str()), Some(true))
    );
    // a robot that re-sends its last frames has them refused, not counted twice
    send(
        &mut ws,
        frame(cut as u64, frames[cut - 1].0, &[(1, &frames[cut - 1].1)]),
    )
    .await;
    let refused = until(&mut ws, "error", S).await.pop().unwrap();
    assert_eq!(refused["code"], "seq_not_increasing");
    stream_fall(&mut ws, &frames[cut..], cut as u64 + 1).await;
    let emergency = expect_fall(&h, &mut ws, "emergency").await;
    assert_eq!(
        warning["alert"], emergency["alert"],
        "the resumed session escalates the alert it raised"
    );
    drop(ws);
    stored(&h).await;
    let all = all_alerts(&h).await;
    assert_eq!(all.len(), 1);
    let q = h.everything();
    let postures = h.store.posture_episodes(&q).await.unwrap();
    let mut starts: Vec<i64> = postures.iter().map(|p| p.start_at).collect();
    let n = starts.len();
    starts.dedup();
    assert_eq!(starts.len(), n, "no duplicated posture episodes");
    assert!(
        postures
            .iter()
            .any(|p| p.posture == carebridge_proto::PostureLabel::Lying),
        "{postures:?}"
    );
}

/// CAD-60, read once per test binary.
fn cad60_data() -> &'static carebridge_datasets::Dataset {
    static CAD60: OnceLock<carebridge_datasets::Dataset> = OnceLock::new();
    CAD60.get_or_init(|| cad60::read(&data().join("CAD-60")).unwrap())
}

async fn real_recordings_get_postures_activities_and_episodes(postgres: bool) {
    let d = cad60_data();
    let h = start(postgres, fast()).await;
    let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
    send(&mut ws, hello("nite15", 30.0)).await;
    let welcome = until(&mut ws, "welcome", S).await.pop().unwrap();
    let activity_model = welcome["models"]["activity"].as_str().unwrap().to_string();
    let r = d
        .recordings
        .iter()
        .find(|r| r.label == "brushing teeth")
        .unwrap();
    let n = r.frames().min(300);
    for (i, s) in r.bodies[0][..n].iter().enumerate() {
        send(&mut ws, frame(i as u64 + 1, i as f64 / 30.0, &[(7, s)])).await;
    }
    let mut activities = Vec::new();
    let mut postures = Vec::new();
    while activities.len() < 3 {
        let m = next(&mut ws, S).await.expect("answers keep coming");
        match m["type"].as_str() {
            Some("activity") => activities.push(m),
            Some("posture") => postures.push(m),
            _ => {}
        }
    }
    assert!(
        !postures.is_empty() && postures[0]["body"] == 7 && postures[0]["posture"] == "standing",
        "{postures:?}"
    );
    let classes: Vec<String> = d.recordings.iter().map(|r| r.label.clone()).collect();
    for a in &activities {
        assert!(
            classes.contains(&a["label"].as_str().unwrap().to_string()),
            "{a}"
        );
        assert_eq!(a["model"], activity_model.as_str());
        assert!(
            a["end_t"].as_f64().unwrap() - a["start_t"].as_f64().unwrap() > 3.5,
            "a window of about 4 s: {a}"
        );
        // body 7 is in every frame: the answer rests on every frame of the window
        let span = a["end_t"].as_f64().unwrap() - a["start_t"].as_f64().unwrap();
        let frames = a["frames"].as_u64().unwrap();
        assert_eq!(frames, (span * 30.0).round() as u64 + 1, "{a}");
    }
    drop(ws);
    stored(&h).await;
    let q = h.everything();
    let episodes = h.store.activity_episodes(&q).await.unwrap();
    assert!(!episodes.is_empty() && episodes.len() <= activities.len().max(episodes.len()));
    assert!(
        episodes
            .iter()
            .all(|e| e.model == activity_model && e.end_at > e.start_at),
        "{episodes:?}"
    );
    assert!(!h.store.posture_episodes(&q).await.unwrap().is_empty());
}

/// The shipped activity model has an open set: on a recording of another dataset (another
/// sensor, room and people) with an activity it never trained on, it says `unknown`, and its
/// confidence is not a constant.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_activity_never_trained_on_is_unknown_and_confidence_varies() {
    let d = carebridge_datasets::readers::msr::read(&data().join("MSRDailyActivity3D")).unwrap();
    let h = start(false, fast()).await;
    let mut answers = Vec::new();
    for label in ["lie down on sofa", "play guitar"] {
        let r = d.recordings.iter().find(|r| r.label == label).unwrap();
        let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
        send(&mut ws, hello("kinect_v1_20", 30.0)).await;
        until(&mut ws, "welcome", S).await;
        for (i, s) in r.bodies[0].iter().enumerate() {
            send(&mut ws, frame(i as u64 + 1, i as f64 / 30.0, &[(1, s)])).await;
        }
        // every window of the recording is answered within a quiet spell of 3 s
        while let Some(m) = next(&mut ws, Duration::from_secs(3)).await {
            if m["type"] == "activity" {
                answers.push((
                    label,
                    m["label"].as_str().unwrap().to_string(),
                    m["confidence"].as_f64().unwrap(),
                ));
            }
        }
    }
    assert!(
        answers
            .iter()
            .any(|(l, a, _)| *l == "lie down on sofa" && a == "unknown"),
        "{answers:?}"
    );
    let mut confidences: Vec<i64> = answers
        .iter()
        .map(|a| (a.2 * 100.0).round() as i64)
        .collect();
    confidences.sort_unstable();
    confidences.dedup();
    assert!(confidences.len() >= 3, "{answers:?}");
    assert!(answers.iter().all(|a| a.2 < 0.995), "{answers:?}");
}

/// The postures of a real recording, posture on every frame, from a server with `config`; and
/// how many posture jobs went to the inference pool.
async fn postures_of(
    recording: &[Skeleton],
    config: RecognizerConfig,
) -> (Vec<(u64, String, f64)>, u64) {
    let h = start(false, config).await;
    let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
    send(
        &mut ws,
        json!({"type": "hello", "skeleton": "nite15", "fps": 30.0, "posture_every_frame": true})
            .to_string(),
    )
    .await;
    until(&mut ws, "welcome", S).await;
    for (i, s) in recording.iter().enumerate() {
        send(&mut ws, frame(i as u64 + 1, i as f64 / 30.0, &[(1, s)])).await;
    }
    let mut postures = Vec::new();
    while postures.len() < recording.len() {
        let m = next(&mut ws, S).await.expect("a posture for every frame");
        if m["type"] == "posture" {
            postures.push((
                m["seq"].as_u64().unwrap(),
                m["posture"].as_str().unwrap().to_string(),
                m["confidence"].as_f64().unwrap(),
            ));
        }
    }
    let metrics = h.metrics.render();
    let on_pool = metrics
        .lines()
        .find_map(|l| l.strip_prefix("carebridge_recognizer_pool_jobs_total{kind=\"posture\"} "))
        .map_or(0, |n| n.parse().unwrap());
    (postures, on_pool)
}

/// Per-frame posture runs in the session's task by default; `posture_on_pool` moves it to the
/// inference pool. Both give the same answer for every frame of a real recording (a lying and a
/// standing recording, so that more than one posture is seen).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn posture_on_the_pool_answers_as_posture_in_the_session_task() {
    static CAD60: OnceLock<carebridge_datasets::Dataset> = OnceLock::new();
    let d = CAD60.get_or_init(|| cad60::read(&data().join("CAD-60")).unwrap());
    let mut recording: Vec<Skeleton> = Vec::new();
    for label in ["relaxing on couch", "brushing teeth"] {
        let r = d.recordings.iter().find(|r| r.label == label).unwrap();
        recording.extend(r.bodies[0][..100].iter().cloned());
    }
    let inline = postures_of(&recording, fast()).await;
    let on_pool = postures_of(
        &recording,
        RecognizerConfig {
            posture_on_pool: true,
            ..fast()
        },
    )
    .await;
    let n = recording.len() as u64;
    assert_eq!(
        (inline.0.len() as u64, inline.1),
        (n, 0),
        "in the session's task"
    );
    assert_eq!(on_pool.1, n, "every frame's posture went to the pool");
    assert_eq!(inline.0, on_pool.0);
    let kinds: std::collections::BTreeSet<&str> =
        inline.0.iter().map(|(_, p, _)| p.as_str()).collect();
    assert!(kinds.len() >= 2, "{kinds:?}");
}

/// A whole real recording streamed: the stored posture episodes are few, have real durations,
/// and add up to the recording's length (within 5 %), and the robot is told of few changes.
async fn stored_posture_minutes_add_up_to_the_recording(postgres: bool) {
    static CAD60: OnceLock<carebridge_datasets::Dataset> = OnceLock::new();
    let d = CAD60.get_or_init(|| cad60::read(&data().join("CAD-60")).unwrap());
    // a seated recording of about a minute
    let r = d
        .recordings
        .iter()
        .find(|r| r.label == "working on computer")
        .unwrap();
    let n = r.frames();
    let h = start(postgres, fast()).await;
    let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
    send(&mut ws, hello("nite15", 30.0)).await;
    until(&mut ws, "welcome", S).await;
    for (i, s) in r.bodies[0].iter().enumerate() {
        send(&mut ws, frame(i as u64 + 1, i as f64 / 30.0, &[(1, s)])).await;
    }
    let mut told = 0;
    while let Some(m) = next(&mut ws, Duration::from_secs(2)).await {
        if m["type"] == "posture" {
            told += 1;
        }
    }
    h.shutdown.cancel();
    let q = h.everything();
    tokio::time::timeout(S, h.served).await.unwrap().unwrap();
    let episodes = h.store.posture_episodes(&q).await.unwrap();
    let stored_ms: i64 = episodes.iter().map(|e| e.end_at - e.start_at).sum();
    let duration_ms = ((n - 1) as f64 / 30.0 * 1000.0) as i64;
    eprintln!(
        "{} frames ({duration_ms} ms): {} episodes, {stored_ms} ms stored, {told} posture messages",
        n,
        episodes.len()
    );
    assert!(
        (stored_ms - duration_ms).abs() as f64 <= 0.05 * duration_ms as f64,
        "stored {stored_ms} ms of postures for a {duration_ms} ms recording: {episodes:?}"
    );
    assert!(episodes.len() <= 3, "{episodes:?}");
    assert!(episodes.iter().all(|e| e.end_at > e.start_at));
    let minutes = duration_ms as f64 / 60_000.0;
    assert!(
        f64::from(told) <= 1.0 + minutes * 2.0,
        "{told} posture messages in {minutes:.1} min"
    );
}

/// A robot that reconnects before the server has noticed its old connection is gone resumes on
/// the new one: the old connection hands the session over (and is closed), and the session
/// continues exactly (its stream position came over: the last frame again is refused).
async fn a_session_resumed_while_its_old_connection_is_open_is_handed_over(postgres: bool) {
    let h = start(postgres, fast()).await;
    let frames = fall();
    let mut first = connect(&h, Some(&h.token), true).await.unwrap();
    send(&mut first, hello("kinect_v1_20", 30.0)).await;
    let welcome = until(&mut first, "welcome", S).await.pop().unwrap();
    let session = welcome["session"].as_str().unwrap().to_string();
    stream_fall(&mut first, &frames[..60], 1).await;
    // the pong comes after every frame before it was handled
    send(&mut first, json!({"type": "ping", "nonce": 1}).to_string()).await;
    until(&mut first, "pong", S).await;
    let mut second = connect(&h, Some(&h.token), true).await.unwrap();
    send(
        &mut second,
        json!({"type":"hello","skeleton":"kinect_v1_20","fps":30,"resume":session}).to_string(),
    )
    .await;
    let welcome = until(&mut second, "welcome", S).await.pop().unwrap();
    assert_eq!(
        (welcome["session"].as_str(), welcome["resumed"].as_bool()),
        (Some(session.as_str()), Some(true))
    );
    let closed = until(&mut first, "close", S).await.pop().unwrap();
    assert_eq!(
        closed["close"], 1000,
        "the old connection is closed normally"
    );
    send(&mut second, frame(60, frames[59].0, &[(1, &frames[59].1)])).await;
    let refused = until(&mut second, "error", S).await.pop().unwrap();
    assert_eq!(
        refused["code"], "seq_not_increasing",
        "the state was handed over"
    );
    send(&mut second, frame(61, frames[60].0, &[(1, &frames[60].1)])).await;
    send(&mut second, json!({"type": "ping", "nonce": 2}).to_string()).await;
    let after = until(&mut second, "pong", S).await;
    assert!(
        after.iter().all(|m| m["type"] != "error"),
        "the next frame is accepted: {after:?}"
    );
}

macro_rules! on_both {
    ($($name:ident),*) => {
        mod on_sqlite { $( #[tokio::test(flavor = "multi_thread", worker_threads = 2)] async fn $name() { super::$name(false).await } )* }
        mod on_postgres { $( #[tokio::test(flavor = "multi_thread", worker_threads = 2)] async fn $name() { super::$name(true).await } )* }
    };
}

on_both!(
    a_fall_is_stored_before_the_robot_hears_of_it,
    a_session_resumed_while_its_old_connection_is_open_is_handed_over,
    a_resumed_session_continues_without_duplicates,
    real_recordings_get_postures_activities_and_episodes,
    stored_posture_minutes_add_up_to_the_recording
);

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn shutdown_finishes_windows_flushes_results_and_closes_with_1001() {
    let h = start(false, fast()).await;
    let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
    send(&mut ws, hello("nite15", 30.0)).await;
    until(&mut ws, "welcome", S).await;
    // A recording in which nobody falls: while a fall is open no activity is recognised, so a
    // fall clip would make the first activity depend on the session's window phase.
    let r = cad60_data()
        .recordings
        .iter()
        .find(|r| r.label == "brushing teeth")
        .unwrap();
    for (i, s) in r.bodies[0][..r.frames().min(200)].iter().enumerate() {
        send(&mut ws, frame(i as u64 + 1, i as f64 / 30.0, &[(1, s)])).await;
    }
    until(&mut ws, "activity", S).await;
    h.shutdown.cancel();
    let closing = until(&mut ws, "close", S).await;
    assert_eq!(closing.last().unwrap()["close"], 1001, "going away");
    let q = h.everything();
    tokio::time::timeout(S, h.served).await.unwrap().unwrap();
    assert!(
        !h.store.activity_episodes(&q).await.unwrap().is_empty(),
        "results flushed at shutdown"
    );
    assert!(!h.store.posture_episodes(&q).await.unwrap().is_empty());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_activated_model_is_picked_up_and_a_broken_one_leaves_the_old_serving() {
    let h = start(
        false,
        RecognizerConfig {
            model_poll_s: 0.1,
            ..fast()
        },
    )
    .await;
    async fn serving(h: &Harness) -> String {
        let mut ws = connect(h, Some(&h.token), true).await.unwrap();
        send(&mut ws, hello("nite15", 30.0)).await;
        let w = until(&mut ws, "welcome", S).await.pop().unwrap();
        w["models"]["posture"].as_str().unwrap().to_string()
    }
    let original = serving(&h).await;
    let bytes = std::fs::read(repo().join("models/posture.json.xz")).unwrap();
    let mut file = carebridge_har::modelfile::ModelFile::from_bytes(&bytes).unwrap();
    file.version = "posture-v2".into();
    let v2 = file.to_json().unwrap().into_bytes();
    carebridge_store::testing::push_active_model(h.store.as_ref(), "posture", "posture-v2", v2)
        .await;
    let mut now = original.clone();
    for _ in 0..50 {
        now = serving(&h).await;
        if now == "posture-v2" {
            break;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    assert_eq!(
        now, "posture-v2",
        "picked up without a restart (was {original})"
    );
    let broken = b"{\"format\":\"carebridge-model\",\"format_version\":1,\"truncated".to_vec();
    carebridge_store::testing::push_active_model(
        h.store.as_ref(),
        "posture",
        "posture-broken",
        broken,
    )
    .await;
    let mut failures = String::new();
    for _ in 0..50 {
        failures = h.metrics.render();
        if failures.contains("carebridge_recognizer_model_load_failures_total 1") {
            break;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    assert!(
        failures.contains("carebridge_recognizer_model_load_failures_total 1"),
        "{failures}"
    );
    assert_eq!(
        serving(&h).await,
        "posture-v2",
        "the broken model left the old one serving"
    );
}
