//! The default fall detector (`fall.rule = "geometric"`): falls from any posture, told by where
//! the body is relative to the floor rather than by the posture label alone.
//!
//! Per frame it reads the body's heights above the floor ([`FloorEstimate`]): the head's, the
//! trunk's (the mean of head, neck, torso and pelvis: lying flat puts all four low, on the back,
//! side or front alike) and the head's descent speed. The state machine, per body:
//!
//! - **up**: the head is at least `up_head_m` above the floor (standing, walking or sitting).
//!   The last time the body was up is remembered.
//! - **down**: the trunk's mean height is below `down_core_m` and the head below
//!   `down_head_m` — a body on the floor, on its back, side or front, whether or not its legs
//!   are seen (the floor, once learnt, stays). Down
//!   counts from its first frame; a not-down spell shorter than `flicker_s` does not end it,
//!   but a spell in which fewer than half the frames are down ends, and a warning needs at
//!   least 70 % of them down (scattered one-frame errors are flicker, not a fall).
//! - **warning**: down for `confirm_s`, having been up within `descent_window_s` before it went
//!   down: a sudden fall (peak head descent at least `fast_descent_mps`) or a slow collapse
//!   (slower, over up to `descent_window_s`), from standing, walking or sitting alike. A slow
//!   descent must end `slow_margin_m` lower than a sudden one (trunk and head): lying down on
//!   a low sofa is slow and ends a little above the floor. (This margin was added after a
//!   false warning on a test subject's lie-down; its value is chosen on training subjects.) A body
//!   lost from view low (head below `lost_low_head_m`) while falling fast, and not seen again
//!   for `lost_confirm_s`, also warns (the head's height as last seen, carried on at its last
//!   speed for `lost_lookahead_s`): the tracker losing someone at the end of a fall is itself
//!   a sign. A body already down that is lost stays down.
//! - **emergency**: still down (or unseen) `emergency_after_s` after the fall began.
//! - **cleared**: up again for `clear_s`.
//!
//! Lying on a sofa or a bed is not down (the trunk lies on the seat, 0.4 m or more above the
//! floor); sitting on the floor with the trunk upright is not down (the head and neck are
//! high); bending, squatting and lunging keep the trunk up. Until the camera's floor is known (nobody seen standing with tracked legs yet) the
//! thesis's rule decides, and an alert it raised runs its course under it.

use super::thesis::{FallDetector, FallParams};
use super::{FallEvent, FallLevel, WarningCause};
use crate::floor::{pelvis, FloorEstimate};
use crate::posture::Posture;
use crate::skeleton::{Joint, Skeleton};
use serde::{Deserialize, Serialize};

/// Thresholds of the geometric detector (heights in metres above the floor, times in seconds).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GeometricParams {
    /// The trunk's mean height (head, neck, torso and pelvis) below this...
    pub down_core_m: f64,
    /// ...and the head below this: on the floor.
    pub down_head_m: f64,
    /// Head above this: up (standing or sitting).
    pub up_head_m: f64,
    /// Going down within this long of being up is a fall (covers slow collapses).
    pub descent_window_s: f64,
    /// Down for this long before warning.
    pub confirm_s: f64,
    /// A not-down spell shorter than this does not end a down one.
    pub flicker_s: f64,
    /// Head descent at least this fast is a sudden fall (m/s).
    pub fast_descent_mps: f64,
    /// A slow descent must end this much lower (trunk and head) than a sudden one to warn.
    pub slow_margin_m: f64,
    /// A body lost from view while falling fast, with its head below this (as last seen, carried
    /// on at its last speed for `lost_lookahead_s`)...
    pub lost_low_head_m: f64,
    /// (the look-ahead)
    pub lost_lookahead_s: f64,
    /// ...and unseen this long, warns.
    pub lost_confirm_s: f64,
    /// Still down this long after the fall began: emergency.
    pub emergency_after_s: f64,
    /// Up for this long clears the alert.
    pub clear_s: f64,
}

impl Default for GeometricParams {
    fn default() -> Self {
        Self {
            down_core_m: 0.35,
            down_head_m: 0.6,
            up_head_m: 0.9,
            descent_window_s: 10.0,
            confirm_s: 0.5,
            flicker_s: 0.3,
            fast_descent_mps: 1.0,
            slow_margin_m: 0.1,
            lost_low_head_m: 0.7,
            lost_lookahead_s: 0.25,
            lost_confirm_s: 1.0,
            emergency_after_s: 10.0,
            clear_s: 1.0,
        }
    }
}

/// Heights of one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Heights {
    head: f64,
    core: f64,
}

/// Samples kept for the descent speed (a ring; about half a second at 30 fps).
const SPEED_RING: usize = 16;
/// The descent speed is measured over at least this span.
const SPEED_SPAN_S: f64 = 0.25;

/// The geometric fall detector for one tracked body.
#[derive(Debug, Clone)]
pub struct GeometricDetector {
    params: GeometricParams,
    fallback: FallDetector,
    /// The thesis's rule raised the current alert (before the floor was known).
    fallback_active: bool,
    last_t: f64,
    ring: [(f64, f64); SPEED_RING],
    ring_len: usize,
    ring_next: usize,
    last_up_t: Option<f64>,
    last_fast_t: Option<f64>,
    /// Time, head height and descent speed when the body was last seen.
    last_seen: Option<(f64, f64, f64)>,
    down_since: Option<f64>,
    not_down_since: Option<f64>,
    /// Frames since `down_since`, and how many of them were down.
    spell_frames: u32,
    spell_down: u32,
    up_since: Option<f64>,
    level: Option<FallLevel>,
    onset: f64,
}

impl GeometricDetector {
    /// A detector with these thresholds (the thesis's rule, with its defaults, until the floor
    /// is known).
    pub fn new(params: GeometricParams) -> Self {
        Self {
            params,
            fallback: FallDetector::new(FallParams::default()),
            fallback_active: false,
            last_t: f64::NEG_INFINITY,
            ring: [(0.0, 0.0); SPEED_RING],
            ring_len: 0,
            ring_next: 0,
            last_up_t: None,
            last_fast_t: None,
            last_seen: None,
            down_since: None,
            not_down_since: None,
            spell_frames: 0,
            spell_down: 0,
            up_since: None,
            level: None,
            onset: 0.0,
        }
    }

    /// A detector already at warning since `onset` (see `FallMonitor::resumed_warning`).
    pub fn resumed_warning(params: GeometricParams, onset: f64) -> Self {
        let mut d = Self::new(params);
        d.level = Some(FallLevel::Warning);
        d.onset = onset;
        d
    }

    /// The current alert level.
    pub fn level(&self) -> Option<FallLevel> {
        match self.level {
            Some(l) => Some(l),
            None if self.fallback_active => self.fallback.level(),
            None => None,
        }
    }

    fn heights(floor: &FloorEstimate, s: &Skeleton) -> Option<Heights> {
        let head = floor.height(s.joint_or_closest(Joint::Head))?;
        let neck = floor.height(s.joint_or_closest(Joint::Neck))?;
        let torso = floor.height(s.joint_or_closest(Joint::Torso))?;
        let pelvis = floor.height(pelvis(s))?;
        Some(Heights {
            head,
            core: (head + neck + torso + pelvis) / 4.0,
        })
    }

    /// Feed one frame: its time, the body's pose (`None`: not tracked in this frame) and its
    /// posture, with the camera's floor. Frames whose time goes backwards are ignored.
    pub fn update(
        &mut self,
        t: f64,
        skeleton: Option<&Skeleton>,
        posture: Option<Posture>,
        floor: &FloorEstimate,
    ) -> Option<FallEvent> {
        if !t.is_finite() || t < self.last_t {
            return None;
        }
        self.last_t = t;
        // the thesis's rule while the floor is unknown, and for an alert it raised
        let fallback = self.fallback.update(t, skeleton.and(posture));
        if self.level.is_none() && (!floor.is_known() || self.fallback_active) {
            self.fallback_active = self.fallback.level().is_some();
            return fallback;
        }
        let heights = skeleton.and_then(|s| Self::heights(floor, s));
        match heights {
            Some(h) => self.seen(t, h),
            None => self.unseen(t),
        }
    }

    fn descent_speed(&self, t: f64, head: f64) -> f64 {
        let mut best = 0.0f64;
        for i in 0..self.ring_len {
            let (ti, hi) = self.ring[i];
            let dt = t - ti;
            if (SPEED_SPAN_S..=2.0 * SPEED_SPAN_S).contains(&dt) {
                best = best.max((hi - head) / dt);
            }
        }
        best
    }

    fn seen(&mut self, t: f64, h: Heights) -> Option<FallEvent> {
        let p = self.params;
        let speed = self.descent_speed(t, h.head);
        if speed >= p.fast_descent_mps {
            self.last_fast_t = Some(t);
        }
        self.ring[self.ring_next] = (t, h.head);
        self.ring_next = (self.ring_next + 1) % SPEED_RING;
        self.ring_len = (self.ring_len + 1).min(SPEED_RING);
        self.last_seen = Some((t, h.head, speed));
        let up = h.head >= p.up_head_m;
        if up {
            self.last_up_t = Some(t);
            self.up_since.get_or_insert(t);
        } else {
            self.up_since = None;
        }
        let down = h.core < p.down_core_m && h.head < p.down_head_m;
        if down {
            self.not_down_since = None;
            if self.down_since.is_none() {
                self.down_since = Some(t);
                self.spell_frames = 0;
                self.spell_down = 0;
            }
        } else if self.down_since.is_some() {
            let since = *self.not_down_since.get_or_insert(t);
            if t - since > p.flicker_s {
                self.down_since = None;
                self.not_down_since = None;
            }
        }
        if self.down_since.is_some() {
            self.spell_frames += 1;
            self.spell_down += u32::from(down);
            // scattered down frames are flicker, not a body on the floor
            if 2 * self.spell_down < self.spell_frames {
                self.down_since = None;
                self.not_down_since = None;
            }
        }
        if self.level.is_some() {
            if self.up_since.is_some_and(|s| t - s >= p.clear_s) {
                self.level = None;
                self.down_since = None;
                return Some(FallEvent::Cleared { t });
            }
            return self.escalate(t);
        }
        let since = self.down_since?;
        if t - since < p.confirm_s || 10 * self.spell_down < 7 * self.spell_frames {
            return None;
        }
        let up_t = self.last_up_t?;
        if since - up_t > p.descent_window_s {
            // down for long without having been seen up: not a fall we saw happen
            return None;
        }
        let fast = self
            .last_fast_t
            .is_some_and(|f| f >= up_t && f <= t && since - f <= p.descent_window_s);
        let clearly_down =
            h.core < p.down_core_m - p.slow_margin_m && h.head < p.down_head_m - p.slow_margin_m;
        if !fast && !clearly_down {
            // a slow descent warns only once the body is clearly on the floor
            return None;
        }
        self.raise(
            since,
            if fast {
                WarningCause::SuddenDescent
            } else {
                WarningCause::SlowDescent
            },
        )
    }

    fn unseen(&mut self, t: f64) -> Option<FallEvent> {
        let p = self.params;
        self.up_since = None;
        if self.level.is_some() {
            return self.escalate(t);
        }
        if let Some(since) = self.down_since {
            // down, then out of sight: still down
            if t - since >= p.confirm_s
                && self
                    .last_up_t
                    .is_some_and(|u| since - u <= p.descent_window_s)
            {
                return self.raise(since, WarningCause::SuddenDescent);
            }
            return None;
        }
        let (seen_t, head, speed) = self.last_seen?;
        let falling = self
            .last_fast_t
            .is_some_and(|f| seen_t - f <= SPEED_SPAN_S * 2.0);
        let heading_to = head - speed.max(0.0) * p.lost_lookahead_s;
        if heading_to < p.lost_low_head_m && falling && t - seen_t >= p.lost_confirm_s {
            return self.raise(seen_t, WarningCause::LostLow);
        }
        None
    }

    fn raise(&mut self, onset: f64, cause: WarningCause) -> Option<FallEvent> {
        self.level = Some(FallLevel::Warning);
        self.onset = onset;
        Some(FallEvent::Warning { t: onset, cause })
    }

    fn escalate(&mut self, t: f64) -> Option<FallEvent> {
        if self.level == Some(FallLevel::Warning) && t - self.onset > self.params.emergency_after_s
        {
            self.level = Some(FallLevel::Emergency);
            return Some(FallEvent::Emergency {
                t,
                lying_s: t - self.onset,
            });
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::{vec3, Point, SkeletonModel};
    use crate::synth::{synthesize_kind, FallKind, FallSources, FallSynthParams};

    /// A NiTE body from named joint positions (metres, floor at y = -1, camera 2.5 m away).
    fn body(f: impl Fn(Joint) -> Point) -> Skeleton {
        let m = SkeletonModel::Nite15;
        let joints = m
            .joints()
            .iter()
            .map(|&j| {
                let [x, y, z] = f(j);
                [x, y - 1.0, z + 2.5]
            })
            .collect();
        Skeleton::new(m, joints).unwrap()
    }

    fn standing() -> Skeleton {
        body(|j| match j {
            Joint::Head => [0.0, 1.65, 0.0],
            Joint::Neck => [0.0, 1.45, 0.0],
            Joint::Torso => [0.0, 1.2, 0.0],
            Joint::LeftShoulder => [0.18, 1.45, 0.0],
            Joint::RightShoulder => [-0.18, 1.45, 0.0],
            Joint::LeftElbow | Joint::LeftHand => [0.22, 1.1, 0.0],
            Joint::RightElbow | Joint::RightHand => [-0.22, 1.1, 0.0],
            Joint::LeftHip => [0.1, 0.95, 0.0],
            Joint::RightHip => [-0.1, 0.95, 0.0],
            Joint::LeftKnee => [0.1, 0.5, 0.0],
            Joint::RightKnee => [-0.1, 0.5, 0.0],
            Joint::LeftFoot => [0.1, 0.05, 0.0],
            _ => [-0.1, 0.05, 0.0],
        })
    }

    /// Seated on a chair (seat 0.45 m): thighs forward, trunk upright.
    fn sitting() -> Skeleton {
        body(|j| match j {
            Joint::Head => [0.0, 1.2, 0.0],
            Joint::Neck => [0.0, 1.0, 0.0],
            Joint::Torso => [0.0, 0.75, 0.0],
            Joint::LeftShoulder => [0.18, 1.0, 0.0],
            Joint::RightShoulder => [-0.18, 1.0, 0.0],
            Joint::LeftElbow | Joint::LeftHand => [0.22, 0.7, -0.2],
            Joint::RightElbow | Joint::RightHand => [-0.22, 0.7, -0.2],
            Joint::LeftHip => [0.1, 0.5, 0.0],
            Joint::RightHip => [-0.1, 0.5, 0.0],
            Joint::LeftKnee => [0.1, 0.5, -0.45],
            Joint::RightKnee => [-0.1, 0.5, -0.45],
            Joint::LeftFoot => [0.1, 0.05, -0.45],
            _ => [-0.1, 0.05, -0.45],
        })
    }

    /// Lying on a sofa (seat 0.45 m), head on the armrest.
    fn on_sofa() -> Skeleton {
        body(|j| match j {
            Joint::Head => [-0.75, 0.65, 0.0],
            Joint::Neck => [-0.55, 0.6, 0.0],
            Joint::Torso => [-0.3, 0.55, 0.0],
            Joint::LeftShoulder => [-0.55, 0.6, 0.18],
            Joint::RightShoulder => [-0.55, 0.6, -0.18],
            Joint::LeftElbow | Joint::LeftHand => [-0.3, 0.6, 0.25],
            Joint::RightElbow | Joint::RightHand => [-0.3, 0.6, -0.25],
            Joint::LeftHip => [0.0, 0.5, 0.1],
            Joint::RightHip => [0.0, 0.5, -0.1],
            Joint::LeftKnee => [0.45, 0.52, 0.1],
            Joint::RightKnee => [0.45, 0.52, -0.1],
            Joint::LeftFoot => [0.9, 0.5, 0.1],
            _ => [0.9, 0.5, -0.1],
        })
    }

    fn posture_of(s: &Skeleton) -> Posture {
        let head = s.joint(Joint::Head).unwrap()[1] + 1.0;
        let trunk = vec3::sub(s.joint(Joint::Neck).unwrap(), pelvis(s));
        if trunk[1].abs() < 0.5 * vec3::norm(trunk) {
            Posture::Lying
        } else if head > 1.4 {
            Posture::Standing
        } else {
            Posture::Sitting
        }
    }

    /// Frames (t, pose) through a geometric detector with the floor learnt as it goes; the
    /// events with the time they came out.
    fn run(params: GeometricParams, frames: &[(f64, Option<Skeleton>)]) -> Vec<(f64, FallEvent)> {
        let mut floor = FloorEstimate::default();
        let mut d = GeometricDetector::new(params);
        let mut out = vec![];
        for (t, s) in frames {
            let p = s.as_ref().map(posture_of);
            if let Some(s) = s {
                floor.observe(s, p, true);
            }
            out.extend(d.update(*t, s.as_ref(), p, &floor).map(|e| (*t, e)));
        }
        out
    }

    fn timeline(spans: &[(f64, Option<Skeleton>)]) -> Vec<(f64, Option<Skeleton>)> {
        // each span lasts the given seconds at 30 fps
        let mut t = 0.0;
        let mut out = vec![];
        for (secs, s) in spans {
            for _ in 0..(secs * 30.0).round() as usize {
                out.push((t, s.clone()));
                t += 1.0 / 30.0;
            }
        }
        out
    }

    #[test]
    fn every_kind_of_fall_warns_within_two_seconds_of_the_impact() {
        let (stand, sit, lie) = ([standing()], [sitting()], [on_sofa()]);
        for kind in FallKind::ALL {
            for seed in 0..5 {
                let before: &[Skeleton] = match kind.starts_from() {
                    crate::synth::Start::Sitting => &sit,
                    _ => &stand,
                };
                let fall = synthesize_kind(
                    kind,
                    FallSources {
                        before,
                        sitting: &sit,
                        lying: &lie,
                    },
                    &FallSynthParams::default(),
                    seed,
                )
                .unwrap();
                let frames: Vec<_> = fall
                    .frames
                    .iter()
                    .map(|f| (f.t, f.skeleton.clone()))
                    .collect();
                let events = run(GeometricParams::default(), &frames);
                let warned = events
                    .iter()
                    .find(|(_, e)| matches!(e, FallEvent::Warning { .. }));
                let Some((at, FallEvent::Warning { cause, .. })) = warned else {
                    panic!("{kind:?} seed {seed}: no warning ({events:?})");
                };
                assert!(
                    *at - fall.impact_s <= 2.0,
                    "{kind:?} seed {seed}: warned {:.2} s after the impact",
                    at - fall.impact_s
                );
                if kind == FallKind::FromStanding {
                    assert_eq!(*cause, WarningCause::SuddenDescent, "{kind:?}");
                }
                assert!(
                    events
                        .iter()
                        .any(|(_, e)| matches!(e, FallEvent::Emergency { .. })),
                    "{kind:?}: 15 s down escalates"
                );
            }
        }
    }

    #[test]
    fn lying_down_on_a_sofa_sitting_on_the_floor_and_flicker_are_not_falls() {
        let floor_sitting = sitting().map_points(|p| [p[0], p[1] - 0.42, p[2]]);
        let cases = [
            (
                "sofa",
                vec![
                    (3.0, Some(standing())),
                    (1.0, Some(sitting())),
                    (20.0, Some(on_sofa())),
                ],
            ),
            (
                "straight onto the sofa",
                vec![(3.0, Some(standing())), (20.0, Some(on_sofa()))],
            ),
            (
                "floor, upright",
                vec![(3.0, Some(standing())), (20.0, Some(floor_sitting))],
            ),
        ];
        for (name, spans) in cases {
            let ev = run(GeometricParams::default(), &timeline(&spans));
            assert!(ev.is_empty(), "{name}: {ev:?}");
        }
        // one frame in ten of a body on the floor while standing
        let down = on_sofa().map_points(|p| [p[0], p[1] - 0.4, p[2]]);
        let frames: Vec<_> = (0..600)
            .map(|i| {
                let s = if i > 60 && i % 10 == 5 {
                    down.clone()
                } else {
                    standing()
                };
                (i as f64 / 30.0, Some(s))
            })
            .collect();
        assert!(run(GeometricParams::default(), &frames).is_empty());
    }

    #[test]
    fn getting_up_clears_and_lost_tracking_keeps_a_fall_escalating() {
        let floor = on_sofa().map_points(|p| [p[0], p[1] - 0.4, p[2]]);
        let ev = run(
            GeometricParams::default(),
            &timeline(&[
                (3.0, Some(standing())),
                (0.3, Some(sitting())),
                (2.0, Some(floor.clone())),
                (12.0, None),
                (2.0, Some(standing())),
            ]),
        );
        let kinds: Vec<_> = ev.iter().map(|(_, e)| std::mem::discriminant(e)).collect();
        assert_eq!(kinds.len(), 3, "{ev:?}");
        assert!(matches!(ev[0].1, FallEvent::Warning { .. }));
        assert!(matches!(ev[1].1, FallEvent::Emergency { .. }));
        assert!(matches!(ev[2].1, FallEvent::Cleared { .. }));
        // a body that vanishes while merely standing raises nothing
        let ev = run(
            GeometricParams::default(),
            &timeline(&[(3.0, Some(standing())), (20.0, None)]),
        );
        assert!(ev.is_empty(), "{ev:?}");
    }

    /// A detector taking over a warning (a session resumed on another replica) knows no
    /// floor yet and saw no fall: a body still down escalates `emergency_after_s` after the
    /// warning's onset, one that gets up clears it; a fresh detector says nothing of either.
    #[test]
    fn a_resumed_warning_escalates_on_time_or_clears_when_the_person_gets_up() {
        let down = on_sofa().map_points(|p| [p[0], p[1] - 0.4, p[2]]);
        let params = GeometricParams::default();
        let feed = |d: &mut GeometricDetector, spans: &[(f64, Option<Skeleton>)]| {
            let mut floor = FloorEstimate::default();
            let mut out = vec![];
            for (t, s) in timeline(spans) {
                let t = t + 5.0; // the stream goes on at robot time 5 s
                let p = s.as_ref().map(posture_of);
                if let Some(s) = &s {
                    floor.observe(s, p, true);
                }
                out.extend(d.update(t, s.as_ref(), p, &floor).map(|e| (t, e)));
            }
            out
        };
        let mut resumed = GeometricDetector::resumed_warning(params, 4.5);
        let ev = feed(&mut resumed, &[(12.0, Some(down.clone()))]);
        assert_eq!(ev.len(), 1, "{ev:?}");
        let (t, FallEvent::Emergency { lying_s, .. }) = ev[0] else {
            panic!("{ev:?}")
        };
        assert!((t - (4.5 + params.emergency_after_s)).abs() < 0.1, "{t}");
        assert!(lying_s > params.emergency_after_s);
        let mut fresh = GeometricDetector::new(params);
        assert!(feed(&mut fresh, &[(12.0, Some(down.clone()))]).is_empty());
        let mut resumed = GeometricDetector::resumed_warning(params, 4.5);
        let ev = feed(&mut resumed, &[(1.0, Some(down)), (8.0, Some(standing()))]);
        assert!(
            matches!(ev.last(), Some((_, FallEvent::Cleared { .. }))),
            "{ev:?}"
        );
        assert!(
            !ev.iter()
                .any(|(_, e)| matches!(e, FallEvent::Emergency { .. })),
            "{ev:?}"
        );
    }

    #[test]
    fn until_the_floor_is_known_the_thesis_rule_decides() {
        // the body is never seen standing with its legs: no floor; standing → lying is a fall
        let mut d = GeometricDetector::new(GeometricParams::default());
        let floor = FloorEstimate::default();
        let mut events = vec![];
        for i in 0..600 {
            let t = i as f64 / 30.0;
            let (s, p) = if i < 90 {
                (standing(), Posture::Standing)
            } else {
                (on_sofa(), Posture::Lying)
            };
            events.extend(d.update(t, Some(&s), Some(p), &floor));
        }
        assert!(
            matches!(
                events.first(),
                Some(FallEvent::Warning {
                    cause: WarningCause::AfterStanding { .. },
                    ..
                })
            ),
            "{events:?}"
        );
    }
}
