//! The recognizer as a service: [`Recognizer::start`] (models, pools, writer, model watcher),
//! its router (`GET /v1/stream`: the robot authenticated before the upgrade) and its drain.

use crate::config::RecognizerConfig;
use crate::error::RecognizerError;
use crate::metrics::RecognizerMetrics;
use crate::models::{self, ModelHandle};
use crate::pool::{InferencePool, PoolPriority};
use crate::protocol::Protocol;
use crate::session::{self, RobotInfo};
use crate::shared::{Registry, SessionGuard, Shared};
use crate::writer::{ResultWriter, WriterLimits};
use crate::READ_BUFFER_BYTES;
use axum::extract::ws::WebSocketUpgrade;
use axum::extract::State;
use axum::http::{HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::{Json, Router};
use carebridge_proto::stream::SUBPROTOCOL;
use carebridge_proto::{ErrorBody, ErrorCode};
use carebridge_store::Store;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;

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

    /// A handle to flush the result writer (tests wait on it instead of a batch interval); it
    /// does not keep the writer alive past the drain.
    pub fn writer_flush(&self) -> crate::writer::FlushHandle {
        self.shared.writer.flush_handle()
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
        Protocol::rosbridge()
    };
    let robot = RobotInfo {
        id: robot_id,
        name: record.robot.name,
        person_id,
        camera: record.robot.camera,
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
