//! The wearable's batches and the room: an `imu` batch is checked, rate-limited, kept for the
//! windows of the body wearing it, and may start an inertial window of its own while the camera
//! has lost that body; a `location` sets the room the answers report; a `resident` names the
//! body whose episodes are the resident's.

use super::Live;
use crate::session::frames::refusal;
use carebridge_proto::stream::{Imu, Location, Resident, StreamError};
use carebridge_proto::ErrorCode;

/// The longest room name.
pub const MAX_ROOM_NAME: usize = 64;

impl Live<'_> {
    /// One `imu` batch.
    pub(super) fn on_imu(&mut self, msg: Imu) -> Result<(), StreamError> {
        let config = &self.conn.shared.config;
        let limits = &config.limits;
        let n = msg.samples.len();
        // a batch over the size limit is refused (below) before it costs any rate
        if n <= limits.max_imu_batch {
            let count = u32::try_from(n).unwrap_or(u32::MAX);
            if !self.conn.imu_rate.take_n(count) {
                let shed = &mut self.conn.imu_shed;
                if shed.count == 0 {
                    shed.first_seq = msg.seq;
                    shed.since = Some(tokio::time::Instant::now());
                }
                shed.count += n as u64;
                shed.last_seq = msg.seq;
                self.conn
                    .shared
                    .metrics
                    .drops
                    .get_or_create(&vec![("what", "imu_samples"), ("reason", "rate_limit")])
                    .inc_by(n as u64);
                return Ok(());
            }
        }
        let state = &mut self.session.state;
        let sole_body = state
            .frames
            .back()
            .and_then(|(_, bodies)| match bodies.as_ref() {
                [(id, _)] => Some(*id),
                _ => None,
            });
        let now = state.now_s();
        // two windows' worth of samples: enough for the window that is due, whatever the jitter
        let keep_s = 2.0 * config.window_s;
        let accepted = state
            .wearables
            .accept(msg, limits, now, sole_body, keep_s)?;
        self.conn
            .shared
            .metrics
            .imu_samples_in
            .inc_by(accepted.samples.len() as u64);
        self.schedule_wearable_window(&accepted.sensor);
        Ok(())
    }

    /// One `location`: the room the following answers report.
    pub(super) fn on_location(&mut self, msg: Location) -> Result<(), StreamError> {
        let room = msg.room.trim();
        if room.is_empty() || room.chars().count() > MAX_ROOM_NAME || !msg.t.is_finite() {
            return Err(refusal(
                ErrorCode::InvalidField,
                format!("room: a name of 1 to {MAX_ROOM_NAME} characters, at a finite time t"),
                None,
            ));
        }
        self.session.state.room = Some(room.to_string());
        Ok(())
    }

    /// One `resident`: the body the robot says is the person it looks after (or, with none,
    /// that it no longer knows). Episodes of every body follow it from their next answer.
    pub(super) fn on_resident(&mut self, msg: Resident) {
        self.session.state.resident = msg.body;
    }
}
