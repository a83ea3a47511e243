//! `carebridge robot tunnel`: the robot's side of the reverse tunnel without OpenSSH (russh
//! client). Logs in to the gateway with the robot's key, asks for the forward, carries each
//! forwarded connection to the local service, and reconnects with [`Backoff`] when the
//! connection breaks. The gateway's host key is trusted on first use and pinned in a
//! known-hosts file, as OpenSSH's `StrictHostKeyChecking=accept-new` does.

use crate::Backoff;
use russh::client::{self, AuthResult, ChannelOpenHandle, Msg, Session};
use russh::keys::{PrivateKey, PrivateKeyWithHashAlg, PublicKeyOrCertificate};
use russh::Channel;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;
use tokio_util::sync::CancellationToken;

/// Why a tunnel could not be opened (the first failure of a connection attempt).
#[derive(Debug, thiserror::Error)]
pub enum TunnelError {
    #[error("cannot reach the gateway: {0}")]
    Connect(String),
    #[error("the gateway's host key does not match the one pinned in {0}")]
    HostKeyChanged(PathBuf),
    #[error("the gateway refused the robot's key")]
    Refused,
    #[error("the gateway refused to forward port {0} (is it in the robot's allowed list?)")]
    ForwardRefused(u32),
    #[error("cannot read the robot's key {path}: {reason}")]
    Key { path: PathBuf, reason: String },
}

/// Reads the robot's private key (OpenSSH format, unencrypted, as `ssh-keygen -N ""` writes).
pub fn load_key(path: &std::path::Path) -> Result<PrivateKey, TunnelError> {
    russh::keys::load_secret_key(path, None).map_err(|e| TunnelError::Key {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })
}

/// One reverse forward: `remote_port` on the gateway to `local` on the robot.
#[derive(Debug, Clone)]
pub struct TunnelOptions {
    /// `host:port` of the gateway.
    pub gateway: String,
    /// The robot's name (the SSH user).
    pub user: String,
    pub key: Arc<PrivateKey>,
    pub known_hosts: PathBuf,
    pub remote_port: u32,
    /// `host:port` of the robot's local service.
    pub local: String,
    pub keepalive: Duration,
    pub backoff: Backoff,
}

struct RobotSide {
    local: String,
    gateway_host: String,
    gateway_port: u16,
    known_hosts: PathBuf,
    host_key_changed: bool,
}

impl client::Handler for RobotSide {
    type Error = russh::Error;

    async fn check_server_key(
        &mut self,
        key: &PublicKeyOrCertificate,
    ) -> Result<bool, Self::Error> {
        let PublicKeyOrCertificate::PublicKey { key, .. } = key else {
            return Ok(false);
        };
        let (host, port, path) = (&self.gateway_host, self.gateway_port, &self.known_hosts);
        match russh::keys::check_known_hosts_path(host, port, key, path) {
            Ok(true) => Ok(true),
            Ok(false) => {
                // First use: pin it.
                if let Some(dir) = path.parent() {
                    let _ = std::fs::create_dir_all(dir);
                }
                Ok(russh::keys::known_hosts::learn_known_hosts_path(host, port, key, path).is_ok())
            }
            Err(_) => {
                self.host_key_changed = true;
                Ok(false)
            }
        }
    }

    async fn server_channel_open_forwarded_tcpip(
        &mut self,
        channel: Channel<Msg>,
        _connected_address: &str,
        _connected_port: u32,
        _originator_address: &str,
        _originator_port: u32,
        reply: ChannelOpenHandle,
        _session: &mut Session,
    ) -> Result<(), Self::Error> {
        let local = self.local.clone();
        match tokio::net::TcpStream::connect(&local).await {
            Ok(mut tcp) => {
                reply.accept().await;
                let _ = tcp.set_nodelay(true);
                tokio::spawn(async move {
                    let mut stream = channel.into_stream();
                    let _ = tokio::io::copy_bidirectional_with_sizes(
                        &mut tcp,
                        &mut stream,
                        65536,
                        65536,
                    )
                    .await;
                });
            }
            Err(e) => {
                tracing::warn!(error = %e, local, "the local service is not answering");
                reply.reject(russh::ChannelOpenFailure::ConnectFailed).await;
            }
        }
        Ok(())
    }
}

/// Connects, logs in and forwards; returns when the connection ends (`Ok`) or fails to open.
async fn run_once(
    opts: &TunnelOptions,
    opened: &tokio::sync::watch::Sender<bool>,
    stop: &CancellationToken,
) -> Result<(), TunnelError> {
    let (host, port) = opts
        .gateway
        .rsplit_once(':')
        .and_then(|(h, p)| Some((h.to_string(), p.parse::<u16>().ok()?)))
        .ok_or_else(|| TunnelError::Connect(format!("{:?} is not host:port", opts.gateway)))?;
    let config = Arc::new(client::Config {
        keepalive_interval: Some(opts.keepalive),
        keepalive_max: 3,
        inactivity_timeout: None,
        nodelay: true,
        ..Default::default()
    });
    let handler = RobotSide {
        local: opts.local.clone(),
        gateway_host: host.clone(),
        gateway_port: port,
        known_hosts: opts.known_hosts.clone(),
        host_key_changed: false,
    };
    let mut session = match client::connect(config, (host.as_str(), port), handler).await {
        Ok(s) => s,
        Err(russh::Error::UnknownKey) => {
            return Err(TunnelError::HostKeyChanged(opts.known_hosts.clone()))
        }
        Err(e) => return Err(TunnelError::Connect(e.to_string())),
    };
    let key = PrivateKeyWithHashAlg::new(opts.key.clone(), None);
    match session.authenticate_publickey(opts.user.clone(), key).await {
        Ok(AuthResult::Success) => {}
        Ok(_) => return Err(TunnelError::Refused),
        Err(e) => return Err(TunnelError::Connect(e.to_string())),
    }
    if session
        .tcpip_forward("127.0.0.1", opts.remote_port)
        .await
        .is_err()
    {
        return Err(TunnelError::ForwardRefused(opts.remote_port));
    }
    tracing::info!(
        gateway = opts.gateway,
        port = opts.remote_port,
        "tunnel open"
    );
    let _ = opened.send(true);
    loop {
        tokio::select! {
            _ = stop.cancelled() => {
                let _ = session.disconnect(russh::Disconnect::ByApplication, "robot stopping", "").await;
                return Ok(());
            }
            _ = tokio::time::sleep(Duration::from_millis(200)) => {
                if session.is_closed() {
                    let _ = opened.send(false);
                    return Ok(());
                }
            }
        }
    }
}

/// Keeps the tunnel open until `stop`: reconnects after a break with backoff. A refused key,
/// a refused port or a changed host key end it (retrying would not help). `opened` says
/// whether the forward is up.
pub async fn keep_open(
    opts: TunnelOptions,
    opened: tokio::sync::watch::Sender<bool>,
    stop: CancellationToken,
) -> Result<(), TunnelError> {
    let mut backoff = opts.backoff.clone();
    while !stop.is_cancelled() {
        match run_once(&opts, &opened, &stop).await {
            Ok(()) => backoff.reset(),
            Err(TunnelError::Connect(e)) => {
                tracing::warn!(error = e, "gateway unreachable; retrying")
            }
            Err(e) => return Err(e),
        }
        let _ = opened.send(false);
        let wait = backoff.next_delay();
        tokio::select! {
            _ = stop.cancelled() => break,
            _ = tokio::time::sleep(wait) => {}
        }
    }
    Ok(())
}
