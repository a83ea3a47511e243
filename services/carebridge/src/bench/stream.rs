//! `carebridge bench stream`: N simulated robots over real WebSockets on loopback, each
//! opening its session (waiting for `welcome`, as a robot does), then streaming a real CAD-60
//! recording at `fps` and asking for the posture on every frame, against an in-process
//! recognizer on a temporary SQLite store. One summary line at the end; with `--timeline`, the
//! latency over time drawn as SVG. With `--imu-hz`, every robot also sends a wrist sensor's
//! real UTD-MHAD samples at that rate, so that every activity window is fused.

use clap::Args;
use std::path::PathBuf;

use crate::settings::Settings;
use anyhow::{Context, Result};
use carebridge_datasets::DatasetSpec;
use carebridge_proto::stream::{ClientMessage, Hello};
use carebridge_service_kit::tokens;
use carebridge_store::NewRobot;
use futures_util::{SinkExt, StreamExt};
use std::collections::HashMap;
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio_tungstenite::tungstenite::Message;
use tokio_util::sync::CancellationToken;

#[derive(Debug, Args)]
pub struct BenchStreamArgs {
    #[arg(long, default_value_t = 100)]
    pub robots: usize,
    #[arg(long, default_value_t = 30.0)]
    pub fps: f64,
    #[arg(long, default_value_t = 10.0)]
    pub seconds: f64,
    /// Folder holding the named datasets (frames come from a real CAD-60 recording).
    #[arg(long, env = "CAREBRIDGE_DATA", default_value = "../shared/data")]
    pub data: PathBuf,
    /// Also draw the latency over time (p50, p99, max per 100 ms) as an SVG file.
    #[arg(long)]
    pub timeline: Option<PathBuf>,
    /// Every robot also sends a right-wrist sensor's samples at this rate (0: none), in
    /// batches of `--imu-batch` samples.
    #[arg(long, default_value_t = 0.0)]
    pub imu_hz: f64,
    #[arg(long, default_value_t = 5)]
    pub imu_batch: usize,
}

/// One robot's wearable: the samples (m/s², rad/s) cycled, at a rate, in batches.
#[derive(Debug, Clone)]
struct WearableLoad {
    samples: Arc<Vec<[f64; 6]>>,
    hz: f64,
    batch: usize,
}

impl WearableLoad {
    /// Batch `k`'s text (samples `k × batch ..`, timed on the robot's clock).
    fn batch_text(&self, k: u64) -> String {
        let first = k as usize * self.batch;
        let samples: Vec<String> = (first..first + self.batch)
            .map(|i| {
                let v = self.samples[i % self.samples.len()];
                format!(
                    "{{\"t\":{},\"accel\":[{},{},{}],\"gyro\":[{},{},{}]}}",
                    i as f64 / self.hz,
                    v[0],
                    v[1],
                    v[2],
                    v[3],
                    v[4],
                    v[5]
                )
            })
            .collect();
        format!(
            "{{\"type\":\"imu\",\"seq\":{},\"sensor\":\"wrist\",\"worn\":\"right_wrist\",\"body\":1,\"samples\":[{}]}}",
            k + 1,
            samples.join(",")
        )
    }
}

#[derive(Debug, Default)]
struct RobotTally {
    sent: u64,
    answered: u64,
    shed: u64,
    windows: u64,
    windows_shed: u64,
    /// Activity answers that fused the wearable.
    windows_fused: u64,
    imu_batches: u64,
    latencies_us: Vec<u64>,
    timeline: Vec<(u64, u64)>,
}

pub async fn run(mut settings: Settings, args: &BenchStreamArgs) -> Result<()> {
    let dir = tempfile::tempdir()?;
    settings.database_url = format!("sqlite://{}", dir.path().join("bench.db").display());
    settings.http.listen = "127.0.0.1:0".parse()?;
    settings.recognizer.limits.max_frames_per_second = (args.fps * 2.0).ceil() as u32;
    let store = crate::serve::open_store(&settings, true).await?;
    let listener = crate::serve::bind(&settings).await?;
    let addr = listener.local_addr()?;
    let person = store.create_person("bench", 0).await?;
    let mut tokens_list = Vec::with_capacity(args.robots);
    for i in 0..args.robots {
        let r = store
            .create_robot(
                &NewRobot {
                    name: format!("bench-{i}"),
                    person_id: Some(person.id),
                    token_hash: "-".into(),
                    allowed_ports: vec![],
                },
                0,
            )
            .await?;
        let (token, hash) = tokens::new_robot_token(r.robot.id);
        store.set_robot_token(r.robot.id, &hash).await?;
        tokens_list.push(token);
    }
    let cad60 = DatasetSpec::parse("cad60", &args.data)?
        .read()
        .context("reading CAD-60")?;
    let rec = cad60.recordings.first().context("CAD-60 is empty")?;
    // The load generator shares the cores with the server: encode each frame's bodies once.
    let frames: Arc<Vec<String>> = Arc::new(
        rec.bodies[0]
            .iter()
            .map(|s| {
                let joints = s.joints().iter().map(|p| [p[0], p[1], p[2], 1.0]).collect();
                serde_json::to_string(&vec![carebridge_proto::stream::Body { id: 1, joints }])
                    .unwrap_or_default()
            })
            .collect(),
    );

    let wearable = if args.imu_hz > 0.0 {
        let utd = DatasetSpec::parse("utd", &args.data)?
            .read()
            .context("reading UTD-MHAD")?;
        let r = utd
            .recordings
            .iter()
            .find(|r| r.wearables.first().is_some_and(|w| w.worn == "right_wrist"))
            .context("UTD-MHAD has no wrist recording")?;
        let samples = r.wearables[0]
            .samples
            .iter()
            .map(|s| {
                let a = s.acc.map(|g| g * 9.806_65);
                let w = s.gyro.map(f64::to_radians);
                [a[0], a[1], a[2], w[0], w[1], w[2]]
            })
            .collect();
        Some(WearableLoad {
            samples: Arc::new(samples),
            hz: args.imu_hz,
            batch: args.imu_batch.max(1),
        })
    } else {
        None
    };
    settings.recognizer.limits.max_imu_samples_per_second = settings
        .recognizer
        .limits
        .max_imu_samples_per_second
        .max((args.imu_hz * 2.0).ceil() as u32);
    let shutdown = CancellationToken::new();
    let server = {
        let (settings, store, shutdown) = (settings.clone(), store.clone(), shutdown.clone());
        tokio::spawn(async move {
            crate::serve::serve(
                &settings,
                Some(crate::serve::Role::Recognizer),
                store,
                listener,
                shutdown,
            )
            .await
        })
    };
    let url = format!("ws://{addr}/v1/stream");
    // Connect every robot and open its session first (as a robot does, it waits for `welcome`),
    // then start streaming together.
    let mut sockets = Vec::with_capacity(args.robots);
    for token in &tokens_list {
        let mut attempts = 0;
        let ws = loop {
            match carebridge_robot::connect(&url, token).await {
                Ok(ws) => break ws,
                Err(e) if attempts < 50 => {
                    attempts += 1;
                    tracing::debug!(error = %e, "bench: waiting for the server");
                    tokio::time::sleep(Duration::from_millis(100)).await;
                }
                Err(e) => return Err(e.into()),
            }
        };
        sockets.push(say_hello(ws, args.fps).await?);
    }
    eprintln!(
        "bench: {} robots connected; streaming {} s at {} fps",
        args.robots, args.seconds, args.fps
    );
    let total = (args.seconds * args.fps) as u64;
    let period = Duration::from_secs_f64(1.0 / args.fps);
    let started = Instant::now();
    let mut tasks = Vec::new();
    for (i, ws) in sockets.into_iter().enumerate() {
        let frames = frames.clone();
        let offset = period.mul_f64(i as f64 / args.robots as f64);
        let load = Load {
            frames,
            total,
            period,
            wearable: wearable.clone(),
        };
        tasks.push(tokio::spawn(async move {
            run_robot(ws, load, offset, started).await
        }));
    }
    let mut tally = RobotTally::default();
    for t in tasks {
        let r = t.await.context("robot task")??;
        tally.sent += r.sent;
        tally.answered += r.answered;
        tally.shed += r.shed;
        tally.windows += r.windows;
        tally.windows_shed += r.windows_shed;
        tally.windows_fused += r.windows_fused;
        tally.imu_batches += r.imu_batches;
        tally.latencies_us.extend(r.latencies_us);
        tally.timeline.extend(r.timeline);
    }
    let elapsed = started.elapsed().as_secs_f64();
    shutdown.cancel();
    let _ = server.await;
    if let Some(path) = &args.timeline {
        std::fs::write(path, timeline_svg(&tally.timeline, args.robots))
            .with_context(|| format!("writing {}", path.display()))?;
        eprintln!("bench: latency timeline written to {}", path.display());
    }
    tally.latencies_us.sort_unstable();
    let pct = |p: f64| {
        let v = &tally.latencies_us;
        if v.is_empty() {
            0.0
        } else {
            v[((v.len() - 1) as f64 * p).round() as usize] as f64 / 1000.0
        }
    };
    let lost = tally.sent.saturating_sub(tally.answered + tally.shed);
    println!(
        "bench stream: robots={} fps={} imu_hz={} seconds={} frames/s={:.0} imu_batches={} p50={:.2}ms p99={:.2}ms max={:.2}ms shed={} lost={} windows={} fused={} windows_shed={}",
        args.robots,
        args.fps,
        args.imu_hz,
        args.seconds,
        tally.answered as f64 / elapsed,
        tally.imu_batches,
        pct(0.5),
        pct(0.99),
        pct(1.0),
        tally.shed,
        lost,
        tally.windows,
        tally.windows_fused,
        tally.windows_shed
    );
    Ok(())
}

/// The fields of an answer the load generator looks at (cheaper than the whole message).
#[derive(serde::Deserialize)]
struct Answer<'a> {
    #[serde(rename = "type", borrow)]
    kind: &'a str,
    #[serde(default)]
    seq: u64,
    #[serde(default, borrow)]
    what: Option<&'a str>,
    #[serde(default)]
    count: u64,
    #[serde(default, borrow)]
    modalities: Option<&'a str>,
}

/// What one simulated robot sends.
struct Load {
    /// Each frame's bodies, encoded.
    frames: Arc<Vec<String>>,
    /// Frames to send, one per period.
    total: u64,
    period: Duration,
    wearable: Option<WearableLoad>,
}

/// Opens a robot's session: `hello`, asking for the posture on every frame, then waits for
/// `welcome`.
async fn say_hello(mut ws: carebridge_robot::Socket, fps: f64) -> Result<carebridge_robot::Socket> {
    let hello = ClientMessage::Hello(Hello {
        skeleton: carebridge_proto::SkeletonModelName::Nite15,
        fps,
        resume: None,
        posture_every_frame: true,
        floor_y: None,
    });
    ws.send(Message::Text(carebridge_robot::encode(&hello).into()))
        .await?;
    while let Some(msg) = ws.next().await {
        if let Message::Text(t) = msg? {
            match serde_json::from_str::<Answer>(&t) {
                Ok(a) if a.kind == "welcome" => return Ok(ws),
                _ => anyhow::bail!("bench: expected welcome, got {t}"),
            }
        }
    }
    anyhow::bail!("bench: the server closed the connection before welcome")
}

/// One simulated robot: sends its frames on a timer and reads its answers in the same task
/// (one task owns the socket: no split halves).
async fn run_robot(
    mut ws: carebridge_robot::Socket,
    load: Load,
    offset: Duration,
    started: Instant,
) -> Result<RobotTally> {
    let Load {
        frames,
        total,
        period,
        wearable,
    } = load;
    let mut sent_at: HashMap<u64, Instant> = HashMap::new();
    let mut tally = RobotTally {
        sent: total,
        ..Default::default()
    };
    tokio::time::sleep(offset).await;
    let mut tick = tokio::time::interval(period);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Burst);
    // the wearable's batches, on their own timer, for as long as the frames go
    let imu_period = wearable.as_ref().map_or(Duration::from_secs(3600), |w| {
        Duration::from_secs_f64(w.batch as f64 / w.hz)
    });
    let mut imu_tick =
        tokio::time::interval_at(tokio::time::Instant::now() + imu_period, imu_period);
    imu_tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Burst);
    // the batches whose time falls within the frames' span (the last frame at (total − 1) ×
    // period), no more: a late robot's timer catching up must not send extra ones
    let imu_total = wearable.as_ref().map_or(0, |_| {
        (total.saturating_sub(1) as f64 * period.as_secs_f64() / imu_period.as_secs_f64() + 1e-9)
            .floor() as u64
    });
    let mut batch = 0u64;
    let mut seq = 0u64;
    let mut last_answer = false;
    let linger = tokio::time::sleep(Duration::from_secs(3600));
    tokio::pin!(linger);
    while !last_answer {
        enum Next {
            Tick,
            Imu,
            Msg(Option<Result<Message, tokio_tungstenite::tungstenite::Error>>),
            Linger,
        }
        let next = tokio::select! {
            _ = tick.tick(), if seq < total => Next::Tick,
            _ = imu_tick.tick(), if batch < imu_total => Next::Imu,
            msg = ws.next() => Next::Msg(msg),
            _ = &mut linger => Next::Linger,
        };
        match next {
            Next::Tick => {
                seq += 1;
                let bodies = &frames[(seq as usize - 1) % frames.len()];
                let t = (seq - 1) as f64 * period.as_secs_f64();
                let text =
                    format!("{{\"type\":\"frame\",\"seq\":{seq},\"t\":{t},\"bodies\":{bodies}}}");
                sent_at.insert(seq, Instant::now());
                ws.send(Message::Text(text.into())).await?;
                if seq == total {
                    linger
                        .as_mut()
                        .reset(tokio::time::Instant::now() + Duration::from_secs(5));
                }
            }
            Next::Imu => {
                if let Some(w) = &wearable {
                    ws.send(Message::Text(w.batch_text(batch).into())).await?;
                    batch += 1;
                    tally.imu_batches += 1;
                }
            }
            Next::Msg(msg) => {
                let Some(Ok(msg)) = msg else { break };
                let Message::Text(t) = msg else { continue };
                match serde_json::from_str::<Answer>(&t) {
                    Ok(a) if a.kind == "posture" => {
                        if let Some(at) = sent_at.remove(&a.seq) {
                            tally.answered += 1;
                            let latency_us = at.elapsed().as_micros() as u64;
                            tally.latencies_us.push(latency_us);
                            tally
                                .timeline
                                .push(((at - started).as_micros() as u64, latency_us));
                        }
                        last_answer = a.seq == total;
                    }
                    Ok(a) if a.kind == "dropped" && a.what == Some("frames") => {
                        tally.shed += a.count
                    }
                    Ok(a) if a.kind == "activity" => {
                        tally.windows += 1;
                        if a.modalities.is_some_and(|m| m.contains("inertial")) {
                            tally.windows_fused += 1;
                        }
                    }
                    Ok(a) if a.kind == "dropped" && a.what == Some("windows") => {
                        tally.windows_shed += a.count
                    }
                    _ => {}
                }
            }
            Next::Linger => break,
        }
    }
    let _ = ws.send(Message::Close(None)).await;
    Ok(tally)
}

/// The latency timeline: p50, p99 and the worst per 100 ms of sending time, against the 50 ms
/// target (so that bursts, such as every robot's windows falling due together, show).
fn timeline_svg(timeline: &[(u64, u64)], robots: usize) -> String {
    let mut bins: std::collections::BTreeMap<u64, Vec<u64>> = Default::default();
    for &(sent_us, latency_us) in timeline {
        bins.entry(sent_us / 100_000).or_default().push(latency_us);
    }
    let (mut p50, mut p99, mut worst) = (Vec::new(), Vec::new(), Vec::new());
    for (bin, v) in bins.iter_mut() {
        v.sort_unstable();
        let at = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize] as f64 / 1000.0;
        let x = *bin as f64 / 10.0;
        p50.push((x, at(0.5)));
        p99.push((x, at(0.99)));
        worst.push((x, at(1.0)));
    }
    let seconds = p50.last().map_or(1.0, |p| p.0);
    let highest_p99 = p99.iter().map(|p| p.1).fold(0.0, f64::max);
    // Round ticks: 0–100 ms, or the next whole hundred above the worst p99.
    let y_max = (highest_p99 / 100.0).ceil().max(1.0) * 100.0;
    carebridge_datasets::svg::line_chart_on(
        &format!("bench stream: latency, frame sent to posture received ({robots} robots)"),
        "seconds since streaming started (per 100 ms sent)",
        carebridge_datasets::svg::YAxis {
            max: y_max,
            unit: "ms",
        },
        &[
            ("p50", p50),
            ("p99", p99),
            ("max (clipped)", worst),
            ("target p99", vec![(0.0, 50.0), (seconds, 50.0)]),
        ],
    )
}
