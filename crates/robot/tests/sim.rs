//! `robot sim` over a real socket with a plain rosbridge client: the subset it serves, the
//! camera, odometry, `/cmd_vel` and its own watchdog.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use base64::Engine;
use carebridge_robot::sim::{Sim, SimConfig};
use futures_util::{SinkExt, StreamExt};
use serde_json::{json, Value};
use std::time::Duration;
use tokio_tungstenite::tungstenite::Message;
use tokio_util::sync::CancellationToken;

type Ws =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

async fn start(config: SimConfig) -> (Sim, CancellationToken) {
    let stop = CancellationToken::new();
    let l = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    (Sim::start(l, config, stop.clone()).unwrap(), stop)
}

async fn client(sim: &Sim) -> Ws {
    tokio_tungstenite::connect_async(format!("ws://{}/", sim.addr()))
        .await
        .unwrap()
        .0
}

async fn send(ws: &mut Ws, v: Value) {
    ws.send(Message::text(v.to_string())).await.unwrap();
}

/// The next message matching `pick` within 5 s.
async fn next_where(ws: &mut Ws, pick: impl Fn(&Value) -> bool) -> Value {
    tokio::time::timeout(Duration::from_secs(5), async {
        loop {
            if let Some(Ok(Message::Text(t))) = ws.next().await {
                let v: Value = serde_json::from_str(t.as_str()).unwrap();
                if pick(&v) {
                    return v;
                }
            }
        }
    })
    .await
    .expect("a matching message within 5 s")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_rosbridge_subset_camera_and_odometry() {
    let (sim, stop) = start(SimConfig::default()).await;
    let mut a = client(&sim).await;
    let mut b = client(&sim).await;
    // Refusals are status messages.
    a.send(Message::text("not json")).await.unwrap();
    let s = next_where(&mut a, |v| v["op"] == "status").await;
    assert_eq!(s["level"], "error");
    send(&mut a, json!({"op": "call_service", "service": "/x"})).await;
    next_where(&mut a, |v| v["op"] == "status").await;
    send(
        &mut a,
        json!({"op": "publish", "topic": "/cmd_vel", "msg": {"linear": 1}}),
    )
    .await;
    let s = next_where(&mut a, |v| v["op"] == "status").await;
    assert!(s["msg"].as_str().unwrap().contains("not a Twist"), "{s}");

    // A publish on any topic reaches the other clients subscribed to it, and only while they are.
    send(
        &mut b,
        json!({"op": "subscribe", "topic": "/chatter", "type": "std_msgs/String"}),
    )
    .await;
    send(
        &mut a,
        json!({"op": "advertise", "topic": "/chatter", "type": "std_msgs/String"}),
    )
    .await;
    tokio::time::sleep(Duration::from_millis(100)).await;
    send(
        &mut a,
        json!({"op": "publish", "topic": "/chatter", "msg": {"data": "hello"}}),
    )
    .await;
    let got = next_where(&mut b, |v| v["topic"] == "/chatter").await;
    assert_eq!(got["msg"]["data"], "hello");

    // Camera: base64 JPEG with a fresh stamp; odometry: a pose.
    send(
        &mut b,
        json!({"op": "subscribe", "topic": "/camera/image/compressed"}),
    )
    .await;
    send(&mut b, json!({"op": "subscribe", "topic": "/odom"})).await;
    let image = next_where(&mut b, |v| v["topic"] == "/camera/image/compressed").await;
    assert_eq!(image["msg"]["format"], "jpeg");
    let jpeg = base64::engine::general_purpose::STANDARD
        .decode(image["msg"]["data"].as_str().unwrap())
        .unwrap();
    assert_eq!(&jpeg[..2], &[0xFF, 0xD8]);
    let stamp = image["msg"]["header"]["stamp"]["sec"].as_u64().unwrap();
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_secs();
    assert!(now.abs_diff(stamp) <= 2, "stamped now");
    let odom = next_where(&mut b, |v| v["topic"] == "/odom").await;
    assert_eq!(odom["msg"]["pose"]["pose"]["orientation"]["w"], 1.0);

    // Unsubscribed: no more odometry.
    send(&mut b, json!({"op": "unsubscribe", "topic": "/odom"})).await;
    send(
        &mut b,
        json!({"op": "unsubscribe", "topic": "/camera/image/compressed"}),
    )
    .await;
    tokio::time::sleep(Duration::from_millis(300)).await;
    while let Ok(Some(_)) = tokio::time::timeout(Duration::from_millis(50), b.next()).await {}
    let quiet = tokio::time::timeout(Duration::from_millis(400), b.next()).await;
    assert!(
        quiet.is_err(),
        "still receiving after unsubscribe: {quiet:?}"
    );
    stop.cancel();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cmd_vel_moves_the_robot_until_its_own_watchdog_stops_it() {
    let (sim, stop) = start(SimConfig {
        watchdog_ms: 300,
        ..SimConfig::default()
    })
    .await;
    let mut ws = client(&sim).await;
    let twist = json!({"linear": {"x": 0.5, "y": 0, "z": 0}, "angular": {"x": 0, "y": 0, "z": 0}});
    send(
        &mut ws,
        json!({"op": "publish", "topic": "/cmd_vel", "msg": twist}),
    )
    .await;
    let mut state = sim.watch_state();
    state.wait_for(|s| s.commands == 1).await.unwrap();
    assert_eq!(sim.state().linear_x, 0.5);
    tokio::time::sleep(Duration::from_millis(800)).await;
    let s = sim.state();
    assert_eq!((s.linear_x, s.watchdog_stops), (0.0, 1), "{s:?}");
    // It moved about 0.5 m/s × 0.3 s before stopping itself.
    assert!((s.x - 0.15).abs() < 0.05, "{s:?}");
    stop.cancel();
}
