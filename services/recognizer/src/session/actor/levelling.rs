//! The camera's up in a live session: every body teaches the session's up estimate; when what
//! is done to the frames changes, what was learnt in the old frame restarts, the robot is told
//! (`levelled`) and the robot's record keeps what was found, so that a session resumed after a
//! restart starts from it ([`crate::session::state::SessionState::start_from_camera`]).

use super::Live;
use carebridge_har::fall::FallMonitor;
use carebridge_har::level::{Levelling, UpDecision};
use carebridge_har::Skeleton;
use carebridge_proto::rest::RobotCamera;
use carebridge_proto::stream::{Levelled, ServerMessage};

impl Live<'_> {
    /// The frame's bodies in a level frame: each teaches the camera's up estimate (as sent);
    /// on a frame where what is done to the frames changes (found off level, or level again),
    /// the floor is learnt again from the body that decided it, the fall histories learnt in
    /// the old frame restart (not a body's open alert), the frames kept for windows are turned
    /// to the new frame and the robot is told;
    /// from then on every body is turned as decided.
    pub(super) fn levelled(
        &mut self,
        seq: u64,
        t: f64,
        bodies: Vec<(u32, Skeleton)>,
        legs_tracked: &[bool],
    ) -> Vec<(u32, Skeleton)> {
        let fall = self.conn.shared.config.fall;
        if std::mem::take(&mut self.session.state.up_untold) {
            // resumed levelled from the robot's record: told with the first frame
            if let UpDecision::Levelled(l) = self.session.state.up.decision() {
                self.tell(seq, t, &l, true);
            }
        }
        for (i, (_, s)) in bodies.iter().enumerate() {
            let legs = legs_tracked.get(i).copied().unwrap_or(false);
            let state = &mut self.session.state;
            let before = state.up.decision();
            let change = state.up.observe(s, legs);
            let after = state.up.decision();
            if let (true, Some(found)) = (after != before, after.found()) {
                self.keep_camera(&found, matches!(after, UpDecision::Levelled(_)));
            }
            let Some(change) = change else {
                continue;
            };
            let state = &mut self.session.state;
            let Some(found) = change.found() else {
                continue;
            };
            // learnt again from this body, which stands straight (it decided the change)
            state.floor = state.floor.restarted_on(&change.level(s));
            for b in state
                .bodies
                .values_mut()
                .filter(|b| b.fall.level().is_none())
            {
                b.fall = FallMonitor::new(&fall);
            }
            // the frames kept for windows (and for a lost joint's last pose) turn with them
            for (_, kept) in state.frames.iter_mut() {
                *kept = kept
                    .iter()
                    .map(|(id, s)| (*id, change.level(&before.unlevel(s)).into_owned()))
                    .collect::<Vec<_>>()
                    .into();
            }
            let turned = matches!(change, UpDecision::Levelled(_));
            tracing::info!(
                session = %state.id,
                tilt_deg = found.tilt_deg,
                turned,
                "the frames' up found anew"
            );
            self.tell(seq, t, &found, turned);
        }
        match self.session.state.up.decision() {
            UpDecision::Levelled(l) => bodies
                .into_iter()
                .map(|(id, s)| (id, l.skeleton(&s)))
                .collect(),
            UpDecision::Learning | UpDecision::Level(_) => bodies,
        }
    }

    fn tell(&self, seq: u64, t: f64, found: &Levelling, turned: bool) {
        self.conn.send(&ServerMessage::Levelled(Levelled {
            seq,
            t,
            tilt_deg: found.tilt_deg,
            up: found.up,
            turned,
        }));
    }

    /// Keeps what was found on the robot's record, off the frame path (one write per decision,
    /// at most one per 150 frames); a failed write only costs a resumed session its head start.
    fn keep_camera(&self, found: &Levelling, turned: bool) {
        let camera = RobotCamera {
            tilt_deg: found.tilt_deg,
            up: found.up,
            turned,
            found_at: carebridge_service_kit::now_ms(),
        };
        let (store, robot) = (self.conn.shared.store.clone(), self.conn.robot.id);
        self.conn.shared.tracker.spawn(async move {
            if let Err(e) = store.set_robot_camera(robot, &camera).await {
                tracing::warn!(robot, error = %e, "could not keep the camera's up on the robot's record");
            }
        });
    }
}
