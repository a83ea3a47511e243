//! Several SSH gateways on one store, as scale-out runs them: two robots open their reverse
//! tunnels to two different gateway instances; each tunnel is recorded with the instance that
//! holds it, and the one relay dials the right one: a caregiver's command to each robot moves
//! that robot and not the other.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use carebridge_e2e::{gateway_named, robot_key, Stack, PASSWORD};
use carebridge_proto::rest::NewRobotRequest;
use carebridge_robot::sim::{Sim, SimConfig};
use carebridge_robot::tunnel::{keep_open, TunnelOptions};
use carebridge_robot::Backoff;
use futures_util::{SinkExt, StreamExt};
use std::sync::Arc;
use std::time::Duration;
use tokio_tungstenite::tungstenite::{client::IntoClientRequest, Message};

/// Takes the lease on `robot` through the relay and commands 0.3 m/s until the relay reports
/// the robot's odometry past 5 cm (or 20 s pass); the distance.
async fn drive(base: &str, bearer: &str, robot: &str) -> f64 {
    let url = format!("{}/v1/teleop/{robot}", base.replace("http://", "ws://"));
    let mut request = url.into_client_request().unwrap();
    request
        .headers_mut()
        .insert("authorization", format!("Bearer {bearer}").parse().unwrap());
    let (mut ws, _) = tokio_tungstenite::connect_async(request).await.unwrap();
    let text = |v: serde_json::Value| Message::text(v.to_string());
    ws.send(text(serde_json::json!({"type": "lease", "action": "take"})))
        .await
        .unwrap();
    let mut furthest: f64 = 0.0;
    let until = tokio::time::Instant::now() + Duration::from_secs(20);
    let mut seq = 0;
    while tokio::time::Instant::now() < until && furthest < 0.05 {
        seq += 1;
        ws.send(text(
            serde_json::json!({"type": "cmd", "seq": seq, "t": 0.0,
            "linear_x": 0.3, "angular_z": 0.0}),
        ))
        .await
        .unwrap();
        if let Ok(Some(Ok(Message::Text(t)))) =
            tokio::time::timeout(Duration::from_millis(100), ws.next()).await
        {
            let v: serde_json::Value = serde_json::from_str(t.as_str()).unwrap();
            if v["type"] == "odom" {
                furthest = furthest.max(v["x"].as_f64().unwrap_or(0.0));
            }
        }
    }
    let _ = ws.close(None).await;
    furthest
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_gateways_each_hold_their_robots_tunnels_and_the_relay_dials_the_right_one() {
    let stack = Stack::start(true).await;
    let dir = tempfile::tempdir().unwrap();
    let second = carebridge_portal::admin::actions::create_robot(
        stack.store.as_ref(),
        &NewRobotRequest {
            name: "ada-bot-2".into(),
            person_id: Some(stack.person),
            allowed_ports: vec![9090],
        },
    )
    .await
    .unwrap();
    let mut sims = Vec::new();
    for (i, (robot_id, name, instance)) in [
        (stack.robot_id, "ada-bot", "gateway-a"),
        (second.robot.id, "ada-bot-2", "gateway-b"),
    ]
    .into_iter()
    .enumerate()
    {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let sim = Sim::start(listener, SimConfig::default(), stack.shutdown.clone()).unwrap();
        let key_dir = dir.path().join(format!("robot-{i}"));
        std::fs::create_dir_all(&key_dir).unwrap();
        let key = robot_key(stack.store.as_ref(), robot_id, &key_dir.join("key")).await;
        let (ssh, _stop) = gateway_named(stack.store.clone(), &key_dir, 0, instance).await;
        let (opened, mut open) = tokio::sync::watch::channel(false);
        tokio::spawn(keep_open(
            TunnelOptions {
                gateway: ssh.to_string(),
                user: name.into(),
                key: Arc::new(key),
                known_hosts: key_dir.join("known_hosts"),
                remote_port: 9090,
                local: sim.addr().to_string(),
                keepalive: Duration::from_secs(5),
                backoff: Backoff::new(Duration::from_millis(100), Duration::from_secs(1), 7),
            },
            opened,
            stack.shutdown.clone(),
        ));
        tokio::time::timeout(Duration::from_secs(20), open.wait_for(|up| *up))
            .await
            .expect("the tunnel opened")
            .unwrap();
        let tunnels = stack.store.tunnels(robot_id).await.unwrap();
        assert_eq!(tunnels.len(), 1, "{tunnels:?}");
        assert_eq!(tunnels[0].gateway, instance, "recorded with its gateway");
        sims.push((name, sim, _stop));
    }
    let login: serde_json::Value = reqwest::Client::new()
        .post(format!("{}/v1/login", stack.base))
        .json(&serde_json::json!({"username": "carol", "password": PASSWORD}))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let bearer = login["token"].as_str().unwrap().to_string();
    for (i, (name, sim, _)) in sims.iter().enumerate() {
        // the robot driven before has stopped (the relay stops it when the caregiver leaves,
        // its own watchdog after half a second)
        tokio::time::sleep(Duration::from_secs(1)).await;
        let before: Vec<f64> = sims.iter().map(|(_, s, _)| s.state().x).collect();
        let moved = drive(&stack.base, &bearer, name).await;
        assert!(
            moved > 0.05,
            "{name} moved {moved} m through its own gateway"
        );
        assert!(sim.state().x > before[i] + 0.05, "{name} itself moved");
        let other = &sims[1 - i].1;
        assert!(
            (other.state().x - before[1 - i]).abs() < 1e-9,
            "the other robot did not move"
        );
    }
    stack.shutdown.cancel();
}
