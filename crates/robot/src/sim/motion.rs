//! The simulated robot's body: a unicycle that integrates `/cmd_vel` into its pose, with its
//! own watchdog (the robot stops by itself when commands stop, whatever the cloud does).

use std::time::{Duration, Instant};

/// Where the robot is and what it is doing.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SimState {
    /// Metres, in the odometry frame.
    pub x: f64,
    pub y: f64,
    /// Heading, radians counter-clockwise, -π to π.
    pub theta: f64,
    /// The velocity being applied now.
    pub linear_x: f64,
    pub angular_z: f64,
    /// Velocity commands received.
    pub commands: u64,
    /// Times the robot's own watchdog stopped it.
    pub watchdog_stops: u64,
}

/// The integrator.
#[derive(Debug)]
pub struct Motion {
    state: SimState,
    watchdog: Duration,
    last_command: Option<Instant>,
    last_step: Instant,
}

impl Motion {
    pub fn new(watchdog: Duration, now: Instant) -> Self {
        Self {
            state: SimState::default(),
            watchdog,
            last_command: None,
            last_step: now,
        }
    }

    pub fn state(&self) -> SimState {
        self.state
    }

    /// A new velocity from `/cmd_vel`, applied from `now`.
    pub fn command(&mut self, linear_x: f64, angular_z: f64, now: Instant) {
        self.step(now);
        self.state.linear_x = linear_x;
        self.state.angular_z = angular_z;
        self.state.commands += 1;
        self.last_command = Some(now);
    }

    /// Advances the pose to `now`; past the watchdog, the robot stops where it got to then.
    pub fn step(&mut self, now: Instant) {
        if let Some(last) = self.last_command {
            let expiry = last + self.watchdog;
            if now >= expiry && self.moving() {
                self.integrate(expiry);
                self.state.linear_x = 0.0;
                self.state.angular_z = 0.0;
                self.state.watchdog_stops += 1;
            }
        }
        self.integrate(now);
    }

    fn moving(&self) -> bool {
        self.state.linear_x != 0.0 || self.state.angular_z != 0.0
    }

    fn integrate(&mut self, until: Instant) {
        let dt = until
            .saturating_duration_since(self.last_step)
            .as_secs_f64();
        self.last_step = self.last_step.max(until);
        let (v, w, th) = (self.state.linear_x, self.state.angular_z, self.state.theta);
        if w.abs() < 1e-9 {
            self.state.x += v * th.cos() * dt;
            self.state.y += v * th.sin() * dt;
        } else {
            let th2 = th + w * dt;
            self.state.x += v / w * (th2.sin() - th.sin());
            self.state.y -= v / w * (th2.cos() - th.cos());
        }
        let th = self.state.theta + w * dt;
        self.state.theta =
            (th + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn driving_straight_then_turning_lands_where_geometry_says() {
        let t0 = Instant::now();
        let mut m = Motion::new(Duration::from_millis(500), t0);
        m.command(0.5, 0.0, t0);
        m.step(t0 + Duration::from_millis(400));
        assert!((m.state().x - 0.2).abs() < 1e-9);
        // A quarter turn on a circle of radius v/w = 1 m.
        let t1 = t0 + Duration::from_millis(400);
        m.command(0.5, 0.5, t1);
        let quarter = Duration::from_secs_f64(std::f64::consts::FRAC_PI_2 / 0.5);
        // Keep commanding so the watchdog does not stop it.
        let mut t = t1;
        while t + Duration::from_millis(100) < t1 + quarter {
            t += Duration::from_millis(100);
            m.command(0.5, 0.5, t);
        }
        m.step(t1 + quarter);
        let s = m.state();
        assert!((s.x - 1.2).abs() < 1e-6, "{s:?}");
        assert!((s.y - 1.0).abs() < 1e-6, "{s:?}");
        assert!((s.theta - std::f64::consts::FRAC_PI_2).abs() < 1e-6);
    }

    #[test]
    fn the_watchdog_stops_the_robot_where_it_was_when_commands_stopped() {
        let t0 = Instant::now();
        let mut m = Motion::new(Duration::from_millis(500), t0);
        m.command(1.0, 0.0, t0);
        m.step(t0 + Duration::from_secs(3));
        let s = m.state();
        assert!(
            (s.x - 0.5).abs() < 1e-9,
            "moved only until the watchdog: {s:?}"
        );
        assert_eq!((s.linear_x, s.angular_z), (0.0, 0.0));
        assert_eq!(s.watchdog_stops, 1);
        m.step(t0 + Duration::from_secs(4));
        assert_eq!(
            m.state().watchdog_stops,
            1,
            "a stopped robot is not stopped again"
        );
    }
}
