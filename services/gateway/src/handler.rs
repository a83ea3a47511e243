//! One robot's SSH connection: authentication by registered public key, refusals of
//! everything but reverse forwards, and the forwards it holds (removed from the store when the
//! connection ends).

use crate::forward::{self, Forward};
use crate::shared::Shared;
use carebridge_service_kit::now_ms;
use carebridge_store::{AuditActor, AuditEntry, RobotRecord};
use russh::keys::{HashAlg, PublicKey};
use russh::server::{Auth, ChannelOpenHandle, Msg, PublicKeyOffer, Session, VerifiedPublicKey};
use russh::{Channel, ChannelId, ChannelOpenFailure};
use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Instant;

/// Makes a [`Connection`] per accepted socket.
pub(crate) struct Acceptor {
    pub shared: Arc<Shared>,
}

impl russh::server::Server for Acceptor {
    type Handler = Connection;

    fn new_client(&mut self, peer: Option<SocketAddr>) -> Connection {
        Connection {
            shared: self.shared.clone(),
            source: peer.map(|p| p.ip().to_string()),
            robot: None,
            forwards: HashMap::new(),
        }
    }
}

pub(crate) struct Connection {
    shared: Arc<Shared>,
    source: Option<String>,
    robot: Option<RobotRecord>,
    forwards: HashMap<(String, u32), Forward>,
}

impl Connection {
    fn actor(&self) -> AuditActor {
        match &self.robot {
            Some(r) => AuditActor::Robot(r.robot.name.clone()),
            None => AuditActor::Anonymous,
        }
    }

    async fn audit(&self, action: &str, target: String, detail: &str) {
        let entry = AuditEntry::new(now_ms(), self.actor(), action, target, detail)
            .from_source(self.source.clone());
        if let Err(e) = self.shared.store.audit(&entry).await {
            tracing::warn!(error = %e, action, "cannot write the audit log");
        }
    }

    fn throttle_key(&self) -> String {
        format!("ip:{}", self.source.as_deref().unwrap_or("unknown"))
    }

    /// The robot this key logs in as, if the key is registered to a robot of that name that
    /// is not revoked.
    async fn robot_for(&self, user: &str, key: &PublicKey) -> Result<RobotRecord, String> {
        let fingerprint = key.fingerprint(HashAlg::Sha256).to_string();
        let store = &self.shared.store;
        let found = store
            .robot_key_by_fingerprint(&fingerprint)
            .await
            .map_err(|e| format!("store unavailable: {e}"))?
            .ok_or_else(|| format!("key {fingerprint} is not registered"))?;
        let robot = store
            .robot(found.robot_id)
            .await
            .map_err(|e| format!("store unavailable: {e}"))?
            .ok_or_else(|| format!("key {fingerprint} has no robot"))?;
        if robot.robot.name != user {
            return Err(format!("key {fingerprint} belongs to another robot"));
        }
        if robot.robot.revoked {
            return Err(format!("robot {user} is revoked"));
        }
        Ok(robot)
    }

    async fn refuse_login(&self, user: &str, why: &str) {
        self.shared.metrics.refusals.inc();
        let locked = self
            .shared
            .throttle
            .lock()
            .ok()
            .and_then(|mut t| t.fail(&self.throttle_key(), Instant::now()));
        self.audit("ssh_login_refused", format!("robot:{user}"), why)
            .await;
        if locked.is_some() {
            tracing::warn!(source = ?self.source, "SSH logins from this source locked out");
        }
    }

    fn locked_out(&self) -> bool {
        self.shared
            .throttle
            .lock()
            .ok()
            .and_then(|t| t.locked(&self.throttle_key(), Instant::now()))
            .is_some()
    }

    /// Refuses a channel request with a message on the channel's stderr and exit status 1,
    /// audited.
    async fn refuse_request(&self, what: &str, channel: ChannelId, session: &mut Session) {
        self.shared.metrics.refusals.inc();
        let msg = format!(
            "carebridge gateway: {what} is refused; robots may only open reverse tunnels \
             (ssh -N -R PORT:127.0.0.1:PORT ...)\r\n"
        );
        // Granted only to say no: OpenSSH prints the message, and exits with status 1.
        let _ = session.channel_success(channel);
        let _ = session.extended_data(channel, 1, msg.into_bytes());
        let _ = session.exit_status_request(channel, 1);
        let _ = session.eof(channel);
        let _ = session.close(channel);
        self.audit("ssh_request_refused", self.actor().to_string(), what)
            .await;
    }
}

impl russh::server::Handler for Connection {
    type Error = russh::Error;

    async fn auth_password(&mut self, user: &str, _: &str) -> Result<Auth, Self::Error> {
        self.refuse_login(user, "password authentication is not accepted")
            .await;
        Ok(Auth::reject())
    }

    async fn auth_publickey_offered(
        &mut self,
        user: &str,
        offer: PublicKeyOffer<'_>,
    ) -> Result<Auth, Self::Error> {
        if self.locked_out() {
            self.audit(
                "ssh_login_throttled",
                format!("robot:{user}"),
                "too many failures",
            )
            .await;
            return Ok(Auth::reject());
        }
        match self.robot_for(user, offer.public_key).await {
            Ok(_) => Ok(Auth::Accept),
            Err(why) => {
                self.refuse_login(user, &why).await;
                Ok(Auth::reject())
            }
        }
    }

    async fn auth_publickey(
        &mut self,
        user: &str,
        key: VerifiedPublicKey<'_>,
    ) -> Result<Auth, Self::Error> {
        if self.locked_out() {
            return Ok(Auth::reject());
        }
        match self.robot_for(user, key.public_key).await {
            Ok(robot) => {
                if let Ok(mut t) = self.shared.throttle.lock() {
                    t.succeed(&self.throttle_key());
                }
                let _ = self
                    .shared
                    .store
                    .touch_robot(robot.robot.id, now_ms())
                    .await;
                self.robot = Some(robot);
                self.shared.metrics.logins.inc();
                self.audit("ssh_login", self.actor().to_string(), "").await;
                Ok(Auth::Accept)
            }
            Err(why) => {
                self.refuse_login(user, &why).await;
                Ok(Auth::reject())
            }
        }
    }

    async fn channel_open_session(
        &mut self,
        _channel: Channel<Msg>,
        reply: ChannelOpenHandle,
        _session: &mut Session,
    ) -> Result<(), Self::Error> {
        // Accepted so that a shell or exec request on it can be refused with a message.
        reply.accept().await;
        Ok(())
    }

    async fn channel_open_direct_tcpip(
        &mut self,
        _channel: Channel<Msg>,
        host: &str,
        port: u32,
        _originator_address: &str,
        _originator_port: u32,
        reply: ChannelOpenHandle,
        _session: &mut Session,
    ) -> Result<(), Self::Error> {
        self.shared.metrics.refusals.inc();
        reply
            .reject(ChannelOpenFailure::AdministrativelyProhibited)
            .await;
        let what = format!("local forwarding to {host}:{port}");
        self.audit("ssh_request_refused", self.actor().to_string(), &what)
            .await;
        Ok(())
    }

    async fn channel_open_x11(
        &mut self,
        _channel: Channel<Msg>,
        _originator_address: &str,
        _originator_port: u32,
        reply: ChannelOpenHandle,
        _session: &mut Session,
    ) -> Result<(), Self::Error> {
        reply
            .reject(ChannelOpenFailure::AdministrativelyProhibited)
            .await;
        self.audit(
            "ssh_request_refused",
            self.actor().to_string(),
            "x11 channel",
        )
        .await;
        Ok(())
    }

    async fn pty_request(
        &mut self,
        channel: ChannelId,
        _term: &str,
        _col_width: u32,
        _row_height: u32,
        _pix_width: u32,
        _pix_height: u32,
        _modes: &[(russh::Pty, u32)],
        session: &mut Session,
    ) -> Result<(), Self::Error> {
        self.shared.metrics.refusals.inc();
        let _ = session.channel_failure(channel);
        self.audit("ssh_request_refused", self.actor().to_string(), "pty")
            .await;
        Ok(())
    }

    async fn x11_request(
        &mut self,
        channel: ChannelId,
        _single_connection: bool,
        _x11_auth_protocol: &str,
        _x11_auth_cookie: &str,
        _x11_screen_number: u32,
        session: &mut Session,
    ) -> Result<(), Self::Error> {
        self.refuse_request("X11 forwarding", channel, session)
            .await;
        Ok(())
    }

    async fn shell_request(
        &mut self,
        channel: ChannelId,
        session: &mut Session,
    ) -> Result<(), Self::Error> {
        self.refuse_request("a shell", channel, session).await;
        Ok(())
    }

    async fn exec_request(
        &mut self,
        channel: ChannelId,
        _data: &[u8],
        session: &mut Session,
    ) -> Result<(), Self::Error> {
        self.refuse_request("exec", channel, session).await;
        Ok(())
    }

    async fn subsystem_request(
        &mut self,
        channel: ChannelId,
        name: &str,
        session: &mut Session,
    ) -> Result<(), Self::Error> {
        self.refuse_request(&format!("the {name} subsystem"), channel, session)
            .await;
        Ok(())
    }

    async fn agent_request(
        &mut self,
        _channel: ChannelId,
        _session: &mut Session,
    ) -> Result<bool, Self::Error> {
        self.shared.metrics.refusals.inc();
        self.audit(
            "ssh_request_refused",
            self.actor().to_string(),
            "agent forwarding",
        )
        .await;
        Ok(false)
    }

    async fn tcpip_forward(
        &mut self,
        address: &str,
        port: &mut u32,
        session: &mut Session,
    ) -> Result<bool, Self::Error> {
        let Some(robot) = self.robot.clone() else {
            return Ok(false);
        };
        let target = format!("robot:{}:{port}", robot.robot.name);
        // The allowed list as it is now, not as it was at login.
        let allowed = match self.shared.store.robot(robot.robot.id).await {
            Ok(Some(r)) => r.robot.allowed_ports,
            _ => Vec::new(),
        };
        let requested = u16::try_from(*port).ok();
        if !requested.is_some_and(|p| allowed.contains(&p)) {
            self.shared.metrics.refusals.inc();
            let why = format!("port {port} is not in the robot's allowed list {allowed:?}");
            self.audit("tunnel_refused", target, &why).await;
            return Ok(false);
        }
        if self.forwards.len() >= self.shared.config.max_forwards_per_connection {
            self.audit(
                "tunnel_refused",
                target,
                "too many forwards on one connection",
            )
            .await;
            return Ok(false);
        }
        let key = (address.to_string(), *port);
        if self.forwards.contains_key(&key) {
            return Ok(true);
        }
        let listener =
            match tokio::net::TcpListener::bind((self.shared.config.forward_bind, 0)).await {
                Ok(l) => l,
                Err(e) => {
                    tracing::warn!(error = %e, "cannot listen for a tunnel");
                    return Ok(false);
                }
            };
        let endpoint = match (listener.local_addr(), &self.shared.config.forward_host) {
            (Ok(a), None) => a.to_string(),
            (Ok(a), Some(host)) => format!("{host}:{}", a.port()),
            (Err(_), _) => return Ok(false),
        };
        let tunnel = match self
            .shared
            .store
            .open_tunnel(
                robot.robot.id,
                *port as u16,
                &endpoint,
                &self.shared.config.instance,
                now_ms(),
            )
            .await
        {
            Ok(t) => t,
            Err(e) => {
                tracing::warn!(error = %e, "cannot record a tunnel");
                return Ok(false);
            }
        };
        let stop = self.shared.shutdown.child_token();
        tokio::spawn(forward::run(
            self.shared.clone(),
            listener,
            session.handle(),
            address.to_string(),
            *port,
            stop.clone(),
        ));
        self.forwards.insert(
            key,
            Forward {
                tunnel_id: tunnel.id,
                stop,
            },
        );
        self.shared.metrics.tunnels_open.inc();
        self.audit("tunnel_opened", target, &endpoint).await;
        Ok(true)
    }

    async fn cancel_tcpip_forward(
        &mut self,
        address: &str,
        port: u32,
        _session: &mut Session,
    ) -> Result<bool, Self::Error> {
        let Some(f) = self.forwards.remove(&(address.to_string(), port)) else {
            return Ok(false);
        };
        f.stop.cancel();
        self.shared.metrics.tunnels_open.dec();
        let _ = self.shared.store.close_tunnel(f.tunnel_id).await;
        self.audit(
            "tunnel_closed",
            format!("{}:{port}", self.actor()),
            "cancelled",
        )
        .await;
        Ok(true)
    }
}

impl Drop for Connection {
    fn drop(&mut self) {
        // The connection ended (closed, or its keepalives went unanswered): its tunnels go.
        let forwards: Vec<Forward> = self.forwards.drain().map(|(_, f)| f).collect();
        if forwards.is_empty() && self.robot.is_none() {
            return;
        }
        let Ok(rt) = tokio::runtime::Handle::try_current() else {
            return;
        };
        let shared = self.shared.clone();
        let actor = self.actor();
        let source = self.source.clone();
        rt.spawn(async move {
            for f in &forwards {
                f.stop.cancel();
                shared.metrics.tunnels_open.dec();
                if let Err(e) = shared.store.close_tunnel(f.tunnel_id).await {
                    tracing::warn!(error = %e, "cannot remove a tunnel; the next start clears it");
                }
            }
            let entry = AuditEntry::new(
                now_ms(),
                actor.clone(),
                "ssh_disconnected",
                actor.to_string(),
                format!("{} tunnel(s) removed", forwards.len()),
            )
            .from_source(source);
            let _ = shared.store.audit(&entry).await;
        });
    }
}
