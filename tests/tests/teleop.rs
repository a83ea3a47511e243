//! Teleoperation through the cloud, end to end, in a real headless Chromium: the simulated robot
//! (`robot sim`'s rosbridge server) opens its reverse tunnel to our SSH gateway with
//! `carebridge_robot::tunnel`; the caregiver logs in on the dashboard, opens the robot's drive
//! page, takes the lease, drives it with the page's button and the keyboard, and closes the page
//! while it moves. The robot moved, and it stopped when the page closed: the robot's own
//! watchdog is set to a minute here, so the stop is the relay's.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use carebridge_e2e::{browser_script, gateway, robot_key, Stack, PASSWORD};
use carebridge_robot::sim::{Sim, SimConfig};
use carebridge_robot::tunnel::{keep_open, TunnelOptions};
use carebridge_robot::Backoff;
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_caregiver_drives_the_robot_from_the_browser_and_closing_the_page_stops_it() {
    let stack = Stack::start(false).await;
    let dir = tempfile::tempdir().unwrap();

    // The robot: a rosbridge server on its own loopback port, its key registered.
    let sim_listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let sim = Sim::start(
        sim_listener,
        SimConfig {
            watchdog_ms: 60_000,
            ..SimConfig::default()
        },
        stack.shutdown.clone(),
    )
    .unwrap();
    let robot_key = robot_key(
        stack.store.as_ref(),
        stack.robot_id,
        &dir.path().join("robot_key"),
    )
    .await;

    // The cloud's gateway, and the robot's tunnel to it.
    let (ssh_addr, gateway_stop) = gateway(stack.store.clone(), dir.path(), 0).await;
    let (opened, mut open) = tokio::sync::watch::channel(false);
    let options = TunnelOptions {
        gateway: ssh_addr.to_string(),
        user: "ada-bot".into(),
        key: Arc::new(robot_key),
        known_hosts: dir.path().join("known_hosts"),
        remote_port: 9090,
        local: sim.addr().to_string(),
        keepalive: Duration::from_secs(5),
        backoff: Backoff::new(Duration::from_millis(100), Duration::from_secs(1), 7),
    };
    tokio::spawn(keep_open(options, opened, stack.shutdown.clone()));
    tokio::time::timeout(Duration::from_secs(20), open.wait_for(|up| *up))
        .await
        .expect("the tunnel opened")
        .unwrap();

    let shot = dir.path().join("teleop.png");
    let mut node = browser_script(
        "teleop.mjs",
        &[
            stack.base.as_ref(),
            "carol".as_ref(),
            PASSWORD.as_ref(),
            shot.as_os_str(),
        ],
    );
    let mut lines = BufReader::new(node.stdout.take().unwrap()).lines();
    let mut stdin = node.stdin.take().unwrap();
    let mut seen = Vec::new();
    let mut moving_before_close = None;
    let mut closed_at = None;
    let outcome = tokio::time::timeout(Duration::from_secs(120), async {
        while let Some(line) = lines.next_line().await.unwrap() {
            seen.push(line.clone());
            if line == "DRIVING" {
                moving_before_close = Some(sim.state());
                stdin.write_all(b"CLOSE\n").await.unwrap();
            }
            if line == "CLOSED" {
                closed_at = Some(Instant::now());
            }
        }
    })
    .await;
    let status = node.wait().await.unwrap();
    assert!(
        outcome.is_ok(),
        "the browser test timed out; it said {seen:?}"
    );
    assert!(status.success(), "the browser test failed: {seen:?}");
    assert!(
        !seen
            .iter()
            .any(|l| l.starts_with("PAGEERROR") || l.starts_with("CONSOLE")),
        "{seen:?}"
    );
    assert!(seen.iter().any(|l| l == "VIDEO 320x240"), "{seen:?}");
    let rtt: f64 = seen
        .iter()
        .find_map(|l| l.strip_prefix("RTT "))
        .expect("an RTT line")
        .parse()
        .unwrap();
    assert!(rtt > 0.0 && rtt < 1000.0, "RTT {rtt} ms");

    // It moved: by the button, then it was moving under the held key when the page closed.
    let before = moving_before_close.expect("the page drove");
    assert!(before.x > 0.05, "the robot moved forward: {before:?}");
    assert!(
        before.linear_x > 0.0,
        "moving when the page closed: {before:?}"
    );
    // And it stopped, promptly, with no command from the page after it closed.
    let closed_at = closed_at.expect("the page closed");
    let mut state = sim.watch_state();
    tokio::time::timeout(
        Duration::from_secs(3),
        state.wait_for(|s| s.linear_x == 0.0),
    )
    .await
    .expect("the robot stopped after the page closed")
    .unwrap();
    let stopped_after = closed_at.elapsed();
    let s = sim.state();
    assert_eq!(
        s.watchdog_stops, 0,
        "the relay stopped it, not the robot's watchdog"
    );
    let at_stop = s.x;
    tokio::time::sleep(Duration::from_millis(500)).await;
    assert_eq!(sim.state().x, at_stop, "still stopped");
    assert!(stopped_after < Duration::from_secs(3));
    // The store has the tunnel the relay went through.
    assert_eq!(stack.store.tunnels(stack.robot_id).await.unwrap().len(), 1);
    if let Ok(path) = std::env::var("CAREBRIDGE_TELEOP_SCREENSHOT") {
        std::fs::copy(&shot, path).unwrap();
    }
    gateway_stop.cancel();
    stack.shutdown.cancel();
}
