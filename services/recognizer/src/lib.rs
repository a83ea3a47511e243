//! The recognizer: robots stream skeleton frames over `GET /v1/stream` and get postures, fall
//! alerts, activities and interactions back in real time; results and alerts go to the store.
//!
//! [`Recognizer::start`] loads the active models and starts the shared parts (inference pool,
//! result writer, model watcher); [`Recognizer::router`] is the HTTP side; each connection is a
//! small actor (`session`). [`Recognizer::drain`] waits for sessions and writes after shutdown.

pub mod config;
pub mod metrics;
pub mod models;
pub mod pool;
pub mod protocol;
pub mod session;
pub mod writer;

pub use config::RecognizerConfig;

use axum::extract::ws::WebSocketUpgrade;
use axum::extract::State;
use axum::http::{HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::{Json, Router};
use carebridge_proto::stream::SUBPROTOCOL;
use carebridge_proto::{ErrorBody, ErrorCode};
use carebridge_store::Store;
use metrics::RecognizerMetrics;
use models::ModelHandle;
use pool::{InferencePool, PoolPriority};
use protocol::Protocol;
use session::actor::RobotInfo;
use session::state::SessionState;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;
use uuid::Uuid;
use writer::{ResultWriter, WriterLimits};

/// The socket read buffer per connection.
pub const READ_BUFFER_BYTES: usize = 8 * 1024;

/// Seconds a disconnected session's state is kept for the robot to resume it.
pub const RESUME_GRACE_S: u64 = 60;

/// What can go wrong starting or running the recognizer.
#[derive(Debug, thiserror::Error)]
pub enum RecognizerError {
    #[error(transparent)]
    Store(#[from] carebridge_store::StoreError),
    #[error("no active {0} model in the registry: push one with `carebridge admin model push FILE --activate`")]
    NoActiveModel(&'static str),
    #[error("the {kind} model {version} cannot be loaded: {reason}")]
    BadModel {
        kind: String,
        version: String,
        reason: String,
    },
    #[error("cannot start the inference pool: {0}")]
    Pool(#[from] std::io::Error),
}

#[derive(Default)]
struct Registry {
    per_robot: HashMap<i64, usize>,
    live: HashMap<Uuid, CancellationToken>,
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
    registry: Mutex<Registry>,
}

impl std::fmt::Debug for Shared {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Shared")
            .field("config", &self.config)
            .finish_non_exhaustive()
    }
}

impl Shared {
    fn registry(&self) -> std::sync::MutexGuard<'_, Registry> {
        // Every critical section is a few map operations; a poisoned lock still holds valid maps.
        self.registry.lock().unwrap_or_else(|p| p.into_inner())
    }

    pub(crate) fn register_live(&self, id: Uuid, token: CancellationToken) {
        self.registry().live.insert(id, token);
    }

    pub(crate) fn forget_live(&self, id: Uuid) {
        self.registry().live.remove(&id);
    }

    /// The state of a session being resumed: taken over from a live connection (which is
    /// closed) or from the parked sessions. `None` if this process does not have it.
    pub(crate) async fn take_session(&self, id: Uuid) -> Option<SessionState> {
        let live = self.registry().live.get(&id).cloned();
        if let Some(token) = live {
            token.cancel();
            for _ in 0..100 {
                if let Some(state) = self.registry().parked.remove(&id) {
                    return Some(state);
                }
                tokio::time::sleep(Duration::from_millis(20)).await;
            }
        }
        self.registry().parked.remove(&id)
    }

    /// Keeps a disconnected session's state for [`RESUME_GRACE_S`], then ends the session.
    pub(crate) fn park(self: &Arc<Self>, state: SessionState) {
        let id = state.id;
        self.registry().parked.insert(id, state);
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
    shared: Arc<Shared>,
    robot: i64,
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

/// The running recognizer.
#[derive(Debug)]
pub struct Recognizer {
    shared: Arc<Shared>,
    writer_task: tokio::task::JoinHandle<()>,
}

impl Recognizer {
    /// Loads the active models and starts the pool, the result writer and the model watcher.
    pub async fn start(
        store: Arc<dyn Store>,
        config: RecognizerConfig,
        metrics: &carebridge_service_kit::Metrics,
        shutdown: CancellationToken,
    ) -> Result<Self, RecognizerError> {
        let metrics = RecognizerMetrics::new(metrics);
        let loaded = models::load_active(store.as_ref()).await?;
        let models: ModelHandle = Arc::new(arc_swap::ArcSwap::from_pointee(loaded));
        // Windows at the lowest priority; per-frame posture, which answers wait on, on threads
        // of its own at the async workers' priority.
        let pool = InferencePool::new(
            config.inference_threads,
            config.inference_queue,
            PoolPriority::Background,
        )?;
        let posture_pool = if config.posture_on_pool {
            Some(InferencePool::new(
                config.inference_threads,
                config.inference_queue,
                PoolPriority::Normal,
            )?)
        } else {
            None
        };
        let limits = WriterLimits {
            batch_max_rows: config.batch_max_rows,
            batch_interval: Duration::from_millis(config.batch_interval_ms),
            max_pending_rows: config.max_pending_rows,
        };
        let (writer, writer_task) = ResultWriter::start(store.clone(), limits, metrics.clone());
        tokio::spawn(models::watch(
            store.clone(),
            models.clone(),
            Duration::from_secs_f64(config.model_poll_s),
            metrics.clone(),
            shutdown.clone(),
        ));
        let shared = Arc::new(Shared {
            store,
            models,
            pool,
            posture_pool,
            writer,
            metrics,
            config,
            shutdown,
            tracker: TaskTracker::new(),
            registry: Mutex::new(Registry::default()),
        });
        Ok(Self {
            shared,
            writer_task,
        })
    }

    /// The versions of the models serving now.
    pub fn model_versions(&self) -> carebridge_proto::stream::ModelVersions {
        self.shared.models.load().versions()
    }

    /// `GET /v1/stream`.
    pub fn router(&self) -> Router {
        Router::new()
            .route("/v1/stream", get(stream))
            .with_state(self.shared.clone())
    }

    /// After shutdown: waits for sessions to finish their windows and alerts, then writes the
    /// remaining results (each bounded by `shutdown_grace_s`).
    pub async fn drain(self) {
        let grace = Duration::from_secs_f64(self.shared.config.shutdown_grace_s);
        self.shared.tracker.close();
        if tokio::time::timeout(grace, self.shared.tracker.wait())
            .await
            .is_err()
        {
            tracing::warn!("sessions still running after the shutdown grace");
        }
        let left = tokio::time::timeout(grace, self.shared.writer.flush())
            .await
            .unwrap_or(usize::MAX);
        if left > 0 {
            tracing::error!(rows = left, "results not written before shutdown");
        }
        let Recognizer {
            shared,
            writer_task,
        } = self;
        drop(shared);
        let _ = tokio::time::timeout(grace, writer_task).await;
    }
}

fn refuse(status: StatusCode, code: ErrorCode, message: &str) -> Response {
    (status, Json(ErrorBody::new(code, message))).into_response()
}

/// Authenticates the robot before the upgrade (missing, wrong and revoked tokens get 401, 403
/// and 410), checks its session limit, then hands the socket to a session.
async fn stream(
    State(shared): State<Arc<Shared>>,
    headers: HeaderMap,
    upgrade: Result<WebSocketUpgrade, axum::extract::ws::rejection::WebSocketUpgradeRejection>,
) -> Response {
    let token = headers
        .get(axum::http::header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "));
    let Some(token) = token else {
        return refuse(
            StatusCode::UNAUTHORIZED,
            ErrorCode::Unauthorized,
            "send Authorization: Bearer <robot token>",
        );
    };
    let wrong = || {
        refuse(
            StatusCode::FORBIDDEN,
            ErrorCode::Forbidden,
            "this token is not valid",
        )
    };
    let Some((robot_id, secret)) = carebridge_service_kit::tokens::parse_robot_token(token) else {
        return wrong();
    };
    let record = match shared.store.robot(robot_id).await {
        Ok(Some(r)) => r,
        Ok(None) => return wrong(),
        Err(e) => {
            tracing::warn!(error = %e, "robot lookup failed");
            return refuse(
                StatusCode::SERVICE_UNAVAILABLE,
                ErrorCode::Unavailable,
                "the store is unavailable; retry shortly",
            );
        }
    };
    if !carebridge_service_kit::tokens::secret_matches(secret, &record.token_hash) {
        return wrong();
    }
    if record.robot.revoked {
        return refuse(
            StatusCode::GONE,
            ErrorCode::Revoked,
            "this robot's token was revoked",
        );
    }
    let Some(person_id) = record.robot.person_id else {
        return refuse(
            StatusCode::CONFLICT,
            ErrorCode::Conflict,
            "this robot is not assigned to a person yet",
        );
    };
    let upgrade = match upgrade {
        Ok(u) => u,
        Err(rejection) => return rejection.into_response(),
    };
    let max = shared.config.limits.max_sessions_per_robot;
    {
        let mut reg = shared.registry();
        let n = reg.per_robot.entry(robot_id).or_insert(0);
        if *n >= max {
            return refuse(
                StatusCode::TOO_MANY_REQUESTS,
                ErrorCode::TooManyRequests,
                &format!("this robot already has {max} sessions open"),
            );
        }
        *n += 1;
    }
    let guard = SessionGuard {
        shared: shared.clone(),
        robot: robot_id,
    };
    let native = headers
        .get(axum::http::header::SEC_WEBSOCKET_PROTOCOL)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.split(',').any(|p| p.trim() == SUBPROTOCOL));
    let protocol = if native {
        Protocol::Native
    } else {
        Protocol::Rosbridge {
            subscribed: false,
            hello_sent: false,
        }
    };
    let robot = RobotInfo {
        id: robot_id,
        name: record.robot.name,
        person_id,
    };
    let limit = shared.config.limits.max_message_bytes;
    let tracker = shared.tracker.clone();
    upgrade
        .protocols([SUBPROTOCOL])
        .max_message_size(limit)
        .max_frame_size(limit)
        // Frames are about a kilobyte: a small read buffer saves zeroing 128 KiB per read.
        .read_buffer_size(READ_BUFFER_BYTES)
        .on_upgrade(move |socket| {
            tracker.track_future(session::run(socket, shared, robot, protocol, guard))
        })
}
