//! The robot stream over real sockets, on SQLite and on Postgres.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use carebridge_har::Skeleton;
use carebridge_recognizer::RecognizerConfig;
use common::*;
use serde_json::{json, Value};
use std::time::Duration;

const S: Duration = Duration::from_secs(10);

/// A standing nite15 body (metres, camera coordinates).
fn standing() -> Skeleton {
    let j: [[f64; 3]; 15] = [
        [0.0, 0.6, 2.5],
        [0.0, 0.35, 2.5],
        [0.0, 0.1, 2.5],
        [-0.2, 0.35, 2.5],
        [-0.25, 0.1, 2.5],
        [0.2, 0.35, 2.5],
        [0.25, 0.1, 2.5],
        [-0.1, -0.15, 2.5],
        [-0.1, -0.55, 2.5],
        [0.1, -0.15, 2.5],
        [0.1, -0.55, 2.5],
        [-0.3, -0.1, 2.5],
        [0.3, -0.1, 2.5],
        [-0.1, -0.95, 2.5],
        [0.1, -0.95, 2.5],
    ];
    Skeleton::new(carebridge_har::SkeletonModel::Nite15, j.to_vec()).unwrap()
}

fn joints_json(n: usize) -> Value {
    json!((0..n)
        .map(|i| [0.0, 0.1 * i as f64, 2.5, 1.0])
        .collect::<Vec<_>>())
}

async fn auth_is_checked_before_the_upgrade_with_distinct_statuses(postgres: bool) {
    let config = RecognizerConfig {
        limits: carebridge_proto::stream::StreamLimits {
            max_sessions_per_robot: 2,
            ..Default::default()
        },
        ..Default::default()
    };
    let h = start(postgres, config).await;
    assert_eq!(connect(&h, None, true).await.err(), Some(401), "missing");
    assert_eq!(
        connect(&h, Some("nonsense"), true).await.err(),
        Some(403),
        "not a token"
    );
    let (id, secret) = carebridge_service_kit::tokens::parse_robot_token(&h.token).unwrap();
    assert_eq!(
        connect(&h, Some(&format!("cbr_{id}_{secret}x")), true)
            .await
            .err(),
        Some(403),
        "wrong secret"
    );
    assert_eq!(
        connect(&h, Some(&format!("cbr_999_{secret}")), true)
            .await
            .err(),
        Some(403),
        "unknown robot"
    );
    let (_, lonely) = new_robot(h.store.as_ref(), "no-person", None).await;
    assert_eq!(
        connect(&h, Some(&lonely), true).await.err(),
        Some(409),
        "robot without a person"
    );
    let a = connect(&h, Some(&h.token), true).await.unwrap();
    let b = connect(&h, Some(&h.token), true).await.unwrap();
    assert_eq!(
        connect(&h, Some(&h.token), true).await.err(),
        Some(429),
        "session limit"
    );
    drop((a, b));
    h.store.revoke_robot(h.robot_id).await.unwrap();
    assert_eq!(
        connect(&h, Some(&h.token), true).await.err(),
        Some(410),
        "revoked"
    );
}

async fn every_bad_message_gets_its_code_and_seq_and_the_connection_stays_up(postgres: bool) {
    let h = start(postgres, RecognizerConfig::default()).await;
    let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
    let good = frame(10, 1.0, &[(1, &standing())]);
    let mut body: Value = serde_json::from_str(&frame(20, 5.0, &[(1, &standing())])).unwrap();
    let with = |f: &dyn Fn(&mut Value)| {
        let mut v = body.clone();
        f(&mut v);
        v.to_string()
    };
    // (message, expected code, expected seq); `None` text = a binary message
    let before: Vec<(Option<String>, &str, Option<u64>)> = vec![
        (Some(frame(1, 0.0, &[(1, &standing())])), "before_hello", Some(1)),
        (Some(json!({"type":"imu","seq":2,"sensor":"w1","worn":"right_wrist","samples":[{"t":0.0,"accel":[0,0,9.8],"gyro":[0,0,0]}]}).to_string()), "before_hello", Some(2)),
        (Some(json!({"type":"location","t":0.0,"room":"kitchen","x":1,"y":2,"theta":0}).to_string()), "before_hello", None),
        (Some("not json".into()), "malformed_message", None),
        (Some("[1, 2]".into()), "malformed_message", None),
        (Some("{\"no\": \"type\"}".into()), "malformed_message", None),
        (Some("{\"type\": 5}".into()), "malformed_message", None),
        (Some("{\"type\": \"warp\", \"seq\": 3}".into()), "unknown_type", Some(3)),
        (Some("{\"type\": \"hello\"}".into()), "invalid_field", None),
        (Some(json!({"type":"hello","skeleton":"kinect_v9","fps":30}).to_string()), "invalid_field", None),
        (Some(json!({"type":"hello","skeleton":"nite15","fps":-1}).to_string()), "validation", None),
        (Some(json!({"type":"hello","skeleton":"nite15","fps":0}).to_string()), "validation", None),
        (Some(json!({"type":"hello","skeleton":"nite15","fps":30,"floor_y":-50.0}).to_string()), "validation", None),
        (Some(json!({"type":"hello","skeleton":"nite15","fps":30,"floor_y":"low"}).to_string()), "invalid_field", None),
        (Some(json!({"type":"hello","skeleton":"nite15","fps":30,"colour":"red"}).to_string()), "invalid_field", None),
        (None, "binary_not_supported", None),
    ];
    let after: Vec<(Option<String>, &str, Option<u64>)> = vec![
        (Some(hello("nite15", 30.0)), "duplicate_hello", None),
        (Some(json!({"type":"frame","seq":11,"t":1.1,"bodies":[{"id":1,"joints":joints_json(14)}]}).to_string()), "wrong_joint_count", Some(11)),
        (Some(json!({"type":"frame","seq":11,"t":1.1,"bodies":[{"id":1,"joints":joints_json(20)}]}).to_string()), "wrong_joint_count", Some(11)),
        (Some(good.replace("2.5,1.0]", "NaN,1.0]")), "invalid_joint", None),
        (Some(good.replace("2.5,1.0]", "Infinity,1.0]")), "invalid_joint", None),
        (Some(with(&|v| v["bodies"][0]["joints"][3][0] = json!("x"))), "invalid_field", Some(20)),
        (Some(with(&|v| v["bodies"][0]["joints"][3][3] = json!(2.0))), "invalid_joint", Some(20)),
        (Some(with(&|v| v["bodies"][0]["joints"][3][3] = json!(-0.5))), "invalid_joint", Some(20)),
        (Some(with(&|v| v["bodies"][0]["joints"][5][2] = json!(1e6))), "invalid_joint", Some(20)),
        (Some(with(&|v| v["bodies"][0]["joints"][5] = json!([1.0, 2.0, 3.0]))), "invalid_field", Some(20)),
        (Some(with(&|v| v["bodies"][0]["joints"][5] = json!(null))), "invalid_field", Some(20)),
        (Some(with(&|v| v["bodies"] = json!((0..7).map(|i| json!({"id": i, "joints": joints_json(15)})).collect::<Vec<_>>()))), "too_many_bodies", Some(20)),
        (Some(with(&|v| v["bodies"] = json!([{"id":1,"joints":joints_json(15)},{"id":1,"joints":joints_json(15)}]))), "invalid_field", Some(20)),
        (Some(with(&|v| v["bodies"][0]["id"] = json!(-1))), "invalid_field", Some(20)),
        (Some(with(&|v| v["bodies"] = json!("none"))), "invalid_field", Some(20)),
        (Some(with(&|v| { v.as_object_mut().unwrap().remove("seq"); })), "invalid_field", None),
        (Some(with(&|v| v["seq"] = json!("20"))), "invalid_field", None),
        (Some(with(&|v| v["extra"] = json!(1))), "invalid_field", Some(20)),
        (Some(with(&|v| v["t"] = json!(-1.0))), "invalid_field", Some(20)),
        (Some(good.clone()), "", None), // accepted: answered with a posture
        (Some(good.clone()), "seq_not_increasing", Some(10)),
        (Some(frame(9, 1.5, &[(1, &standing())])), "seq_not_increasing", Some(9)),
        (Some(frame(12, 0.5, &[(1, &standing())])), "time_backwards", Some(12)),
        (Some(json!({"type":"imu","seq":1,"sensor":"w1","worn":"ankle","samples":[{"t":1.0,"accel":[0,0,9.8],"gyro":[0,0,0]}]}).to_string()), "invalid_field", Some(1)),
        (Some(json!({"type":"imu","seq":1,"sensor":"w1","worn":"right_wrist","samples":[{"t":1.0,"accel":[0,9.8],"gyro":[0,0,0]}]}).to_string()), "invalid_field", Some(1)),
        (Some(json!({"type":"location","t":1.0,"x":1,"y":2,"theta":0}).to_string()), "invalid_field", None),
        (Some(json!({"type":"ping","nonce":"seven"}).to_string()), "invalid_field", None),
        (Some("{\"type\": \"frame\", \"seq\": 13, \"t\": 2.0, \"bodies\": [".into()), "malformed_message", None),
    ];
    body["seq"] = json!(20);
    let mut checked = 0;
    for (phase, catalogue) in [("before hello", &before), ("after hello", &after)] {
        if phase == "after hello" {
            send(&mut ws, hello("nite15", 30.0)).await;
            assert_eq!(next(&mut ws, S).await.unwrap()["type"], "welcome");
        }
        for (msg, code, seq) in catalogue {
            match msg {
                Some(text) => send(&mut ws, text.clone()).await,
                None => futures_util::SinkExt::send(
                    &mut ws,
                    tokio_tungstenite::tungstenite::Message::Binary(vec![1, 2, 3].into()),
                )
                .await
                .unwrap(),
            }
            let answer = next(&mut ws, S)
                .await
                .unwrap_or_else(|| panic!("no answer to {msg:?}"));
            if code.is_empty() {
                assert_eq!(answer["type"], "posture", "{answer}");
                continue;
            }
            assert_eq!(answer["type"], "error", "{msg:?} → {answer}");
            assert_eq!(answer["code"], *code, "{msg:?} → {answer}");
            assert!(answer["message"].as_str().is_some_and(|m| !m.is_empty()));
            assert_eq!(answer["seq"].as_u64(), *seq, "{msg:?} → {answer}");
            checked += 1;
        }
    }
    assert!(checked >= 30, "the catalogue has {checked} bad messages");
    send(&mut ws, json!({"type":"ping","nonce":7}).to_string()).await;
    assert_eq!(
        next(&mut ws, S).await.unwrap(),
        json!({"type":"pong","nonce":7}),
        "still up after {checked} refusals"
    );
}

async fn limits_close_shed_and_announce(postgres: bool) {
    let limits = carebridge_proto::stream::StreamLimits {
        max_message_bytes: 2048,
        max_frames_per_second: 10,
        idle_timeout_s: 0.5,
        ..Default::default()
    };
    let h = start(
        postgres,
        RecognizerConfig {
            limits,
            ..Default::default()
        },
    )
    .await;
    // rate: 40 frames at once → about 10 pass, the rest are shed and announced (at least 10 even
    // on a loaded machine, where the bucket refills while the frames go out)
    let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
    send(&mut ws, hello("nite15", 30.0)).await;
    until(&mut ws, "welcome", S).await;
    let s = standing();
    for i in 0..40u64 {
        send(&mut ws, frame(i + 1, i as f64 / 30.0, &[(1, &s)])).await;
    }
    let seen = until(&mut ws, "dropped", S).await;
    let dropped = seen.last().unwrap();
    assert_eq!(
        (dropped["what"].as_str(), dropped["reason"].as_str()),
        (Some("frames"), Some("rate_limit")),
        "{dropped}"
    );
    assert!(dropped["count"].as_u64().unwrap() >= 10, "{dropped}");
    // idle: nothing for 0.5 s → closed with 4000
    let closed = until(&mut ws, "close", S).await;
    assert_eq!(closed.last().unwrap()["close"], 4000);
    // size: a message over 2048 bytes → closed with 1009
    let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
    send(&mut ws, hello("nite15", 30.0)).await;
    until(&mut ws, "welcome", S).await;
    send(
        &mut ws,
        format!("{{\"type\":\"ping\",\"pad\":\"{}\"}}", "x".repeat(4096)),
    )
    .await;
    let closed = until(&mut ws, "close", S).await;
    assert_eq!(closed.last().unwrap()["close"], 1009);
}

async fn a_robot_too_slow_to_read_loses_old_answers_then_is_closed(postgres: bool) {
    let limits = carebridge_proto::stream::StreamLimits {
        max_frames_per_second: 1_000_000,
        send_queue: 16,
        slow_peer_grace_s: 0.3,
        ..Default::default()
    };
    let h = start(
        postgres,
        RecognizerConfig {
            limits,
            ..Default::default()
        },
    )
    .await;
    // A robot that sends and never reads. Its receive buffer is left to the kernel: a buffer
    // fixed with SO_RCVBUF cannot grow when small answers overflow its memory before the TCP
    // window closes, so the kernel prunes it, shrinks the window, and drops the server's
    // segments with the acknowledgements they carry; both ends then sit in retransmission
    // backoff, the robot stops sending, and the server can only close it as idle.
    let socket = tokio::net::TcpSocket::new_v4().unwrap();
    let tcp = socket.connect(h.addr.parse().unwrap()).await.unwrap();
    let mut req = tokio_tungstenite::tungstenite::client::IntoClientRequest::into_client_request(
        format!("ws://{}/v1/stream", h.addr),
    )
    .unwrap();
    req.headers_mut().insert(
        "authorization",
        format!("Bearer {}", h.token).parse().unwrap(),
    );
    req.headers_mut()
        .insert("sec-websocket-protocol", "carebridge.v1".parse().unwrap());
    let (mut ws, _) =
        tokio_tungstenite::client_async(req, tokio_tungstenite::MaybeTlsStream::Plain(tcp))
            .await
            .unwrap();
    send(
        &mut ws,
        json!({"type":"hello","skeleton":"nite15","fps":30,"posture_every_frame":true}).to_string(),
    )
    .await;
    let s = standing();
    // Send until the server gives up on us (it stops reading once it closes the session).
    let sender = tokio::spawn(async move {
        for i in 0..200_000u64 {
            let text = frame(i + 1, i as f64 / 30.0, &[(1, &s)]);
            match tokio::time::timeout(
                Duration::from_secs(2),
                futures_util::SinkExt::send(
                    &mut ws,
                    tokio_tungstenite::tungstenite::Message::Text(text.into()),
                ),
            )
            .await
            {
                Ok(Ok(())) => {}
                _ => break,
            }
        }
        ws
    });
    let ended = |m: &str| metric(m, &["session_ends_total", "slow_peer"]);
    let mut metrics = String::new();
    for _ in 0..200 {
        metrics = h.metrics.render();
        if ended(&metrics) >= 1.0 {
            break;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    assert_eq!(
        ended(&metrics),
        1.0,
        "the session ended as too slow: {metrics}"
    );
    assert!(
        metric(&metrics, &["drops_total", "\"answers\"", "slow_peer"]) > 0.0,
        "old answers were shed first: {metrics}"
    );
    sender.abort();
}

async fn windows_beyond_the_inference_queue_are_shed_and_announced(postgres: bool) {
    // One inference thread with one place: six bodies' activity windows fall due on the same
    // frame; one takes the place (unless a window from before still holds it) and the others
    // are shed at once and announced, never queued behind it.
    let h = start(
        postgres,
        RecognizerConfig {
            limits: carebridge_proto::stream::StreamLimits {
                max_frames_per_second: 1_000_000,
                ..Default::default()
            },
            window_s: 1.0,
            hop_s: 1.0,
            inference_threads: 1,
            inference_queue: 1,
            ..Default::default()
        },
    )
    .await;
    let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
    send(&mut ws, hello("nite15", 30.0)).await;
    until(&mut ws, "welcome", S).await;
    let s = standing();
    let bodies: Vec<(u32, &Skeleton)> = (1..=6).map(|id| (id, &s)).collect();
    for i in 0..150u64 {
        send(&mut ws, frame(i + 1, i as f64 / 30.0, &bodies)).await;
    }
    let (mut activities, mut interactions) = (0, 0);
    // Shed and announced, by what ("windows" for activity, "interaction_windows").
    let mut shed = std::collections::BTreeMap::<String, u64>::new();
    while let Some(m) = next(&mut ws, Duration::from_secs(2)).await {
        match m["type"].as_str() {
            Some("activity") => activities += 1,
            Some("interaction") => interactions += 1,
            Some("dropped") if m["reason"] == "overload" => {
                *shed
                    .entry(m["what"].as_str().unwrap().to_string())
                    .or_default() += m["count"].as_u64().unwrap();
            }
            _ => {}
        }
    }
    let windows_shed = shed.get("windows").copied().unwrap_or(0);
    assert!(
        activities + interactions >= 1,
        "the first window finds the place free: {shed:?}"
    );
    // 1 s windows with a 1 s hop at 30 fps: the first round after 30 frames plus a phase below
    // 30, so 150 frames bring at least four rounds, and at most one window of each runs.
    assert!(
        windows_shed >= 4 * 5,
        "the rest of each round is shed: {shed:?}, {activities} run"
    );
    assert!(
        activities + windows_shed >= 4 * 6,
        "every window is run or announced: {activities} + {windows_shed}"
    );
    let metrics = h.metrics.render();
    for (what, announced) in &shed {
        let counted = metric(
            &metrics,
            &["drops_total", &format!("what=\"{what}\""), "overload"],
        );
        assert_eq!(
            counted, *announced as f64,
            "the metric counts what was announced: {what}"
        );
    }
}

macro_rules! on_both {
    ($($name:ident),*) => {
        mod on_sqlite { $( #[tokio::test(flavor = "multi_thread", worker_threads = 2)] async fn $name() { super::$name(false).await } )* }
        mod on_postgres { $( #[tokio::test(flavor = "multi_thread", worker_threads = 2)] async fn $name() { super::$name(true).await } )* }
    };
}

on_both!(
    auth_is_checked_before_the_upgrade_with_distinct_statuses,
    every_bad_message_gets_its_code_and_seq_and_the_connection_stays_up,
    limits_close_shed_and_announce,
    windows_beyond_the_inference_queue_are_shed_and_announced,
    a_robot_too_slow_to_read_loses_old_answers_then_is_closed
);
