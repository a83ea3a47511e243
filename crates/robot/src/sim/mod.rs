//! `carebridge robot sim`: a simulated robot that serves a rosbridge v2 subset on its local port
//! — `advertise`, `unadvertise`, `publish`, `subscribe`, `unsubscribe`, and `status` messages
//! for what it refuses — publishes camera frames (JPEG with the time printed on them) and
//! odometry, and drives its [`motion`] model from `/cmd_vel`, with its own watchdog.
//!
//! Publishing goes through one in-process bus, so a client's publish on any topic reaches the
//! other clients subscribed to it, as rosbridge_server does. Each client's outgoing queue is
//! drop-oldest ([`CLIENT_QUEUE`] messages): a slow client loses old frames, never blocks others.

mod camera;
pub mod motion;

pub use camera::{clock_text, render};
pub use motion::SimState;

use base64::Engine;
use carebridge_proto::rosbridge::{
    CompressedImage, Odometry, Point, Pose, PoseWithCovariance, Quaternion, RosbridgeMessage,
    Twist, TwistWithCovariance, Vector3, CAMERA_TOPIC, CMD_VEL_TOPIC, ODOM_TOPIC,
};
use futures_util::{SinkExt, StreamExt};
use motion::Motion;
use std::collections::HashSet;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{broadcast, watch};
use tokio_tungstenite::tungstenite::protocol::WebSocketConfig;
use tokio_tungstenite::tungstenite::Message;
use tokio_util::sync::CancellationToken;

/// Messages queued per client before its oldest are dropped.
pub const CLIENT_QUEUE: usize = 8;

/// How the simulated robot behaves.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// Camera frames per second (only while someone subscribes to the camera).
    pub camera_fps: f64,
    pub width: u16,
    pub height: u16,
    pub jpeg_quality: u8,
    /// Odometry messages per second.
    pub odom_hz: f64,
    /// Commands' silence after which the robot stops itself.
    pub watchdog_ms: u64,
    /// The largest message a client may send.
    pub max_message_bytes: usize,
    pub cmd_vel_topic: String,
    pub camera_topic: String,
    pub odom_topic: String,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            camera_fps: 15.0,
            width: 320,
            height: 240,
            jpeg_quality: 75,
            odom_hz: 10.0,
            watchdog_ms: 500,
            max_message_bytes: 1 << 20,
            cmd_vel_topic: CMD_VEL_TOPIC.into(),
            camera_topic: CAMERA_TOPIC.into(),
            odom_topic: ODOM_TOPIC.into(),
        }
    }
}

/// A velocity command as the robot received it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReceivedCommand {
    pub twist: Twist,
    pub at: Instant,
}

/// One message on the bus: its topic and its rosbridge `publish` text.
#[derive(Debug)]
struct Published {
    topic: String,
    text: String,
}

struct Shared {
    config: SimConfig,
    motion: Mutex<Motion>,
    state: watch::Sender<SimState>,
    bus: broadcast::Sender<Arc<Published>>,
    commands: broadcast::Sender<ReceivedCommand>,
    camera_subscribers: AtomicUsize,
}

impl Shared {
    fn step(&self) -> SimState {
        let s = match self.motion.lock() {
            Ok(mut m) => {
                m.step(Instant::now());
                m.state()
            }
            Err(_) => SimState::default(),
        };
        self.state.send_replace(s);
        s
    }
}

/// A running simulated robot.
#[derive(Clone)]
pub struct Sim {
    shared: Arc<Shared>,
    addr: SocketAddr,
}

impl std::fmt::Debug for Sim {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Sim").field("addr", &self.addr).finish()
    }
}

impl Sim {
    /// Serves on the bound listener until `shutdown`.
    pub fn start(
        listener: TcpListener,
        config: SimConfig,
        shutdown: CancellationToken,
    ) -> std::io::Result<Self> {
        let addr = listener.local_addr()?;
        let now = Instant::now();
        let shared = Arc::new(Shared {
            motion: Mutex::new(Motion::new(Duration::from_millis(config.watchdog_ms), now)),
            config,
            state: watch::channel(SimState::default()).0,
            bus: broadcast::channel(CLIENT_QUEUE).0,
            commands: broadcast::channel(256).0,
            camera_subscribers: AtomicUsize::new(0),
        });
        tokio::spawn(accept_loop(listener, shared.clone(), shutdown.clone()));
        tokio::spawn(odometry(shared.clone(), shutdown.clone()));
        tokio::spawn(camera_loop(shared.clone(), shutdown));
        Ok(Self { shared, addr })
    }

    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The pose now.
    pub fn state(&self) -> SimState {
        self.shared.step()
    }

    /// The pose as it changes (updated at `odom_hz` and on every command).
    pub fn watch_state(&self) -> watch::Receiver<SimState> {
        self.shared.state.subscribe()
    }

    /// Every velocity command from now on, with when it arrived.
    pub fn commands(&self) -> broadcast::Receiver<ReceivedCommand> {
        self.shared.commands.subscribe()
    }
}

async fn accept_loop(listener: TcpListener, shared: Arc<Shared>, shutdown: CancellationToken) {
    loop {
        tokio::select! {
            accepted = listener.accept() => match accepted {
                Ok((tcp, peer)) => {
                    let _ = tcp.set_nodelay(true);
                    tokio::spawn(client(tcp, peer, shared.clone(), shutdown.clone()));
                }
                Err(e) => {
                    tracing::warn!(error = %e, "sim: accept failed");
                    tokio::time::sleep(Duration::from_millis(100)).await;
                }
            },
            _ = shutdown.cancelled() => return,
        }
    }
}

fn status(level: &str, msg: String) -> Message {
    let m = RosbridgeMessage::Status {
        id: None,
        level: level.into(),
        msg,
    };
    Message::text(serde_json::to_string(&m).unwrap_or_default())
}

async fn client(tcp: TcpStream, peer: SocketAddr, shared: Arc<Shared>, stop: CancellationToken) {
    let cfg = WebSocketConfig::default()
        .max_message_size(Some(shared.config.max_message_bytes))
        .max_frame_size(Some(shared.config.max_message_bytes));
    let Ok(ws) = tokio_tungstenite::accept_async_with_config(tcp, Some(cfg)).await else {
        return;
    };
    tracing::info!(%peer, "sim: rosbridge client connected");
    let (mut sink, mut stream) = ws.split();
    let mut bus = shared.bus.subscribe();
    let mut subscribed: HashSet<String> = HashSet::new();
    let camera = shared.config.camera_topic.clone();
    loop {
        let out = tokio::select! {
            _ = stop.cancelled() => break,
            msg = stream.next() => match msg {
                Some(Ok(Message::Text(t))) => handle(t.as_str(), &shared, &mut subscribed),
                Some(Ok(Message::Binary(_))) => {
                    Some(status("error", "binary messages are not supported".into()))
                }
                Some(Ok(Message::Close(_))) | None | Some(Err(_)) => break,
                Some(Ok(_)) => None,
            },
            published = bus.recv() => match published {
                Ok(p) if subscribed.contains(&p.topic) => Some(Message::text(p.text.clone())),
                Ok(_) | Err(broadcast::error::RecvError::Lagged(_)) => None,
                Err(broadcast::error::RecvError::Closed) => break,
            },
        };
        if let Some(m) = out {
            if sink.send(m).await.is_err() {
                break;
            }
        }
    }
    if subscribed.contains(&camera) {
        shared.camera_subscribers.fetch_sub(1, Ordering::SeqCst);
    }
    tracing::info!(%peer, "sim: rosbridge client gone");
}

/// One client message; the answer to send back, if any.
fn handle(text: &str, shared: &Shared, subscribed: &mut HashSet<String>) -> Option<Message> {
    let msg = match serde_json::from_str::<RosbridgeMessage>(text) {
        Ok(m) => m,
        Err(e) => return Some(status("error", format!("unreadable message: {e}"))),
    };
    let camera = &shared.config.camera_topic;
    match msg {
        RosbridgeMessage::Advertise { .. } | RosbridgeMessage::Unadvertise { .. } => None,
        RosbridgeMessage::Publish { topic, msg, .. } if topic == shared.config.cmd_vel_topic => {
            match serde_json::from_value::<Twist>(msg) {
                Ok(t) if t.linear.x.is_finite() && t.angular.z.is_finite() => {
                    let now = Instant::now();
                    if let Ok(mut m) = shared.motion.lock() {
                        m.command(t.linear.x, t.angular.z, now);
                        shared.state.send_replace(m.state());
                    }
                    let _ = shared.commands.send(ReceivedCommand { twist: t, at: now });
                    None
                }
                Ok(_) => Some(status(
                    "error",
                    format!("{topic}: velocities must be numbers"),
                )),
                Err(e) => Some(status("error", format!("{topic}: not a Twist: {e}"))),
            }
        }
        RosbridgeMessage::Publish { topic, msg, .. } => {
            let text = publish_text(&topic, msg);
            let _ = shared.bus.send(Arc::new(Published { topic, text }));
            None
        }
        RosbridgeMessage::Subscribe { topic, .. } => {
            if subscribed.insert(topic.clone()) && &topic == camera {
                shared.camera_subscribers.fetch_add(1, Ordering::SeqCst);
            }
            None
        }
        RosbridgeMessage::Unsubscribe { topic, .. } => {
            if subscribed.remove(&topic) && &topic == camera {
                shared.camera_subscribers.fetch_sub(1, Ordering::SeqCst);
            }
            None
        }
        RosbridgeMessage::Status { .. } => None,
    }
}

fn publish_text(topic: &str, msg: serde_json::Value) -> String {
    let m = RosbridgeMessage::Publish {
        id: None,
        topic: topic.to_string(),
        msg,
    };
    serde_json::to_string(&m).unwrap_or_default()
}

/// A ROS 2 header stamped now.
fn header_now(frame_id: &str) -> serde_json::Value {
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default();
    serde_json::json!({
        "stamp": {"sec": now.as_secs(), "nanosec": now.subsec_nanos()},
        "frame_id": frame_id,
    })
}

async fn odometry(shared: Arc<Shared>, stop: CancellationToken) {
    let period = Duration::from_secs_f64(1.0 / shared.config.odom_hz.max(0.1));
    let mut tick = tokio::time::interval(period);
    loop {
        tokio::select! {
            _ = tick.tick() => {}
            _ = stop.cancelled() => return,
        }
        let s = shared.step();
        let odom = Odometry {
            header: header_now("odom"),
            pose: PoseWithCovariance {
                pose: Pose {
                    position: Point {
                        x: s.x,
                        y: s.y,
                        z: 0.0,
                    },
                    orientation: Quaternion::from_yaw(s.theta),
                },
            },
            twist: TwistWithCovariance {
                twist: Twist {
                    linear: Vector3 {
                        x: s.linear_x,
                        ..Vector3::default()
                    },
                    angular: Vector3 {
                        z: s.angular_z,
                        ..Vector3::default()
                    },
                },
            },
        };
        if let Ok(msg) = serde_json::to_value(odom) {
            let topic = shared.config.odom_topic.clone();
            let text = publish_text(&topic, msg);
            let _ = shared.bus.send(Arc::new(Published { topic, text }));
        }
    }
}

async fn camera_loop(shared: Arc<Shared>, stop: CancellationToken) {
    let period = Duration::from_secs_f64(1.0 / shared.config.camera_fps.max(0.1));
    let mut tick = tokio::time::interval(period);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut seq = 0u64;
    loop {
        tokio::select! {
            _ = tick.tick() => {}
            _ = stop.cancelled() => return,
        }
        if shared.camera_subscribers.load(Ordering::SeqCst) == 0 {
            continue;
        }
        seq += 1;
        let pose = shared.step();
        let c = shared.config.clone();
        let now_ms = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_millis() as i64);
        let header = header_now("camera");
        // JPEG encoding is CPU work: off the async workers.
        let frame = tokio::task::spawn_blocking(move || {
            render(c.width, c.height, c.jpeg_quality, &pose, now_ms, seq)
        })
        .await;
        let Ok(Ok(jpeg)) = frame else {
            continue;
        };
        let image = CompressedImage {
            header,
            format: "jpeg".into(),
            data: base64::engine::general_purpose::STANDARD.encode(jpeg),
        };
        if let Ok(msg) = serde_json::to_value(image) {
            let topic = shared.config.camera_topic.clone();
            let text = publish_text(&topic, msg);
            let _ = shared.bus.send(Arc::new(Published { topic, text }));
        }
    }
}
