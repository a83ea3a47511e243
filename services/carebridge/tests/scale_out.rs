//! The behaviour scale-out relies on, with real processes: two `carebridge serve --role
//! recognizer` replicas on one Postgres behind a TCP proxy (as a load balancer is). The replica
//! serving the robot is killed (SIGKILL) just after it raised a fall warning; the robot
//! reconnects through the proxy to the other replica and resumes its session, the warning still
//! escalates to an emergency, and the caregiver sees exactly one alert.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::*;
use std::io::{BufRead, BufReader, Write};
use std::process::Stdio;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// A TCP proxy on loopback: each connection goes to the first backend that accepts it, in
/// order (a load balancer's failover); how many connections each backend got is counted.
fn proxy(rt: &tokio::runtime::Runtime, backends: Vec<String>) -> (u16, Arc<Vec<AtomicUsize>>) {
    let listener = rt
        .block_on(tokio::net::TcpListener::bind("127.0.0.1:0"))
        .unwrap();
    let port = listener.local_addr().unwrap().port();
    let counts = Arc::new(
        backends
            .iter()
            .map(|_| AtomicUsize::new(0))
            .collect::<Vec<_>>(),
    );
    let served = counts.clone();
    rt.spawn(async move {
        while let Ok((mut client, _)) = listener.accept().await {
            let (backends, served) = (backends.clone(), served.clone());
            tokio::spawn(async move {
                for (i, b) in backends.iter().enumerate() {
                    if let Ok(mut server) = tokio::net::TcpStream::connect(b).await {
                        served[i].fetch_add(1, Ordering::SeqCst);
                        let _ = tokio::io::copy_bidirectional(&mut client, &mut server).await;
                        return;
                    }
                }
            });
        }
    });
    (port, counts)
}

#[test]
fn a_robot_fails_over_to_another_recognizer_and_its_alert_is_neither_lost_nor_doubled() {
    let rt = tokio::runtime::Runtime::new().unwrap();
    let url = rt.block_on(carebridge_store::testing::postgres_url());
    let dir = tempfile::tempdir().unwrap();
    let env = [
        ("CAREBRIDGE_DATABASE_URL", url.as_str()),
        // the robot streams faster than real time
        (
            "CAREBRIDGE_RECOGNIZER__LIMITS__MAX_FRAMES_PER_SECOND",
            "400",
        ),
    ];
    let ok = |args: &[&str], stdin: Option<&str>| {
        let mut child = carebridge(dir.path(), &env, args)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        if let Some(s) = stdin {
            writeln!(child.stdin.take().unwrap(), "{s}").unwrap();
        }
        drop(child.stdin.take());
        let out = child.wait_with_output().unwrap();
        assert!(out.status.success(), "{args:?}: {}", text(&out.stderr));
        text(&out.stdout)
    };
    ok(&["migrate"], None);
    let password = "a long enough password";
    ok(&["admin", "person", "add", "Grandma Rose"], None);
    ok(
        &[
            "admin",
            "caregiver",
            "add",
            "alice",
            "--display-name",
            "Alice",
        ],
        Some(password),
    );
    ok(&["admin", "assign", "alice", "1"], None);
    let robot = ok(&["admin", "robot", "add", "rosebot", "--person", "1"], None);
    let token = robot.lines().find(|l| l.starts_with("cbr_")).unwrap();

    let first = Server::start(dir.path(), &env, &["serve", "--role", "recognizer"]);
    let second = Server::start(dir.path(), &env, &["serve", "--role", "recognizer"]);
    let portal = Server::start(dir.path(), &env, &["serve", "--role", "portal"]);
    let addr = |s: &Server| s.base.trim_start_matches("http://").to_string();
    let (port, served) = proxy(&rt, vec![addr(&first), addr(&second)]);

    // the fall the detector sees, at twice real time, through the proxy
    let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
    let stream_url = format!("ws://127.0.0.1:{port}/v1/stream");
    let mut robot = carebridge(
        dir.path(),
        &[],
        &[
            "robot",
            "replay",
            "--url",
            &stream_url,
            "--token",
            token,
            "--fall",
            "--speed",
            "2",
            "--seed",
            "0",
            "--data",
            data.to_str().unwrap(),
        ],
    )
    .stdout(Stdio::piped())
    .stderr(Stdio::piped())
    .spawn()
    .unwrap();
    let mut said = String::new();
    let mut lines = BufReader::new(robot.stdout.take().unwrap()).lines();
    let mut first = Some(first);
    for line in lines.by_ref() {
        let line = line.unwrap();
        said.push_str(&line);
        said.push('\n');
        if line.contains("FALL Warning") {
            // the replica that raised it dies at once, with no goodbye
            let mut dying = first.take().unwrap();
            dying.child.kill().unwrap();
            dying.child.wait().unwrap();
            break;
        }
    }
    for line in lines {
        said.push_str(&line.unwrap());
        said.push('\n');
    }
    let status = robot.wait().unwrap();
    let mut stderr = String::new();
    std::io::Read::read_to_string(&mut robot.stderr.take().unwrap(), &mut stderr).unwrap();
    eprintln!("the robot said:\n{said}{stderr}");
    assert!(status.success(), "{said}{stderr}");
    assert!(first.is_none(), "the robot never heard of a fall:\n{said}");
    assert!(
        served[1].load(Ordering::SeqCst) >= 1,
        "the robot reached the second replica"
    );
    let sessions: std::collections::BTreeSet<&str> = said
        .lines()
        .filter(|l| l.starts_with("welcome: session "))
        .filter_map(|l| l.split_whitespace().nth(2))
        .collect();
    assert!(
        said.matches("welcome: session").count() >= 2 && sessions.len() == 1,
        "one session, resumed on the other replica: {sessions:?}\n{said}"
    );
    assert!(
        said.contains("FALL Emergency"),
        "the warning escalated on the surviving replica:\n{said}"
    );
    // the surviving replica took over why it was raised, from the store
    assert!(
        said.lines()
            .any(|l| l.contains("FALL Emergency") && l.contains("(sudden descent)")),
        "the emergency says why the warning was raised:\n{said}"
    );

    // the caregiver's view: one fall, one alert, escalated
    let client = reqwest::blocking::Client::new();
    let login: serde_json::Value = client
        .post(format!("{}/v1/login", portal.base))
        .json(&serde_json::json!({"username": "alice", "password": password}))
        .send()
        .unwrap()
        .json()
        .unwrap();
    let bearer = login["token"].as_str().unwrap();
    let deadline = Instant::now() + Duration::from_secs(10);
    let alerts = loop {
        let alerts: serde_json::Value = client
            .get(format!("{}/v1/alerts", portal.base))
            .bearer_auth(bearer)
            .send()
            .unwrap()
            .json()
            .unwrap();
        let items = alerts["items"].as_array().unwrap().clone();
        if items.iter().any(|a| a["level"] == "emergency") || Instant::now() > deadline {
            break items;
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    assert_eq!(alerts.len(), 1, "neither lost nor doubled: {alerts:?}");
    assert_eq!(alerts[0]["level"], "emergency", "{alerts:?}");
    drop(second);
    drop(portal);
}
