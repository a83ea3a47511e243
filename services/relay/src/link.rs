//! The relay's connection to one robot: a rosbridge v2 client on the endpoint the gateway
//! recorded for the robot's rosbridge port (the far end of its SSH tunnel).
//!
//! It advertises `/cmd_vel` and subscribes to the camera and odometry. Upstream it sends only
//! what the hub asks: the *latest* velocity command (a `watch`: a newer command replaces an
//! unsent older one, nothing queues behind anything) and pings. Downstream, camera frames go
//! straight to the viewers' drop-oldest broadcast and odometry to a `watch`, without passing
//! through the hub, so video never delays a command. A robot that does not answer pings for
//! three intervals is dropped and reconnected.

use crate::metrics::RobotMetrics;
use crate::RelayConfig;
use base64::Engine;
use bytes::Bytes;
use carebridge_proto::rosbridge::{
    CompressedImage, Odometry, RosbridgeMessage, Twist, Vector3, COMPRESSED_IMAGE_TYPE,
    ODOMETRY_TYPE, TWIST_TYPE,
};
use carebridge_proto::teleop::{Odom, VideoHeader};
use carebridge_service_kit::now_ms;
use carebridge_store::Store;
use futures_util::{SinkExt, StreamExt};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::{broadcast, mpsc, watch};
use tokio::time::Instant;
use tokio_tungstenite::tungstenite::protocol::WebSocketConfig;
use tokio_tungstenite::tungstenite::Message;
use tokio_util::sync::CancellationToken;

/// The velocity the robot should have now, as the hub decided it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandOut {
    pub seq: u64,
    pub linear_x: f64,
    pub angular_z: f64,
    /// When the browser's message was read, for `command_relay_seconds`.
    pub received: Option<Instant>,
}

impl CommandOut {
    pub const STOP: Self = Self {
        seq: 0,
        linear_x: 0.0,
        angular_z: 0.0,
        received: None,
    };
}

/// What the link tells the hub.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LinkEvent {
    /// Connected to the robot's rosbridge.
    Up,
    /// Not connected (no tunnel, refused, or dropped).
    Down,
    /// A ping's round trip, ms.
    Rtt(f64),
}

/// The channels a link works with.
#[derive(Debug)]
pub struct LinkChannels {
    pub command: watch::Receiver<CommandOut>,
    pub video: broadcast::Sender<Bytes>,
    pub odom: watch::Sender<Option<Odom>>,
    pub events: mpsc::Sender<LinkEvent>,
}

/// Keeps a connection to the robot until `stop`, reconnecting every `robot_retry_ms`.
pub async fn run(
    store: Arc<dyn Store>,
    robot_id: i64,
    config: RelayConfig,
    metrics: RobotMetrics,
    mut ch: LinkChannels,
    stop: CancellationToken,
) {
    let retry = Duration::from_millis(config.robot_retry_ms);
    let mut last = None;
    while !stop.is_cancelled() {
        match connect(store.as_ref(), robot_id, &config).await {
            Ok(ws) => {
                let _ = ch.events.send(LinkEvent::Up).await;
                last = Some(LinkEvent::Up);
                if let Err(e) = session(ws, &config, &metrics, &mut ch, &stop).await {
                    tracing::info!(robot_id, error = %e, "teleop: robot link lost");
                }
            }
            Err(why) => tracing::debug!(robot_id, %why, "teleop: robot unreachable"),
        }
        if last != Some(LinkEvent::Down) {
            let _ = ch.events.send(LinkEvent::Down).await;
            last = Some(LinkEvent::Down);
        }
        tokio::select! {
            _ = tokio::time::sleep(retry) => {}
            _ = stop.cancelled() => {}
        }
    }
}

type Ws =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

async fn connect(store: &dyn Store, robot_id: i64, config: &RelayConfig) -> Result<Ws, String> {
    let tunnels = store.tunnels(robot_id).await.map_err(|e| e.to_string())?;
    let tunnel = tunnels
        .iter()
        .find(|t| t.port == config.rosbridge_port)
        .ok_or_else(|| format!("no tunnel for port {}", config.rosbridge_port))?;
    let url = format!("ws://{}/", tunnel.endpoint);
    let ws_config = WebSocketConfig::default()
        .max_message_size(Some(config.max_robot_message_bytes))
        .max_frame_size(Some(config.max_robot_message_bytes));
    let timeout = Duration::from_millis(config.robot_connect_timeout_ms);
    let (mut ws, _) = tokio::time::timeout(
        timeout,
        tokio_tungstenite::connect_async_with_config(&url, Some(ws_config), true),
    )
    .await
    .map_err(|_| format!("connecting to {url} timed out"))?
    .map_err(|e| format!("connecting to {url}: {e}"))?;
    let setup = [
        RosbridgeMessage::Advertise {
            id: Some("carebridge-relay-cmd".into()),
            topic: config.cmd_vel_topic.clone(),
            msg_type: TWIST_TYPE.into(),
        },
        RosbridgeMessage::Subscribe {
            id: Some("carebridge-relay-camera".into()),
            topic: config.camera_topic.clone(),
            msg_type: Some(COMPRESSED_IMAGE_TYPE.into()),
            throttle_rate: None,
            queue_length: Some(1),
        },
        RosbridgeMessage::Subscribe {
            id: Some("carebridge-relay-odom".into()),
            topic: config.odom_topic.clone(),
            msg_type: Some(ODOMETRY_TYPE.into()),
            throttle_rate: None,
            queue_length: Some(1),
        },
    ];
    for m in setup {
        let text = serde_json::to_string(&m).map_err(|e| e.to_string())?;
        ws.send(Message::text(text))
            .await
            .map_err(|e| format!("subscribing on {url}: {e}"))?;
    }
    Ok(ws)
}

/// One connection's life: commands and pings up, camera and odometry down.
async fn session(
    ws: Ws,
    config: &RelayConfig,
    metrics: &RobotMetrics,
    ch: &mut LinkChannels,
    stop: &CancellationToken,
) -> Result<(), String> {
    let (mut sink, mut stream) = ws.split();
    // A command from before this connection is stale: the robot's own watchdog stopped it.
    ch.command.borrow_and_update();
    let ping_every = Duration::from_millis(config.robot_ping_interval_ms.max(1));
    let mut ping = tokio::time::interval(ping_every);
    ping.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut nonce: u64 = 0;
    let mut pending: Option<(u64, Instant)> = None;
    let mut last_pong = Instant::now();
    let mut video_seq: u64 = 0;
    loop {
        tokio::select! {
            biased;
            changed = ch.command.changed() => {
                if changed.is_err() {
                    return Ok(());
                }
                let c = *ch.command.borrow_and_update();
                let text = publish_twist(&config.cmd_vel_topic, &c)?;
                let len = text.len();
                sink.send(Message::text(text)).await.map_err(|e| e.to_string())?;
                metrics.cmd.record(len);
                if let Some(at) = c.received {
                    metrics.command_relay_seconds.observe(at.elapsed().as_secs_f64());
                }
            }
            _ = stop.cancelled() => {
                let _ = sink.send(Message::Close(None)).await;
                return Ok(());
            }
            _ = ping.tick() => {
                if last_pong.elapsed() > ping_every * 3 {
                    return Err("the robot stopped answering pings".into());
                }
                nonce += 1;
                pending = Some((nonce, Instant::now()));
                sink.send(Message::Ping(Bytes::copy_from_slice(&nonce.to_be_bytes())))
                    .await
                    .map_err(|e| e.to_string())?;
            }
            msg = stream.next() => match msg {
                None => return Err("the robot closed the connection".into()),
                Some(Err(e)) => return Err(e.to_string()),
                Some(Ok(Message::Pong(p))) => {
                    if let Some((n, sent)) = pending {
                        if p.as_ref() == n.to_be_bytes() {
                            last_pong = Instant::now();
                            pending = None;
                            let ms = sent.elapsed().as_secs_f64() * 1e3;
                            let _ = ch.events.try_send(LinkEvent::Rtt(ms));
                        }
                    }
                }
                Some(Ok(Message::Text(t))) => {
                    from_robot(t.as_str(), config, metrics, ch, &mut video_seq);
                }
                Some(Ok(Message::Close(_))) => return Err("the robot closed the connection".into()),
                Some(Ok(_)) => {}
            }
        }
    }
}

fn publish_twist(topic: &str, c: &CommandOut) -> Result<String, String> {
    let twist = Twist {
        linear: Vector3 {
            x: c.linear_x,
            ..Vector3::default()
        },
        angular: Vector3 {
            z: c.angular_z,
            ..Vector3::default()
        },
    };
    let msg = serde_json::to_value(twist).map_err(|e| e.to_string())?;
    serde_json::to_string(&RosbridgeMessage::Publish {
        id: None,
        topic: topic.to_string(),
        msg,
    })
    .map_err(|e| e.to_string())
}

/// One message from the robot: a camera frame to the viewers, odometry to the watch, a status
/// to the log; anything else is ignored (a rosbridge server may send what we did not ask for).
fn from_robot(
    text: &str,
    config: &RelayConfig,
    metrics: &RobotMetrics,
    ch: &LinkChannels,
    video_seq: &mut u64,
) {
    let msg = match serde_json::from_str::<RosbridgeMessage>(text) {
        Ok(m) => m,
        Err(e) => {
            tracing::debug!(error = %e, "teleop: unreadable message from the robot");
            return;
        }
    };
    match msg {
        RosbridgeMessage::Publish { topic, msg, .. } if topic == config.camera_topic => {
            metrics.video.record(text.len());
            let Ok(image) = serde_json::from_value::<CompressedImage>(msg) else {
                return;
            };
            let Ok(jpeg) = base64::engine::general_purpose::STANDARD.decode(image.data) else {
                return;
            };
            *video_seq += 1;
            let header = VideoHeader {
                seq: *video_seq,
                captured_ms: stamp_ms(&image.header).unwrap_or_else(|| now_ms().max(0) as u64),
            };
            // No receivers (every viewer gone) is not an error.
            let _ = ch.video.send(Bytes::from(header.encode(&jpeg)));
        }
        RosbridgeMessage::Publish { topic, msg, .. } if topic == config.odom_topic => {
            metrics.odom.record(text.len());
            if let Ok(o) = serde_json::from_value::<Odometry>(msg) {
                let p = o.pose.pose;
                ch.odom.send_replace(Some(Odom {
                    x: p.position.x,
                    y: p.position.y,
                    theta: p.orientation.yaw(),
                    t: stamp_ms(&o.header).map_or_else(|| now_ms() as f64, |t| t as f64),
                }));
            }
        }
        RosbridgeMessage::Status { level, msg, .. } => {
            tracing::info!(%level, %msg, "teleop: rosbridge status from the robot");
        }
        _ => {}
    }
}

/// A ROS header's stamp in ms since the epoch (ROS 1 `secs`/`nsecs`, ROS 2 `sec`/`nanosec`).
fn stamp_ms(header: &serde_json::Value) -> Option<u64> {
    let stamp = header.get("stamp")?;
    let secs = stamp.get("sec").or_else(|| stamp.get("secs"))?.as_u64()?;
    let nanos = stamp
        .get("nanosec")
        .or_else(|| stamp.get("nsecs"))
        .and_then(|n| n.as_u64())
        .unwrap_or(0);
    (secs > 0).then(|| secs * 1000 + nanos / 1_000_000)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_read_from_ros1_and_ros2_headers() {
        let ros2 =
            serde_json::json!({"stamp": {"sec": 1_700_000_000u64, "nanosec": 250_000_000u64}});
        let ros1 = serde_json::json!({"stamp": {"secs": 1_700_000_000u64, "nsecs": 5_000_000u64}});
        assert_eq!(stamp_ms(&ros2), Some(1_700_000_000_250));
        assert_eq!(stamp_ms(&ros1), Some(1_700_000_000_005));
        assert_eq!(stamp_ms(&serde_json::json!({})), None);
        assert_eq!(stamp_ms(&serde_json::json!({"stamp": {"sec": 0}})), None);
    }

    #[test]
    fn a_command_is_a_rosbridge_publish_of_a_twist() {
        let c = CommandOut {
            seq: 3,
            linear_x: 0.25,
            angular_z: -0.5,
            received: None,
        };
        let text = publish_twist("/cmd_vel", &c).unwrap();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["op"], "publish");
        assert_eq!(v["topic"], "/cmd_vel");
        assert_eq!(v["msg"]["linear"]["x"], 0.25);
        assert_eq!(v["msg"]["angular"]["z"], -0.5);
        assert_eq!(v["msg"]["linear"]["y"], 0.0);
    }
}
