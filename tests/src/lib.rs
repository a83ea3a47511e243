//! The whole stack in one process for end-to-end tests, started through `carebridge::serve`,
//! the composition users run (every role, the ops router, readiness, the model inspector), on
//! one listener and one store (a SQLite file, or a Postgres server), seeded with a person, her
//! caregiver and her robot; and a robot that replays a fall synthesised from real recordings.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test support: fail loudly

use carebridge_har::{Skeleton, SkeletonModel};
use carebridge_proto::rest::{NewCaregiverRequest, NewRobotRequest, Role};
use carebridge_proto::stream::Body;
use carebridge_proto::SkeletonModelName;
use carebridge_robot::{Backoff, Sequence, StreamOptions};
use carebridge_store::Store;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;
use tokio_util::sync::CancellationToken;

/// The seeded caregiver's password.
pub const PASSWORD: &str = "a long caregiver password";

/// The repository root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The real recordings.
pub fn data() -> PathBuf {
    repo().join("../shared/data")
}

/// An SSH gateway on `127.0.0.1:port` (0: any free port; a port just freed is retried until it
/// binds, for restarts), its host key in `dir/host_key`; its address and its own stop token.
pub async fn gateway(
    store: Arc<dyn Store>,
    dir: &Path,
    port: u16,
) -> (std::net::SocketAddr, CancellationToken) {
    gateway_named(store, dir, port, "gateway-1").await
}

/// [`gateway`], as the instance `instance` (several gateways on one store record their
/// tunnels each under its own name).
pub async fn gateway_named(
    store: Arc<dyn Store>,
    dir: &Path,
    port: u16,
    instance: &str,
) -> (std::net::SocketAddr, CancellationToken) {
    let key = carebridge_gateway::load_or_create_host_key(&dir.join("host_key")).unwrap();
    let shutdown = CancellationToken::new();
    let gw = carebridge_gateway::Gateway::new(
        store,
        carebridge_gateway::GatewayConfig {
            instance: instance.into(),
            ..carebridge_gateway::GatewayConfig::default()
        },
        key,
        &carebridge_service_kit::Metrics::default(),
        shutdown.clone(),
    );
    let listener = loop {
        match tokio::net::TcpListener::bind(("127.0.0.1", port)).await {
            Ok(l) => break l,
            Err(_) => tokio::time::sleep(Duration::from_millis(50)).await,
        }
    };
    let addr = listener.local_addr().unwrap();
    tokio::spawn(gw.serve(listener));
    (addr, shutdown)
}

/// A new Ed25519 key for a robot, saved at `path` and registered for it (the gateway's login).
pub async fn robot_key(store: &dyn Store, robot_id: i64, path: &Path) -> russh::keys::PrivateKey {
    let key = carebridge_gateway::load_or_create_host_key(path).unwrap();
    let public = key.public_key().to_openssh().unwrap();
    let (line, fingerprint) = carebridge_portal::admin::actions::parse_public_key(&public).unwrap();
    store
        .add_robot_key(robot_id, &line, &fingerprint, 0)
        .await
        .unwrap();
    key
}

/// Starts one of the Chromium scripts in `tests/browser` (`node SCRIPT ARGS...`) with piped
/// standard input and output; it is killed if dropped.
///
/// Node, the scripts' npm packages and Chromium are installed first when missing
/// (`carebridge_testkit`).
///
/// # Panics
/// When they are missing and cannot be installed.
pub fn browser_script(script: &str, args: &[&std::ffi::OsStr]) -> tokio::process::Child {
    carebridge_testkit::provide(carebridge_testkit::Tool::BrowserPackages);
    carebridge_testkit::provide(carebridge_testkit::Tool::Chromium);
    let dir = repo().join("tests/browser");
    tokio::process::Command::new("node")
        .arg(dir.join(script))
        .args(args)
        .current_dir(&dir)
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .kill_on_drop(true)
        .spawn()
        .expect("node (apt: nodejs)")
}

/// A running stack.
pub struct Stack {
    pub store: Arc<dyn Store>,
    pub base: String,
    pub person: i64,
    pub robot_token: String,
    pub robot_id: i64,
    pub shutdown: CancellationToken,
    _dir: Option<tempfile::TempDir>,
}

impl std::fmt::Debug for Stack {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Stack").field("base", &self.base).finish()
    }
}

impl Stack {
    /// Starts every role through `carebridge::serve`; seeds person "Ada", caregiver "carol" (and
    /// admin "root", both with [`PASSWORD`]) and robot "ada-bot".
    pub async fn start(postgres: bool) -> Stack {
        let (store, dir, _) = carebridge_store::testing::migrated_store(postgres).await;
        let s = store.as_ref();
        let person = carebridge_portal::admin::actions::create_person(s, "Ada")
            .await
            .unwrap();
        for (username, role) in [("carol", Role::Caregiver), ("root", Role::Admin)] {
            let c = carebridge_portal::admin::actions::create_caregiver(
                s,
                &NewCaregiverRequest {
                    username: username.into(),
                    display_name: format!("{username} (test)"),
                    password: PASSWORD.into(),
                    role,
                },
            )
            .await
            .unwrap();
            s.assign(c.id, person.id).await.unwrap();
        }
        let robot = carebridge_portal::admin::actions::create_robot(
            s,
            &NewRobotRequest {
                name: "ada-bot".into(),
                person_id: Some(person.id),
                allowed_ports: vec![9090],
            },
        )
        .await
        .unwrap();

        // The composition users run: every role on one listener, as `carebridge serve` does
        // (it installs the built-in models, which are the committed ones).
        let dir = match dir {
            Some(d) => d,
            None => tempfile::tempdir().unwrap(),
        };
        let mut settings = carebridge::Settings::default();
        // The fall is replayed faster than real time.
        settings.recognizer.limits.max_frames_per_second = 400;
        settings.gateway.listen = "127.0.0.1:0".parse().unwrap();
        settings.gateway.host_key_path = dir.path().join("stack_host_key");
        // Tests start gateways of their own on the same store; this one has its own name.
        settings.gateway.ssh.instance = "stack-gateway".into();
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let base = format!("http://{}", listener.local_addr().unwrap());
        let shutdown = CancellationToken::new();
        let served = {
            let (store, shutdown) = (store.clone(), shutdown.clone());
            tokio::spawn(async move {
                carebridge::serve(&settings, None, store, listener, shutdown)
                    .await
                    .unwrap();
            })
        };
        // Ready once the models are in and the roles answer.
        let client = reqwest::Client::new();
        let mut ready = false;
        for _ in 0..600 {
            if let Ok(r) = client.get(format!("{base}/readyz")).send().await {
                ready = r.status().is_success();
                if ready {
                    break;
                }
            }
            assert!(!served.is_finished(), "carebridge::serve ended at start");
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        assert!(ready, "the stack was not ready within 12 s");
        Stack {
            store,
            base,
            person: person.id,
            robot_id: robot.robot.id,
            robot_token: robot.token,
            shutdown,
            _dir: Some(dir),
        }
    }

    /// The robot streams a fall synthesised from real MSRDailyActivity3D frames, `speed`
    /// times faster than real time, and returns when the replay has ended.
    /// Replays the fall at `speed`; the person answers the robot's check with `answer`.
    pub async fn replay_fall(
        &self,
        speed: f64,
        answer: Option<carebridge_proto::stream::FallAnswer>,
    ) {
        let seq = fall_sequence();
        let opts = StreamOptions {
            url: format!("{}/v1/stream", self.base.replace("http://", "ws://")),
            token: self.robot_token.clone(),
            speed,
            posture_every_frame: false,
            max_retries: 3,
            backoff: Backoff::new(Duration::from_millis(100), Duration::from_secs(1), 7),
            linger_s: 1.0,
            fall_answer: answer,
        };
        let (tx, mut rx) = tokio::sync::mpsc::channel(1024);
        let drain = tokio::spawn(async move { while rx.recv().await.is_some() {} });
        carebridge_robot::stream(&seq, &opts, tx, self.shutdown.clone())
            .await
            .unwrap();
        drain.await.unwrap();
    }
}

/// The fall the robot replays: the library's own detector sees it (warning, then emergency).
pub fn fall_sequence() -> Sequence {
    let msr = carebridge_datasets::readers::msr::read(&data().join("MSRDailyActivity3D")).unwrap();
    let bytes = std::fs::read(repo().join("models/posture.json.xz")).unwrap();
    let file = carebridge_har::modelfile::ModelFile::from_bytes(&bytes).unwrap();
    let carebridge_har::modelfile::Payload::Posture(net) = file.payload else {
        panic!("the posture model file holds no posture net")
    };
    let frames = carebridge_datasets::falls::detected_fall(&msr, &net)
        .expect("a synthesised fall the detector sees");
    assert_eq!(msr.skeleton_model, SkeletonModel::KinectV1_20);
    Sequence {
        imu: vec![],
        skeleton: SkeletonModelName::KinectV1_20,
        fps: 30.0,
        frames: frames.iter().map(|(t, s)| (*t, vec![body(s)])).collect(),
        room: None,
        resident: None,
        floor_y: None,
    }
}

fn body(s: &Skeleton) -> Body {
    Body {
        id: 1,
        joints: s.joints().iter().map(|p| [p[0], p[1], p[2], 1.0]).collect(),
    }
}
