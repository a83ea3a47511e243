//! `carebridge robot replay`: stream a recorded sequence (any supported dataset, the generic
//! format, or a synthesised fall) to a recognizer at its real pace or faster, and print the answers.

use crate::cli::ReplayArgs;
use anyhow::{bail, Context, Result};
use carebridge_datasets::{Dataset, DatasetSpec, Recording};
use carebridge_har::fall::FallEvent;
use carebridge_har::synth::{synthesize_fall, FallSynthParams};
use carebridge_har::{Skeleton, SkeletonModel};
use carebridge_proto::stream::{Body, ServerMessage};
use carebridge_proto::SkeletonModelName;
use carebridge_robot::{Backoff, Sequence, StreamOptions};
use std::path::Path;
use std::time::Duration;
use tokio::sync::mpsc;
use tokio_util::sync::CancellationToken;

/// The wire name of a skeleton model.
pub fn wire_model(m: SkeletonModel) -> SkeletonModelName {
    match m {
        SkeletonModel::Nite15 => SkeletonModelName::Nite15,
        SkeletonModel::KinectV1_20 => SkeletonModelName::KinectV1_20,
        SkeletonModel::KinectV2_25 => SkeletonModelName::KinectV2_25,
    }
}

fn body(id: u32, s: &Skeleton) -> Body {
    Body {
        id,
        joints: s.joints().iter().map(|p| [p[0], p[1], p[2], 1.0]).collect(),
    }
}

/// A dataset recording as a stream: body `i` of the recording is tracker body `i + 1`.
pub fn recording_sequence(d: &Dataset, r: &Recording) -> Sequence {
    let frames = (0..r.frames())
        .map(|i| {
            (
                i as f64 / d.fps,
                r.bodies
                    .iter()
                    .enumerate()
                    .map(|(b, f)| body(b as u32 + 1, &f[i]))
                    .collect(),
            )
        })
        .collect();
    Sequence {
        skeleton: wire_model(d.skeleton_model),
        fps: d.fps,
        frames,
    }
}

/// A synthesised fall from real MSRDailyActivity3D standing and lying frames (seed chooses
/// which), with twelve seconds on the floor.
pub fn fall_sequence(data: &Path, seed: u64) -> Result<Sequence> {
    let d = DatasetSpec::parse("msr", data)?.read()?;
    let walks: Vec<&Recording> = d.recordings.iter().filter(|r| r.label == "walk").collect();
    let lies: Vec<&Recording> = d
        .recordings
        .iter()
        .filter(|r| r.label == "lie down on sofa")
        .collect();
    let (Some(w), Some(l)) = (
        walks.get(seed as usize % walks.len().max(1)),
        lies.get(seed as usize % lies.len().max(1)),
    ) else {
        bail!("MSRDailyActivity3D has no walk or lie-down recordings");
    };
    let standing = &w.bodies[0][..w.frames().min(90)];
    let lying = &l.bodies[0][l.frames() * 85 / 100..];
    let params = FallSynthParams {
        lying_s: 12.0,
        ..Default::default()
    };
    let fall =
        synthesize_fall(standing, lying, &params, seed).map_err(|e| anyhow::anyhow!("{e}"))?;
    let frames = fall
        .frames
        .iter()
        .map(|(t, s)| (*t, vec![body(1, s)]))
        .collect();
    Ok(Sequence {
        skeleton: wire_model(d.skeleton_model),
        fps: params.fps,
        frames,
    })
}

/// Whether the library's own detector sees a fall in a synthesised sequence (used to pick
/// demonstration falls that the posture net recognises).
pub fn detector_sees_fall(
    net: &carebridge_har::posture::PostureClassifier,
    seq: &Sequence,
    model: SkeletonModel,
) -> bool {
    let frames: Vec<(f64, Skeleton)> = seq
        .frames
        .iter()
        .filter_map(|(t, b)| {
            let pts = b
                .first()?
                .joints
                .iter()
                .map(|j| [j[0], j[1], j[2]])
                .collect();
            Some((*t, Skeleton::new(model, pts).ok()?))
        })
        .collect();
    let net = carebridge_datasets::falls::PostureNet { clf: net, model };
    carebridge_datasets::falls::detect(net, Default::default(), &frames)
        .iter()
        .any(|e| matches!(e, FallEvent::Emergency { .. }))
}

/// One answer as a line for people.
pub fn describe(msg: &ServerMessage) -> String {
    match msg {
        ServerMessage::Welcome(w) => format!(
            "welcome: session {} (posture {}, activity {})",
            w.session, w.models.posture, w.models.activity
        ),
        ServerMessage::Posture(p) => format!(
            "t={:6.2}s body {} posture {:?} ({:.2})",
            p.t, p.body, p.posture, p.confidence
        ),
        ServerMessage::Fall(f) => format!(
            "t={:6.2}s body {} FALL {:?} alert {}{}",
            f.t,
            f.body,
            f.level,
            f.alert,
            if f.ask {
                " (the robot asks: are you OK?)"
            } else {
                ""
            }
        ),
        ServerMessage::Activity(a) => format!(
            "t={:6.2}-{:.2}s body {} activity {:?} ({:.2})",
            a.start_t, a.end_t, a.body, a.label, a.confidence
        ),
        ServerMessage::Interaction(i) => format!(
            "t={:6.2}-{:.2}s bodies {:?} interaction {:?} ({:.2})",
            i.start_t, i.end_t, i.bodies, i.label, i.confidence
        ),
        ServerMessage::Error(e) => format!(
            "error {}: {} (seq {:?})",
            e.error.code.as_str(),
            e.error.message,
            e.seq
        ),
        ServerMessage::Dropped(d) => format!("dropped {} {} ({:?})", d.count, d.what, d.reason),
        ServerMessage::Pong(p) => format!("pong {}", p.nonce),
    }
}

pub fn default_options(url: &str, token: &str, speed: f64) -> StreamOptions {
    StreamOptions {
        url: url.to_string(),
        token: token.to_string(),
        speed,
        posture_every_frame: false,
        max_retries: 10,
        backoff: Backoff::new(Duration::from_millis(200), Duration::from_secs(10), 1),
        linger_s: 1.5,
        fall_answer: None,
    }
}

pub async fn replay(args: &ReplayArgs) -> Result<()> {
    let seq = if args.fall {
        fall_sequence(&args.data, args.seed)?
    } else {
        let Some(name) = &args.dataset else {
            bail!("give --dataset NAME (and --recording or --label), or --fall")
        };
        let d = DatasetSpec::parse(name, &args.data)?
            .read()
            .with_context(|| format!("reading {name}"))?;
        let r = d
            .recordings
            .iter()
            .find(|r| {
                args.recording.as_ref().is_none_or(|id| &r.id == id)
                    && args.label.as_ref().is_none_or(|l| &r.label == l)
            })
            .context("no recording matches --recording / --label")?;
        println!(
            "replaying {} ({}, {} frames at {} fps)",
            r.id,
            r.label,
            r.frames(),
            d.fps
        );
        recording_sequence(&d, r)
    };
    let mut opts = default_options(&args.url, &args.token, args.speed);
    opts.posture_every_frame = args.every_frame;
    opts.fall_answer = args.answer.map(crate::cli::AnswerArg::wire);
    let (tx, mut rx) = mpsc::channel(1024);
    let printer = tokio::spawn(async move {
        while let Some(m) = rx.recv().await {
            println!("{}", describe(&m));
        }
    });
    let session = carebridge_robot::stream(&seq, &opts, tx, CancellationToken::new()).await?;
    let _ = printer.await;
    println!("done: session {session}");
    Ok(())
}

/// `carebridge robot tunnel`: runs until Ctrl-C or SIGTERM.
pub async fn tunnel(args: &crate::cli::TunnelArgs) -> Result<()> {
    let (port, local) = args
        .forward
        .split_once(':')
        .and_then(|(p, rest)| Some((p.parse::<u32>().ok()?, rest.to_string())))
        .filter(|(_, local)| local.contains(':'))
        .with_context(|| format!("--forward {:?} is not PORT:HOST:HOSTPORT", args.forward))?;
    let key = carebridge_robot::tunnel::load_key(&args.key)?;
    let opts = carebridge_robot::tunnel::TunnelOptions {
        gateway: args.gateway.clone(),
        user: args.name.clone(),
        key: std::sync::Arc::new(key),
        known_hosts: args.known_hosts.clone(),
        remote_port: port,
        local,
        keepalive: Duration::from_secs(10),
        backoff: Backoff::new(Duration::from_millis(500), Duration::from_secs(30), 1),
    };
    let stop = tokio_util::sync::CancellationToken::new();
    crate::serve_cmd::spawn_signal_handler(stop.clone());
    let (opened, mut state) = tokio::sync::watch::channel(false);
    let printer = tokio::spawn(async move {
        while state.changed().await.is_ok() {
            let up = *state.borrow_and_update();
            println!("tunnel {}", if up { "open" } else { "down; reconnecting" });
        }
    });
    carebridge_robot::tunnel::keep_open(opts, opened, stop).await?;
    printer.abort();
    Ok(())
}

/// `carebridge robot sim`: serves until Ctrl-C or SIGTERM, printing the pose once a second
/// while it changes.
pub async fn sim(args: &crate::cli::SimArgs) -> Result<()> {
    let listener = tokio::net::TcpListener::bind(args.listen)
        .await
        .with_context(|| format!("cannot listen on {}", args.listen))?;
    let config = carebridge_robot::sim::SimConfig {
        camera_fps: args.fps,
        width: args.width,
        height: args.height,
        watchdog_ms: args.watchdog_ms,
        ..Default::default()
    };
    let stop = tokio_util::sync::CancellationToken::new();
    crate::serve_cmd::spawn_signal_handler(stop.clone());
    let sim = carebridge_robot::sim::Sim::start(listener, config, stop.clone())?;
    println!(
        "simulated robot: rosbridge v2 on ws://{} (camera {} fps {}x{}, /cmd_vel watchdog {} ms)",
        sim.addr(),
        args.fps,
        args.width,
        args.height,
        args.watchdog_ms
    );
    if let Some(url) = &args.recognizer {
        let token = args
            .token
            .clone()
            .context("--recognizer needs the robot's --token")?;
        let seq = fall_sequence(&args.data, 10)?;
        let mut opts = default_options(url, &token, 1.0);
        opts.fall_answer = args.answer.map(crate::cli::AnswerArg::wire);
        let (tx, mut rx) = mpsc::channel(1024);
        tokio::spawn(async move {
            while let Some(m) = rx.recv().await {
                println!("{}", describe(&m));
            }
        });
        let stop = stop.clone();
        tokio::spawn(async move {
            match carebridge_robot::stream(&seq, &opts, tx, stop).await {
                Ok(session) => println!("the person's stream ended: session {session}"),
                Err(e) => eprintln!("streaming to the recognizer failed: {e}"),
            }
        });
    }
    let mut last = sim.state();
    loop {
        tokio::select! {
            _ = tokio::time::sleep(Duration::from_secs(1)) => {}
            _ = stop.cancelled() => return Ok(()),
        }
        let s = sim.state();
        if (s.x, s.y, s.theta) != (last.x, last.y, last.theta) {
            println!(
                "pose x {:+.2} m  y {:+.2} m  heading {:+.0}°  ({} commands, {} watchdog stops)",
                s.x,
                s.y,
                s.theta.to_degrees(),
                s.commands,
                s.watchdog_stops
            );
        }
        last = s;
    }
}
