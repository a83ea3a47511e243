//! The robot's own tunnel client (`carebridge_robot::tunnel`, russh) against our gateway:
//! bytes reach the robot's local service and come back; after the gateway restarts, the
//! client reconnects by itself; a port the robot may not forward is refused for good.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use carebridge_e2e::{gateway, robot_key};
use carebridge_robot::tunnel::{keep_open, TunnelError, TunnelOptions};
use carebridge_robot::Backoff;
use carebridge_store::{NewRobot, Store};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio_util::sync::CancellationToken;

async fn echo() -> u16 {
    let l = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let port = l.local_addr().unwrap().port();
    tokio::spawn(async move {
        while let Ok((mut s, _)) = l.accept().await {
            tokio::spawn(async move {
                let mut buf = [0u8; 1024];
                while let Ok(n) = s.read(&mut buf).await {
                    if n == 0 || s.write_all(&buf[..n]).await.is_err() {
                        break;
                    }
                }
            });
        }
    });
    port
}

async fn endpoint(store: &dyn Store, robot: i64, within: Duration) -> String {
    let deadline = Instant::now() + within;
    loop {
        if let Some(t) = store.tunnels(robot).await.unwrap().first() {
            return t.endpoint.clone();
        }
        assert!(Instant::now() < deadline, "no tunnel within {within:?}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

async fn round_trip(endpoint: &str, msg: &[u8]) -> Vec<u8> {
    let mut s = tokio::net::TcpStream::connect(endpoint).await.unwrap();
    s.write_all(msg).await.unwrap();
    let mut buf = vec![0u8; msg.len()];
    s.read_exact(&mut buf).await.unwrap();
    buf
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_robot_tunnel_client_forwards_and_reconnects() {
    let dir = tempfile::tempdir().unwrap();
    let store = carebridge_store::open(
        &format!("sqlite://{}", dir.path().join("t.db").display()),
        4,
    )
    .unwrap();
    store.migrate().await.unwrap();
    let robot = store
        .create_robot(
            &NewRobot {
                name: "rosebot".into(),
                person_id: None,
                token_hash: "-".into(),
                allowed_ports: vec![9090],
            },
            0,
        )
        .await
        .unwrap()
        .robot
        .id;
    let robot_key = robot_key(store.as_ref(), robot, &dir.path().join("robot_key")).await;

    let port = tokio::net::TcpListener::bind("127.0.0.1:0")
        .await
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let (_, first) = gateway(store.clone(), dir.path(), port).await;
    let local = echo().await;
    let opts = |remote_port| TunnelOptions {
        gateway: format!("127.0.0.1:{port}"),
        user: "rosebot".into(),
        key: Arc::new(robot_key.clone()),
        known_hosts: dir.path().join("known_hosts"),
        remote_port,
        local: format!("127.0.0.1:{local}"),
        keepalive: Duration::from_secs(1),
        backoff: Backoff::new(Duration::from_millis(100), Duration::from_millis(500), 3),
    };
    let stop = CancellationToken::new();
    let (opened, mut is_open) = tokio::sync::watch::channel(false);
    let client = tokio::spawn(keep_open(opts(9090), opened, stop.clone()));
    let e = endpoint(store.as_ref(), robot, Duration::from_secs(10)).await;
    assert_eq!(
        round_trip(&e, b"ping through the tunnel").await,
        b"ping through the tunnel"
    );
    assert!(*is_open.borrow_and_update());
    assert!(
        dir.path().join("known_hosts").exists(),
        "the host key is pinned"
    );

    // The gateway restarts (same host key, same port): the client comes back by itself.
    first.cancel();
    let deadline = Instant::now() + Duration::from_secs(10);
    while !store.tunnels(robot).await.unwrap().is_empty() {
        assert!(
            Instant::now() < deadline,
            "the tunnel outlived its connection"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let (_, second) = gateway(store.clone(), dir.path(), port).await;
    let e = endpoint(store.as_ref(), robot, Duration::from_secs(15)).await;
    assert_eq!(round_trip(&e, b"again").await, b"again");

    // A port the robot may not forward ends the client with a clear error.
    let (opened, _) = tokio::sync::watch::channel(false);
    let refused = keep_open(opts(22), opened, CancellationToken::new()).await;
    assert!(
        matches!(refused, Err(TunnelError::ForwardRefused(22))),
        "{refused:?}"
    );

    stop.cancel();
    client.await.unwrap().unwrap();
    second.cancel();
}
