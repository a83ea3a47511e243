//! What the hub tells the robot to do: the lease holder's commands, clamped to the robot's
//! speed limits (a command that is not a number stops the robot), and zero velocity when it
//! must stop.

use super::Hub;
use crate::link::CommandOut;
use crate::metrics::StopReason;
use carebridge_proto::teleop::Command;
use carebridge_proto::ErrorCode;
use tokio::time::Instant;

impl Hub {
    pub(super) fn on_command(&mut self, viewer: u64, cmd: Command, received: Instant) {
        if self.holder != Some(viewer) {
            let msg = match self.holder {
                Some(h) => format!("{} holds the lease; commands are theirs", self.name_of(h)),
                None => "take the lease first: {\"type\":\"lease\",\"action\":\"take\"}".into(),
            };
            self.tell(viewer, ErrorCode::LeaseHeld, msg);
            return;
        }
        self.holder_seen = Instant::now();
        if let Some(v) = self.viewers.get_mut(&viewer) {
            v.echo_t = Some(cmd.t);
        }
        if !cmd.linear_x.is_finite() || !cmd.angular_z.is_finite() {
            self.stop(StopReason::Invalid);
            self.tell(
                viewer,
                ErrorCode::InvalidField,
                format!("command {}: velocities must be numbers; stopped", cmd.seq),
            );
            return;
        }
        let (lin, ang) = (
            clamp(cmd.linear_x, self.limits.linear_mps),
            clamp(cmd.angular_z, self.limits.angular_rps),
        );
        let stop = lin == 0.0 && ang == 0.0;
        if !stop && !self.commands_budget.take() {
            let max = self.config.max_commands_per_second;
            self.tell(
                viewer,
                ErrorCode::RateLimited,
                format!("command {}: more than {max} commands per second", cmd.seq),
            );
            return;
        }
        if !self.online {
            let told = self
                .viewers
                .get_mut(&viewer)
                .map(|v| std::mem::replace(&mut v.told_offline, true));
            if told == Some(false) {
                self.tell(
                    viewer,
                    ErrorCode::RobotOffline,
                    "the robot has no tunnel open; commands wait for it to come back".into(),
                );
            }
            return;
        }
        self.send(lin, ang, Some(received));
    }

    pub(super) fn moving(&self) -> bool {
        self.sent != (0.0, 0.0)
    }

    /// Zero velocity, if the robot was told to move.
    pub(super) fn stop(&mut self, reason: StopReason) {
        if self.moving() {
            self.metrics.stopped(reason);
            self.send(0.0, 0.0, None);
        }
    }

    pub(super) fn send(&mut self, linear_x: f64, angular_z: f64, received: Option<Instant>) {
        self.seq += 1;
        self.sent = (linear_x, angular_z);
        self.command.send_replace(CommandOut {
            seq: self.seq,
            linear_x,
            angular_z,
            received,
        });
    }
}

fn clamp(v: f64, max: f64) -> f64 {
    v.clamp(-max, max)
}
