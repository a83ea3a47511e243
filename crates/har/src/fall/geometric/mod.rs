//! The default fall detector (`fall.rule = "geometric"`): falls from any posture, told by where
//! the body is relative to the floor rather than by the posture label alone.
//!
//! Per frame it reads the body's heights above the floor ([`FloorEstimate`]): the head's, the
//! trunk's (the mean of head, neck, torso and pelvis: lying flat puts all four low, on the back,
//! side or front alike), the pelvis's, and how fast the head and the pelvis descend. The state
//! machine, per body:
//!
//! - **up**: the head is at least `up_head_m` above the floor and the pelvis at least
//!   `floor_seat_m` (standing, walking or sitting on a seat). The last time the body was up is
//!   remembered.
//! - **down**: the trunk's mean height is below `down_core_m` and the head below
//!   `down_head_m` — a body on the floor, on its back, side or front, whether or not its legs
//!   are seen (the floor, once learnt, stays) — or the pelvis below `floor_seat_m`: seated on
//!   the floor, the trunk upright, as many falls end (onto the buttocks, or against a wall).
//!   Down counts from its first frame; a not-down spell shorter than `flicker_s` does not end it,
//!   but a spell in which fewer than half the frames are down ends, and a warning needs at
//!   least 70 % of them down (scattered one-frame errors are flicker, not a fall).
//! - **warning**: down for `confirm_s`, having been up within `descent_window_s` before it went
//!   down: a sudden fall (peak descent of the head or the pelvis at least `fast_descent_mps`)
//!   or a slow collapse (slower, over up to `descent_window_s`), from standing, walking or
//!   sitting alike. A slow descent must end `slow_margin_m` lower than a sudden one (trunk and
//!   head): lying down on a low sofa is slow and ends a little above the floor. (This margin was
//!   added after a false warning on a test subject's lie-down; its value is chosen on training
//!   subjects.) Seated on the floor warns only after a sudden descent: sitting down on the
//!   floor on purpose is slow. A body
//!   lost from view low (head below `lost_low_head_m`) while falling fast, and not seen again
//!   for `lost_confirm_s`, also warns (the head's height as last seen, carried on at its last
//!   speed for `lost_lookahead_s`): the tracker losing someone at the end of a fall is itself
//!   a sign. A body already down that is lost stays down.
//! - **still down**: down for `still_down_s` (60 s) with no fall seen — a slow slide from a
//!   chair to sitting on the floor, a slow descent that ended not clearly on the floor, someone
//!   found on the floor who was never seen falling (they fell out of view, or the robot came to
//!   them) — also warns, with its own cause, at that moment: nobody seen there for a minute
//!   should be left unasked. Sitting on the floor on purpose for a minute is asked about too;
//!   that is the price of catching the slide.
//! - **emergency**: still down (or unseen) `emergency_after_s` after the fall began (after the
//!   warning, for one raised for being still down).
//! - **cleared**: up again for `clear_s`.
//!
//! Lying on a sofa or a bed is not down (the trunk lies on the seat, 0.4 m or more above the
//! floor); sitting down on the floor slowly, on purpose, is down but not a fall; bending,
//! squatting and lunging keep the trunk and the pelvis up. Until the camera's floor is known
//! (nobody seen standing with tracked legs yet) the thesis's rule decides, and an alert it
//! raised runs its course under it.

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
    /// Head above this (and the pelvis above `floor_seat_m`): up (standing or sitting). 0.8 m
    /// is what `eval --task falls` chooses on its training subjects (0.9 until session 32: the
    /// choice had moved to 0.8 with the seated falls of session 29, and the service went on
    /// shipping 0.9; a test now holds the two together).
    pub up_head_m: f64,
    /// The pelvis (the hips' midpoint) below this: seated on the floor. Heights are from the
    /// floor as learnt from the feet joints, a few centimetres above the real floor: seated on
    /// the floor the pelvis is about 0.05 m above it, on a chair or a sofa 0.4 m or more. Set
    /// before any test run, not chosen on results.
    pub floor_seat_m: f64,
    /// Going down within this long of being up is a fall (covers slow collapses).
    pub descent_window_s: f64,
    /// Down for this long before warning.
    pub confirm_s: f64,
    /// A not-down spell shorter than this does not end a down one.
    pub flicker_s: f64,
    /// A descent of the head or the pelvis at least this fast is a sudden fall (m/s).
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
    /// Down this long, however the body got there (no fall seen: a slow slide to sitting on the
    /// floor, someone found there), warns; 0 turns it off. Set before any run, not chosen on
    /// results: a minute is long enough for someone who sat down on purpose to be settled,
    /// short against the hour on the floor that harms.
    pub still_down_s: f64,
    /// Still down this long after the fall began (after the warning, for one raised for being
    /// still down): emergency.
    pub emergency_after_s: f64,
    /// Up for this long clears the alert.
    pub clear_s: f64,
}

impl Default for GeometricParams {
    fn default() -> Self {
        Self {
            down_core_m: 0.35,
            down_head_m: 0.6,
            up_head_m: 0.8,
            floor_seat_m: 0.25,
            descent_window_s: 10.0,
            confirm_s: 0.5,
            flicker_s: 0.3,
            fast_descent_mps: 1.0,
            slow_margin_m: 0.1,
            lost_low_head_m: 0.7,
            lost_lookahead_s: 0.25,
            lost_confirm_s: 1.0,
            still_down_s: 60.0,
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
    pelvis: f64,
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
    /// (time, head height, pelvis height) of the last frames.
    ring: [(f64, f64, f64); SPEED_RING],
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
    /// When the warning escalates unless the body is up again.
    emergency_at: f64,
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
            ring: [(0.0, 0.0, 0.0); SPEED_RING],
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
            emergency_at: f64::INFINITY,
        }
    }

    /// A detector already at warning since `onset` (see `FallMonitor::resumed_warning`).
    pub fn resumed_warning(params: GeometricParams, onset: f64) -> Self {
        let mut d = Self::new(params);
        d.level = Some(FallLevel::Warning);
        d.onset = onset;
        d.emergency_at = onset + params.emergency_after_s;
        d
    }

    /// Since when the body has been down (lying or seated on the floor), if it is.
    pub fn down_since(&self) -> Option<f64> {
        self.down_since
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
            pelvis,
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

    /// The fastest descent of the head and of the pelvis over the last `SPEED_SPAN_S` to twice
    /// it, in m/s.
    fn descent_speeds(&self, t: f64, h: Heights) -> (f64, f64) {
        let (mut head, mut pelvis) = (0.0f64, 0.0f64);
        for i in 0..self.ring_len {
            let (ti, hi, pi) = self.ring[i];
            let dt = t - ti;
            if (SPEED_SPAN_S..=2.0 * SPEED_SPAN_S).contains(&dt) {
                head = head.max((hi - h.head) / dt);
                pelvis = pelvis.max((pi - h.pelvis) / dt);
            }
        }
        (head, pelvis)
    }

    fn seen(&mut self, t: f64, h: Heights) -> Option<FallEvent> {
        let p = self.params;
        // a sudden descent of the head, or of the pelvis (a body bent over whose legs give way
        // drops its pelvis far more than its head)
        let (speed, pelvis_speed) = self.descent_speeds(t, h);
        if speed.max(pelvis_speed) >= p.fast_descent_mps {
            self.last_fast_t = Some(t);
        }
        self.ring[self.ring_next] = (t, h.head, h.pelvis);
        self.ring_next = (self.ring_next + 1) % SPEED_RING;
        self.ring_len = (self.ring_len + 1).min(SPEED_RING);
        self.last_seen = Some((t, h.head, speed));
        let up = h.head >= p.up_head_m && h.pelvis >= p.floor_seat_m;
        if up {
            self.last_up_t = Some(t);
            self.up_since.get_or_insert(t);
        } else {
            self.up_since = None;
        }
        // lying on the floor, or seated on it
        let down = (h.core < p.down_core_m && h.head < p.down_head_m) || h.pelvis < p.floor_seat_m;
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
        if let Some(cause) = self.seen_falling(t, since, h) {
            return self.raise(since, cause, since + p.emergency_after_s);
        }
        if p.still_down_s > 0.0 && t - since >= p.still_down_s {
            // down for long, with no fall seen: ask now, escalate if it stays so
            return self.raise(
                since,
                WarningCause::StillDown { down_s: t - since },
                t + p.emergency_after_s,
            );
        }
        None
    }

    /// Whether the down spell since `since` followed a fall seen happen: up within
    /// `descent_window_s` before it, and a sudden descent, or a slow one that ended clearly on
    /// the floor.
    fn seen_falling(&self, t: f64, since: f64, h: Heights) -> Option<WarningCause> {
        let p = self.params;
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
        // a slow descent warns only once the body is clearly on the floor (lying: seated on it
        // after a slow descent may be someone sitting down on purpose, asked about only once
        // they have stayed there `still_down_s`)
        if fast {
            Some(WarningCause::SuddenDescent)
        } else if clearly_down {
            Some(WarningCause::SlowDescent)
        } else {
            None
        }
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
                return self.raise(
                    since,
                    WarningCause::SuddenDescent,
                    since + p.emergency_after_s,
                );
            }
            return None;
        }
        let (seen_t, head, speed) = self.last_seen?;
        let falling = self
            .last_fast_t
            .is_some_and(|f| seen_t - f <= SPEED_SPAN_S * 2.0);
        let heading_to = head - speed.max(0.0) * p.lost_lookahead_s;
        if heading_to < p.lost_low_head_m && falling && t - seen_t >= p.lost_confirm_s {
            return self.raise(seen_t, WarningCause::LostLow, seen_t + p.emergency_after_s);
        }
        None
    }

    fn raise(&mut self, onset: f64, cause: WarningCause, emergency_at: f64) -> Option<FallEvent> {
        self.level = Some(FallLevel::Warning);
        self.onset = onset;
        self.emergency_at = emergency_at;
        Some(FallEvent::Warning { t: onset, cause })
    }

    fn escalate(&mut self, t: f64) -> Option<FallEvent> {
        if self.level == Some(FallLevel::Warning) && t > self.emergency_at {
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
mod tests;
