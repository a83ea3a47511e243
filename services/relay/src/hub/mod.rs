//! One robot's teleoperation hub: a task that owns the lease, the viewers and the velocity the
//! robot is told, fed by a closed [`HubEvent`] enum from the viewers' connections and by its
//! link to the robot.
//!
//! Safety rules, all here: only the lease holder's commands are obeyed, clamped to the robot's
//! speed limits; zero velocity is sent when the holder is silent for `command_timeout_ms`,
//! releases the lease, disconnects, or sends a command that is not a number, and when the last
//! viewer leaves. The lease passes to the next in line on release, on disconnect, or after
//! `lease_timeout_ms` of silence.

use crate::link::{self, CommandOut, LinkChannels, LinkEvent};
use crate::metrics::{RobotMetrics, StopReason};
use crate::RelayConfig;
use bytes::Bytes;
use carebridge_proto::rest::SpeedLimits;
use carebridge_proto::teleop::{Command, LeaseAction, Odom, TeleopState};
use carebridge_proto::{ErrorBody, ErrorCode};
use carebridge_service_kit::throttle::RateLimit;
use carebridge_store::{AuditActor, AuditEntry, LeaseGrant, Store};

mod drive;
mod lease;
use std::collections::{BTreeMap, VecDeque};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::{broadcast, mpsc, watch};
use tokio::time::Instant;
use tokio_util::sync::CancellationToken;

/// Events a hub handles, from viewers' connections.
#[derive(Debug)]
pub enum HubEvent {
    Join {
        viewer: u64,
        caregiver: String,
        /// The robot's limits as the upgrade read them (an admin's change applies from the next
        /// viewer on).
        limits: SpeedLimits,
        state: watch::Sender<TeleopState>,
        errors: mpsc::Sender<ErrorBody>,
    },
    Leave {
        viewer: u64,
    },
    Lease {
        viewer: u64,
        action: LeaseAction,
    },
    Cmd {
        viewer: u64,
        cmd: Command,
        received: Instant,
    },
    Heartbeat {
        viewer: u64,
        t: f64,
    },
}

/// How the relay reaches a running hub.
#[derive(Debug, Clone)]
pub struct HubHandle {
    pub events: mpsc::Sender<HubEvent>,
    pub video: broadcast::Sender<Bytes>,
    pub odom: watch::Receiver<Option<Odom>>,
}

/// The video fan-out: every viewer reads the same frames; one that falls `depth` frames
/// behind loses the oldest (drop-oldest per viewer, never blocking the link or other viewers).
pub fn video_channel(depth: usize) -> (broadcast::Sender<Bytes>, broadcast::Receiver<Bytes>) {
    broadcast::channel(depth.max(1))
}

/// Audit entries waiting for the store, per hub; lease changes are human-paced, so a full queue
/// means the store is down: the entry is logged as lost.
pub const AUDIT_QUEUE: usize = 64;

async fn write_audit(store: Arc<dyn Store>, mut entries: mpsc::Receiver<AuditEntry>) {
    while let Some(entry) = entries.recv().await {
        if let Err(e) = store.audit(&entry).await {
            tracing::warn!(error = %e, action = entry.action, "cannot write the audit log");
        }
    }
}

/// The events queue of a hub: viewers wait (backpressure) when it is full; nothing is dropped.
pub const HUB_QUEUE: usize = 256;

struct Viewer {
    caregiver: String,
    state: watch::Sender<TeleopState>,
    errors: mpsc::Sender<ErrorBody>,
    echo_t: Option<f64>,
    told_offline: bool,
}

struct Hub {
    /// The store holds which relay has the robot's lease (so two relays never both grant it).
    store: Arc<dyn Store>,
    robot_id: i64,
    /// This relay process, as the store's lease names it.
    relay: String,
    /// Until when the store's lease is ours, and when to renew it (while anyone here holds it).
    store_lease: Option<(Instant, Instant)>,
    /// To the hub's audit writer, which keeps the entries in order.
    audit: mpsc::Sender<AuditEntry>,
    /// The robot's name, for the audit log.
    robot: String,
    config: RelayConfig,
    metrics: RobotMetrics,
    limits: SpeedLimits,
    viewers: BTreeMap<u64, Viewer>,
    holder: Option<u64>,
    line: VecDeque<u64>,
    holder_seen: Instant,
    sent: (f64, f64),
    seq: u64,
    command: watch::Sender<CommandOut>,
    commands_budget: RateLimit,
    online: bool,
    rtt_ms: Option<f64>,
}

/// Starts the hub of one robot and its link. The hub ends when every sender of its events is
/// gone (the last viewer left) or on `shutdown`, after telling the robot to stop.
#[allow(clippy::too_many_arguments)] // one hub's whole context, passed once at its start
pub fn spawn(
    store: Arc<dyn Store>,
    relay: String,
    robot_id: i64,
    robot: String,
    limits: SpeedLimits,
    config: RelayConfig,
    metrics: RobotMetrics,
    shutdown: CancellationToken,
) -> HubHandle {
    let (events_tx, events) = mpsc::channel(HUB_QUEUE);
    let (link_tx, link_events) = mpsc::channel(16);
    let (video, _) = video_channel(config.video_queue_frames);
    let (odom_tx, odom) = watch::channel(None);
    let (command, command_rx) = watch::channel(CommandOut::STOP);
    let link_stop = CancellationToken::new();
    let link = tokio::spawn(link::run(
        store.clone(),
        robot_id,
        config.clone(),
        metrics.clone(),
        LinkChannels {
            command: command_rx,
            video: video.clone(),
            odom: odom_tx,
            events: link_tx,
        },
        link_stop.clone(),
    ));
    let (audit, audit_rx) = mpsc::channel(AUDIT_QUEUE);
    tokio::spawn(write_audit(store.clone(), audit_rx));
    let hub = Hub {
        store,
        robot_id,
        relay,
        store_lease: None,
        audit,
        robot,
        commands_budget: RateLimit::new(config.max_commands_per_second),
        config,
        metrics,
        limits,
        viewers: BTreeMap::new(),
        holder: None,
        line: VecDeque::new(),
        holder_seen: Instant::now(),
        sent: (0.0, 0.0),
        seq: 0,
        command,
        online: false,
        rtt_ms: None,
    };
    tokio::spawn(async move {
        hub.run(events, link_events, shutdown).await;
        link_stop.cancel();
        // The link sends the last command (zero) before it sees the stop; give it a moment.
        let _ = tokio::time::timeout(Duration::from_secs(2), link).await;
    });
    HubHandle {
        events: events_tx,
        video,
        odom,
    }
}

impl Hub {
    async fn run(
        mut self,
        mut events: mpsc::Receiver<HubEvent>,
        mut link: mpsc::Receiver<LinkEvent>,
        shutdown: CancellationToken,
    ) {
        loop {
            let deadline = self.deadline();
            let renew = self.store_lease.map(|(_, renew)| renew);
            tokio::select! {
                ev = events.recv() => match ev {
                    Some(ev) => self.on_event(ev).await,
                    None => break,
                },
                Some(ev) = link.recv() => self.on_link(ev),
                _ = sleep_until(deadline) => self.on_timeout().await,
                _ = sleep_until(renew) => self.renew_store_lease().await,
                _ = shutdown.cancelled() => break,
            }
        }
        self.stop(StopReason::Disconnect);
        self.release_store_lease().await;
    }

    /// When the holder's silence next matters: the watchdog while the robot moves, the lease
    /// timeout while it stands.
    fn deadline(&self) -> Option<Instant> {
        self.holder?;
        let wait = if self.moving() {
            self.config.command_timeout_ms
        } else {
            self.config.lease_timeout_ms
        };
        Some(self.holder_seen + Duration::from_millis(wait))
    }

    async fn on_timeout(&mut self) {
        let silent = self.holder_seen.elapsed();
        if self.moving() && silent >= Duration::from_millis(self.config.command_timeout_ms) {
            self.stop(StopReason::Watchdog);
        }
        if silent >= Duration::from_millis(self.config.lease_timeout_ms) {
            self.pass_lease(StopReason::Release, "silent for lease_timeout_ms")
                .await;
        }
        self.publish_state();
    }

    fn on_link(&mut self, ev: LinkEvent) {
        match ev {
            LinkEvent::Up => {
                self.online = true;
                for v in self.viewers.values_mut() {
                    v.told_offline = false;
                }
            }
            LinkEvent::Down => {
                self.online = false;
                self.rtt_ms = None;
                // Whatever we sent was lost with the connection; the robot's watchdog stops it.
                self.sent = (0.0, 0.0);
            }
            LinkEvent::Rtt(ms) => self.rtt_ms = Some(ms),
        }
        self.publish_state();
    }

    async fn on_event(&mut self, ev: HubEvent) {
        match ev {
            HubEvent::Join {
                viewer,
                caregiver,
                limits,
                state,
                errors,
            } => {
                self.limits = limits;
                self.viewers.insert(
                    viewer,
                    Viewer {
                        caregiver,
                        state,
                        errors,
                        echo_t: None,
                        told_offline: false,
                    },
                );
            }
            HubEvent::Leave { viewer } => {
                self.line.retain(|v| *v != viewer);
                if self.holder == Some(viewer) {
                    self.pass_lease(StopReason::Disconnect, "disconnected")
                        .await;
                }
                self.viewers.remove(&viewer);
            }
            HubEvent::Lease { viewer, action } => self.on_lease(viewer, action).await,
            HubEvent::Cmd {
                viewer,
                cmd,
                received,
            } => self.on_command(viewer, cmd, received),
            HubEvent::Heartbeat { viewer, t } => {
                if let Some(v) = self.viewers.get_mut(&viewer) {
                    v.echo_t = Some(t);
                }
                if self.holder == Some(viewer) {
                    self.holder_seen = Instant::now();
                }
            }
        }
        self.publish_state();
    }

    async fn on_lease(&mut self, viewer: u64, action: LeaseAction) {
        match (action, self.holder) {
            (LeaseAction::Take, None) => {
                let caregiver = self.name_of(viewer);
                match self.claim_store_lease(&caregiver).await {
                    Ok(LeaseGrant::Granted) => self.give_lease(viewer),
                    Ok(LeaseGrant::HeldElsewhere { caregiver, .. }) => self.tell(
                        viewer,
                        ErrorCode::LeaseHeld,
                        format!("{caregiver} holds the lease (through another relay); ask again when they are done"),
                    ),
                    Err(e) => self.tell(
                        viewer,
                        ErrorCode::Unavailable,
                        format!("the lease cannot be granted now (the store: {e}); ask again"),
                    ),
                }
            }
            (LeaseAction::Take, Some(h)) if h == viewer => {}
            (LeaseAction::Take, Some(h)) => {
                if !self.line.contains(&viewer) {
                    self.line.push_back(viewer);
                }
                let holder = self.name_of(h);
                let place = self.place_of(viewer).unwrap_or(0);
                self.tell(
                    viewer,
                    ErrorCode::LeaseHeld,
                    format!("{holder} holds the lease; you are number {place} in line"),
                );
            }
            (LeaseAction::Release, Some(h)) if h == viewer => {
                self.pass_lease(StopReason::Release, "released").await
            }
            (LeaseAction::Release, _) => self.line.retain(|v| *v != viewer),
        }
    }

    fn give_lease(&mut self, viewer: u64) {
        self.holder = Some(viewer);
        self.holder_seen = Instant::now();
        self.commands_budget = RateLimit::new(self.config.max_commands_per_second);
        self.audit(viewer, "teleop_lease_taken", "");
    }

    /// The holder is done (released, left or went silent): stop the robot, and the next in
    /// line still here takes over (the store's lease stays this relay's); with nobody in line
    /// the store's lease is given up.
    async fn pass_lease(&mut self, reason: StopReason, why: &str) {
        self.stop(reason);
        if let Some(h) = self.holder {
            self.audit(h, "teleop_lease_released", why);
        }
        self.holder = None;
        while let Some(next) = self.line.pop_front() {
            if self.viewers.contains_key(&next) {
                if self.store_lease.is_some() {
                    self.give_lease(next);
                    return;
                }
                let caregiver = self.name_of(next);
                if let Ok(LeaseGrant::Granted) = self.claim_store_lease(&caregiver).await {
                    self.give_lease(next);
                    return;
                }
            }
        }
        self.release_store_lease().await;
    }

    /// Who drove which robot, and when, goes to the audit log (written off the hub's loop, in
    /// order).
    fn audit(&self, viewer: u64, action: &'static str, detail: &str) {
        let entry = AuditEntry::new(
            carebridge_service_kit::now_ms(),
            AuditActor::Caregiver(self.name_of(viewer)),
            action,
            format!("robot:{}", self.robot),
            detail,
        );
        if let Err(e) = self.audit.try_send(entry) {
            tracing::warn!(error = %e, "teleop: an audit entry was lost (the store is behind)");
        }
    }

    fn name_of(&self, viewer: u64) -> String {
        self.viewers
            .get(&viewer)
            .map_or_else(|| "someone".into(), |v| v.caregiver.clone())
    }

    fn place_of(&self, viewer: u64) -> Option<u32> {
        let i = self.line.iter().position(|v| *v == viewer)?;
        u32::try_from(i + 1).ok()
    }

    fn tell(&self, viewer: u64, code: ErrorCode, message: String) {
        if let Some(v) = self.viewers.get(&viewer) {
            // A full error queue means the viewer floods us; it loses errors, not state.
            let _ = v.errors.try_send(ErrorBody::new(code, message));
        }
    }

    /// Every viewer's state (a `watch`: a slow viewer sees the latest, never a backlog).
    fn publish_state(&self) {
        let holder = self.holder.map(|h| self.name_of(h));
        let viewers = u32::try_from(self.viewers.len()).unwrap_or(u32::MAX);
        for (id, v) in &self.viewers {
            v.state.send_replace(TeleopState {
                holder: holder.clone(),
                you_hold: self.holder == Some(*id),
                robot_online: self.online,
                echo_t: v.echo_t,
                robot_rtt_ms: self.rtt_ms,
                linear_x: self.sent.0,
                angular_z: self.sent.1,
                speed_limits: self.limits,
                viewers,
                queued: self.place_of(*id),
            });
        }
    }
}

async fn sleep_until(deadline: Option<Instant>) {
    match deadline {
        Some(d) => tokio::time::sleep_until(d).await,
        None => std::future::pending().await,
    }
}

/// The state a viewer starts with, before the hub's first word.
pub fn initial_state(limits: SpeedLimits) -> TeleopState {
    TeleopState {
        holder: None,
        you_hold: false,
        robot_online: false,
        echo_t: None,
        robot_rtt_ms: None,
        linear_x: 0.0,
        angular_z: 0.0,
        speed_limits: limits,
        viewers: 0,
        queued: None,
    }
}
