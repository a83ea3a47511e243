//! The thesis's fall rule, kept as the named baseline (`fall.rule = "thesis"`): a state machine
//! over timestamped postures. Lying within 2 s of
//! the last standing raises a warning; lying for more than 10 s after that, an emergency.
//!
//! Beyond the thesis: a posture change counts only once it has lasted `debounce_s` seconds
//! without interruption (flicker of a few frames is ignored; the change is dated from its first
//! frame); a lying posture reached through a *stable* sitting one (sitting for at least
//! `debounce_s`) is lying down, not falling, when `sitting_first_is_not_a_fall` (the default:
//! real lie-down-on-sofa recordings go standing → sitting → lying within 2 s, falls pass through
//! sitting-like frames only for a moment); lost tracking (`None`) neither raises nor clears an alert,
//! but an alert already raised keeps escalating while the person is out of sight; getting up
//! (standing or sitting, debounced) clears it; thresholds are per detector, so per person.

use super::{FallEvent, FallLevel, WarningCause};
use crate::posture::Posture;
use serde::{Deserialize, Serialize};

/// Thresholds of the thesis's fall rule.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FallParams {
    /// A lying posture that starts less than this many seconds after the last standing one is a
    /// fall (thesis: 2 s).
    pub warning_window_s: f64,
    /// A fall whose lying lasts longer than this is an emergency (thesis: 10 s).
    pub emergency_after_s: f64,
    /// Seconds a new posture must last, uninterrupted, before it counts.
    pub debounce_s: f64,
    /// Lying that follows a stable sitting posture is not a fall.
    pub sitting_first_is_not_a_fall: bool,
}

impl Default for FallParams {
    fn default() -> Self {
        Self {
            warning_window_s: 2.0,
            emergency_after_s: 10.0,
            debounce_s: 0.5,
            sitting_first_is_not_a_fall: true,
        }
    }
}

/// Fall detector for one tracked body.
#[derive(Debug, Clone)]
pub struct FallDetector {
    params: FallParams,
    stable: Option<Posture>,
    candidate: Option<(Posture, f64)>,
    last_standing_t: Option<f64>,
    lying_since: Option<f64>,
    level: Option<FallLevel>,
    last_t: f64,
}

impl FallDetector {
    /// A detector with the given thresholds.
    pub fn new(params: FallParams) -> Self {
        Self {
            params,
            stable: None,
            candidate: None,
            last_standing_t: None,
            lying_since: None,
            level: None,
            last_t: f64::NEG_INFINITY,
        }
    }

    /// A detector already at warning for a body lying since `onset` (see
    /// `FallMonitor::resumed_warning`).
    pub fn resumed_warning(params: FallParams, onset: f64) -> Self {
        let mut d = Self::new(params);
        d.stable = Some(Posture::Lying);
        d.lying_since = Some(onset);
        d.level = Some(FallLevel::Warning);
        d
    }

    /// The current alert level, if any.
    pub fn level(&self) -> Option<FallLevel> {
        self.level
    }

    /// The debounced posture.
    pub fn posture(&self) -> Option<Posture> {
        self.stable
    }

    /// Feed one frame: its time in seconds and its posture (`None`: tracking lost). Frames whose
    /// time goes backwards are ignored.
    pub fn update(&mut self, t: f64, posture: Option<Posture>) -> Option<FallEvent> {
        if !t.is_finite() || t < self.last_t {
            return None;
        }
        self.last_t = t;
        let Some(p) = posture else {
            self.candidate = None;
            return self.escalate(t);
        };
        if Some(p) == self.stable {
            self.candidate = None;
            if p == Posture::Standing {
                self.last_standing_t = Some(t);
            }
            return self.escalate(t);
        }
        let since = match self.candidate {
            Some((c, since)) if c == p => since,
            _ => t,
        };
        self.candidate = Some((p, since));
        if t - since < self.params.debounce_s {
            return self.escalate(t);
        }
        self.candidate = None;
        let previous = self.stable.replace(p);
        match p {
            Posture::Standing | Posture::Sitting => {
                if p == Posture::Standing {
                    self.last_standing_t = Some(t);
                }
                self.lying_since = None;
                self.level.take().map(|_| FallEvent::Cleared { t })
            }
            Posture::Lying => {
                self.lying_since = Some(since);
                if self.level.is_some() {
                    return self.escalate(t);
                }
                let lying_down =
                    self.params.sitting_first_is_not_a_fall && previous == Some(Posture::Sitting);
                match self.last_standing_t {
                    Some(st) if since - st < self.params.warning_window_s && !lying_down => {
                        self.level = Some(FallLevel::Warning);
                        Some(FallEvent::Warning {
                            t: since,
                            cause: WarningCause::AfterStanding {
                                after_s: since - st,
                            },
                        })
                    }
                    _ => None,
                }
            }
        }
    }

    fn escalate(&mut self, t: f64) -> Option<FallEvent> {
        match (self.level, self.lying_since) {
            (Some(FallLevel::Warning), Some(since))
                if t - since > self.params.emergency_after_s =>
            {
                self.level = Some(FallLevel::Emergency);
                Some(FallEvent::Emergency {
                    t,
                    lying_s: t - since,
                })
            }
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use Posture::*;

    /// Run a timeline of (from, to, posture) at 30 fps and collect the events.
    fn run(params: FallParams, spans: &[(f64, f64, Option<Posture>)]) -> Vec<FallEvent> {
        let mut d = FallDetector::new(params);
        let mut out = vec![];
        for &(from, to, p) in spans {
            let mut t = from;
            while t < to - 1e-9 {
                out.extend(d.update(t, p));
                t += 1.0 / 30.0;
            }
        }
        out
    }

    /// Taking over a warning (a session resumed elsewhere): escalates from the onset if the
    /// person stays down, clears if they stand up.
    #[test]
    fn a_resumed_warning_escalates_from_its_onset_or_clears() {
        let p = FallParams::default();
        let mut d = FallDetector::resumed_warning(p, 2.0);
        let mut ev = vec![];
        let mut t = 3.0;
        while t < 14.0 {
            ev.extend(d.update(t, Some(Posture::Lying)));
            t += 1.0 / 30.0;
        }
        assert_eq!(ev.len(), 1, "{ev:?}");
        let FallEvent::Emergency { t, .. } = ev[0] else {
            panic!("{ev:?}")
        };
        assert!((t - (2.0 + p.emergency_after_s)).abs() < 0.1, "{t}");
        let mut d = FallDetector::resumed_warning(p, 2.0);
        let mut ev = vec![];
        let mut t = 3.0;
        while t < 6.0 {
            ev.extend(d.update(t, Some(Posture::Standing)));
            t += 1.0 / 30.0;
        }
        assert!(
            matches!(ev.as_slice(), [FallEvent::Cleared { .. }]),
            "{ev:?}"
        );
    }

    #[test]
    fn a_fall_warns_then_escalates_after_ten_seconds() {
        let ev = run(
            FallParams::default(),
            &[
                (0.0, 5.0, Some(Standing)),
                (5.0, 5.3, Some(Sitting)),
                (5.3, 20.0, Some(Lying)),
            ],
        );
        assert_eq!(ev.len(), 2, "{ev:?}");
        match ev[0] {
            FallEvent::Warning {
                t,
                cause: WarningCause::AfterStanding { after_s },
            } => {
                assert!((t - 5.3).abs() < 0.05, "warning dated {t}");
                assert!(after_s < 2.0 && after_s > 0.25);
            }
            e => panic!("expected a warning, got {e:?}"),
        }
        match ev[1] {
            FallEvent::Emergency { t, lying_s } => {
                assert!(lying_s > 10.0 && lying_s < 10.1);
                assert!((t - 15.3).abs() < 0.1, "{t}");
            }
            e => panic!("expected an emergency, got {e:?}"),
        }
    }

    #[test]
    fn lying_down_quickly_through_sitting_is_not_a_fall_unless_asked() {
        let spans = [
            (0.0, 5.0, Some(Standing)),
            (5.0, 5.9, Some(Sitting)),
            (5.9, 20.0, Some(Lying)),
        ];
        assert!(run(FallParams::default(), &spans).is_empty());
        let thesis = FallParams {
            sitting_first_is_not_a_fall: false,
            ..FallParams::default()
        };
        assert!(matches!(
            run(thesis, &spans).as_slice(),
            [FallEvent::Warning { .. }, FallEvent::Emergency { .. }]
        ));
    }

    #[test]
    fn lying_down_slowly_is_not_a_fall() {
        let ev = run(
            FallParams::default(),
            &[
                (0.0, 5.0, Some(Standing)),
                (5.0, 8.0, Some(Sitting)),
                (8.0, 30.0, Some(Lying)),
            ],
        );
        assert!(ev.is_empty(), "{ev:?}");
    }

    #[test]
    fn the_window_is_a_parameter() {
        // standing, 2.5 s unseen, then lying
        let spans = [
            (0.0, 5.0, Some(Standing)),
            (5.0, 7.5, None),
            (7.5, 9.0, Some(Lying)),
        ];
        assert!(run(FallParams::default(), &spans).is_empty());
        let wide = FallParams {
            warning_window_s: 3.0,
            ..FallParams::default()
        };
        assert!(matches!(
            run(wide, &spans).as_slice(),
            [FallEvent::Warning { .. }]
        ));
    }

    #[test]
    fn single_frame_flicker_is_ignored() {
        let mut d = FallDetector::new(FallParams::default());
        let mut events = vec![];
        for i in 0..300 {
            let t = i as f64 / 30.0;
            // after a second of standing, every 10th frame the classifier says lying for one frame
            let p = if i > 30 && i % 10 == 5 {
                Lying
            } else {
                Standing
            };
            events.extend(d.update(t, Some(p)));
        }
        assert!(events.is_empty());
        assert_eq!(d.posture(), Some(Standing));
    }

    #[test]
    fn lost_tracking_keeps_and_escalates_an_alert_and_getting_up_clears_it() {
        let ev = run(
            FallParams::default(),
            &[
                (0.0, 3.0, Some(Standing)),
                (3.0, 4.0, Some(Lying)),
                (4.0, 16.0, None),
                (16.0, 17.0, Some(Standing)),
            ],
        );
        assert!(
            matches!(
                ev.as_slice(),
                [
                    FallEvent::Warning { .. },
                    FallEvent::Emergency { .. },
                    FallEvent::Cleared { .. }
                ]
            ),
            "{ev:?}"
        );
    }

    #[test]
    fn lost_tracking_alone_raises_nothing() {
        let ev = run(
            FallParams::default(),
            &[(0.0, 3.0, Some(Standing)), (3.0, 30.0, None)],
        );
        assert!(ev.is_empty());
    }

    #[test]
    fn a_gap_in_tracking_counts_towards_the_window() {
        // standing, 2.5 s unseen, then lying: the last standing was 2.5 s ago, so no warning
        let ev = run(
            FallParams::default(),
            &[
                (0.0, 3.0, Some(Standing)),
                (3.0, 5.5, None),
                (5.5, 8.0, Some(Lying)),
            ],
        );
        assert!(ev.is_empty(), "{ev:?}");
    }

    #[test]
    fn time_going_backwards_is_ignored() {
        let mut d = FallDetector::new(FallParams::default());
        for i in 0..30 {
            d.update(i as f64 / 30.0, Some(Standing));
        }
        assert_eq!(d.update(0.1, Some(Lying)), None);
        assert_eq!(d.update(f64::NAN, Some(Lying)), None);
        assert_eq!(d.posture(), Some(Standing));
    }
}
