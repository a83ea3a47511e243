//! "Are you OK?": after a fall warning the robot asks the person and answers with `fall_check`
//! (`ok` resolves the alert, by the person; `help` escalates at once; no answer within
//! `fall.ask_timeout_s` escalates), over a real socket on SQLite and Postgres, natively and
//! through rosbridge's topic.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use carebridge_har::fall::FallSettings;
use carebridge_proto::stream::StreamLimits;
use carebridge_proto::{AlertLevel, AlertState};
use carebridge_recognizer::RecognizerConfig;
use common::*;
use serde_json::{json, Value};
use std::time::Duration;

const S: Duration = Duration::from_secs(20);

fn config(ask_timeout_s: f64) -> RecognizerConfig {
    RecognizerConfig {
        limits: StreamLimits {
            max_frames_per_second: 100_000,
            ..Default::default()
        },
        fall: FallSettings {
            ask_timeout_s,
            ..FallSettings::default()
        },
        ..Default::default()
    }
}

/// Streams the fall's frames up to the warning and returns it with the index of the next frame.
async fn until_warning(ws: &mut Ws) -> (Value, usize) {
    let frames = fall();
    for (i, (t, s)) in frames.iter().enumerate() {
        send(ws, frame(i as u64 + 1, *t, &[(1, s)])).await;
        // read whatever has arrived, without waiting
        while let Some(m) = next(ws, Duration::from_millis(1)).await {
            if m["type"] == "fall" {
                assert_eq!(m["level"], "warning", "{m}");
                assert_eq!(m["ask"], true, "a warning asks the robot to check: {m}");
                return (m, i + 1);
            }
        }
    }
    panic!("the fall raised no warning");
}

async fn rest(ws: &mut Ws, from: usize) {
    for (i, (t, s)) in fall().iter().enumerate().skip(from) {
        send(ws, frame(i as u64 + 1, *t, &[(1, s)])).await;
    }
}

/// Reads until `kind` or silence; returns what came.
async fn read_for(ws: &mut Ws, within: Duration) -> Vec<Value> {
    let mut out = vec![];
    while let Some(m) = next(ws, within).await {
        out.push(m);
    }
    out
}

async fn ok_resolves_the_alert_by_the_person(postgres: bool) {
    let h = start(postgres, config(30.0)).await;
    let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
    send(&mut ws, hello("kinect_v1_20", 30.0)).await;
    until(&mut ws, "welcome", S).await;
    let (warning, next_frame) = until_warning(&mut ws).await;
    let id: uuid::Uuid = warning["alert"].as_str().unwrap().parse().unwrap();
    send(
        &mut ws,
        json!({"type": "fall_check", "alert": id, "answer": "ok"}).to_string(),
    )
    .await;
    // the person lies on for more than 10 s: no emergency follows an "ok"
    rest(&mut ws, next_frame).await;
    let after = read_for(&mut ws, Duration::from_secs(2)).await;
    assert!(
        !after.iter().any(|m| m["type"] == "fall"),
        "no emergency after ok: {after:?}"
    );
    let alert = h.store.alert(id).await.unwrap().unwrap();
    assert_eq!(alert.state, AlertState::Resolved);
    assert_eq!(alert.level, AlertLevel::Warning);
    assert_eq!(
        alert.resolved_by.as_deref(),
        Some("person (answered robot robot-1)"),
        "{alert:?}"
    );
    let audit = h.store.audit_log(20).await.unwrap();
    assert!(
        audit.iter().any(|e| e.action == "fall_check"
            && e.target == format!("alert:{id}")
            && e.detail.contains("answer ok")
            && e.actor == carebridge_store::AuditActor::Robot("robot-1".into())),
        "{audit:?}"
    );
    // a second answer for the same alert is refused, the connection stays
    send(
        &mut ws,
        json!({"type": "fall_check", "alert": id, "answer": "help"}).to_string(),
    )
    .await;
    let err = until(&mut ws, "error", S).await.pop().unwrap();
    assert_eq!(err["code"], "unknown_alert", "{err}");
    send(&mut ws, json!({"type": "ping", "nonce": 7}).to_string()).await;
    assert_eq!(until(&mut ws, "pong", S).await.pop().unwrap()["nonce"], 7);
}

async fn help_escalates_at_once(postgres: bool) {
    let h = start(postgres, config(30.0)).await;
    let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
    send(&mut ws, hello("kinect_v1_20", 30.0)).await;
    until(&mut ws, "welcome", S).await;
    let (warning, _) = until_warning(&mut ws).await;
    let id: uuid::Uuid = warning["alert"].as_str().unwrap().parse().unwrap();
    send(
        &mut ws,
        json!({"type": "fall_check", "alert": id, "answer": "help"}).to_string(),
    )
    .await;
    let emergency = until(&mut ws, "fall", S).await.pop().unwrap();
    assert_eq!(emergency["level"], "emergency", "{emergency}");
    assert_eq!(emergency["alert"], warning["alert"]);
    assert!(
        emergency["t"].as_f64().unwrap() - warning["t"].as_f64().unwrap() < 2.0,
        "at once, not after 10 s: {warning} → {emergency}"
    );
    let alert = h.store.alert(id).await.unwrap().unwrap();
    assert_eq!(alert.level, AlertLevel::Emergency);
    assert_eq!(
        alert.note.as_deref(),
        Some("the person asked the robot for help"),
        "caregivers see what the person said"
    );
    let audit = h.store.audit_log(20).await.unwrap();
    assert!(audit
        .iter()
        .any(|e| e.action == "fall_check" && e.detail.contains("answer help")));
}

async fn no_answer_escalates_after_the_timeout(postgres: bool) {
    let h = start(postgres, config(3.0)).await;
    let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
    send(&mut ws, hello("kinect_v1_20", 30.0)).await;
    until(&mut ws, "welcome", S).await;
    let (warning, next_frame) = until_warning(&mut ws).await;
    rest(&mut ws, next_frame).await;
    let seen = read_for(&mut ws, Duration::from_secs(2)).await;
    let falls: Vec<&Value> = seen.iter().filter(|m| m["type"] == "fall").collect();
    assert_eq!(
        falls.len(),
        1,
        "one escalation, not a second at 10 s: {falls:?}"
    );
    let dt = falls[0]["t"].as_f64().unwrap() - warning["t"].as_f64().unwrap();
    assert!(
        (2.5..5.0).contains(&dt),
        "escalated {dt} s after the warning"
    );
    let id: uuid::Uuid = warning["alert"].as_str().unwrap().parse().unwrap();
    let alert = h.store.alert(id).await.unwrap().unwrap();
    assert_eq!(alert.level, AlertLevel::Emergency);
    assert_eq!(
        alert.note.as_deref(),
        Some("nobody answered the robot's check")
    );
    let audit = h.store.audit_log(20).await.unwrap();
    assert!(audit
        .iter()
        .any(|e| e.action == "fall_check" && e.detail.contains("answer no_answer")));
}

/// Streams the fall's frames up to time `until_t`, says `end`, and returns what is heard
/// until the close.
async fn ended_at(h: &Harness, until_t: f64) -> Vec<Value> {
    let mut ws = connect(h, Some(&h.token), true).await.unwrap();
    send(&mut ws, hello("kinect_v1_20", 30.0)).await;
    until(&mut ws, "welcome", S).await;
    for (i, (t, s)) in fall().iter().enumerate() {
        if *t > until_t {
            break;
        }
        send(&mut ws, frame(i as u64 + 1, *t, &[(1, s)])).await;
    }
    send(&mut ws, json!({"type": "end"}).to_string()).await;
    until(&mut ws, "close", S).await
}

/// The robot that says `end` reads on until the close: an alert its last frame raised (being
/// stored as `end` arrives) is heard before it. Before session 34 the close could overtake it.
async fn the_alert_of_the_last_frame_before_end_is_heard_before_the_close(postgres: bool) {
    let h = start(postgres, config(30.0)).await;
    let whole = ended_at(&h, f64::INFINITY).await;
    let fall_at = |heard: &[Value], level: &str| {
        heard
            .iter()
            .find(|m| m["type"] == "fall" && m["level"] == level)
            .and_then(|m| m["t"].as_f64())
    };
    let warned = fall_at(&whole, "warning").expect("the fall is warned");
    let escalated = fall_at(&whole, "emergency").expect("the fall escalates");
    for _ in 0..3 {
        let heard = ended_at(&h, warned).await;
        assert_eq!(fall_at(&heard, "warning"), Some(warned), "{heard:?}");
        let heard = ended_at(&h, escalated).await;
        assert_eq!(fall_at(&heard, "emergency"), Some(escalated), "{heard:?}");
    }
}

macro_rules! on_both {
    ($($name:ident),*) => {
        mod on_sqlite { $( #[tokio::test(flavor = "multi_thread", worker_threads = 2)] async fn $name() { super::$name(false).await } )* }
        mod on_postgres { $( #[tokio::test(flavor = "multi_thread", worker_threads = 2)] async fn $name() { super::$name(true).await } )* }
    };
}

on_both!(
    ok_resolves_the_alert_by_the_person,
    help_escalates_at_once,
    no_answer_escalates_after_the_timeout,
    the_alert_of_the_last_frame_before_end_is_heard_before_the_close
);

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_check_for_an_unknown_alert_is_refused_and_rosbridge_carries_the_answer() {
    let h = start(false, config(30.0)).await;
    let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
    send(&mut ws, hello("kinect_v1_20", 30.0)).await;
    until(&mut ws, "welcome", S).await;
    send(
        &mut ws,
        json!({"type": "fall_check", "alert": uuid::Uuid::nil(), "answer": "ok"}).to_string(),
    )
    .await;
    let err = until(&mut ws, "error", S).await.pop().unwrap();
    assert_eq!(err["code"], "unknown_alert", "{err}");
    send(
        &mut ws,
        json!({"type": "fall_check", "alert": uuid::Uuid::nil(), "answer": "maybe"}).to_string(),
    )
    .await;
    let err = until(&mut ws, "error", S).await.pop().unwrap();
    assert_eq!(err["code"], "invalid_field", "{err}");
    drop(ws);

    // rosbridge: the robot publishes the answer on /carebridge/fall_check
    let mut ws = connect(&h, Some(&h.token), false).await.unwrap();
    send(
        &mut ws,
        json!({"op": "subscribe", "topic": "/carebridge/results"}).to_string(),
    )
    .await;
    let frames = fall();
    let mut warning = None;
    for (i, (t, s)) in frames.iter().enumerate() {
        let joints: Vec<[f64; 4]> = s.joints().iter().map(|p| [p[0], p[1], p[2], 1.0]).collect();
        send(
            &mut ws,
            json!({"op": "publish", "topic": "/carebridge/skeleton", "msg": {
                "seq": i + 1, "t": t, "skeleton": "kinect_v1_20", "fps": 30.0,
                "bodies": [{"id": 1, "joints": joints}]}})
            .to_string(),
        )
        .await;
        while let Some(m) = next(&mut ws, Duration::from_millis(1)).await {
            if let Some(data) = m["msg"]["data"].as_str() {
                let inner: Value = serde_json::from_str(data).unwrap();
                if inner["type"] == "fall" {
                    warning = Some(inner);
                }
            }
        }
        if warning.is_some() {
            break;
        }
    }
    let warning = warning.expect("a warning over rosbridge");
    let id = warning["alert"].as_str().unwrap().to_string();
    let check = json!({"alert": id, "answer": "ok"}).to_string();
    send(
        &mut ws,
        json!({"op": "publish", "topic": "/carebridge/fall_check", "msg": {"data": check}})
            .to_string(),
    )
    .await;
    let deadline = std::time::Instant::now() + S;
    loop {
        let a = h.store.alert(id.parse().unwrap()).await.unwrap().unwrap();
        if a.state == AlertState::Resolved {
            break;
        }
        assert!(std::time::Instant::now() < deadline, "not resolved: {a:?}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

/// An answer after the detector's own emergency is stored and audited, but the robot is not
/// told of the emergency twice.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn help_after_the_emergency_is_not_announced_twice() {
    let h = start(false, config(30.0)).await;
    let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
    send(&mut ws, hello("kinect_v1_20", 30.0)).await;
    until(&mut ws, "welcome", S).await;
    let (warning, next_frame) = until_warning(&mut ws).await;
    rest(&mut ws, next_frame).await;
    let emergency = until(&mut ws, "fall", S).await.pop().unwrap();
    assert_eq!(emergency["level"], "emergency", "{emergency}");
    let id: uuid::Uuid = warning["alert"].as_str().unwrap().parse().unwrap();
    send(
        &mut ws,
        json!({"type": "fall_check", "alert": id, "answer": "help"}).to_string(),
    )
    .await;
    let after = read_for(&mut ws, Duration::from_secs(2)).await;
    assert!(!after.iter().any(|m| m["type"] == "fall"), "{after:?}");
    let deadline = std::time::Instant::now() + S;
    while !h
        .store
        .audit_log(20)
        .await
        .unwrap()
        .iter()
        .any(|e| e.action == "fall_check" && e.detail.contains("answer help"))
    {
        assert!(
            std::time::Instant::now() < deadline,
            "the answer was not audited"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}
