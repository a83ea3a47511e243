//! `carebridge demo`: the whole recognizer path in one command, on a temporary store.
//!
//! Starts every role in one process on a fresh SQLite file, creates a person, a robot and a
//! caregiver, streams real recordings (a CAD-60 activity, an SBU two-person interaction) and a
//! fall synthesised from real MSRDailyActivity3D frames through robot clients, prints what is
//! recognised and the alert as it happens, then keeps serving and says how to reach it. A
//! simulated robot (`robot sim`) opens its reverse tunnel to the demo's SSH gateway, so the
//! caregiver can drive it from the dashboard.

pub mod sample;

use clap::Args;
use std::path::PathBuf;

use crate::replay::{
    default_options, describe, detector_sees_fall, fall_sequence, recording_sequence,
};
use crate::serve;
use crate::settings::Settings;
use anyhow::{Context, Result};
use carebridge_datasets::DatasetSpec;
use carebridge_proto::rest::Role as AccountRole;
use carebridge_robot::Sequence;
use carebridge_service_kit::tokens;
use carebridge_store::{AlertFilter, NewCaregiver, NewRobot, Store};
use tokio::sync::mpsc;
use tokio_util::sync::CancellationToken;

#[derive(Debug, Args)]
pub struct DemoArgs {
    /// How much faster than real time the recordings are streamed.
    #[arg(long, default_value_t = 3.0)]
    pub speed: f64,
    /// Folder holding the named datasets. Default: `../shared/data` when it is there, else the
    /// committed sample of seven recordings (data/sample/SOURCE.md), built into the binary.
    #[arg(long, env = "CAREBRIDGE_DATA")]
    pub data: Option<PathBuf>,
    /// Stop after the replays instead of serving on.
    #[arg(long)]
    pub exit: bool,
}

pub async fn run(mut settings: Settings, args: &DemoArgs) -> Result<()> {
    let dir = tempfile::Builder::new()
        .prefix("carebridge-demo-")
        .tempdir()
        .context("creating a temporary folder")?;
    let (data, sample) = crate::demo::sample::data_folder(args.data.as_deref(), dir.path())?;
    if sample {
        println!(
            "reading the recordings: the committed sample (no {}; --data DIR for real datasets) ...",
            crate::demo::sample::DEFAULT_DATA
        );
    } else {
        println!("reading the recordings in {} ...", data.display());
    }
    let replays = sequences(&data)?;
    settings.database_url = format!("sqlite://{}", dir.path().join("demo.db").display());
    settings.gateway.host_key_path = dir.path().join("host_key");
    // A free port for the SSH gateway, known before `serve` binds it (the robot dials it).
    let ssh_port = std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    settings.gateway.listen = std::net::SocketAddr::from(([127, 0, 0, 1], ssh_port));
    // The recordings are replayed faster than real time: let their frame rate through.
    let fastest = replays.iter().map(|(_, s)| s.fps).fold(30.0, f64::max);
    settings.recognizer.limits.max_frames_per_second = (fastest * args.speed * 1.5).ceil() as u32;
    let store = serve::open_store(&settings, true).await?;
    let listener = serve::bind(&settings).await?;
    let addr = listener.local_addr()?;
    let now = carebridge_service_kit::now_ms();
    let person = store.create_person("Ada", now).await?;
    let password = tokens::random_secret()[..16].to_string();
    let hash = tokens::hash_password(&password).map_err(anyhow::Error::msg)?;
    let carla = store
        .create_caregiver(
            &NewCaregiver {
                username: "carla".into(),
                display_name: "Carla".into(),
                password_hash: hash,
                role: AccountRole::Caregiver,
            },
            now,
        )
        .await?;
    store.assign(carla.id, person.id).await?;
    let robot = store
        .create_robot(
            &NewRobot {
                name: "robot-ada".into(),
                person_id: Some(person.id),
                token_hash: "-".into(),
                allowed_ports: vec![9090],
            },
            now,
        )
        .await?;
    let (token, token_hash) = tokens::new_robot_token(robot.robot.id);
    store.set_robot_token(robot.robot.id, &token_hash).await?;
    println!(
        "demo store: {} (person Ada, caregiver carla, robot robot-ada)",
        dir.path().display()
    );

    let shutdown = CancellationToken::new();
    serve::spawn_signal_handler(shutdown.clone());
    let server = {
        let (settings, store, shutdown) = (settings.clone(), store.clone(), shutdown.clone());
        tokio::spawn(async move { serve::serve(&settings, None, store, listener, shutdown).await })
    };

    let url = format!("ws://{addr}/v1/stream");
    for (title, seq) in &replays {
        println!(
            "\n== robot-ada streams {title} ({} frames, {}x real time)",
            seq.frames.len(),
            args.speed
        );
        let (tx, mut rx) = mpsc::channel(1024);
        let printer = tokio::spawn(async move {
            while let Some(m) = rx.recv().await {
                if !matches!(m, carebridge_proto::stream::ServerMessage::Welcome(_)) {
                    println!("   {}", describe(&m));
                }
            }
        });
        carebridge_robot::stream(
            seq,
            &default_options(&url, &token, args.speed),
            tx,
            shutdown.clone(),
        )
        .await?;
        let _ = printer.await;
    }
    report_store(store.as_ref(), person.id).await?;
    let drive = match simulated_robot(store.as_ref(), robot.robot.id, dir.path(), ssh_port, &shutdown).await {
        Ok(()) => format!("  drive robot-ada (simulated, through the SSH gateway): http://{addr}/teleop.html?robot=robot-ada"),
        Err(e) => format!("  (the simulated robot's tunnel did not open: {e:#})"),
    };
    println!("\ncarebridge demo is serving on http://{addr} (robot stream ws://{addr}/v1/stream)");
    println!("  dashboard: open http://{addr}/ and log in as carla / {password}");
    println!("  API: http://{addr}/docs (OpenAPI at http://{addr}/v1/openapi.json)");
    println!("{drive}");
    println!("  stream more: carebridge robot replay --url ws://{addr}/v1/stream --token {token} --data {} --dataset cad60 --label \"drinking water\"", data.display());
    if args.exit {
        shutdown.cancel();
    } else {
        println!("  Ctrl-C to stop (the temporary store is removed)");
    }
    server.await.context("server task")??;
    Ok(())
}

/// Starts `robot sim` for robot-ada and its reverse tunnel to the gateway on `ssh_port`, with a
/// key made for it; returns once the tunnel is open (or after 15 s, with why not).
async fn simulated_robot(
    store: &dyn Store,
    robot_id: i64,
    dir: &std::path::Path,
    ssh_port: u16,
    shutdown: &CancellationToken,
) -> Result<()> {
    use carebridge_robot::tunnel::{keep_open, TunnelOptions};
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await?;
    let sim = carebridge_robot::sim::Sim::start(listener, Default::default(), shutdown.clone())?;
    let key = carebridge_gateway::load_or_create_host_key(&dir.join("robot_key"))?;
    let public = key.public_key().to_openssh()?;
    let (line, fingerprint) = carebridge_portal::admin::actions::parse_public_key(&public)
        .map_err(|e| anyhow::anyhow!("the robot key: {e:?}"))?;
    store
        .add_robot_key(
            robot_id,
            &line,
            &fingerprint,
            carebridge_service_kit::now_ms(),
        )
        .await?;
    let options = TunnelOptions {
        gateway: format!("127.0.0.1:{ssh_port}"),
        user: "robot-ada".into(),
        key: std::sync::Arc::new(key),
        known_hosts: dir.join("known_hosts"),
        remote_port: 9090,
        local: sim.addr().to_string(),
        keepalive: std::time::Duration::from_secs(10),
        backoff: carebridge_robot::Backoff::new(
            std::time::Duration::from_millis(200),
            std::time::Duration::from_secs(5),
            1,
        ),
    };
    let (opened, mut open) = tokio::sync::watch::channel(false);
    tokio::spawn(keep_open(options, opened, shutdown.clone()));
    tokio::time::timeout(std::time::Duration::from_secs(15), open.wait_for(|up| *up))
        .await
        .context("waiting 15 s for the tunnel")??;
    Ok(())
}

fn sequences(data: &std::path::Path) -> Result<Vec<(String, Sequence)>> {
    let cad60 = DatasetSpec::parse("cad60", data)?
        .read()
        .context("reading CAD-60")?;
    let r = cad60
        .recordings
        .iter()
        .find(|r| r.label == "drinking water")
        .context("CAD-60 has no drinking water")?;
    let mut out = vec![(
        format!("CAD-60 {} ({})", r.id, r.label),
        recording_sequence(&cad60, r, None),
    )];
    let sbu = DatasetSpec::parse("sbu", data)?
        .read()
        .context("reading SBU")?;
    let longest_hug = sbu
        .recordings
        .iter()
        .filter(|r| r.label == "hugging")
        .max_by_key(|r| r.frames());
    if let Some(r) = longest_hug.or(sbu.recordings.first()) {
        out.push((
            format!("SBU {} ({}, two people)", r.id, r.label),
            recording_sequence(&sbu, r, None),
        ));
    }
    let net = default_posture_net()?;
    let fall = (0..20u64)
        .filter_map(|seed| fall_sequence(data, seed).ok())
        .find(|seq| detector_sees_fall(&net, seq, carebridge_har::SkeletonModel::KinectV1_20))
        .context("no synthesised fall is recognised")?;
    out.push((
        "a fall synthesised from real MSRDailyActivity3D frames".to_string(),
        fall,
    ));
    Ok(out)
}

fn default_posture_net() -> Result<carebridge_har::posture::PostureClassifier> {
    let file = crate::models::default_model("posture")?;
    match file.payload {
        carebridge_har::modelfile::Payload::Posture(net) => Ok(net),
        _ => anyhow::bail!("the default posture model is not a posture net"),
    }
}

async fn report_store(store: &dyn Store, person: i64) -> Result<()> {
    let alerts = store
        .alerts(&AlertFilter {
            person_ids: Some(vec![person]),
            limit: 10,
            ..Default::default()
        })
        .await?;
    println!("\n== in the store");
    for a in &alerts {
        println!(
            "   alert {} {:?} {:?} (model {})",
            a.id, a.level, a.state, a.model
        );
    }
    let q = carebridge_store::RangeQuery {
        person_id: person,
        from: 0,
        to: i64::MAX,
        after_id: 0,
        limit: 1000,
    };
    let (a, p, i) = (
        store.activity_episodes(&q).await?.len(),
        store.posture_episodes(&q).await?.len(),
        store.interaction_episodes(&q).await?.len(),
    );
    println!("   {a} activity episodes, {p} posture episodes, {i} interaction episodes");
    Ok(())
}
