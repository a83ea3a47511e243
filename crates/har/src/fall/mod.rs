//! Fall detection: two rules over one tracked body's frames, chosen by `fall.rule`.
//!
//! - [`thesis`] (`"thesis"`), the thesis's rule kept as the baseline: lying within 2 s of the
//!   last standing posture is a fall; it reads the posture labels only.
//! - [`geometric`] (`"geometric"`, the default): the body's heights above the floor, its
//!   descent and its trunk's inclination, with the floor learnt online per camera
//!   ([`crate::floor`]); it catches falls from sitting, slow collapses, falls that end on the
//!   side or face down, with the legs out of view, and a body lost from view as it falls.
//!
//! Both raise a warning, escalate it to an emergency when the person stays down and clear it
//! when they are up again; [`FallMonitor`] runs whichever the settings name.

pub mod geometric;
pub mod thesis;

pub use geometric::{GeometricDetector, GeometricParams};
pub use thesis::{FallDetector, FallParams};

use crate::floor::FloorEstimate;
use crate::posture::Posture;
use crate::skeleton::Skeleton;
use serde::{Deserialize, Serialize};

/// Alert level.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FallLevel {
    /// A probable fall.
    Warning,
    /// The person has stayed down.
    Emergency,
}

/// Why a warning was raised.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "cause")]
pub enum WarningCause {
    /// The thesis's rule: lying began `after_s` seconds after the last standing frame.
    AfterStanding {
        /// Seconds from the last standing frame to the start of lying.
        after_s: f64,
    },
    /// On the floor (lying, or seated on it) after a fast descent of the head.
    SuddenDescent,
    /// On the floor after a slow descent (a collapse, a slide from a chair).
    SlowDescent,
    /// Lost from view low while falling fast, and not seen again.
    LostLow,
    /// Down (lying, or seated on the floor) for `down_s` seconds with no fall seen: a slow slide
    /// from a chair, someone found on the floor.
    StillDown {
        /// Seconds down when the warning was raised.
        down_s: f64,
    },
}

impl WarningCause {
    /// A stable name, as the stream's `fall.cause` says it (`sudden_descent`, `slow_descent`,
    /// `lost_from_view`, `still_down`, `lying_after_standing`).
    pub fn name(self) -> &'static str {
        match self {
            Self::AfterStanding { .. } => "lying_after_standing",
            Self::SuddenDescent => "sudden_descent",
            Self::SlowDescent => "slow_descent",
            Self::LostLow => "lost_from_view",
            Self::StillDown { .. } => "still_down",
        }
    }
}

/// What a detector says about one update.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum FallEvent {
    /// A fall was detected, dated from its onset `t` (when lying or being down began).
    Warning {
        /// When the fall's end state began.
        t: f64,
        /// Why.
        cause: WarningCause,
    },
    /// The fallen person has been down for `lying_s` seconds.
    Emergency {
        /// Time of the escalation.
        t: f64,
        /// Seconds down so far.
        lying_s: f64,
    },
    /// The person got up: the alert is over.
    Cleared {
        /// Time of the recovery.
        t: f64,
    },
}

/// Which rule detects falls.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FallRule {
    /// The thesis's posture rule (the baseline).
    Thesis,
    /// Heights above the floor, descent and inclination (the default).
    #[default]
    Geometric,
}

impl FallRule {
    /// A stable name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Thesis => "thesis",
            Self::Geometric => "geometric",
        }
    }
}

/// The settings of both rules and which one runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FallSettings {
    /// The rule.
    pub rule: FallRule,
    /// The thesis rule's thresholds.
    pub thesis: FallParams,
    /// The geometric rule's thresholds.
    pub geometric: GeometricParams,
    /// Seconds the robot has to answer its "are you OK?" (`fall_check`) after a warning before
    /// the alert becomes an emergency (read by the recognizer; the rules do not use it).
    pub ask_timeout_s: f64,
}

impl Default for FallSettings {
    fn default() -> Self {
        Self {
            rule: FallRule::default(),
            thesis: FallParams::default(),
            geometric: GeometricParams::default(),
            ask_timeout_s: 30.0,
        }
    }
}

/// One body's fall detector, of either rule.
#[derive(Debug, Clone)]
pub enum FallMonitor {
    /// The thesis's rule.
    Thesis(FallDetector),
    /// The geometric rule.
    Geometric(Box<GeometricDetector>),
}

impl FallMonitor {
    /// A detector of the rule the settings name.
    pub fn new(settings: &FallSettings) -> Self {
        match settings.rule {
            FallRule::Thesis => Self::Thesis(FallDetector::new(settings.thesis)),
            FallRule::Geometric => {
                Self::Geometric(Box::new(GeometricDetector::new(settings.geometric)))
            }
        }
    }

    /// A detector taking over a warning another detector raised (a session resumed on another
    /// replica, whose detector state stayed behind): already at warning since robot time
    /// `onset`, so that a body still down escalates on time and one that gets up clears it.
    pub fn resumed_warning(settings: &FallSettings, onset: f64) -> Self {
        match settings.rule {
            FallRule::Thesis => Self::Thesis(FallDetector::resumed_warning(settings.thesis, onset)),
            FallRule::Geometric => Self::Geometric(Box::new(GeometricDetector::resumed_warning(
                settings.geometric,
                onset,
            ))),
        }
    }

    /// Feed one frame: time, pose (`None`: the body is not tracked in this frame), posture and
    /// the camera's floor.
    pub fn update(
        &mut self,
        t: f64,
        skeleton: Option<&Skeleton>,
        posture: Option<Posture>,
        floor: &FloorEstimate,
    ) -> Option<FallEvent> {
        match self {
            Self::Thesis(d) => d.update(t, skeleton.and(posture)),
            Self::Geometric(d) => d.update(t, skeleton, posture, floor),
        }
    }

    /// The current alert level.
    pub fn level(&self) -> Option<FallLevel> {
        match self {
            Self::Thesis(d) => d.level(),
            Self::Geometric(d) => d.level(),
        }
    }

    /// Since when the body has been down on the floor, as the geometric rule reads it (the
    /// thesis's rule has no such state: `None`).
    pub fn down_since(&self) -> Option<f64> {
        match self {
            Self::Thesis(_) => None,
            Self::Geometric(d) => d.down_since(),
        }
    }
}
