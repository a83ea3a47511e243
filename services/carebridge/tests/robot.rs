//! `carebridge robot sim` as a robot maker would run it: a rosbridge v2 server on its port.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

#[test]
fn robot_sim_serves_rosbridge_and_moves_on_cmd_vel() {
    use futures_util::{SinkExt, StreamExt};
    use std::io::BufRead;
    let dir = tempfile::tempdir().unwrap();
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let listen = format!("127.0.0.1:{port}");
    let mut child = common::carebridge(dir.path(), &[], &["robot", "sim", "--listen", &listen])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = std::io::BufReader::new(child.stdout.take().unwrap()).lines();
    let first = lines.next().unwrap().unwrap();
    assert!(
        first.contains(&format!("rosbridge v2 on ws://{listen}")),
        "{first}"
    );
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let (mut ws, _) = tokio_tungstenite::connect_async(format!("ws://{listen}/"))
            .await
            .unwrap();
        let twist = serde_json::json!({"op": "publish", "topic": "/cmd_vel",
            "msg": {"linear": {"x": 0.4, "y": 0, "z": 0}, "angular": {"x": 0, "y": 0, "z": 0}}});
        ws.send(tokio_tungstenite::tungstenite::Message::text(
            twist.to_string(),
        ))
        .await
        .unwrap();
        let sub = serde_json::json!({"op": "subscribe", "topic": "/odom"});
        ws.send(tokio_tungstenite::tungstenite::Message::text(
            sub.to_string(),
        ))
        .await
        .unwrap();
        let moved = tokio::time::timeout(std::time::Duration::from_secs(5), async {
            loop {
                let Some(Ok(tokio_tungstenite::tungstenite::Message::Text(t))) = ws.next().await
                else {
                    panic!("the sim closed");
                };
                let v: serde_json::Value = serde_json::from_str(t.as_str()).unwrap();
                let x = v["msg"]["pose"]["pose"]["position"]["x"]
                    .as_f64()
                    .unwrap_or(0.0);
                if x > 0.01 {
                    return x;
                }
            }
        })
        .await
        .expect("odometry shows it moving");
        assert!(moved > 0.01);
    });
    // It prints its pose once a second while it moves.
    let pose = lines.next().unwrap().unwrap();
    assert!(pose.starts_with("pose x +0."), "{pose}");
    child.kill().unwrap();
    let _ = child.wait();
}
