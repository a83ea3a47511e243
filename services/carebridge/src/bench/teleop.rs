//! `carebridge bench teleop`: the latency the teleoperation relay adds to a velocity command,
//! and the video it delivers to a room of viewers, on loopback.
//!
//! A simulated robot (`robot sim`'s rosbridge server) sits behind a tunnel row pointing at its
//! port, as the gateway would record it; the relay runs on its own listener with its shipped
//! settings. Commands alternate between two paths, one at a time at 20 Hz: through the relay
//! (operator's WebSocket → relay → robot) and directly (a rosbridge client → robot). Each is
//! timed from the send to the robot's receipt, on one clock; the relay's added latency is the
//! difference. Meanwhile `--viewers` connections watch the camera and count the frames they get.

use clap::Args;

use anyhow::{Context, Result};
use carebridge_proto::rest::Role;
use carebridge_proto::rosbridge::{RosbridgeMessage, Twist, Vector3};
use carebridge_proto::teleop::{ClientMessage, Command, LeaseAction};
use carebridge_robot::sim::{ReceivedCommand, Sim, SimConfig};
use carebridge_store::{NewCaregiver, NewRobot, Store};
use futures_util::{SinkExt, StreamExt};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::sync::broadcast;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::Message;
use tokio_util::sync::CancellationToken;

#[derive(Debug, Args)]
pub struct BenchTeleopArgs {
    /// Commands to time (20 Hz), each through the relay and directly; video is counted for as
    /// long as they take.
    #[arg(long, default_value_t = 600)]
    pub commands: usize,
    /// Viewers watching the camera.
    #[arg(long, default_value_t = 10)]
    pub viewers: usize,
    /// The simulated camera's rate and size.
    #[arg(long, default_value_t = 30.0)]
    pub fps: f64,
    #[arg(long, default_value_t = 640)]
    pub width: u16,
    #[arg(long, default_value_t = 480)]
    pub height: u16,
}

const TOKEN: &str = "cbs_bench";

struct Viewer {
    frames: Arc<AtomicU64>,
    bytes: Arc<AtomicU64>,
}

async fn seed(store: &dyn Store, addr: &str) -> Result<()> {
    store.migrate().await?;
    let person = store.create_person("Bench", 0).await?.id;
    let c = store
        .create_caregiver(
            &NewCaregiver {
                username: "bench".into(),
                display_name: "Bench".into(),
                password_hash: "-".into(),
                role: Role::Caregiver,
            },
            0,
        )
        .await?;
    store.assign(c.id, person).await?;
    let hash = carebridge_service_kit::tokens::hash_secret(TOKEN);
    store
        .create_login_session(&hash, c.id, 0, i64::MAX / 2)
        .await?;
    let robot = store
        .create_robot(
            &NewRobot {
                name: "bench-bot".into(),
                person_id: Some(person),
                token_hash: "-".into(),
                allowed_ports: vec![9090],
            },
            0,
        )
        .await?
        .robot
        .id;
    store.open_tunnel(robot, 9090, addr, "bench", 0).await?;
    Ok(())
}

type Ws =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

async fn connect(relay: &str) -> Result<Ws> {
    let mut req = format!("ws://{relay}/v1/teleop/bench-bot").into_client_request()?;
    req.headers_mut()
        .insert("authorization", format!("Bearer {TOKEN}").parse()?);
    let (ws, _) = tokio_tungstenite::connect_async(req)
        .await
        .context("connecting to the relay")?;
    Ok(ws)
}

/// A viewer that counts video frames and bytes until the stream ends.
async fn viewer(relay: &str) -> Result<Viewer> {
    let ws = connect(relay).await?;
    let frames = Arc::new(AtomicU64::new(0));
    let bytes = Arc::new(AtomicU64::new(0));
    let (f, b) = (frames.clone(), bytes.clone());
    tokio::spawn(async move {
        let (_, mut rx) = ws.split();
        while let Some(Ok(m)) = rx.next().await {
            if let Message::Binary(data) = m {
                f.fetch_add(1, Ordering::Relaxed);
                b.fetch_add(data.len() as u64, Ordering::Relaxed);
            }
        }
    });
    Ok(Viewer { frames, bytes })
}

/// The time from `sent` to the robot's receipt of the next command with this speed.
async fn receipt(
    rx: &mut broadcast::Receiver<ReceivedCommand>,
    sent: Instant,
    linear: f64,
) -> Result<Duration> {
    loop {
        let c = tokio::time::timeout(Duration::from_secs(5), rx.recv())
            .await
            .context("the robot got no command within 5 s")??;
        if c.twist.linear.x == linear {
            return Ok(c.at.duration_since(sent));
        }
    }
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

pub async fn run(args: &BenchTeleopArgs) -> Result<()> {
    let dir = tempfile::tempdir()?;
    let url = format!("sqlite://{}", dir.path().join("bench.db").display());
    let store = carebridge_store::open(&url, 4)?;
    let shutdown = CancellationToken::new();
    let sim_listener = tokio::net::TcpListener::bind("127.0.0.1:0").await?;
    let sim_config = SimConfig {
        camera_fps: args.fps,
        width: args.width,
        height: args.height,
        ..SimConfig::default()
    };
    let sim = Sim::start(sim_listener, sim_config, shutdown.clone())?;
    seed(store.as_ref(), &sim.addr().to_string()).await?;
    let metrics = carebridge_service_kit::Metrics::default();
    let relay = carebridge_relay::Relay::new(
        store.clone(),
        carebridge_relay::RelayConfig::default(),
        &metrics,
        shutdown.clone(),
    );
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await?;
    let relay_addr = listener.local_addr()?.to_string();
    let sd = shutdown.clone();
    let router = relay.router();
    tokio::spawn(async move { carebridge_service_kit::serve_http(listener, router, sd).await });
    println!(
        "bench teleop: {} commands at 20 Hz (relay and direct, alternating), {} viewers, camera {}x{} at {} fps",
        args.commands, args.viewers, args.width, args.height, args.fps
    );

    let mut viewers = Vec::new();
    for _ in 0..args.viewers {
        viewers.push(viewer(&relay_addr).await?);
    }
    let mut operator = connect(&relay_addr).await?;
    let lease = ClientMessage::Lease {
        action: LeaseAction::Take,
    };
    operator
        .send(Message::text(serde_json::to_string(&lease)?))
        .await?;
    let (mut op_tx, mut op_rx) = operator.split();
    tokio::spawn(async move { while let Some(Ok(_)) = op_rx.next().await {} });
    let (direct, _) = tokio_tungstenite::connect_async(format!("ws://{}/", sim.addr())).await?;
    let (mut direct_tx, mut direct_rx) = direct.split();
    tokio::spawn(async move { while let Some(Ok(_)) = direct_rx.next().await {} });
    let mut received = sim.commands();
    // Wait for the relay's link to the robot (its first state says online).
    let online = Instant::now();
    loop {
        let frames: u64 = viewers
            .iter()
            .map(|v| v.frames.load(Ordering::Relaxed))
            .sum();
        if frames > 0 {
            break;
        }
        if online.elapsed() > Duration::from_secs(10) {
            anyhow::bail!("no video through the relay within 10 s");
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }

    let video_start = Instant::now();
    let frames_at_start: Vec<u64> = viewers
        .iter()
        .map(|v| v.frames.load(Ordering::Relaxed))
        .collect();
    let bytes_at_start: u64 = viewers
        .iter()
        .map(|v| v.bytes.load(Ordering::Relaxed))
        .sum();
    let mut through_relay = Vec::with_capacity(args.commands);
    let mut direct_ms = Vec::with_capacity(args.commands);
    let mut tick = tokio::time::interval(Duration::from_millis(50));
    for i in 0..args.commands {
        // Two speeds alternate so that each receipt is matched to its own send.
        let linear = if i.is_multiple_of(2) { 0.1 } else { 0.2 };
        tick.tick().await;
        let cmd = ClientMessage::Cmd(Command {
            seq: i as u64 + 1,
            t: 0.0,
            linear_x: linear,
            angular_z: 0.0,
        });
        let text = serde_json::to_string(&cmd)?;
        let sent = Instant::now();
        op_tx.send(Message::text(text)).await?;
        through_relay.push(receipt(&mut received, sent, linear).await?.as_secs_f64() * 1e3);
        let twist = Twist {
            linear: Vector3 {
                x: linear + 0.5,
                ..Vector3::default()
            },
            angular: Vector3::default(),
        };
        let publish = RosbridgeMessage::Publish {
            id: None,
            topic: carebridge_proto::rosbridge::CMD_VEL_TOPIC.into(),
            msg: serde_json::to_value(twist)?,
        };
        let text = serde_json::to_string(&publish)?;
        let sent = Instant::now();
        direct_tx.send(Message::text(text)).await?;
        direct_ms.push(
            receipt(&mut received, sent, linear + 0.5)
                .await?
                .as_secs_f64()
                * 1e3,
        );
        if (i + 1) % 100 == 0 {
            println!("  {} / {} commands", i + 1, args.commands);
        }
    }
    let seconds = video_start.elapsed().as_secs_f64();
    let mut fps: Vec<f64> = viewers
        .iter()
        .zip(&frames_at_start)
        .map(|(v, start)| (v.frames.load(Ordering::Relaxed) - start) as f64 / seconds)
        .collect();
    fps.sort_by(f64::total_cmp);
    let bytes: u64 = viewers
        .iter()
        .map(|v| v.bytes.load(Ordering::Relaxed))
        .sum::<u64>()
        - bytes_at_start;
    let dropped = metrics
        .render()
        .lines()
        .find(|l| l.starts_with("carebridge_relay_video_dropped_total"))
        .and_then(|l| l.rsplit(' ').next().map(str::to_string))
        .unwrap_or_else(|| "0".into());
    shutdown.cancel();

    through_relay.sort_by(f64::total_cmp);
    direct_ms.sort_by(f64::total_cmp);
    let (r50, r99, rmax) = (
        percentile(&through_relay, 0.5),
        percentile(&through_relay, 0.99),
        percentile(&through_relay, 1.0),
    );
    let (d50, d99) = (percentile(&direct_ms, 0.5), percentile(&direct_ms, 0.99));
    println!(
        "command latency, send to robot receipt ({} each): through the relay p50 {r50:.3} ms p99 {r99:.3} ms max {rmax:.3} ms; direct p50 {d50:.3} ms p99 {d99:.3} ms",
        args.commands
    );
    println!(
        "relay added latency: p50 {:.3} ms, p99 {:.3} ms (target p99 < 5 ms)",
        r50 - d50,
        r99 - d99
    );
    println!(
        "video to {} viewers over {seconds:.1} s: fps min {:.1} median {:.1} max {:.1} (camera {} fps), {:.2} MB/s in all, {dropped} frames dropped for slow viewers",
        args.viewers,
        fps.first().copied().unwrap_or(0.0),
        percentile(&fps, 0.5),
        fps.last().copied().unwrap_or(0.0),
        args.fps,
        bytes as f64 / seconds / 1e6,
    );
    Ok(())
}
