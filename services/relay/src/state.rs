//! The relay's shared state: the store, this process's relay id, the settings and the table of
//! running hubs (one per watched robot) with the viewer slots on them.

use crate::config::RelayConfig;
use crate::error::RelayError;
use crate::hub::{self, HubHandle};
use crate::metrics::RelayMetrics;
use carebridge_service_kit::{Metrics, Shutdown};
use carebridge_store::Store;
use std::collections::HashMap;
use std::sync::atomic::AtomicU64;
use std::sync::{Arc, Mutex};

/// The relay's shared state: cheap to clone, one per process.
#[derive(Clone)]
pub struct Relay {
    pub(crate) inner: Arc<Inner>,
}

pub(crate) struct Inner {
    pub(crate) store: Arc<dyn Store>,
    /// This relay process's name in the store's teleoperation leases (unique per process).
    pub(crate) relay_id: String,
    pub(crate) config: RelayConfig,
    pub(crate) metrics: RelayMetrics,
    pub(crate) shutdown: Shutdown,
    pub(crate) hubs: Mutex<HashMap<i64, HubEntry>>,
    pub(crate) next_viewer: AtomicU64,
}

pub(crate) struct HubEntry {
    handle: HubHandle,
    viewers: usize,
}

impl std::fmt::Debug for Relay {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Relay")
            .field("config", &self.inner.config)
            .finish_non_exhaustive()
    }
}

impl Relay {
    pub fn new(
        store: Arc<dyn Store>,
        config: RelayConfig,
        metrics: &Metrics,
        shutdown: Shutdown,
    ) -> Self {
        Self {
            inner: Arc::new(Inner {
                store,
                relay_id: format!(
                    "relay-{}",
                    &carebridge_service_kit::tokens::random_secret()[..16]
                ),
                config,
                metrics: RelayMetrics::register(metrics),
                shutdown,
                hubs: Mutex::default(),
                next_viewer: AtomicU64::new(1),
            }),
        }
    }

    /// A viewer slot on the robot's hub (starting the hub if it is the first), or 429.
    pub(crate) fn join(
        &self,
        robot_id: i64,
        robot_name: &str,
        limits: carebridge_proto::rest::SpeedLimits,
    ) -> Result<(HubHandle, ViewerSlot), RelayError> {
        let i = &self.inner;
        let mut hubs = i.hubs.lock().map_err(|_| poisoned())?;
        let entry = hubs.entry(robot_id).or_insert_with(|| HubEntry {
            handle: hub::spawn(
                i.store.clone(),
                i.relay_id.clone(),
                robot_id,
                robot_name.to_string(),
                limits,
                i.config.clone(),
                i.metrics.robot(robot_name),
                i.shutdown.child_token(),
            ),
            viewers: 0,
        });
        if entry.viewers >= i.config.max_viewers_per_robot {
            return Err(RelayError::TooManyViewers {
                robot: robot_name.to_string(),
                max: i.config.max_viewers_per_robot,
            });
        }
        entry.viewers += 1;
        Ok((
            entry.handle.clone(),
            ViewerSlot {
                relay: self.clone(),
                robot_id,
            },
        ))
    }
}

fn poisoned() -> RelayError {
    RelayError::Internal("the relay's hub table is unusable after a panic; restart it".into())
}

/// A place among a robot's viewers; giving it back (drop) ends the hub after the last one,
/// which stops the robot.
pub struct ViewerSlot {
    relay: Relay,
    robot_id: i64,
}

impl std::fmt::Debug for ViewerSlot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ViewerSlot")
            .field("robot_id", &self.robot_id)
            .finish()
    }
}

impl Drop for ViewerSlot {
    fn drop(&mut self) {
        if let Ok(mut hubs) = self.relay.inner.hubs.lock() {
            if let Some(entry) = hubs.get_mut(&self.robot_id) {
                entry.viewers = entry.viewers.saturating_sub(1);
                if entry.viewers == 0 {
                    // Dropping the last sender ends the hub, which stops the robot first.
                    hubs.remove(&self.robot_id);
                }
            }
        }
    }
}
