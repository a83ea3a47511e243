//! A relay on a real socket with a real store, a simulated robot behind a tunnel row, and
//! WebSocket clients for the caregivers: carol and erin look after Ada (robot `ada-bot`), dave
//! looks after Bea (`bea-bot`).
#![allow(clippy::unwrap_used, clippy::expect_used, dead_code)]

use carebridge_proto::rest::Role;
use carebridge_proto::teleop::{ClientMessage, ServerMessage, TeleopState, VideoHeader};
use carebridge_relay::{Relay, RelayConfig};
use carebridge_robot::sim::{Sim, SimConfig};
use carebridge_service_kit::{tokens, Metrics};
use carebridge_store::{NewCaregiver, NewRobot, Store};
use futures_util::{SinkExt, StreamExt};
use std::sync::Arc;
use std::time::Duration;
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::http::HeaderValue;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::{MaybeTlsStream, WebSocketStream};
use tokio_util::sync::CancellationToken;

pub struct Harness {
    pub store: Arc<dyn Store>,
    pub base: String,
    pub sim: Sim,
    pub ada_robot: i64,
    pub metrics: Metrics,
    pub shutdown: CancellationToken,
    _dir: Option<tempfile::TempDir>,
}

impl Drop for Harness {
    fn drop(&mut self) {
        self.shutdown.cancel();
    }
}

async fn caregiver(store: &dyn Store, name: &str, person: Option<i64>) {
    let c = store
        .create_caregiver(
            &NewCaregiver {
                username: name.into(),
                display_name: name.to_uppercase(),
                password_hash: "-".into(),
                role: Role::Caregiver,
            },
            0,
        )
        .await
        .unwrap();
    if let Some(p) = person {
        store.assign(c.id, p).await.unwrap();
    }
    // The session token is `cbs_<name>` in these tests.
    let hash = tokens::hash_secret(&format!("cbs_{name}"));
    store
        .create_login_session(&hash, c.id, 0, i64::MAX / 2)
        .await
        .unwrap();
}

/// The settings tests use: quick reconnection to the robot, the rest as shipped.
pub fn quick() -> RelayConfig {
    RelayConfig {
        robot_retry_ms: 100,
        robot_ping_interval_ms: 200,
        ..RelayConfig::default()
    }
}

/// A sim whose own watchdog never fires within a test, so that any zero velocity it receives
/// came from the relay.
pub fn patient_sim() -> SimConfig {
    SimConfig {
        watchdog_ms: 60_000,
        camera_fps: 20.0,
        ..SimConfig::default()
    }
}

pub async fn start(postgres: bool, config: RelayConfig, sim: SimConfig) -> Harness {
    let (store, dir, _) = carebridge_store::testing::migrated_store(postgres).await;
    let s = store.as_ref();
    let ada = s.create_person("Ada", 0).await.unwrap().id;
    let bea = s.create_person("Bea", 0).await.unwrap().id;
    caregiver(s, "carol", Some(ada)).await;
    caregiver(s, "erin", Some(ada)).await;
    caregiver(s, "dave", Some(bea)).await;
    let robot = |name: &str, person| NewRobot {
        name: name.into(),
        person_id: Some(person),
        token_hash: "-".into(),
        allowed_ports: vec![9090],
    };
    let ada_robot = s
        .create_robot(&robot("ada-bot", ada), 0)
        .await
        .unwrap()
        .robot
        .id;
    s.create_robot(&robot("bea-bot", bea), 0).await.unwrap();
    let shutdown = CancellationToken::new();
    let sim_listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let sim = Sim::start(sim_listener, sim, shutdown.clone()).unwrap();
    // What the gateway records when ada-bot's `ssh -R 9090:...` is up.
    s.open_tunnel(ada_robot, 9090, &sim.addr().to_string(), "test-gw", 0)
        .await
        .unwrap();
    let metrics = Metrics::default();
    let relay = Relay::new(store.clone(), config, &metrics, shutdown.clone());
    let readiness = carebridge_service_kit::Readiness::new(store.clone());
    let router = relay.router().merge(carebridge_service_kit::ops_router(
        readiness,
        metrics.clone(),
    ));
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let base = format!("127.0.0.1:{}", listener.local_addr().unwrap().port());
    let sd = shutdown.clone();
    tokio::spawn(async move {
        carebridge_service_kit::serve_http(listener, router, sd)
            .await
            .unwrap();
    });
    Harness {
        store,
        base,
        sim,
        ada_robot,
        metrics,
        shutdown,
        _dir: dir,
    }
}

pub type Ws = WebSocketStream<MaybeTlsStream<TcpStream>>;

/// The upgrade request for a robot as a caregiver, with extra headers.
pub fn request(
    base: &str,
    robot: &str,
    who: Option<&str>,
    extra: &[(&'static str, &str)],
) -> tokio_tungstenite::tungstenite::handshake::client::Request {
    let mut req = format!("ws://{base}/v1/teleop/{robot}")
        .into_client_request()
        .unwrap();
    if let Some(who) = who {
        req.headers_mut().insert(
            "authorization",
            HeaderValue::from_str(&format!("Bearer cbs_{who}")).unwrap(),
        );
    }
    for (k, v) in extra {
        req.headers_mut()
            .insert(*k, HeaderValue::from_str(v).unwrap());
    }
    req
}

/// The HTTP status an upgrade is refused with (or 101).
pub async fn upgrade_status(
    base: &str,
    robot: &str,
    who: Option<&str>,
    extra: &[(&'static str, &str)],
) -> u16 {
    match tokio_tungstenite::connect_async(request(base, robot, who, extra)).await {
        Ok((_, resp)) => resp.status().as_u16(),
        Err(tokio_tungstenite::tungstenite::Error::Http(resp)) => resp.status().as_u16(),
        Err(e) => panic!("upgrade failed without an HTTP answer: {e}"),
    }
}

/// A connected browser stand-in.
pub struct Operator {
    pub ws: Ws,
}

impl Operator {
    pub async fn connect(h: &Harness, who: &str) -> Self {
        let (ws, _) = tokio_tungstenite::connect_async(request(&h.base, "ada-bot", Some(who), &[]))
            .await
            .unwrap();
        Self { ws }
    }

    pub async fn send(&mut self, m: &ClientMessage) {
        self.send_text(&serde_json::to_string(m).unwrap()).await;
    }

    pub async fn send_text(&mut self, t: &str) {
        self.ws.send(Message::text(t.to_string())).await.unwrap();
    }

    pub async fn take(&mut self) {
        self.send(&ClientMessage::Lease {
            action: carebridge_proto::teleop::LeaseAction::Take,
        })
        .await;
    }

    pub async fn cmd(&mut self, seq: u64, linear_x: f64, angular_z: f64) {
        self.send(&ClientMessage::Cmd(carebridge_proto::teleop::Command {
            seq,
            t: seq as f64,
            linear_x,
            angular_z,
        }))
        .await;
    }

    /// The next text message that matches, skipping video and others (panics after 5 s).
    pub async fn until<T>(&mut self, mut pick: impl FnMut(&ServerMessage) -> Option<T>) -> T {
        let deadline = tokio::time::Instant::now() + Duration::from_secs(5);
        loop {
            let msg = tokio::time::timeout_at(deadline, self.ws.next())
                .await
                .expect("no matching message within 5 s")
                .expect("the connection ended")
                .expect("a WebSocket error");
            if let Message::Text(t) = msg {
                let m: ServerMessage = serde_json::from_str(t.as_str()).unwrap();
                if let Some(v) = pick(&m) {
                    return v;
                }
            }
        }
    }

    pub async fn state_where(&mut self, mut ok: impl FnMut(&TeleopState) -> bool) -> TeleopState {
        self.until(|m| match m {
            ServerMessage::State(s) if ok(s) => Some(s.clone()),
            _ => None,
        })
        .await
    }

    pub async fn error_code(&mut self) -> carebridge_proto::ErrorCode {
        self.until(|m| match m {
            ServerMessage::Error(e) => Some(e.code),
            _ => None,
        })
        .await
    }

    /// How many errors with `code` arrive within `window` (other messages are skipped).
    pub async fn count_errors(
        &mut self,
        code: carebridge_proto::ErrorCode,
        window: Duration,
    ) -> usize {
        let mut seen = 0;
        let _ = tokio::time::timeout(window, async {
            loop {
                if self.error_code().await == code {
                    seen += 1;
                }
            }
        })
        .await;
        seen
    }

    /// The next video frame: its header and JPEG bytes.
    pub async fn video_frame(&mut self) -> (VideoHeader, Vec<u8>) {
        let deadline = tokio::time::Instant::now() + Duration::from_secs(5);
        loop {
            let msg = tokio::time::timeout_at(deadline, self.ws.next())
                .await
                .expect("no video within 5 s")
                .unwrap()
                .unwrap();
            if let Message::Binary(b) = msg {
                let (h, jpeg) = VideoHeader::decode(&b).expect("a video frame");
                return (h, jpeg.to_vec());
            }
        }
    }
}

/// The next command the robot receives within `within`, if any.
pub async fn next_command(
    rx: &mut tokio::sync::broadcast::Receiver<carebridge_robot::sim::ReceivedCommand>,
    within: Duration,
) -> Option<carebridge_robot::sim::ReceivedCommand> {
    tokio::time::timeout(within, rx.recv())
        .await
        .ok()
        .map(|r| r.unwrap())
}
