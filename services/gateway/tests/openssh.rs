//! The gateway with the real OpenSSH client (the system's `ssh` and `ssh-keygen`): a reverse
//! tunnel carries bytes to the robot's local service and back; a wrong key, an unknown robot,
//! a disallowed port and a shell are refused; the tunnel is removed when the robot goes (or
//! stops answering keepalives); the host key persists across restarts.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use carebridge_gateway::{load_or_create_host_key, Gateway, GatewayConfig};
use carebridge_store::{NewRobot, Store};
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::process::{Child, Command};
use tokio_util::sync::CancellationToken;

struct Fixture {
    store: Arc<dyn Store>,
    dir: tempfile::TempDir,
    port: u16,
    robot: i64,
    key: PathBuf,
    other_key: PathBuf,
    shutdown: CancellationToken,
}

fn keygen(dir: &Path, name: &str) -> PathBuf {
    carebridge_testkit::provide(carebridge_testkit::Tool::OpensshClient);
    let path = dir.join(name);
    let ok = std::process::Command::new("ssh-keygen")
        .args(["-q", "-t", "ed25519", "-N", "", "-C", name, "-f"])
        .arg(&path)
        .status()
        .expect("ssh-keygen (apt: openssh-client)")
        .success();
    assert!(ok);
    path
}

async fn start_gateway(
    store: Arc<dyn Store>,
    dir: &Path,
    config: GatewayConfig,
) -> (u16, CancellationToken) {
    let host_key = load_or_create_host_key(&dir.join("host_key")).unwrap();
    let shutdown = CancellationToken::new();
    let gw = Gateway::new(
        store,
        config,
        host_key,
        &carebridge_service_kit::Metrics::default(),
        shutdown.clone(),
    );
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let port = listener.local_addr().unwrap().port();
    tokio::spawn(async move { gw.serve(listener).await.unwrap() });
    (port, shutdown)
}

async fn fixture(config: GatewayConfig) -> Fixture {
    let dir = tempfile::tempdir().unwrap();
    let store = carebridge_store::open(
        &format!("sqlite://{}", dir.path().join("g.db").display()),
        4,
    )
    .unwrap();
    store.migrate().await.unwrap();
    let robot = store
        .create_robot(
            &NewRobot {
                name: "rosebot".into(),
                person_id: None,
                token_hash: "-".into(),
                allowed_ports: vec![9090],
            },
            0,
        )
        .await
        .unwrap()
        .robot
        .id;
    let key = keygen(dir.path(), "robot_key");
    let other_key = keygen(dir.path(), "other_key");
    let public = std::fs::read_to_string(key.with_extension("pub")).unwrap();
    let parsed = russh::keys::PublicKey::from_openssh(public.trim()).unwrap();
    let fingerprint = parsed.fingerprint(russh::keys::HashAlg::Sha256).to_string();
    store
        .add_robot_key(robot, public.trim(), &fingerprint, 0)
        .await
        .unwrap();
    let (port, shutdown) = start_gateway(store.clone(), dir.path(), config).await;
    Fixture {
        store,
        dir,
        port,
        robot,
        key,
        other_key,
        shutdown,
    }
}

impl Fixture {
    /// `ssh [args] [defaults] user@127.0.0.1 [command]`. The caller's `-o` options come first,
    /// so they win (OpenSSH keeps the first value of each). The host key is remembered under one
    /// alias, so that a restarted gateway on another port is the same host to the robot.
    fn ssh(&self, user: &str, key: &Path, args: &[&str], command: &[&str]) -> Command {
        let mut cmd = Command::new("ssh");
        cmd.args(args)
            .args(["-p", &self.port.to_string(), "-i"])
            .arg(key)
            .args([
                "-o",
                "IdentitiesOnly=yes",
                "-o",
                "BatchMode=yes",
                "-o",
                "StrictHostKeyChecking=accept-new",
                "-o",
                "HostKeyAlias=carebridge-gateway",
                "-o",
                "ExitOnForwardFailure=yes",
                "-o",
                "ServerAliveInterval=1",
                "-o",
                "ConnectTimeout=10",
                "-F",
                "/dev/null",
            ])
            .arg("-o")
            .arg(format!(
                "UserKnownHostsFile={}",
                self.dir.path().join("known_hosts").display()
            ))
            .arg(format!("{user}@127.0.0.1"))
            .args(command)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .kill_on_drop(true);
        cmd
    }

    async fn tunnels(&self) -> Vec<carebridge_store::Tunnel> {
        self.store.tunnels(self.robot).await.unwrap()
    }

    async fn wait_tunnels(&self, n: usize, within: Duration) -> Vec<carebridge_store::Tunnel> {
        let deadline = Instant::now() + within;
        loop {
            let t = self.tunnels().await;
            if t.len() == n {
                return t;
            }
            assert!(
                Instant::now() < deadline,
                "expected {n} tunnels, have {t:?}"
            );
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }

    async fn audit(&self) -> Vec<(String, String)> {
        self.store
            .audit_log(1000)
            .await
            .unwrap()
            .into_iter()
            .map(|e| (e.action, e.detail))
            .collect()
    }
}

/// The robot's local service: echoes every byte, upper-cased.
async fn local_service() -> u16 {
    let l = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let port = l.local_addr().unwrap().port();
    tokio::spawn(async move {
        while let Ok((mut s, _)) = l.accept().await {
            tokio::spawn(async move {
                let mut buf = [0u8; 4096];
                while let Ok(n) = s.read(&mut buf).await {
                    if n == 0 {
                        break;
                    }
                    let up: Vec<u8> = buf[..n].iter().map(|b| b.to_ascii_uppercase()).collect();
                    if s.write_all(&up).await.is_err() {
                        break;
                    }
                }
            });
        }
    });
    port
}

async fn finished(child: Child) -> (bool, String) {
    let out = tokio::time::timeout(Duration::from_secs(20), child.wait_with_output())
        .await
        .expect("ssh ended")
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_reverse_tunnel_carries_bytes_to_the_robot_and_is_removed_when_it_goes() {
    let f = fixture(GatewayConfig::default()).await;
    let service = local_service().await;
    let forward = format!("9090:127.0.0.1:{service}");
    let ssh = f
        .ssh("rosebot", &f.key, &["-N", "-R", &forward], &[])
        .spawn()
        .unwrap();
    let tunnels = f.wait_tunnels(1, Duration::from_secs(15)).await;
    assert_eq!(tunnels[0].port, 9090, "the port is the service's name");
    assert_ne!(
        tunnels[0].endpoint, "127.0.0.1:9090",
        "the gateway chose its own address"
    );
    // Two connections through the tunnel at once, both ways.
    let mut a = tokio::net::TcpStream::connect(&tunnels[0].endpoint)
        .await
        .unwrap();
    let mut b = tokio::net::TcpStream::connect(&tunnels[0].endpoint)
        .await
        .unwrap();
    a.write_all(b"hello robot").await.unwrap();
    b.write_all(b"second").await.unwrap();
    let mut buf = [0u8; 11];
    a.read_exact(&mut buf).await.unwrap();
    assert_eq!(&buf, b"HELLO ROBOT");
    let mut buf = [0u8; 6];
    b.read_exact(&mut buf).await.unwrap();
    assert_eq!(&buf, b"SECOND");
    let audit = f.audit().await;
    assert!(audit.iter().any(|(a, _)| a == "ssh_login"), "{audit:?}");
    assert!(audit
        .iter()
        .any(|(a, d)| a == "tunnel_opened" && d == &tunnels[0].endpoint));

    drop(ssh); // kills the client
    f.wait_tunnels(0, Duration::from_secs(10)).await;
    assert!(
        tokio::net::TcpStream::connect(&tunnels[0].endpoint)
            .await
            .is_err(),
        "the listener is gone"
    );
    f.shutdown.cancel();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn wrong_keys_unknown_robots_disallowed_ports_and_shells_are_refused() {
    let f = fixture(GatewayConfig::default()).await;
    let (ok, err) = finished(
        f.ssh(
            "rosebot",
            &f.other_key,
            &["-N", "-R", "9090:127.0.0.1:1"],
            &[],
        )
        .spawn()
        .unwrap(),
    )
    .await;
    assert!(
        !ok && err.contains("Permission denied"),
        "a key that is not the robot's: {err}"
    );
    let (ok, err) = finished(
        f.ssh("nobody", &f.key, &["-N", "-R", "9090:127.0.0.1:1"], &[])
            .spawn()
            .unwrap(),
    )
    .await;
    assert!(
        !ok && err.contains("Permission denied"),
        "an unknown robot: {err}"
    );
    let (ok, err) = finished(
        f.ssh("rosebot", &f.key, &["-N", "-R", "2222:127.0.0.1:22"], &[])
            .spawn()
            .unwrap(),
    )
    .await;
    assert!(
        !ok && err.to_lowercase().contains("forwarding"),
        "a disallowed port: {err}"
    );
    let (ok, err) = finished(f.ssh("rosebot", &f.key, &["-T"], &[]).spawn().unwrap()).await;
    assert!(!ok && err.contains("a shell is refused"), "a shell: {err}");
    let (ok, err) = finished(
        f.ssh("rosebot", &f.key, &["-T"], &["cat", "/etc/passwd"])
            .spawn()
            .unwrap(),
    )
    .await;
    assert!(!ok && err.contains("exec is refused"), "exec: {err}");
    assert!(f.tunnels().await.is_empty());
    let audit = f.audit().await;
    for action in ["ssh_login_refused", "tunnel_refused", "ssh_request_refused"] {
        assert!(
            audit.iter().any(|(a, _)| a == action),
            "{action} not audited: {audit:?}"
        );
    }
    // Passwords are never offered.
    let (ok, err) = finished(
        f.ssh(
            "rosebot",
            &f.key,
            &[
                "-o",
                "PubkeyAuthentication=no",
                "-o",
                "PreferredAuthentications=password,keyboard-interactive",
                "-N",
            ],
            &[],
        )
        .spawn()
        .unwrap(),
    )
    .await;
    assert!(
        !ok && err.contains("Permission denied (publickey)"),
        "{err}"
    );
    f.shutdown.cancel();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_robot_that_stops_answering_is_dropped_by_keepalives() {
    // Keepalives every 0.5 s, two unanswered and the connection goes: within ~1.5 s.
    let f = fixture(GatewayConfig {
        keepalive_interval_s: 0.5,
        keepalive_max: 2,
        ..Default::default()
    })
    .await;
    let service = local_service().await;
    let forward = format!("9090:127.0.0.1:{service}");
    let mut cmd = f.ssh(
        "rosebot",
        &f.key,
        &["-N", "-R", &forward, "-o", "ServerAliveInterval=0"],
        &[],
    );
    let ssh = cmd.spawn().unwrap();
    f.wait_tunnels(1, Duration::from_secs(15)).await;
    // The robot freezes (its process stops; the TCP connection stays open).
    let pid = ssh.id().unwrap().to_string();
    assert!(std::process::Command::new("kill")
        .args(["-STOP", &pid])
        .status()
        .unwrap()
        .success());
    let t0 = Instant::now();
    f.wait_tunnels(0, Duration::from_secs(10)).await;
    let took = t0.elapsed();
    let _ = std::process::Command::new("kill")
        .args(["-KILL", &pid])
        .status();
    assert!(took < Duration::from_secs(5), "took {took:?}");
    f.shutdown.cancel();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_host_key_survives_a_restart() {
    let f = fixture(GatewayConfig::default()).await;
    let service = local_service().await;
    let forward = format!("9090:127.0.0.1:{service}");
    let first = f
        .ssh("rosebot", &f.key, &["-N", "-R", &forward], &[])
        .spawn()
        .unwrap();
    f.wait_tunnels(1, Duration::from_secs(15)).await;
    drop(first);
    f.wait_tunnels(0, Duration::from_secs(10)).await;
    f.shutdown.cancel();
    // A new gateway on the same host key file: the robot's known_hosts still matches.
    let (port, shutdown) =
        start_gateway(f.store.clone(), f.dir.path(), GatewayConfig::default()).await;
    let f = Fixture {
        port,
        shutdown,
        ..f
    };
    let again = f
        .ssh(
            "rosebot",
            &f.key,
            &["-N", "-R", &forward, "-o", "StrictHostKeyChecking=yes"],
            &[],
        )
        .spawn()
        .unwrap();
    f.wait_tunnels(1, Duration::from_secs(15)).await;
    drop(again);
    // And a different key file would not match (the check is real).
    std::fs::remove_file(f.dir.path().join("host_key")).unwrap();
    f.shutdown.cancel();
    let (port, shutdown) =
        start_gateway(f.store.clone(), f.dir.path(), GatewayConfig::default()).await;
    let f = Fixture {
        port,
        shutdown,
        ..f
    };
    let (ok, err) = finished(
        f.ssh(
            "rosebot",
            &f.key,
            &["-N", "-o", "StrictHostKeyChecking=yes"],
            &[],
        )
        .spawn()
        .unwrap(),
    )
    .await;
    assert!(
        !ok && err.contains("HOST IDENTIFICATION HAS CHANGED"),
        "{err}"
    );
    f.shutdown.cancel();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn failed_logins_from_one_source_are_throttled() {
    let f = fixture(GatewayConfig {
        login_max_failures: 2,
        auth_rejection_ms: 0,
        ..Default::default()
    })
    .await;
    for _ in 0..2 {
        let (ok, _) = finished(
            f.ssh("rosebot", &f.other_key, &["-N"], &[])
                .spawn()
                .unwrap(),
        )
        .await;
        assert!(!ok);
    }
    // Locked out: now even the robot's own key is refused from this address.
    let (ok, err) = finished(
        f.ssh("rosebot", &f.key, &["-N", "-R", "9090:127.0.0.1:1"], &[])
            .spawn()
            .unwrap(),
    )
    .await;
    assert!(!ok && err.contains("Permission denied"), "{err}");
    assert!(f
        .audit()
        .await
        .iter()
        .any(|(a, _)| a == "ssh_login_throttled"));
    assert!(f.tunnels().await.is_empty());
    f.shutdown.cancel();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn auth_attempts_per_connection_are_limited_and_refusals_take_their_time() {
    let f = fixture(GatewayConfig {
        max_auth_attempts: 1,
        ..Default::default()
    })
    .await;
    // The wrong key is offered first: with one attempt, the right one is never reached.
    let both = ["-N", "-i", f.other_key.to_str().unwrap()];
    let (ok, err) = finished(f.ssh("rosebot", &f.key, &both, &[]).spawn().unwrap()).await;
    assert!(
        !ok && err.contains("Too many authentication attempts"),
        "{err}"
    );
    assert!(f.tunnels().await.is_empty());
    f.shutdown.cancel();
    // With the default budget and slow refusals: a wrong key alone is refused, slowly ...
    let config = GatewayConfig {
        auth_rejection_ms: 700,
        ..Default::default()
    };
    let (port, shutdown) = start_gateway(f.store.clone(), f.dir.path(), config).await;
    let f = Fixture {
        port,
        shutdown,
        ..f
    };
    let t0 = Instant::now();
    let (ok, err) = finished(
        f.ssh("rosebot", &f.other_key, &["-N"], &[])
            .spawn()
            .unwrap(),
    )
    .await;
    assert!(!ok && err.contains("Permission denied"), "{err}");
    assert!(
        t0.elapsed() >= Duration::from_millis(700),
        "a refusal takes auth_rejection_ms: {:?}",
        t0.elapsed()
    );
    // ... and the same client as before gets in with its second key.
    let service = local_service().await;
    let forward = format!("9090:127.0.0.1:{service}");
    let args = ["-N", "-i", f.other_key.to_str().unwrap(), "-R", &forward];
    let _ssh = f.ssh("rosebot", &f.key, &args, &[]).spawn().unwrap();
    f.wait_tunnels(1, Duration::from_secs(15)).await;
    f.shutdown.cancel();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn forwards_per_connection_and_connections_per_forward_are_limited() {
    let f = fixture(GatewayConfig {
        max_forwards_per_connection: 1,
        max_connections_per_forward: 1,
        forward_host: Some("localhost".into()),
        ..Default::default()
    })
    .await;
    f.store
        .set_allowed_ports(f.robot, &[8080, 9090])
        .await
        .unwrap();
    let service = local_service().await;
    let one = format!("9090:127.0.0.1:{service}");
    let two = format!("8080:127.0.0.1:{service}");
    // Two forwards on one connection: the second is refused, and ssh gives up.
    let (ok, err) = finished(
        f.ssh("rosebot", &f.key, &["-N", "-R", &one, "-R", &two], &[])
            .spawn()
            .unwrap(),
    )
    .await;
    assert!(
        !ok && err.contains("remote port forwarding failed"),
        "{err}"
    );
    assert!(f
        .audit()
        .await
        .iter()
        .any(|(a, d)| a == "tunnel_refused" && d.contains("too many forwards")));
    f.wait_tunnels(0, Duration::from_secs(10)).await;
    // One forward: the endpoint is recorded under the advertised host name.
    let _ssh = f
        .ssh("rosebot", &f.key, &["-N", "-R", &one], &[])
        .spawn()
        .unwrap();
    let endpoint = f.wait_tunnels(1, Duration::from_secs(15)).await[0]
        .endpoint
        .clone();
    assert!(endpoint.starts_with("localhost:"), "{endpoint}");
    let mut first = tokio::net::TcpStream::connect(&endpoint).await.unwrap();
    first.write_all(b"hi").await.unwrap();
    let mut buf = [0u8; 2];
    first.read_exact(&mut buf).await.unwrap();
    assert_eq!(&buf, b"HI");
    // A second connection at once is closed; the first carries on.
    let mut second = tokio::net::TcpStream::connect(&endpoint).await.unwrap();
    let _ = second.write_all(b"no").await;
    let mut got = Vec::new();
    let read = tokio::time::timeout(Duration::from_secs(5), second.read_to_end(&mut got)).await;
    assert!(
        matches!(read, Ok(Ok(0)) | Ok(Err(_))),
        "the second connection was served: {read:?} {got:?}"
    );
    first.write_all(b"ok").await.unwrap();
    first.read_exact(&mut buf).await.unwrap();
    assert_eq!(&buf, b"OK");
    f.shutdown.cancel();
}
