//! Two relay replicas on one store, as scale-out runs them: the teleoperation lease of a robot
//! lives in the store, so while a caregiver holds it through one relay, another caregiver
//! asking through the other relay is refused (and told who holds it), and that relay obeys none
//! of their commands; once the first lets go, the second gets it.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use carebridge_e2e::{Stack, PASSWORD};
use futures_util::{SinkExt, StreamExt};
use std::time::Duration;
use tokio_tungstenite::tungstenite::{client::IntoClientRequest, Message};

type Socket =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

async fn login(base: &str, username: &str) -> String {
    let v: serde_json::Value = reqwest::Client::new()
        .post(format!("{base}/v1/login"))
        .json(&serde_json::json!({"username": username, "password": PASSWORD}))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    v["token"].as_str().unwrap().to_string()
}

async fn connect(relay: &str, bearer: &str) -> Socket {
    let url = format!("{}/v1/teleop/ada-bot", relay.replace("http://", "ws://"));
    let mut request = url.into_client_request().unwrap();
    request
        .headers_mut()
        .insert("authorization", format!("Bearer {bearer}").parse().unwrap());
    tokio_tungstenite::connect_async(request).await.unwrap().0
}

async fn lease(ws: &mut Socket, action: &str) {
    ws.send(Message::text(
        serde_json::json!({"type": "lease", "action": action}).to_string(),
    ))
    .await
    .unwrap();
}

/// The next message that `pick` accepts, within 5 s.
async fn until(ws: &mut Socket, pick: impl Fn(&serde_json::Value) -> bool) -> serde_json::Value {
    tokio::time::timeout(Duration::from_secs(5), async {
        loop {
            let Some(Ok(Message::Text(t))) = ws.next().await else {
                panic!("the relay closed");
            };
            let v: serde_json::Value = serde_json::from_str(t.as_str()).unwrap();
            if pick(&v) {
                return v;
            }
        }
    })
    .await
    .expect("the relay answered")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_relays_never_both_grant_a_robots_lease() {
    let stack = Stack::start(true).await;
    // a second relay replica on the same store
    let second = carebridge_relay::Relay::new(
        stack.store.clone(),
        carebridge_relay::RelayConfig::default(),
        &carebridge_service_kit::Metrics::default(),
        stack.shutdown.clone(),
    );
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let other = format!("http://{}", listener.local_addr().unwrap());
    let sd = stack.shutdown.clone();
    tokio::spawn(async move {
        carebridge_service_kit::serve_http(listener, second.router(), sd)
            .await
            .unwrap()
    });
    let (carol, root) = (
        login(&stack.base, "carol").await,
        login(&stack.base, "root").await,
    );
    let mut a = connect(&stack.base, &carol).await;
    let mut b = connect(&other, &root).await;
    lease(&mut a, "take").await;
    until(&mut a, |v| v["type"] == "state" && v["you_hold"] == true).await;

    lease(&mut b, "take").await;
    let refused = until(&mut b, |v| v["type"] == "error").await;
    assert_eq!(refused["code"], "lease_held", "{refused}");
    assert!(
        refused["message"]
            .as_str()
            .unwrap()
            .contains("carol holds the lease (through another relay)"),
        "{refused}"
    );
    b.send(Message::text(
        serde_json::json!({"type": "cmd", "seq": 1, "t": 0.0, "linear_x": 0.3, "angular_z": 0.0})
            .to_string(),
    ))
    .await
    .unwrap();
    let ignored = until(&mut b, |v| v["type"] == "error").await;
    assert_eq!(ignored["code"], "lease_held", "{ignored}");

    // carol lets go: root, through the other relay, gets it
    lease(&mut a, "release").await;
    until(&mut a, |v| v["type"] == "state" && v["you_hold"] == false).await;
    lease(&mut b, "take").await;
    until(&mut b, |v| v["type"] == "state" && v["you_hold"] == true).await;
    // and now carol's relay refuses carol
    lease(&mut a, "take").await;
    let refused = until(&mut a, |v| v["type"] == "error").await;
    assert!(
        refused["message"]
            .as_str()
            .unwrap()
            .contains("root holds the lease (through another relay)"),
        "{refused}"
    );
    stack.shutdown.cancel();
}
