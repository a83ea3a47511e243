//! `hello`: a new session, or a resumed one (handed over by this process's connection that had
//! it, parked here, or rebuilt from the store when another process had it, taking over its
//! open alerts), then the welcome.

use super::{ActiveSession, Actor, Phase};
use crate::session::alerts;
use crate::session::frames::{refusal, skeleton_model};
use crate::session::state::SessionState;
use carebridge_proto::stream::{Hello, ServerMessage, StreamError, Welcome};
use carebridge_proto::ErrorCode;
use uuid::Uuid;

/// The furthest a `hello.floor_y` may be from the camera (metres).
pub const MAX_FLOOR_Y_M: f64 = 10.0;

impl Actor {
    /// `hello`: opens a new session, or resumes one (from this process, or from the store when
    /// another process had it), then welcomes the robot.
    pub(super) async fn on_hello(&mut self, hello: Hello) -> Result<(), StreamError> {
        if !hello.fps.is_finite() || hello.fps <= 0.0 || hello.fps > 240.0 {
            return Err(StreamError {
                error: carebridge_proto::ErrorBody::validation(
                    "fps",
                    format!("fps must be in (0, 240], got {}", hello.fps),
                ),
                seq: None,
            });
        }
        if let Some(y) = hello
            .floor_y
            .filter(|y| !(y.is_finite() && y.abs() <= MAX_FLOOR_Y_M))
        {
            return Err(StreamError {
                error: carebridge_proto::ErrorBody::validation(
                    "floor_y",
                    format!("floor_y must be within ±{MAX_FLOOR_Y_M} m, got {y}"),
                ),
                seq: None,
            });
        }
        let skeleton = skeleton_model(hello.skeleton);
        let now = carebridge_service_kit::now_ms();
        let store = self.conn.shared.store.clone();
        let (state, resumed) = match hello.resume {
            Some(id) => {
                let stored = store
                    .stream_session(id)
                    .await
                    .map_err(|e| unavailable(&e))?;
                let stored = match stored {
                    Some(s) if s.robot_id == self.conn.robot.id => s,
                    _ => {
                        return Err(refusal(
                            ErrorCode::UnknownSession,
                            format!("session {id} is not one of this robot's"),
                            None,
                        ))
                    }
                };
                let parked = self.conn.shared.take_session(id).await;
                let state = match parked {
                    Some(state) if state.skeleton == skeleton => state,
                    _ => {
                        let mut state = self.new_state(id, skeleton, &hello);
                        state.clock_offset_ms = stored.clock_offset_ms;
                        // the camera's up as this session found it (kept on the robot's
                        // record), unless the robot vouches for its frame; a new session
                        // starts fresh: the robot may have been set up anew since
                        if let (None, Some(camera)) = (hello.floor_y, &self.conn.robot.camera) {
                            state.start_from_camera(camera);
                        }
                        // resumed on another replica: take over its open alerts
                        let open = store
                            .session_open_alerts(id)
                            .await
                            .map_err(|e| unavailable(&e))?;
                        alerts::take_over(&mut state, &open, &self.conn.shared.config);
                        state
                    }
                };
                store
                    .end_stream_session(id, None)
                    .await
                    .map_err(|e| unavailable(&e))?;
                (state, true)
            }
            None => {
                let id = Uuid::now_v7();
                store
                    .open_stream_session(id, self.conn.robot.id, skeleton.name(), now)
                    .await
                    .map_err(|e| unavailable(&e))?;
                (self.new_state(id, skeleton, &hello), false)
            }
        };
        let mut state = state;
        state.posture_every_frame = hello.posture_every_frame;
        let session = state.id;
        self.conn
            .shared
            .register_live(session, self.conn.takeover.clone());
        let alerts = self.conn.start_alerts();
        self.phase = Phase::Active(Box::new(ActiveSession { state, alerts }));
        let _ = store.touch_robot(self.conn.robot.id, now).await;
        let models = self.conn.shared.models.load();
        self.conn.send(&ServerMessage::Welcome(Welcome {
            session,
            resumed,
            models: models.versions(),
            limits: self.conn.shared.config.limits.clone(),
        }));
        Ok(())
    }

    fn new_state(
        &self,
        id: Uuid,
        skeleton: carebridge_har::SkeletonModel,
        hello: &Hello,
    ) -> SessionState {
        SessionState::new(id, skeleton, hello, &self.conn.shared.config)
    }
}

fn unavailable(e: &carebridge_store::StoreError) -> StreamError {
    tracing::warn!(error = %e, "store error during hello");
    refusal(
        ErrorCode::Unavailable,
        "the store is unavailable; retry hello shortly",
        None,
    )
}
