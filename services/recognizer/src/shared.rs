//! What every session shares: the store, the models, the pools, the result writer, the
//! settings, and the registry of live and parked sessions (for resuming).

use crate::config::RecognizerConfig;
use crate::metrics::RecognizerMetrics;
use crate::models::ModelHandle;
use crate::pool::InferencePool;
use crate::session::state::SessionState;
use crate::writer::ResultWriter;
use crate::RESUME_GRACE_S;
use carebridge_store::Store;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::sync::oneshot;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;
use uuid::Uuid;

/// How long a resumed session waits for its old connection to hand the state over (the old
/// connection finishes its in-flight work first).
pub const HANDOVER_TIMEOUT: Duration = Duration::from_secs(2);

/// A session live on a connection of this process.
struct LiveSession {
    /// Ends the connection (a resume elsewhere took it over).
    takeover: CancellationToken,
    /// Where the resuming connection waits for the state, once one asked.
    handover: Option<oneshot::Sender<SessionState>>,
}

/// The sessions of this process: per robot (for the limit), live, and parked.
#[derive(Default)]
pub(crate) struct Registry {
    pub(crate) per_robot: HashMap<i64, usize>,
    live: HashMap<Uuid, LiveSession>,
    parked: HashMap<Uuid, SessionState>,
}

/// What every session shares.
pub struct Shared {
    pub(crate) store: Arc<dyn Store>,
    pub(crate) models: ModelHandle,
    /// Activity and interaction windows.
    pub(crate) pool: InferencePool,
    /// Per-frame posture, when `posture_on_pool` (otherwise it runs in the session's task).
    pub(crate) posture_pool: Option<InferencePool>,
    pub(crate) writer: ResultWriter,
    pub(crate) metrics: RecognizerMetrics,
    pub(crate) config: RecognizerConfig,
    pub(crate) shutdown: CancellationToken,
    pub(crate) tracker: TaskTracker,
    pub(crate) registry: Mutex<Registry>,
}

impl std::fmt::Debug for Shared {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Shared")
            .field("config", &self.config)
            .finish_non_exhaustive()
    }
}

impl Shared {
    pub(crate) fn registry(&self) -> std::sync::MutexGuard<'_, Registry> {
        // Every critical section is a few map operations; a poisoned lock still holds valid maps.
        self.registry.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// A session of this process is live on a connection; `takeover` ends that connection.
    pub(crate) fn register_live(&self, id: Uuid, takeover: CancellationToken) {
        let live = LiveSession {
            takeover,
            handover: None,
        };
        self.registry().live.insert(id, live);
    }

    /// The state of a session being resumed: handed over by its live connection (which is
    /// ended), or taken from the parked sessions. `None` if this process does not have it.
    pub(crate) async fn take_session(&self, id: Uuid) -> Option<SessionState> {
        let handover = {
            let mut registry = self.registry();
            match registry.live.get_mut(&id) {
                Some(live) => {
                    let (tx, rx) = oneshot::channel();
                    live.handover = Some(tx);
                    live.takeover.cancel();
                    rx
                }
                None => return registry.parked.remove(&id),
            }
        };
        match tokio::time::timeout(HANDOVER_TIMEOUT, handover).await {
            Ok(Ok(state)) => Some(state),
            // the old connection did not finish in time: resume from the store instead
            _ => self.registry().parked.remove(&id),
        }
    }

    /// A connection's session ended: its state goes to the connection resuming it, if one
    /// asked, or is parked for [`RESUME_GRACE_S`] (`park`: not at shutdown). One critical
    /// section, so that a resume never finds the session in neither place.
    pub(crate) fn end_live(self: &Arc<Self>, state: SessionState, park: bool) {
        let id = state.id;
        let handover = {
            let mut registry = self.registry();
            let handover = registry.live.remove(&id).and_then(|l| l.handover);
            match handover {
                Some(tx) => Some((tx, state)),
                None => {
                    if park {
                        registry.parked.insert(id, state);
                    }
                    None
                }
            }
        };
        match handover {
            Some((tx, state)) => {
                if let Err(state) = tx.send(state) {
                    // the resuming connection gave up waiting: keep it for the next try
                    if park {
                        self.registry().parked.insert(id, state);
                        self.expire_parked(id);
                    }
                }
            }
            None if park => self.expire_parked(id),
            None => {}
        }
    }

    /// Ends a parked session in the store once [`RESUME_GRACE_S`] has passed without a resume.
    fn expire_parked(self: &Arc<Self>, id: Uuid) {
        let shared = self.clone();
        tokio::spawn(async move {
            tokio::select! {
                _ = tokio::time::sleep(Duration::from_secs(RESUME_GRACE_S)) => {}
                _ = shared.shutdown.cancelled() => return,
            }
            if shared.registry().parked.remove(&id).is_some() {
                if let Err(e) = shared
                    .store
                    .end_stream_session(id, Some(carebridge_service_kit::now_ms()))
                    .await
                {
                    tracing::warn!(error = %e, session = %id, "cannot mark the session ended");
                }
            }
        });
    }
}

/// A place among a robot's sessions, given back when the connection ends.
#[derive(Debug)]
pub struct SessionGuard {
    pub(crate) shared: Arc<Shared>,
    pub(crate) robot: i64,
}

impl Drop for SessionGuard {
    fn drop(&mut self) {
        let mut reg = self.shared.registry();
        if let Some(n) = reg.per_robot.get_mut(&self.robot) {
            *n = n.saturating_sub(1);
            if *n == 0 {
                reg.per_robot.remove(&self.robot);
            }
        }
    }
}
