//! The teleoperation relay over real sockets: a caregiver's WebSocket, the relay, and the
//! simulated robot's rosbridge server behind the endpoint a tunnel recorded.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use carebridge_proto::rest::SpeedLimits;
use carebridge_proto::teleop::{ClientMessage, LeaseAction, ServerMessage};
use carebridge_proto::ErrorCode;
use carebridge_relay::RelayConfig;
use common::*;
use futures_util::{SinkExt, StreamExt};
use std::time::{Duration, Instant};

async fn refusals(postgres: bool) {
    let h = start(
        postgres,
        RelayConfig {
            max_viewers_per_robot: 2,
            ..quick()
        },
        patient_sim(),
    )
    .await;
    let b = &h.base;
    assert_eq!(
        upgrade_status(b, "ada-bot", None, &[]).await,
        401,
        "no token"
    );
    assert_eq!(
        upgrade_status(b, "ada-bot", Some("mallory"), &[]).await,
        401,
        "unknown token"
    );
    assert_eq!(
        upgrade_status(b, "ada-bot", Some("dave"), &[]).await,
        404,
        "dave does not look after Ada"
    );
    assert_eq!(
        upgrade_status(b, "no-such-bot", Some("carol"), &[]).await,
        404
    );
    assert_eq!(
        upgrade_status(
            b,
            "ada-bot",
            Some("carol"),
            &[("origin", "http://evil.example")]
        )
        .await,
        403,
        "a page from another site"
    );
    let same_site = format!("http://{b}");
    assert_eq!(
        upgrade_status(b, "ada-bot", Some("carol"), &[("origin", &same_site)]).await,
        101
    );
    let refused: Vec<String> = h
        .store
        .audit_log(100)
        .await
        .unwrap()
        .into_iter()
        .filter(|e| e.action == "teleop_refused")
        .map(|e| format!("{} {}", e.actor, e.target))
        .collect();
    assert!(
        refused.contains(&"caregiver:dave robot:ada-bot".to_string()),
        "{refused:?}"
    );
    assert!(
        refused.contains(&"caregiver:carol robot:no-such-bot".to_string()),
        "{refused:?}"
    );
    // Plain HTTP is not an upgrade.
    let plain = reqwest::Client::new()
        .get(format!("http://{b}/v1/teleop/ada-bot"))
        .bearer_auth("cbs_carol")
        .send()
        .await
        .unwrap();
    assert!(plain.status().is_client_error(), "{}", plain.status());
    // The viewer limit: two held open, the third refused.
    let _a = Operator::connect(&h, "carol").await;
    let _b = Operator::connect(&h, "erin").await;
    assert_eq!(upgrade_status(b, "ada-bot", Some("carol"), &[]).await, 429);
    // A revoked robot cannot be driven.
    h.store.revoke_robot(h.ada_robot).await.unwrap();
    assert_eq!(upgrade_status(b, "ada-bot", Some("carol"), &[]).await, 404);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn refusals_before_the_upgrade_on_sqlite() {
    refusals(false).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn refusals_before_the_upgrade_on_postgres() {
    refusals(true).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_holder_drives_clamped_to_the_robots_limits_while_others_watch() {
    let h = start(false, quick(), patient_sim()).await;
    let limits = SpeedLimits {
        linear_mps: 0.3,
        angular_rps: 0.6,
    };
    h.store
        .set_speed_limits(h.ada_robot, &limits)
        .await
        .unwrap();
    let mut commands = h.sim.commands();
    let mut carol = Operator::connect(&h, "carol").await;
    let mut erin = Operator::connect(&h, "erin").await;
    carol.state_where(|s| s.robot_online).await;
    carol.take().await;
    let s = carol.state_where(|s| s.you_hold).await;
    assert_eq!(s.holder.as_deref(), Some("carol"));
    assert_eq!(s.speed_limits, limits);
    let s = erin.state_where(|s| s.holder.is_some()).await;
    assert!(!s.you_hold);
    assert_eq!(s.viewers, 2);

    // Too fast forward and too fast a turn: clamped.
    carol.cmd(1, 5.0, -9.0).await;
    let got = next_command(&mut commands, Duration::from_secs(2))
        .await
        .unwrap();
    assert_eq!((got.twist.linear.x, got.twist.angular.z), (0.3, -0.6));
    let s = carol.state_where(|s| s.echo_t == Some(1.0)).await;
    assert_eq!((s.linear_x, s.angular_z), (0.3, -0.6));

    // A watcher's command is refused and never reaches the robot.
    erin.cmd(7, 0.1, 0.0).await;
    assert_eq!(erin.error_code().await, ErrorCode::LeaseHeld);
    carol.cmd(2, 0.2, 0.0).await;
    let got = next_command(&mut commands, Duration::from_secs(2))
        .await
        .unwrap();
    assert_eq!(
        got.twist.linear.x, 0.2,
        "the next command is carol's, not erin's"
    );

    // Both see the robot move and its camera.
    let moved = erin
        .until(|m| match m {
            ServerMessage::Odom(o) if o.x > 0.01 => Some(*o),
            _ => None,
        })
        .await;
    assert!(moved.x > 0.01);
    for op in [&mut carol, &mut erin] {
        let (header, jpeg) = op.video_frame().await;
        assert!(header.seq >= 1);
        assert_eq!(&jpeg[..2], &[0xFF, 0xD8], "a JPEG");
        let age = carebridge_service_kit::now_ms() as u64 - header.captured_ms;
        assert!(age < 5_000, "captured {age} ms ago");
    }
    assert!(h.sim.state().x > 0.0);

    // Metrics per robot and stream.
    let text = h.metrics.render();
    for stream in ["video", "cmd", "odom", "control"] {
        let line = text
            .lines()
            .find(|l| {
                l.starts_with("carebridge_relay_messages_total")
                    && l.contains("robot=\"ada-bot\"")
                    && l.contains(&format!("stream=\"{stream}\""))
            })
            .unwrap_or_else(|| panic!("no {stream} counter in\n{text}"));
        let n: f64 = line.rsplit(' ').next().unwrap().parse().unwrap();
        assert!(n >= 1.0, "{line}");
    }
    assert!(text.contains("carebridge_relay_message_bytes_bucket"));
    assert!(
        text.contains("carebridge_relay_command_relay_seconds_count 2"),
        "{text}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn silence_stops_the_robot_and_heartbeats_keep_it_going() {
    let h = start(false, quick(), patient_sim()).await;
    let mut commands = h.sim.commands();
    let mut carol = Operator::connect(&h, "carol").await;
    carol.state_where(|s| s.robot_online).await;
    carol.take().await;
    carol.state_where(|s| s.you_hold).await;
    carol.cmd(1, 0.2, 0.0).await;
    let first = next_command(&mut commands, Duration::from_secs(2))
        .await
        .unwrap();
    assert_eq!(first.twist.linear.x, 0.2);
    // Heartbeats every 100 ms for 1.2 s: no stop.
    let until = Instant::now() + Duration::from_millis(1200);
    while Instant::now() < until {
        carol.send(&ClientMessage::Heartbeat { t: 1.0 }).await;
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let heard = next_command(&mut commands, Duration::from_millis(10)).await;
    assert!(heard.is_none(), "heartbeats keep the command: {heard:?}");
    // Then silence: the relay (not the robot, whose watchdog is a minute) sends zero.
    let quiet = Instant::now();
    let stop = next_command(&mut commands, Duration::from_secs(3))
        .await
        .unwrap();
    assert_eq!((stop.twist.linear.x, stop.twist.angular.z), (0.0, 0.0));
    let after = stop.at.duration_since(quiet);
    assert!(
        after >= Duration::from_millis(350) && after <= Duration::from_millis(1500),
        "stopped {after:?} after the last heartbeat (timeout 500 ms)"
    );
    let s = carol.state_where(|s| s.linear_x == 0.0).await;
    assert!(
        s.you_hold,
        "a short silence stops the robot but keeps the lease"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_disconnecting_holder_stops_the_robot_and_the_lease_passes_in_line() {
    let config = RelayConfig {
        // Long, so that only the disconnect can explain a prompt stop.
        command_timeout_ms: 10_000,
        lease_timeout_ms: 20_000,
        ..quick()
    };
    let h = start(false, config, patient_sim()).await;
    let mut commands = h.sim.commands();
    let mut carol = Operator::connect(&h, "carol").await;
    let mut erin = Operator::connect(&h, "erin").await;
    carol.state_where(|s| s.robot_online).await;
    carol.take().await;
    carol.state_where(|s| s.you_hold).await;
    erin.take().await;
    assert_eq!(erin.error_code().await, ErrorCode::LeaseHeld);
    let s = erin.state_where(|s| s.queued.is_some()).await;
    assert_eq!(s.queued, Some(1));
    carol.cmd(1, 0.25, 0.1).await;
    next_command(&mut commands, Duration::from_secs(2))
        .await
        .unwrap();
    let gone = Instant::now();
    drop(carol);
    let stop = next_command(&mut commands, Duration::from_secs(2))
        .await
        .unwrap();
    assert_eq!((stop.twist.linear.x, stop.twist.angular.z), (0.0, 0.0));
    assert!(stop.at.duration_since(gone) < Duration::from_millis(1000));
    let s = erin.state_where(|s| s.you_hold).await;
    assert_eq!(s.holder.as_deref(), Some("erin"));
    assert_eq!(s.queued, None);
    // The new holder drives.
    erin.cmd(1, 0.1, 0.0).await;
    let got = next_command(&mut commands, Duration::from_secs(2))
        .await
        .unwrap();
    assert_eq!(got.twist.linear.x, 0.1);
    // Released: the robot stops and the lease is free.
    erin.send(&ClientMessage::Lease {
        action: LeaseAction::Release,
    })
    .await;
    let stop = next_command(&mut commands, Duration::from_secs(2))
        .await
        .unwrap();
    assert_eq!(stop.twist.linear.x, 0.0);
    erin.state_where(|s| s.holder.is_none()).await;
    // Who drove, and how each drive ended, is in the audit log.
    tokio::time::sleep(Duration::from_millis(200)).await;
    let mut log: Vec<(String, String, String)> = h
        .store
        .audit_log(100)
        .await
        .unwrap()
        .into_iter()
        .filter(|e| e.target == "robot:ada-bot")
        .map(|e| (e.actor.to_string(), e.action, e.detail))
        .collect();
    log.reverse();
    let lease = |who: &str, what: &str, why: &str| {
        (
            format!("caregiver:{who}"),
            what.to_string(),
            why.to_string(),
        )
    };
    assert_eq!(
        log,
        vec![
            lease("carol", "teleop_lease_taken", ""),
            lease("carol", "teleop_lease_released", "disconnected"),
            lease("erin", "teleop_lease_taken", ""),
            lease("erin", "teleop_lease_released", "released"),
        ]
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_silent_holder_loses_the_lease_to_the_next_in_line() {
    let config = RelayConfig {
        lease_timeout_ms: 400,
        ..quick()
    };
    let h = start(false, config, patient_sim()).await;
    let mut carol = Operator::connect(&h, "carol").await;
    let mut erin = Operator::connect(&h, "erin").await;
    carol.take().await;
    carol.state_where(|s| s.you_hold).await;
    erin.take().await;
    let s = erin.state_where(|s| s.you_hold).await;
    assert_eq!(s.holder.as_deref(), Some("erin"));
    let s = carol.state_where(|s| !s.you_hold).await;
    assert_eq!(s.holder.as_deref(), Some("erin"));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_messages_get_their_codes_and_the_connection_stays_up() {
    let config = RelayConfig {
        max_client_message_bytes: 1024,
        ..quick()
    };
    let h = start(false, config, patient_sim()).await;
    let mut commands = h.sim.commands();
    let mut carol = Operator::connect(&h, "carol").await;
    carol.state_where(|s| s.robot_online).await;
    let catalogue: &[(&str, ErrorCode)] = &[
        ("not json", ErrorCode::MalformedMessage),
        ("", ErrorCode::MalformedMessage),
        ("42", ErrorCode::MalformedMessage),
        (r#"{"no":"type"}"#, ErrorCode::MalformedMessage),
        (r#"{"type":7}"#, ErrorCode::MalformedMessage),
        (r#"{"type":"fly"}"#, ErrorCode::UnknownType),
        (r#"{"type":"lease"}"#, ErrorCode::InvalidField),
        (
            r#"{"type":"lease","action":"steal"}"#,
            ErrorCode::InvalidField,
        ),
        (
            r#"{"type":"cmd","seq":1,"t":0,"linear_x":"fast","angular_z":0}"#,
            ErrorCode::InvalidField,
        ),
        (
            r#"{"type":"cmd","seq":-1,"t":0,"linear_x":0,"angular_z":0}"#,
            ErrorCode::InvalidField,
        ),
        (r#"{"type":"heartbeat"}"#, ErrorCode::InvalidField),
        // Before taking the lease, a valid command is refused.
        (
            r#"{"type":"cmd","seq":1,"t":0,"linear_x":0.1,"angular_z":0}"#,
            ErrorCode::LeaseHeld,
        ),
    ];
    for (text, code) in catalogue {
        carol.send_text(text).await;
        assert_eq!(carol.error_code().await, *code, "for {text:?}");
    }
    carol
        .ws
        .send(tokio_tungstenite::tungstenite::Message::binary(vec![
            1, 2, 3,
        ]))
        .await
        .unwrap();
    assert_eq!(carol.error_code().await, ErrorCode::BinaryNotSupported);
    // Still up: the lease, a command, and a number too large for a velocity (JSON has no NaN or
    // infinity, so it is refused as unreadable; the relay also checks finiteness itself).
    carol.take().await;
    carol.state_where(|s| s.you_hold).await;
    carol.cmd(1, 0.1, 0.0).await;
    assert_eq!(
        next_command(&mut commands, Duration::from_secs(2))
            .await
            .unwrap()
            .twist
            .linear
            .x,
        0.1
    );
    carol
        .send_text(r#"{"type":"cmd","seq":2,"t":0,"linear_x":1e400,"angular_z":0}"#)
        .await;
    assert_eq!(carol.error_code().await, ErrorCode::MalformedMessage);
    assert!(
        commands.try_recv().is_err(),
        "nothing sent for a bad command"
    );
    // Past the size limit the connection is closed.
    let big = format!(
        r#"{{"type":"heartbeat","t":0,"pad":"{}"}}"#,
        "x".repeat(2000)
    );
    let _ = carol
        .ws
        .send(tokio_tungstenite::tungstenite::Message::text(big))
        .await;
    let end = tokio::time::timeout(Duration::from_secs(3), async {
        loop {
            match carol.ws.next().await {
                None | Some(Err(_)) => return None,
                Some(Ok(tokio_tungstenite::tungstenite::Message::Close(f))) => return f,
                Some(Ok(_)) => {}
            }
        }
    })
    .await
    .expect("the connection is closed");
    if let Some(f) = end {
        assert_eq!(u16::from(f.code), 1009, "message too big");
    }
    // And the robot was told to stop when its holder went.
    let stop = next_command(&mut commands, Duration::from_secs(2))
        .await
        .unwrap();
    assert_eq!(stop.twist.linear.x, 0.0);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn commands_beyond_the_rate_are_refused_but_a_stop_never_is() {
    let config = RelayConfig {
        max_commands_per_second: 5,
        ..quick()
    };
    let h = start(false, config, patient_sim()).await;
    let mut commands = h.sim.commands();
    let mut carol = Operator::connect(&h, "carol").await;
    carol.state_where(|s| s.robot_online).await;
    carol.take().await;
    carol.state_where(|s| s.you_hold).await;
    for seq in 1..=8 {
        carol.cmd(seq, 0.1, 0.0).await;
    }
    carol.cmd(9, 0.0, 0.0).await;
    let limited = carol
        .count_errors(ErrorCode::RateLimited, Duration::from_millis(800))
        .await;
    assert!(limited >= 2, "{limited} refused");
    let mut last = None;
    while let Some(c) = next_command(&mut commands, Duration::from_millis(300)).await {
        last = Some(c);
    }
    assert_eq!(last.unwrap().twist.linear.x, 0.0, "the stop went through");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_robot_shows_online_when_its_tunnel_opens_and_offline_when_it_closes() {
    let h = start(false, quick(), patient_sim()).await;
    let tunnel = h.store.tunnels(h.ada_robot).await.unwrap().remove(0);
    h.store.close_tunnel(tunnel.id).await.unwrap();
    let mut carol = Operator::connect(&h, "carol").await;
    carol.take().await;
    let s = carol.state_where(|s| s.you_hold).await;
    assert!(!s.robot_online);
    carol.cmd(1, 0.1, 0.0).await;
    assert_eq!(carol.error_code().await, ErrorCode::RobotOffline);
    h.store
        .open_tunnel(h.ada_robot, 9090, &h.sim.addr().to_string(), "test-gw", 0)
        .await
        .unwrap();
    let s = carol
        .state_where(|s| s.robot_online && s.robot_rtt_ms.is_some())
        .await;
    assert!(s.robot_rtt_ms.unwrap() < 1000.0);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn logging_out_ends_the_drive() {
    let config = RelayConfig {
        session_recheck_s: 1,
        ..quick()
    };
    let h = start(false, config, patient_sim()).await;
    let mut carol = Operator::connect(&h, "carol").await;
    carol.state_where(|_| true).await;
    let hash = carebridge_service_kit::tokens::hash_secret("cbs_carol");
    h.store.revoke_login_session(&hash, 1).await.unwrap();
    let closed = tokio::time::timeout(Duration::from_secs(4), async {
        loop {
            match carol.ws.next().await {
                Some(Ok(tokio_tungstenite::tungstenite::Message::Close(f))) => return f,
                None | Some(Err(_)) => return None,
                Some(Ok(_)) => {}
            }
        }
    })
    .await
    .expect("closed after logout");
    assert_eq!(
        u16::from(closed.unwrap().code),
        carebridge_relay::CLOSE_LOGGED_OUT
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_viewer_that_does_not_read_never_delays_the_drivers_commands() {
    let h = start(false, quick(), patient_sim()).await;
    // In place of the sim, a robot whose camera sends 384 KiB frames 20 times a second (the
    // relay does not decode the JPEG), so that a viewer who does not read fills her socket
    // buffers within a second; it reports each /cmd_vel it receives, with when.
    let flood = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = flood.local_addr().unwrap().to_string();
    let (got_tx, mut got) = tokio::sync::mpsc::unbounded_channel::<(Instant, f64)>();
    tokio::spawn(async move {
        use base64::Engine;
        let data = base64::engine::general_purpose::STANDARD.encode(vec![0xAB_u8; 384 * 1024]);
        let frame = serde_json::json!({"op": "publish", "topic": "/camera/image/compressed",
            "msg": {"format": "jpeg", "data": data}})
        .to_string();
        while let Ok((tcp, _)) = flood.accept().await {
            let Ok(ws) = tokio_tungstenite::accept_async(tcp).await else {
                continue;
            };
            let (mut tx, mut rx) = ws.split();
            let got_tx = got_tx.clone();
            tokio::spawn(async move {
                while let Some(Ok(m)) = rx.next().await {
                    let Ok(v) =
                        serde_json::from_str::<serde_json::Value>(m.to_text().unwrap_or(""))
                    else {
                        continue;
                    };
                    if v["op"] == "publish" && v["topic"] == "/cmd_vel" {
                        let x = v["msg"]["linear"]["x"].as_f64().unwrap();
                        let _ = got_tx.send((Instant::now(), x));
                    }
                }
            });
            let frame = frame.clone();
            tokio::spawn(async move {
                let mut tick = tokio::time::interval(Duration::from_millis(50));
                loop {
                    tick.tick().await;
                    if tx
                        .send(tokio_tungstenite::tungstenite::Message::text(frame.clone()))
                        .await
                        .is_err()
                    {
                        return;
                    }
                }
            });
        }
    });
    let tunnel = h.store.tunnels(h.ada_robot).await.unwrap().remove(0);
    h.store.close_tunnel(tunnel.id).await.unwrap();
    h.store
        .open_tunnel(h.ada_robot, 9090, &addr, "test-gw", 0)
        .await
        .unwrap();
    // Erin's socket has a tiny receive window and she does not read.
    let socket = tokio::net::TcpSocket::new_v4().unwrap();
    socket.set_recv_buffer_size(4096).unwrap();
    let tcp = socket.connect(h.base.parse().unwrap()).await.unwrap();
    let (mut erin, _) =
        tokio_tungstenite::client_async(request(&h.base, "ada-bot", Some("erin"), &[]), tcp)
            .await
            .unwrap();
    let mut carol = Operator::connect(&h, "carol").await;
    carol.state_where(|s| s.robot_online).await;
    carol.take().await;
    carol.state_where(|s| s.you_hold).await;
    // Carol reads in the background (as a browser does) while she drives.
    let (mut to_relay, mut from_relay) = carol.ws.split();
    let reader = tokio::spawn(async move { while let Some(Ok(_)) = from_relay.next().await {} });
    let mut worst = Duration::ZERO;
    let mut seq = 0u64;
    let drive_until = Instant::now() + Duration::from_secs(3);
    while Instant::now() < drive_until {
        seq += 1;
        let sent = Instant::now();
        let linear = if seq.is_multiple_of(2) { 0.1 } else { 0.2 };
        let frame =
            serde_json::json!({"type":"cmd","seq":seq,"t":0,"linear_x":linear,"angular_z":0});
        to_relay
            .send(tokio_tungstenite::tungstenite::Message::text(
                frame.to_string(),
            ))
            .await
            .unwrap();
        let (at, x) = tokio::time::timeout(Duration::from_secs(2), got.recv())
            .await
            .expect("the robot got the command")
            .unwrap();
        assert_eq!(x, linear);
        worst = worst.max(at.duration_since(sent));
        tokio::time::sleep(Duration::from_millis(60)).await;
    }
    reader.abort();
    assert!(seq >= 5, "{seq} commands");
    assert!(
        worst < Duration::from_millis(250),
        "a command took {worst:?}"
    );
    // While stuck, Erin sends more bad messages than her error queue holds (within the message
    // rate), then asks for the lease: the refusals beyond `error_queue` are dropped rather than
    // blocking her reader, so her `take` still reaches the hub.
    let error_queue = quick().error_queue;
    for _ in 0..error_queue + 24 {
        erin.send(tokio_tungstenite::tungstenite::Message::text("not json"))
            .await
            .unwrap();
    }
    tokio::time::sleep(Duration::from_millis(1100)).await;
    erin.send(tokio_tungstenite::tungstenite::Message::text(
        r#"{"type":"lease","action":"take"}"#,
    ))
    .await
    .unwrap();
    // Erin was stuck (her frames were shed oldest first), not cut off: she reads on.
    let (mut frames, mut errors, mut in_line) = (0, 0, false);
    let reading_until = Instant::now() + Duration::from_secs(20);
    while frames < 5 || !in_line {
        assert!(
            Instant::now() < reading_until,
            "erin's take never reached the hub ({frames} frames, {errors} refusals)"
        );
        match tokio::time::timeout(Duration::from_secs(10), erin.next()).await {
            Ok(Some(Ok(tokio_tungstenite::tungstenite::Message::Binary(_)))) => frames += 1,
            Ok(Some(Ok(tokio_tungstenite::tungstenite::Message::Text(t)))) => {
                let v: serde_json::Value = serde_json::from_str(&t).unwrap();
                if v["type"] == "error" {
                    errors += 1;
                }
                // In line behind Carol, or already holding it if Carol's lease lapsed.
                if v["type"] == "state" && (v["queued"] == 1 || v["you_hold"] == true) {
                    in_line = true;
                }
            }
            Ok(Some(Ok(_))) => {}
            other => panic!("erin's stream ended: {other:?} ({frames} frames, in line: {in_line})"),
        }
    }
    assert!(
        (1..=error_queue + 1).contains(&errors),
        "{errors} refusals reached erin; her queue holds {error_queue}"
    );
    let text = h.metrics.render();
    let dropped: f64 = text
        .lines()
        .find(|l| l.starts_with("carebridge_relay_video_dropped_total{robot=\"ada-bot\"}"))
        .and_then(|l| l.rsplit(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or(0.0);
    assert!(
        dropped >= 1.0,
        "erin's writer never blocked, so nothing was shown:\n{text}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_robot_message_over_the_limit_drops_the_link() {
    // The sim's 320x240 camera frames are several kB of base64: over a 1000-byte limit.
    let config = RelayConfig {
        max_robot_message_bytes: 1000,
        ..quick()
    };
    let h = start(false, config, patient_sim()).await;
    let mut carol = Operator::connect(&h, "carol").await;
    carol.state_where(|s| s.robot_online).await;
    carol.state_where(|s| !s.robot_online).await;
    // It reconnects: small messages (odometry) get through between drops.
    carol
        .until(|m| matches!(m, ServerMessage::Odom(_)).then_some(()))
        .await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_robot_that_stops_answering_pings_is_dropped() {
    let h = start(false, quick(), patient_sim()).await;
    // A "robot" that completes the WebSocket handshake and then never reads again (so it never
    // answers a ping), in place of the sim.
    let frozen = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = frozen.local_addr().unwrap().to_string();
    tokio::spawn(async move {
        let mut held = Vec::new();
        while let Ok((tcp, _)) = frozen.accept().await {
            if let Ok(ws) = tokio_tungstenite::accept_async(tcp).await {
                held.push(ws);
            }
        }
    });
    let tunnel = h.store.tunnels(h.ada_robot).await.unwrap().remove(0);
    h.store.close_tunnel(tunnel.id).await.unwrap();
    h.store
        .open_tunnel(h.ada_robot, 9090, &addr, "test-gw", 0)
        .await
        .unwrap();
    let mut carol = Operator::connect(&h, "carol").await;
    carol.state_where(|s| s.robot_online).await;
    let up = Instant::now();
    carol.state_where(|s| !s.robot_online).await;
    // Pings every 200 ms; three intervals without a pong.
    assert!(up.elapsed() < Duration::from_secs(3), "{:?}", up.elapsed());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn messages_beyond_the_per_connection_rate_are_refused() {
    let config = RelayConfig {
        max_client_messages_per_second: 5,
        ..quick()
    };
    let h = start(false, config, patient_sim()).await;
    let mut carol = Operator::connect(&h, "carol").await;
    carol.state_where(|_| true).await;
    for i in 0..12 {
        carol
            .send(&ClientMessage::Heartbeat { t: f64::from(i) })
            .await;
    }
    let limited = carol
        .count_errors(ErrorCode::RateLimited, Duration::from_millis(800))
        .await;
    assert!(limited >= 5, "{limited} of 12 refused at 5 per second");
    // A second later the budget is back.
    tokio::time::sleep(Duration::from_millis(1100)).await;
    carol.send(&ClientMessage::Heartbeat { t: 99.0 }).await;
    carol.state_where(|s| s.echo_t == Some(99.0)).await;
}
