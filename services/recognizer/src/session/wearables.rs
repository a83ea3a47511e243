//! A session's wearables (thesis ch. 7): each sensor's recent samples, where it is worn and the
//! body wearing it; the checks of an `imu` batch (size, values, order, the number of sensors,
//! the clock skew against the skeleton stream) and the conversion from the wire's units
//! (m/s², rad/s, as ROS `sensor_msgs/Imu`) to the recognition's (g, deg/s).

use super::frames::refusal;
use carebridge_har::inertial::ImuSample;
use carebridge_proto::stream::{Imu, StreamError, StreamLimits, WornAt};
use carebridge_proto::ErrorCode;
use std::collections::{BTreeMap, VecDeque};

/// Standard gravity, m/s² per g.
pub const STANDARD_GRAVITY: f64 = 9.806_65;
/// The longest sensor id.
pub const MAX_SENSOR_ID: usize = 64;
/// Accelerations beyond this (m/s², about 50 g) or angular velocities beyond this (rad/s, about
/// 11,500 deg/s) are not a body's: refused as `invalid_field`.
pub const MAX_ACCEL: f64 = 500.0;
pub const MAX_GYRO: f64 = 200.0;

/// One wearable of a session.
#[derive(Debug, Clone)]
pub struct Wearable {
    pub worn: WornAt,
    /// The tracked body wearing it, once known.
    pub body: Option<u32>,
    /// Its recent samples (g, deg/s), oldest first, at most `keep_s` seconds of them.
    pub samples: VecDeque<ImuSample>,
    /// Robot time of the end of the last window it answered in (skeleton-led or its own).
    pub last_window_t: f64,
}

impl Wearable {
    /// The latest sample's time.
    pub fn last_t(&self) -> Option<f64> {
        self.samples.back().map(|s| s.t)
    }

    /// The samples within `[from, to]`.
    pub fn between(&self, from: f64, to: f64) -> Vec<ImuSample> {
        self.samples
            .iter()
            .filter(|s| s.t >= from && s.t <= to)
            .copied()
            .collect()
    }
}

/// The clocks of the two streams against the server's: the robot time of the latest message
/// minus the server time it arrived at (seconds on the session's monotonic clock). Their
/// difference is the skew between the wearable's clock and the camera's, whatever the network
/// delay and however long ago the last frame came.
#[derive(Debug, Clone, Copy, Default)]
pub struct ClockLead {
    pub frames: Option<f64>,
}

/// A session's wearables by sensor id.
#[derive(Debug, Clone, Default)]
pub struct Wearables {
    pub by_sensor: BTreeMap<String, Wearable>,
    pub lead: ClockLead,
}

/// An accepted batch: which sensor, and its samples in the recognition's units.
#[derive(Debug)]
pub struct AcceptedBatch {
    pub sensor: String,
    pub samples: Vec<ImuSample>,
}

impl Wearables {
    /// The wearable a body wears, if any.
    pub fn worn_by(&self, body: u32) -> Option<&Wearable> {
        self.by_sensor.values().find(|w| w.body == Some(body))
    }

    /// Whether `body` wears a wearable whose last sample is at most `timeout_s` before `t`.
    pub fn still_sending_on(&self, body: u32, t: f64, timeout_s: f64) -> bool {
        self.worn_by(body)
            .and_then(|w| w.last_t())
            .is_some_and(|lt| t - lt <= timeout_s)
    }

    /// Checks a batch: `now_s` is the server's time it arrived (the session's monotonic clock),
    /// `sole_body` the only body of the latest frame, if there is exactly one. On success the
    /// samples are kept (and older ones beyond `keep_s` forgotten), the body assignment updated,
    /// and the converted samples returned.
    pub fn accept(
        &mut self,
        msg: Imu,
        limits: &StreamLimits,
        now_s: f64,
        sole_body: Option<u32>,
        keep_s: f64,
    ) -> Result<AcceptedBatch, StreamError> {
        let seq = Some(msg.seq);
        let invalid = |m: String| refusal(ErrorCode::InvalidField, m, seq);
        if msg.sensor.is_empty() || msg.sensor.chars().count() > MAX_SENSOR_ID {
            return Err(invalid(format!(
                "sensor: an id of 1 to {MAX_SENSOR_ID} characters"
            )));
        }
        if msg.samples.is_empty() {
            return Err(invalid("samples: a batch has at least one sample".into()));
        }
        if msg.samples.len() > limits.max_imu_batch {
            return Err(refusal(
                ErrorCode::BatchTooLarge,
                format!(
                    "{} samples in one batch; the limit is {} (max_imu_batch)",
                    msg.samples.len(),
                    limits.max_imu_batch
                ),
                seq,
            ));
        }
        let known = self.by_sensor.get(&msg.sensor);
        if known.is_none() && self.by_sensor.len() >= limits.max_wearables {
            return Err(refusal(
                ErrorCode::TooManyWearables,
                format!(
                    "sensor {:?} would be wearable {} of this session; the limit is {} (max_wearables)",
                    msg.sensor,
                    self.by_sensor.len() + 1,
                    limits.max_wearables
                ),
                seq,
            ));
        }
        let mut previous = known.and_then(Wearable::last_t);
        let mut samples = Vec::with_capacity(msg.samples.len());
        for (i, s) in msg.samples.iter().enumerate() {
            let values = s.accel.iter().chain(&s.gyro);
            if !s.t.is_finite() || values.clone().any(|v| !v.is_finite()) {
                return Err(invalid(format!(
                    "samples[{i}]: a value is not a finite number"
                )));
            }
            if s.accel.iter().any(|a| a.abs() > MAX_ACCEL)
                || s.gyro.iter().any(|g| g.abs() > MAX_GYRO)
            {
                return Err(invalid(format!(
                    "samples[{i}]: beyond ±{MAX_ACCEL} m/s² or ±{MAX_GYRO} rad/s (the units are m/s² and rad/s)"
                )));
            }
            if let Some(p) = previous {
                if s.t <= p {
                    return Err(refusal(
                        ErrorCode::TimeBackwards,
                        format!(
                            "samples[{i}] at {} s is not after the sensor's previous sample ({p} s)",
                            s.t
                        ),
                        seq,
                    ));
                }
            }
            previous = Some(s.t);
            samples.push(ImuSample {
                t: s.t,
                acc: s.accel.map(|a| a / STANDARD_GRAVITY),
                gyro: s.gyro.map(f64::to_degrees),
            });
        }
        let last_t = samples.last().map_or(0.0, |s| s.t);
        if let Some(frames) = self.lead.frames {
            let skew = (last_t - now_s) - frames;
            if skew.abs() > limits.max_clock_skew_s {
                return Err(refusal(
                    ErrorCode::ClockSkew,
                    format!(
                        "the wearable's clock is {skew:+.2} s off the skeleton frames'; the limit is {} s (max_clock_skew_s): stamp both with the robot's clock",
                        limits.max_clock_skew_s
                    ),
                    seq,
                ));
            }
        }
        let wearable = self
            .by_sensor
            .entry(msg.sensor.clone())
            .or_insert_with(|| Wearable {
                worn: msg.worn,
                body: None,
                samples: VecDeque::new(),
                last_window_t: f64::NEG_INFINITY,
            });
        wearable.worn = msg.worn;
        if let Some(body) = msg.body.or(wearable.body).or(sole_body) {
            // one body, one wearable of a placement: a new assignment takes it from another
            if msg.body.is_some() {
                for (id, w) in self.by_sensor.iter_mut() {
                    if *id != msg.sensor && w.body == Some(body) && w.worn == msg.worn {
                        w.body = None;
                    }
                }
            }
            if let Some(w) = self.by_sensor.get_mut(&msg.sensor) {
                w.body = Some(body);
            }
        }
        if let Some(w) = self.by_sensor.get_mut(&msg.sensor) {
            w.samples.extend(samples.iter().copied());
            while w.samples.front().is_some_and(|s| s.t < last_t - keep_s) {
                w.samples.pop_front();
            }
        }
        Ok(AcceptedBatch {
            sensor: msg.sensor,
            samples,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use carebridge_proto::stream::ImuSample as WireSample;

    fn batch(sensor: &str, body: Option<u32>, t0: f64, n: usize) -> Imu {
        Imu {
            seq: 1,
            sensor: sensor.into(),
            worn: WornAt::RightWrist,
            body,
            samples: (0..n)
                .map(|i| WireSample {
                    t: t0 + i as f64 * 0.02,
                    accel: [0.0, 0.0, STANDARD_GRAVITY],
                    gyro: [std::f64::consts::PI, 0.0, 0.0],
                })
                .collect(),
        }
    }

    fn code(r: Result<AcceptedBatch, StreamError>) -> ErrorCode {
        r.map(|_| ()).unwrap_err().error.code
    }

    #[test]
    fn units_are_converted_and_old_samples_forgotten() {
        let mut w = Wearables::default();
        let limits = StreamLimits::default();
        let got = w
            .accept(batch("w1", Some(3), 0.0, 50), &limits, 0.0, None, 2.0)
            .unwrap();
        assert!((got.samples[0].acc[2] - 1.0).abs() < 1e-12, "m/s² to g");
        assert!(
            (got.samples[0].gyro[0] - 180.0).abs() < 1e-9,
            "rad/s to deg/s"
        );
        for k in 1..5 {
            w.accept(
                batch("w1", None, k as f64, 50),
                &limits,
                k as f64,
                None,
                2.0,
            )
            .unwrap();
        }
        let kept = &w.by_sensor["w1"].samples;
        let span = kept.back().unwrap().t - kept.front().unwrap().t;
        assert!(span <= 2.0 + 1e-9, "kept {span} s");
        assert_eq!(w.by_sensor["w1"].body, Some(3), "the assignment sticks");
    }

    #[test]
    fn every_limit_is_refused_with_its_own_code() {
        let limits = StreamLimits::default();
        let mut w = Wearables::default();
        assert_eq!(
            code(w.accept(
                batch("w", None, 0.0, limits.max_imu_batch + 1),
                &limits,
                0.0,
                None,
                8.0
            )),
            ErrorCode::BatchTooLarge
        );
        assert!(w.by_sensor.is_empty(), "a refused batch keeps nothing");
        for i in 0..limits.max_wearables {
            w.accept(
                batch(&format!("w{i}"), None, 0.0, 2),
                &limits,
                0.0,
                None,
                8.0,
            )
            .unwrap();
        }
        assert_eq!(
            code(w.accept(batch("one-more", None, 0.0, 2), &limits, 0.0, None, 8.0)),
            ErrorCode::TooManyWearables
        );
        assert_eq!(
            code(w.accept(batch("w0", None, 0.0, 2), &limits, 0.1, None, 8.0)),
            ErrorCode::TimeBackwards,
            "samples older than the sensor's last one"
        );
        let mut bad = batch("w0", None, 5.0, 2);
        bad.samples[1].accel[0] = f64::NAN;
        assert_eq!(
            code(w.accept(bad, &limits, 5.0, None, 8.0)),
            ErrorCode::InvalidField
        );
        let mut g = batch("w0", None, 5.0, 2);
        g.samples[0].gyro[1] = 1000.0; // deg/s sent as rad/s
        assert_eq!(
            code(w.accept(g, &limits, 5.0, None, 8.0)),
            ErrorCode::InvalidField
        );
        assert_eq!(
            code(w.accept(batch("", None, 5.0, 2), &limits, 5.0, None, 8.0)),
            ErrorCode::InvalidField
        );
    }

    #[test]
    fn clock_skew_is_measured_against_arrival_not_against_the_last_frame() {
        let limits = StreamLimits::default();
        let mut w = Wearables::default();
        // frames stamped 100 s ahead of the server's clock
        w.lead.frames = Some(100.0);
        // ten seconds later, with no frame since: a wearable on the same clock is fine
        w.accept(batch("w", None, 110.0, 2), &limits, 10.0, None, 8.0)
            .unwrap();
        // a wearable on its own clock (starting at 0) is not
        assert_eq!(
            code(w.accept(batch("x", None, 12.0, 2), &limits, 12.0, None, 8.0)),
            ErrorCode::ClockSkew
        );
        // within the limit either way
        w.accept(batch("y", None, 120.0 + 0.9, 2), &limits, 20.0, None, 8.0)
            .unwrap();
        assert_eq!(
            code(w.accept(batch("z", None, 120.0 - 1.1, 2), &limits, 20.0, None, 8.0)),
            ErrorCode::ClockSkew
        );
    }

    #[test]
    fn a_wearable_goes_to_the_named_body_else_the_only_one() {
        let limits = StreamLimits::default();
        let mut w = Wearables::default();
        w.accept(batch("a", None, 0.0, 2), &limits, 0.0, None, 8.0)
            .unwrap();
        assert_eq!(
            w.by_sensor["a"].body, None,
            "two bodies in view: not guessed"
        );
        w.accept(batch("a", None, 1.0, 2), &limits, 1.0, Some(7), 8.0)
            .unwrap();
        assert_eq!(w.by_sensor["a"].body, Some(7), "the only body in view");
        w.accept(batch("a", None, 2.0, 2), &limits, 2.0, Some(8), 8.0)
            .unwrap();
        assert_eq!(w.by_sensor["a"].body, Some(7), "kept once known");
        w.accept(batch("b", Some(7), 0.0, 2), &limits, 0.0, None, 8.0)
            .unwrap();
        assert_eq!(
            (w.by_sensor["a"].body, w.by_sensor["b"].body),
            (None, Some(7)),
            "a new wrist sensor named for body 7 replaces the old one"
        );
        assert!(w.worn_by(7).is_some_and(|x| x.last_t() == Some(0.02)));
    }
}
