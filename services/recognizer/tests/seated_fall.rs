//! A fall that ends seated on the floor, over a real socket: a real MSRDailyActivity3D person
//! walking, then dropping onto the buttocks and staying seated on the floor, the trunk upright
//! (their own real sitting frames put on the floor). The robot hears a warning and then an
//! emergency, and the store holds the alert. Until session 29 nothing was raised: only a body
//! lying on the floor was "down". And a slow slide off the sofa to sitting on the floor, with
//! nothing sudden about it: warned once the person has been on the floor a minute (until
//! session 31 it raised nothing, however long they stayed there).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use carebridge_har::synth::{synthesize_kind, FallKind, FallSources, FallSynthParams};
use carebridge_har::Skeleton;
use common::*;
use std::time::Duration;

const S: Duration = Duration::from_secs(20);

/// Subject s08's walk, sitting still on the sofa and lying on it, then a fall of `kind` (seed
/// 3): the frames in view and when the body reached the floor.
fn seated_fall() -> (Vec<(f64, Skeleton)>, f64) {
    fall_of(FallKind::EndsSeated)
}

fn fall_of(kind: FallKind) -> (Vec<(f64, Skeleton)>, f64) {
    let d = carebridge_datasets::readers::msr::read(&data().join("MSRDailyActivity3D")).unwrap();
    let of = |label: &str, id_part: &str| {
        d.recordings
            .iter()
            .find(|r| r.label == label && r.subject == "s08" && r.id.contains(id_part))
            .unwrap_or_else(|| panic!("s08 {label} {id_part}"))
    };
    let walk = of("walk", "");
    let sit = of("sit still", "e01");
    let lie = of("lie down on sofa", "");
    let (ns, nl) = (sit.frames(), lie.frames());
    let sitting = &sit.bodies[0][ns / 5..ns * 4 / 5];
    let fall = synthesize_kind(
        kind,
        FallSources {
            before: if kind == FallKind::SlidesFromChair {
                sitting
            } else {
                &walk.bodies[0][..60]
            },
            sitting,
            lying: &lie.bodies[0][nl * 85 / 100..],
        },
        &FallSynthParams::default(),
        3,
    )
    .unwrap();
    let frames = fall
        .frames
        .into_iter()
        .filter_map(|f| f.skeleton.map(|s| (f.t, s)))
        .collect();
    (frames, fall.impact_s)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_fall_that_ends_seated_on_the_floor_raises_an_alert() {
    let (frames, impact) = seated_fall();
    let h = start(false, fast()).await;
    let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
    send(&mut ws, hello("kinect_v1_20", 30.0)).await;
    until(&mut ws, "welcome", S).await;
    for (i, (t, s)) in frames.iter().enumerate() {
        send(&mut ws, frame(1 + i as u64, *t, &[(1, s)])).await;
    }
    let warning = until(&mut ws, "fall", S).await.last().unwrap().clone();
    assert_eq!(warning["level"], "warning", "{warning}");
    let t = warning["t"].as_f64().unwrap();
    // the warning's time is the fall's onset: the body reached the floor at `impact`
    assert!(
        (impact - 1.0..=impact + 2.0).contains(&t),
        "warned at {t:.2} s, the body reached the floor at {impact:.2} s"
    );
    let emergency = until(&mut ws, "fall", S).await.last().unwrap().clone();
    assert_eq!(emergency["level"], "emergency", "{emergency}");
    assert_eq!(warning["alert"], emergency["alert"]);
    let id: uuid::Uuid = warning["alert"].as_str().unwrap().parse().unwrap();
    let stored = h.store.alert(id).await.unwrap().expect("stored");
    assert_eq!(stored.person_id, h.person_id);
    assert_eq!(stored.level, carebridge_proto::AlertLevel::Emergency);
    // why: the drop was seen
    assert_eq!(warning["cause"], "sudden_descent", "{warning}");
    assert_eq!(emergency["cause"], "sudden_descent", "{emergency}");
    assert_eq!(
        stored.cause,
        Some(carebridge_proto::FallCause::SuddenDescent)
    );
}

/// Sliding off the sofa over a few seconds and staying seated on the floor: nothing for the
/// first minute (no sudden descent, not lying), then a warning whose onset is when the body got
/// down, asked about; then an emergency, stored.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_slow_slide_off_the_sofa_is_asked_about_after_a_minute_on_the_floor() {
    let (frames, on_floor) = fall_of(FallKind::SlidesFromChair);
    let still_down = carebridge_har::fall::GeometricParams::default().still_down_s;
    let h = start(false, fast()).await;
    let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
    send(&mut ws, hello("kinect_v1_20", 30.0)).await;
    until(&mut ws, "welcome", S).await;
    // the first 50 s of frames on the floor: nothing yet
    let quiet = frames
        .iter()
        .position(|(t, _)| *t > on_floor + still_down - 10.0)
        .unwrap();
    for (i, (t, s)) in frames[..quiet].iter().enumerate() {
        send(&mut ws, frame(1 + i as u64, *t, &[(1, s)])).await;
    }
    send(
        &mut ws,
        serde_json::json!({"type": "ping", "nonce": 7}).to_string(),
    )
    .await;
    let before = until(&mut ws, "pong", S).await;
    assert!(
        before.iter().all(|m| m["type"] != "fall"),
        "a slow slide is not warned at once: {before:?}"
    );
    for (i, (t, s)) in frames.iter().enumerate().skip(quiet) {
        send(&mut ws, frame(1 + i as u64, *t, &[(1, s)])).await;
    }
    let warning = until(&mut ws, "fall", S).await.last().unwrap().clone();
    assert_eq!(warning["level"], "warning", "{warning}");
    assert_eq!(warning["ask"], true, "{warning}");
    let t = warning["t"].as_f64().unwrap();
    assert!(
        (on_floor + still_down - 6.0..=on_floor + still_down + 2.0).contains(&t),
        "warned at {t:.2} s; on the floor from {on_floor:.2} s"
    );
    let emergency = until(&mut ws, "fall", S).await.last().unwrap().clone();
    assert_eq!(emergency["level"], "emergency", "{emergency}");
    assert_eq!(warning["alert"], emergency["alert"]);
    let id: uuid::Uuid = warning["alert"].as_str().unwrap().parse().unwrap();
    let stored = h.store.alert(id).await.unwrap().expect("stored");
    assert_eq!(stored.level, carebridge_proto::AlertLevel::Emergency);
    // why: on the floor a minute, with no fall seen; the caregiver is told so
    assert_eq!(warning["cause"], "still_down", "{warning}");
    assert_eq!(emergency["cause"], "still_down", "{emergency}");
    assert_eq!(stored.cause, Some(carebridge_proto::FallCause::StillDown));
    // operators can watch how often the still-down rule fires
    let metrics = h.metrics.render();
    assert_eq!(
        metric(
            &metrics,
            &["carebridge_recognizer_fall_warnings_total", "still_down"]
        ),
        1.0,
        "{metrics}"
    );
    assert_eq!(
        metric(
            &metrics,
            &[
                "carebridge_recognizer_fall_warnings_total",
                "sudden_descent"
            ]
        ),
        0.0
    );
}

/// Someone who fell out of view, found lying on the floor by a robot that has just connected:
/// nobody has been seen upright in this session, so the service cannot learn the floor. With
/// the floor in its `hello` (a robot knows its camera's height) the body is warned once it has
/// been down a minute; without it, the floor is unknown and nothing is raised.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn someone_found_on_the_floor_is_warned_when_the_robot_says_where_its_floor_is() {
    let (frames, found) = fall_of(FallKind::FoundOnFloor);
    // the floor the fall was built on: the standing feet's lowest point (before the fall)
    let floor_y = frames
        .iter()
        .take_while(|(t, _)| *t < 2.0)
        .map(|(_, s)| {
            let j = |name| s.joint(name).unwrap()[1];
            j(carebridge_har::Joint::LeftFoot).min(j(carebridge_har::Joint::RightFoot))
        })
        .fold(f64::INFINITY, f64::min);
    let on_floor: Vec<_> = frames.iter().filter(|(t, _)| *t >= found).collect();
    let still_down = carebridge_har::fall::GeometricParams::default().still_down_s;
    let h = start(false, fast()).await;
    for says_floor in [true, false] {
        let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
        let mut hi: serde_json::Value = serde_json::from_str(&hello("kinect_v1_20", 30.0)).unwrap();
        if says_floor {
            hi["floor_y"] = serde_json::json!(floor_y);
        }
        send(&mut ws, hi.to_string()).await;
        until(&mut ws, "welcome", S).await;
        for (i, (t, s)) in on_floor.iter().enumerate() {
            send(&mut ws, frame(1 + i as u64, *t, &[(1, s)])).await;
        }
        send(
            &mut ws,
            serde_json::json!({"type": "ping", "nonce": 1}).to_string(),
        )
        .await;
        let heard = until(&mut ws, "pong", S).await;
        let mut falls: Vec<_> = heard.into_iter().filter(|m| m["type"] == "fall").collect();
        if !says_floor {
            assert!(falls.is_empty(), "no floor, no fall: {falls:?}");
            continue;
        }
        // alerts are announced once stored: on a busy machine the warning, the emergency or
        // both come after the pong
        while falls.len() < 2 {
            falls.extend(until(&mut ws, "fall", S).await.pop());
        }
        let [warning, emergency] = falls.as_slice() else {
            panic!("a warning, then an emergency: {falls:?}");
        };
        assert_eq!(warning["level"], "warning");
        assert_eq!(warning["cause"], "still_down");
        let t = warning["t"].as_f64().unwrap();
        assert!(
            (found + still_down - 0.5..=found + still_down + 1.0).contains(&t),
            "warned at {t:.2} s; found at {found:.2} s"
        );
        assert_eq!(emergency["level"], "emergency");
    }
    // the store holds the one alert, of the session that knew its floor
    let stored = all_alerts(&h).await;
    assert_eq!(stored.len(), 1, "{stored:?}");
}
