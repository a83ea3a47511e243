//! `carebridge bench tunnel`: bytes through a reverse tunnel, our gateway against OpenSSH's
//! `sshd`, in the same run. Both are driven by the same `ssh -N -R` client to the same local
//! sink on loopback; the sink answers once it has read every byte, so the time covers the whole
//! trip through the gateway and the robot's ssh. Needs `ssh`, `ssh-keygen` and `/usr/sbin/sshd`
//! (Debian's openssh-client and openssh-server).

use clap::Args;

use anyhow::{bail, Context, Result};
use carebridge_store::{NewRobot, Store};
use std::path::Path;
use std::process::Stdio;
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::process::{Child, Command};
use tokio_util::sync::CancellationToken;

#[derive(Debug, Args)]
pub struct BenchTunnelArgs {
    /// Megabytes per run.
    #[arg(long, default_value_t = 200)]
    pub megabytes: u64,
    /// Runs through each (interleaved); the medians are compared.
    #[arg(long, default_value_t = 5)]
    pub runs: usize,
}

const CHUNK: usize = 64 * 1024;

fn keygen(path: &Path) -> Result<()> {
    let ok = std::process::Command::new("ssh-keygen")
        .args(["-q", "-t", "ed25519", "-N", "", "-f"])
        .arg(path)
        .status()
        .context("running ssh-keygen (apt: openssh-client)")?
        .success();
    if !ok {
        bail!("ssh-keygen failed");
    }
    Ok(())
}

/// The robot's local service: reads `total` bytes per connection, then answers "done".
async fn sink(total: u64) -> Result<u16> {
    let l = tokio::net::TcpListener::bind("127.0.0.1:0").await?;
    let port = l.local_addr()?.port();
    tokio::spawn(async move {
        while let Ok((mut s, _)) = l.accept().await {
            tokio::spawn(async move {
                let mut buf = vec![0u8; CHUNK];
                let mut got = 0u64;
                while got < total {
                    match s.read(&mut buf).await {
                        Ok(0) | Err(_) => return,
                        Ok(n) => got += n as u64,
                    }
                }
                let _ = s.write_all(b"done").await;
            });
        }
    });
    Ok(port)
}

/// Sends `total` bytes to `endpoint` and waits for the sink's answer; MB/s.
async fn push(endpoint: &str, total: u64) -> Result<f64> {
    let mut s = tokio::net::TcpStream::connect(endpoint)
        .await
        .with_context(|| format!("connecting to the tunnel at {endpoint}"))?;
    s.set_nodelay(true)?;
    let chunk = vec![0x5au8; CHUNK];
    let t0 = Instant::now();
    let mut sent = 0u64;
    while sent < total {
        let n = (total - sent).min(CHUNK as u64) as usize;
        s.write_all(&chunk[..n]).await?;
        sent += n as u64;
    }
    let mut done = [0u8; 4];
    s.read_exact(&mut done)
        .await
        .context("the sink never answered")?;
    Ok(total as f64 / 1e6 / t0.elapsed().as_secs_f64())
}

fn ssh_client(
    port: u16,
    key: &Path,
    user: &str,
    forward: &str,
    known_hosts: &Path,
) -> Result<Child> {
    Command::new("ssh")
        .args(["-N", "-R", forward, "-p", &port.to_string(), "-i"])
        .arg(key)
        .args([
            "-o",
            "IdentitiesOnly=yes",
            "-o",
            "BatchMode=yes",
            "-o",
            "StrictHostKeyChecking=no",
        ])
        .args([
            "-o",
            "ExitOnForwardFailure=yes",
            "-F",
            "/dev/null",
            "-c",
            "chacha20-poly1305@openssh.com",
        ])
        .arg("-o")
        .arg(format!("UserKnownHostsFile={}", known_hosts.display()))
        .arg(format!("{user}@127.0.0.1"))
        .stdin(Stdio::null())
        .stderr(Stdio::null())
        .kill_on_drop(true)
        .spawn()
        .context("running ssh (apt: openssh-client)")
}

async fn free_port() -> Result<u16> {
    let l = tokio::net::TcpListener::bind("127.0.0.1:0").await?;
    Ok(l.local_addr()?.port())
}

async fn wait_connectable(endpoint: &str) -> Result<()> {
    let deadline = Instant::now() + Duration::from_secs(15);
    while Instant::now() < deadline {
        if tokio::net::TcpStream::connect(endpoint).await.is_ok() {
            return Ok(());
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    bail!("the tunnel at {endpoint} never opened")
}

/// Our gateway in-process; returns the tunnel endpoint once `ssh -R` is up.
async fn through_gateway(
    dir: &Path,
    key: &Path,
    service: u16,
    shutdown: &CancellationToken,
) -> Result<(String, Child)> {
    let store: Arc<dyn Store> =
        carebridge_store::open(&format!("sqlite://{}", dir.join("bench.db").display()), 4)?;
    store.migrate().await?;
    let robot = store
        .create_robot(
            &NewRobot {
                name: "bench-robot".into(),
                person_id: None,
                token_hash: "-".into(),
                allowed_ports: vec![9090],
            },
            0,
        )
        .await?;
    let public = std::fs::read_to_string(key.with_extension("pub"))?;
    let (line, fingerprint) = carebridge_portal::admin::actions::parse_public_key(&public)
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    store
        .add_robot_key(robot.robot.id, &line, &fingerprint, 0)
        .await?;
    let host_key = carebridge_gateway::load_or_create_host_key(&dir.join("gateway_host_key"))?;
    let gw = carebridge_gateway::Gateway::new(
        store.clone(),
        Default::default(),
        host_key,
        &carebridge_service_kit::Metrics::default(),
        shutdown.clone(),
    );
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await?;
    let port = listener.local_addr()?.port();
    tokio::spawn(gw.serve(listener));
    let client = ssh_client(
        port,
        key,
        "bench-robot",
        &format!("9090:127.0.0.1:{service}"),
        &dir.join("known_hosts"),
    )?;
    let deadline = Instant::now() + Duration::from_secs(15);
    loop {
        if let Some(t) = store.tunnels(robot.robot.id).await?.first() {
            return Ok((t.endpoint.clone(), client));
        }
        if Instant::now() > deadline {
            bail!("no tunnel through the gateway within 15 s");
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

/// OpenSSH's sshd on loopback with a throwaway configuration; returns the endpoint.
async fn through_sshd(dir: &Path, key: &Path, service: u16) -> Result<(String, Child, Child)> {
    let host_key = dir.join("sshd_host_key");
    keygen(&host_key)?;
    std::fs::copy(key.with_extension("pub"), dir.join("authorized_keys"))?;
    std::fs::create_dir_all("/run/sshd").ok();
    let port = free_port().await?;
    let config = dir.join("sshd_config");
    std::fs::write(
        &config,
        format!(
            "Port {port}\nListenAddress 127.0.0.1\nHostKey {}\nAuthorizedKeysFile {}\nPidFile {}\n\
             PermitRootLogin prohibit-password\nStrictModes no\nUsePAM no\nPasswordAuthentication no\n\
             KbdInteractiveAuthentication no\nAllowTcpForwarding remote\nGatewayPorts no\n",
            host_key.display(),
            dir.join("authorized_keys").display(),
            dir.join("sshd.pid").display()
        ),
    )?;
    let sshd = Command::new("/usr/sbin/sshd")
        .args(["-D", "-e", "-f"])
        .arg(&config)
        .stderr(Stdio::null())
        .kill_on_drop(true)
        .spawn()
        .context("running /usr/sbin/sshd (apt: openssh-server)")?;
    wait_connectable(&format!("127.0.0.1:{port}")).await?;
    let remote = free_port().await?;
    let user = std::env::var("USER").unwrap_or_else(|_| "root".into());
    let client = ssh_client(
        port,
        key,
        &user,
        &format!("{remote}:127.0.0.1:{service}"),
        &dir.join("known_hosts"),
    )?;
    let endpoint = format!("127.0.0.1:{remote}");
    wait_connectable(&endpoint).await?;
    Ok((endpoint, client, sshd))
}

pub async fn run(args: &BenchTunnelArgs) -> Result<()> {
    let dir = tempfile::tempdir()?;
    let key = dir.path().join("robot_key");
    keygen(&key)?;
    let total = args.megabytes * 1_000_000;
    let service = sink(total).await?;
    let shutdown = CancellationToken::new();
    let (gw_endpoint, _gw_client) = through_gateway(dir.path(), &key, service, &shutdown).await?;
    let (sshd_endpoint, _sshd_client, _sshd) = through_sshd(dir.path(), &key, service).await?;
    let mut ours = Vec::new();
    let mut theirs = Vec::new();
    // Interleaved, so that the machine's noise falls on both alike.
    for run in 1..=args.runs {
        let a = push(&gw_endpoint, total).await?;
        let b = push(&sshd_endpoint, total).await?;
        println!("run {run}: gateway {a:.0} MB/s, sshd {b:.0} MB/s");
        ours.push(a);
        theirs.push(b);
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (a, b) = (median(&mut ours), median(&mut theirs));
    println!(
        "bench tunnel: {} MB x {} runs, chacha20-poly1305: gateway {a:.0} MB/s, sshd {b:.0} MB/s (medians), ratio {:.2}",
        args.megabytes,
        args.runs,
        a / b
    );
    shutdown.cancel();
    Ok(())
}
