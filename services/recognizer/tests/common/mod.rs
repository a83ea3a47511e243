//! A recognizer on a real socket with a real store, and a WebSocket robot to talk to it.
#![allow(clippy::unwrap_used, clippy::expect_used, dead_code)]

use carebridge_har::Skeleton;
use carebridge_recognizer::{Recognizer, RecognizerConfig};
use carebridge_store::{NewRobot, Store};
use futures_util::{SinkExt, StreamExt};
use serde_json::Value;
use std::path::Path;
use std::sync::Arc;
use std::time::Duration;
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::{MaybeTlsStream, WebSocketStream};
use tokio_util::sync::CancellationToken;

pub type Ws = WebSocketStream<MaybeTlsStream<TcpStream>>;

pub struct Harness {
    pub store: Arc<dyn Store>,
    pub addr: String,
    pub token: String,
    pub robot_id: i64,
    pub person_id: i64,
    pub shutdown: CancellationToken,
    pub served: tokio::task::JoinHandle<()>,
    pub metrics: carebridge_service_kit::Metrics,
    /// The store's URL (for tests that act on the Postgres server).
    pub url: String,
    /// The recognizer's result writer (to wait for results to be stored).
    pub writer: carebridge_recognizer::writer::FlushHandle,

    _dir: Option<tempfile::TempDir>,
}

impl Harness {
    /// Every stored result of the harness's person (more than any test stores).
    pub fn everything(&self) -> carebridge_store::RangeQuery {
        carebridge_store::RangeQuery {
            person_id: self.person_id,
            from: 0,
            to: i64::MAX,
            after_id: 0,
            limit: 1000,
        }
    }
}

pub fn repo() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}

pub async fn new_robot(store: &dyn Store, name: &str, person: Option<i64>) -> (i64, String) {
    let rec = store
        .create_robot(
            &NewRobot {
                name: name.into(),
                person_id: person,
                token_hash: "-".into(),
                allowed_ports: vec![],
            },
            0,
        )
        .await
        .unwrap();
    let (token, hash) = carebridge_service_kit::tokens::new_robot_token(rec.robot.id);
    store.set_robot_token(rec.robot.id, &hash).await.unwrap();
    (rec.robot.id, token)
}

/// The defaults, with no frame-rate limit, so that recordings can be streamed faster than real
/// time.
#[allow(dead_code)] // not every test binary streams recordings
pub fn fast() -> RecognizerConfig {
    RecognizerConfig {
        limits: carebridge_proto::stream::StreamLimits {
            max_frames_per_second: 100_000,
            ..Default::default()
        },
        ..Default::default()
    }
}

pub async fn start(postgres: bool, config: RecognizerConfig) -> Harness {
    start_with(postgres, config, false).await
}

/// As [`start`], with the committed skeleton-and-wearable model active too when `multimodal`.
pub async fn start_with(postgres: bool, config: RecognizerConfig, multimodal: bool) -> Harness {
    let (store, dir, url) = carebridge_store::testing::migrated_store(postgres).await;
    carebridge_store::testing::install_committed_models(store.as_ref()).await;
    if multimodal {
        carebridge_store::testing::install_committed_multimodal(store.as_ref()).await;
    }
    let person = store.create_person("Ada", 0).await.unwrap();
    let (robot_id, token) = new_robot(store.as_ref(), "robot-1", Some(person.id)).await;
    let shutdown = CancellationToken::new();
    let metrics = carebridge_service_kit::Metrics::default();
    let recognizer = Recognizer::start(store.clone(), config, &metrics, shutdown.clone())
        .await
        .unwrap();
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap().to_string();
    let router = recognizer.router();
    let writer = recognizer.writer_flush();
    let sd = shutdown.clone();
    let served = tokio::spawn(async move {
        carebridge_service_kit::serve_http(listener, router, sd)
            .await
            .unwrap();
        recognizer.drain().await;
    });
    Harness {
        store,
        addr,
        token,
        robot_id,
        person_id: person.id,
        shutdown,
        served,
        metrics,
        url,
        writer,
        _dir: dir,
    }
}

/// Connects as a robot; `Err` carries the HTTP status of a refused upgrade.
/// Stops `h`'s recognizer and serves a new one with `config` on the same address and store (a
/// restart, or another replica taking over); the new one runs until the returned token is
/// cancelled.
pub async fn restart(h: &mut Harness, config: RecognizerConfig) -> CancellationToken {
    h.shutdown.cancel();
    tokio::time::timeout(Duration::from_secs(20), &mut h.served)
        .await
        .unwrap()
        .unwrap();
    let listener = tokio::net::TcpListener::bind(&h.addr).await.unwrap();
    let shutdown = CancellationToken::new();
    let metrics = carebridge_service_kit::Metrics::default();
    let second = Recognizer::start(h.store.clone(), config, &metrics, shutdown.clone())
        .await
        .unwrap();
    let router = second.router();
    let sd = shutdown.clone();
    tokio::spawn(async move {
        carebridge_service_kit::serve_http(listener, router, sd)
            .await
            .unwrap()
    });
    shutdown
}

pub async fn connect(h: &Harness, token: Option<&str>, native: bool) -> Result<Ws, u16> {
    let mut req = format!("ws://{}/v1/stream", h.addr)
        .into_client_request()
        .unwrap();
    if let Some(t) = token {
        req.headers_mut()
            .insert("authorization", format!("Bearer {t}").parse().unwrap());
    }
    if native {
        req.headers_mut()
            .insert("sec-websocket-protocol", "carebridge.v1".parse().unwrap());
    }
    match tokio_tungstenite::connect_async(req).await {
        Ok((ws, _)) => Ok(ws),
        Err(tokio_tungstenite::tungstenite::Error::Http(resp)) => Err(resp.status().as_u16()),
        Err(e) => panic!("connect: {e}"),
    }
}

pub async fn send(ws: &mut Ws, v: impl Into<String>) {
    ws.send(Message::Text(v.into().into())).await.unwrap();
}

/// The next JSON text message (skipping pings), or `None` on close or timeout. A close frame is
/// returned as `{"close": code}`.
pub async fn next(ws: &mut Ws, within: Duration) -> Option<Value> {
    // One deadline for the whole wait: pings arriving more often than `within` must not extend it.
    let deadline = tokio::time::Instant::now() + within;
    loop {
        match tokio::time::timeout_at(deadline, ws.next()).await {
            Ok(Some(Ok(Message::Text(t)))) => return Some(serde_json::from_str(&t).unwrap()),
            Ok(Some(Ok(Message::Close(c)))) => {
                return Some(
                    serde_json::json!({ "close": c.map(|c| u16::from(c.code)).unwrap_or(0) }),
                )
            }
            Ok(Some(Ok(_))) => continue,
            _ => return None,
        }
    }
}

/// Messages until one has `type == kind` (returned last), or panics after `within`.
pub async fn until(ws: &mut Ws, kind: &str, within: Duration) -> Vec<Value> {
    let deadline = tokio::time::Instant::now() + within;
    let mut seen = Vec::new();
    loop {
        let left = deadline.saturating_duration_since(tokio::time::Instant::now());
        let Some(m) = next(ws, left).await else {
            panic!(
                "no {kind} within {within:?}; saw {:?}",
                seen.iter()
                    .map(|m: &Value| m["type"].clone())
                    .collect::<Vec<_>>()
            );
        };
        let done = m["type"] == kind || (kind == "close" && m.get("close").is_some());
        seen.push(m);
        if done {
            return seen;
        }
    }
}

/// Every alert the store holds (the first ten, newest first).
pub async fn all_alerts(h: &Harness) -> Vec<carebridge_proto::rest::Alert> {
    h.store
        .alerts(&carebridge_store::AlertFilter {
            limit: 10,
            ..Default::default()
        })
        .await
        .unwrap()
}

/// The value of the first series in a Prometheus text rendering whose line holds every one of
/// `parts` (0 when there is none).
pub fn metric(rendered: &str, parts: &[&str]) -> f64 {
    rendered
        .lines()
        .filter(|l| !l.starts_with('#'))
        .find(|l| parts.iter().all(|p| l.contains(p)))
        .and_then(|l| l.split_whitespace().last()?.parse::<f64>().ok())
        .unwrap_or(0.0)
}

pub fn hello(skeleton: &str, fps: f64) -> String {
    serde_json::json!({ "type": "hello", "skeleton": skeleton, "fps": fps }).to_string()
}

pub fn frame(seq: u64, t: f64, bodies: &[(u32, &Skeleton)]) -> String {
    let bodies: Vec<Value> = bodies
        .iter()
        .map(|(id, s)| serde_json::json!({ "id": id, "joints": s.joints().iter().map(|p| [p[0], p[1], p[2], 1.0]).collect::<Vec<_>>() }))
        .collect();
    serde_json::json!({ "type": "frame", "seq": seq, "t": t, "bodies": bodies }).to_string()
}

pub fn data() -> std::path::PathBuf {
    repo().join("../shared/data")
}

/// A synthesised fall (kinect_v1_20, 30 fps) that the library itself detects as a warning then
/// an emergency, built from real MSRDailyActivity3D frames.
pub fn fall() -> &'static Vec<(f64, Skeleton)> {
    static FALL: std::sync::OnceLock<Vec<(f64, Skeleton)>> = std::sync::OnceLock::new();
    FALL.get_or_init(|| {
        let d =
            carebridge_datasets::readers::msr::read(&data().join("MSRDailyActivity3D")).unwrap();
        let bytes = std::fs::read(repo().join("models/posture.json.xz")).unwrap();
        let file = carebridge_har::modelfile::ModelFile::from_bytes(&bytes).unwrap();
        let carebridge_har::modelfile::Payload::Posture(net) = file.payload else {
            panic!("posture model")
        };
        if let Some(frames) = carebridge_datasets::falls::detected_fall(&d, &net) {
            return frames;
        }
        panic!("no synthesised fall is detected offline");
    })
}

/// Waits until every session has ended (its last episodes handed to the result writer), then
/// until the writer has stored everything: no fixed sleep for a batch interval.
pub async fn stored(h: &Harness) {
    let open = || {
        h.metrics
            .render()
            .lines()
            .find_map(|l| l.strip_prefix("carebridge_recognizer_sessions "))
            .and_then(|v| v.trim().parse::<f64>().ok())
            .unwrap_or(f64::NAN)
    };
    for _ in 0..500 {
        if open() == 0.0 {
            break;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    assert_eq!(open(), 0.0, "sessions still open");
    assert_eq!(h.writer.flush().await, 0, "results left unwritten");
}
