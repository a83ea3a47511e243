//! `carebridge robot ...`: the robot side. `replay` streams a recorded sequence (any supported
//! dataset, the generic format, or a synthesised fall) to a recognizer at its real pace or
//! faster and prints the answers; `tunnel` keeps a reverse tunnel open; `sim` is a simulated
//! robot.

use clap::{Args, Subcommand, ValueEnum};
use std::path::PathBuf;

use crate::replay::{default_options, describe, fall_sequence, recording_sequence};
use anyhow::{bail, Context, Result};
use carebridge_datasets::DatasetSpec;
use carebridge_robot::{Backoff, Sequence};
use std::time::Duration;
use tokio::sync::mpsc;
use tokio_util::sync::CancellationToken;

#[derive(Debug, Subcommand)]
pub enum RobotCommand {
    /// Stream a recorded sequence at its real pace (or faster) and print the answers.
    Replay(ReplayArgs),
    /// Keep a reverse tunnel open to the gateway (no OpenSSH needed), reconnecting on breaks.
    Tunnel(TunnelArgs),
    /// A simulated robot: a rosbridge v2 server with a camera, odometry and `/cmd_vel`.
    Sim(SimArgs),
}

#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The recognizer's stream endpoint.
    #[arg(long, default_value = "ws://127.0.0.1:8080/v1/stream")]
    pub url: String,
    /// The robot's token.
    #[arg(long, env = "CAREBRIDGE_ROBOT_TOKEN", hide_env_values = true)]
    pub token: String,
    /// cad60, msr, sbu, utd or generic:PATH.
    #[arg(long)]
    pub dataset: Option<String>,
    /// Folder holding the named datasets.
    #[arg(long, env = "CAREBRIDGE_DATA", default_value = "../shared/data")]
    pub data: PathBuf,
    /// A recording id ...
    #[arg(long)]
    pub recording: Option<String>,
    /// ... or the first recording with this label.
    #[arg(long)]
    pub label: Option<String>,
    /// Seconds FROM:TO of the recording during which the camera loses the person (frames with
    /// no body); a wearable, if the recording has one, goes on sending.
    #[arg(long, value_parser = parse_span)]
    pub camera_lost: Option<(f64, f64)>,
    /// Send the skeleton only, not the recording's wearable.
    #[arg(long)]
    pub skeleton_only: bool,
    /// The room to say the person is in (`location`), instead of the recording's own (CAD-60's
    /// environment); `--room none` says no room.
    #[arg(long)]
    pub room: Option<String>,
    /// Say which tracked body is the person the robot looks after (`resident`, after every
    /// `welcome`): its episodes are the resident's, every other body's a visitor's. Without it
    /// the service decides (proto/README.md, "Who it was").
    #[arg(long)]
    pub resident: Option<u32>,
    /// Say where the floor is on the frames' up axis (`hello.floor_y`, metres), as a robot
    /// that knows its camera's height would; without it the service learns it.
    #[arg(long, allow_negative_numbers = true)]
    pub floor_y: Option<f64>,
    /// Stream a fall synthesised from real MSRDailyActivity3D frames instead.
    #[arg(long)]
    pub fall: bool,
    /// What the person answers when the service asks the robot to check after a fall warning
    /// (`ok`, `help`, or `none`: the robot asked and nobody answered); without it the robot
    /// sends no answer and the service's timeout decides.
    #[arg(long, value_enum)]
    pub answer: Option<AnswerArg>,
    /// Which synthesised fall.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// 1: real pace; 4: four times faster; 0: as fast as possible.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Ask for the posture on every frame.
    #[arg(long)]
    pub every_frame: bool,
}

#[derive(Debug, Args)]
pub struct TunnelArgs {
    /// The gateway, `host:port`.
    #[arg(long)]
    pub gateway: String,
    /// The robot's name (its SSH user).
    #[arg(long)]
    pub name: String,
    /// The robot's private key (OpenSSH format, unencrypted).
    #[arg(long)]
    pub key: PathBuf,
    /// `PORT:HOST:HOSTPORT`, as `ssh -R` takes it: the gateway's PORT to the robot's HOST:HOSTPORT.
    #[arg(long, default_value = "9090:127.0.0.1:9090")]
    pub forward: String,
    /// Where the gateway's host key is pinned on first use.
    #[arg(long, default_value = "carebridge_known_hosts")]
    pub known_hosts: PathBuf,
}

#[derive(Debug, Args)]
pub struct SimArgs {
    /// Where its rosbridge server listens (the port `robot tunnel` forwards).
    #[arg(long, default_value = "127.0.0.1:9090")]
    pub listen: std::net::SocketAddr,
    /// Camera frames per second.
    #[arg(long, default_value_t = 15.0)]
    pub fps: f64,
    /// Camera image size.
    #[arg(long, default_value_t = 320)]
    pub width: u16,
    #[arg(long, default_value_t = 240)]
    pub height: u16,
    /// The robot stops by itself after this long without a command.
    #[arg(long, default_value_t = 500)]
    pub watchdog_ms: u64,
    /// Also stream to this recognizer (e.g. ws://127.0.0.1:8080/v1/stream) a person who falls (a
    /// fall synthesised from real MSRDailyActivity3D frames), as a robot at home would.
    #[arg(long)]
    pub recognizer: Option<String>,
    /// The robot's token for `--recognizer`.
    #[arg(long, env = "CAREBRIDGE_ROBOT_TOKEN")]
    pub token: Option<String>,
    /// What the person answers when the service asks the robot to check after the fall
    /// warning (`ok`, `help`, `none`); without it the robot sends no answer.
    #[arg(long, value_enum)]
    pub answer: Option<AnswerArg>,
    /// Folder holding the named datasets (for the fall's frames).
    #[arg(long, env = "CAREBRIDGE_DATA", default_value = "../shared/data")]
    pub data: PathBuf,
}

/// The person's answer to the robot's check after a fall warning.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum AnswerArg {
    /// "I'm fine": the alert is resolved, by the person.
    Ok,
    /// "Help!": an emergency at once.
    Help,
    /// Nobody answered: an emergency.
    None,
}

impl AnswerArg {
    pub fn wire(self) -> carebridge_proto::stream::FallAnswer {
        use carebridge_proto::stream::FallAnswer;
        match self {
            Self::Ok => FallAnswer::Ok,
            Self::Help => FallAnswer::Help,
            Self::None => FallAnswer::NoAnswer,
        }
    }
}

/// Runs one robot command.
pub async fn run(command: RobotCommand) -> Result<()> {
    match command {
        RobotCommand::Replay(args) => replay(&args).await,
        RobotCommand::Tunnel(args) => tunnel(&args).await,
        RobotCommand::Sim(args) => sim(&args).await,
    }
}

/// `FROM:TO` seconds.
fn parse_span(text: &str) -> Result<(f64, f64), String> {
    let (a, b) = text
        .split_once(':')
        .ok_or_else(|| format!("{text:?}: expected FROM:TO in seconds"))?;
    let parse = |x: &str| {
        x.trim()
            .parse::<f64>()
            .map_err(|_| format!("{x:?} is not a number"))
    };
    let (a, b) = (parse(a)?, parse(b)?);
    if !(a.is_finite() && b.is_finite() && a < b) {
        return Err(format!("{text:?}: FROM must be before TO"));
    }
    Ok((a, b))
}

pub async fn replay(args: &ReplayArgs) -> Result<()> {
    let seq = replay_sequence(args)?;
    let mut opts = default_options(&args.url, &args.token, args.speed);
    opts.posture_every_frame = args.every_frame;
    opts.fall_answer = args.answer.map(crate::commands::robot::AnswerArg::wire);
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

/// The sequence `robot replay` streams: the synthesised fall or the chosen recording, each
/// in the room `--room` says (the recording's own by default; the fall's none).
fn replay_sequence(args: &ReplayArgs) -> Result<Sequence> {
    if args.fall {
        let mut seq = fall_sequence(&args.data, args.seed)?;
        say_room(&mut seq, args.room.as_deref());
        seq.resident = args.resident;
        seq.floor_y = args.floor_y;
        println!(
            "replaying a fall synthesised from MSRDailyActivity3D frames ({} frames{})",
            seq.frames.len(),
            in_the_room(&seq)
        );
        return Ok(seq);
    }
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
    let mut seq = recording_sequence(&d, r, args.camera_lost);
    if args.skeleton_only {
        seq.imu.clear();
    }
    say_room(&mut seq, args.room.as_deref());
    seq.resident = args.resident;
    seq.floor_y = args.floor_y;
    let samples: usize = seq.imu.iter().map(|b| b.samples.len()).sum();
    println!(
        "replaying {} ({}, {} frames at {:.1} fps{}{})",
        r.id,
        r.label,
        r.frames(),
        seq.fps,
        if samples > 0 {
            format!(", {samples} inertial samples in {} batches", seq.imu.len())
        } else {
            String::new()
        },
        in_the_room(&seq)
    );
    Ok(seq)
}

/// ", in the ROOM" when the sequence says a room.
fn in_the_room(seq: &Sequence) -> String {
    seq.room
        .as_deref()
        .map(|room| format!(", in the {room}"))
        .unwrap_or_default()
}

/// `--room NAME` says that room; `--room none` says none; no `--room` keeps the sequence's.
fn say_room(seq: &mut Sequence, room: Option<&str>) {
    match room {
        Some("none") => seq.room = None,
        Some(room) => seq.room = Some(room.to_string()),
        None => {}
    }
}

/// `carebridge robot tunnel`: runs until Ctrl-C or SIGTERM.
pub async fn tunnel(args: &TunnelArgs) -> Result<()> {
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
    crate::serve::spawn_signal_handler(stop.clone());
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
pub async fn sim(args: &SimArgs) -> Result<()> {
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
    crate::serve::spawn_signal_handler(stop.clone());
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
        opts.fall_answer = args.answer.map(crate::commands::robot::AnswerArg::wire);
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

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Replay {
        #[command(flatten)]
        args: ReplayArgs,
    }

    fn sequence(extra: &[&str]) -> Sequence {
        let data = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data");
        let argv = ["replay", "--token", "t", "--data", data];
        let parsed = Replay::try_parse_from(argv.iter().chain(extra)).unwrap();
        replay_sequence(&parsed.args).unwrap()
    }

    #[test]
    fn the_room_is_said_for_a_fall_as_for_a_recording() {
        assert_eq!(sequence(&["--fall"]).room, None);
        let fall = sequence(&["--fall", "--room", "kitchen"]);
        assert_eq!(fall.room.as_deref(), Some("kitchen"));
        assert!(!fall.frames.is_empty());
        let cad60 = ["--dataset", "cad60", "--label", "drinking water"];
        let own = sequence(&cad60);
        assert!(
            own.room.is_some(),
            "a CAD-60 recording says its environment"
        );
        let moved = sequence(&[&cad60[..], &["--room", "office"]].concat());
        assert_eq!(moved.room.as_deref(), Some("office"));
        let silent = sequence(&[&cad60[..], &["--room", "none"]].concat());
        assert_eq!(silent.room, None);
    }

    #[test]
    fn the_resident_is_named_only_when_asked() {
        let cad60 = ["--dataset", "cad60", "--label", "drinking water"];
        assert_eq!(sequence(&cad60).resident, None);
        let named = sequence(&[&cad60[..], &["--resident", "2"]].concat());
        assert_eq!(named.resident, Some(2));
        assert_eq!(sequence(&["--fall", "--resident", "1"]).resident, Some(1));
    }

    #[test]
    fn the_floor_is_said_only_when_asked() {
        assert_eq!(sequence(&["--fall"]).floor_y, None);
        assert_eq!(
            sequence(&["--fall", "--floor-y", "-1.1"]).floor_y,
            Some(-1.1)
        );
    }
}
