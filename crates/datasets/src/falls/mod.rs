//! Fall detection measured on real recordings: falls of every kind synthesised from real frames
//! of people the models never trained on ([`bench`]), and every real recording in which nobody
//! falls, of every dataset, as negatives ([`real`]); and recordings of real falls, each marked
//! with its impact ([`marked`]). [`CameraRun`] is the one path a recording
//! takes through the posture net, the camera's floor estimate and each body's fall detector, as
//! in the recognizer.

pub mod bench;
pub mod marked;
mod posture_checks;
pub mod real;
pub mod report;
pub mod written;

pub use posture_checks::{detect, detected_fall, evaluate, FallReport, RealRun, NOT_FALLS};

use carebridge_har::fall::{FallEvent, FallMonitor, FallSettings};
use carebridge_har::floor::FloorEstimate;
use carebridge_har::level::{LevelParams, UpDecision, UpEstimate};
use carebridge_har::normalize::pitch_down;
use carebridge_har::posture::{Posture, PostureClassifier};
use carebridge_har::{Skeleton, SkeletonModel};

/// How the benchmark plays a recording: every frame or one in `keep_every` (a tracker that slowed
/// down, each frame keeping its time), as the recording's camera saw it or from a camera pitched
/// `tilt_deg` further down whose frame nobody levelled (the stream's contract asks for a
/// gravity-aligned frame; this is a robot that sends its camera's own); to a camera that starts
/// knowing nothing, or one that has watched the same people stand and walk before (its up
/// estimate decided, as a robot's is long before most falls).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Playback {
    /// One frame kept in this many (1: all).
    pub keep_every: usize,
    /// Degrees the camera is pitched further down, its frame not levelled (0: as recorded).
    pub tilt_deg: f64,
    /// The camera's up estimate learns from the same source's frames first ([`learn_up`]).
    pub up_learnt_first: bool,
    /// The robot's record says its camera was pitched this much further down than it now is
    /// (someone levelled it since): the up estimate starts from that stale record.
    pub recorded_tilt_deg: Option<f64>,
}

impl Playback {
    /// Every frame, as recorded.
    pub const AS_RECORDED: Playback = Playback {
        keep_every: 1,
        tilt_deg: 0.0,
        up_learnt_first: false,
        recorded_tilt_deg: None,
    };

    /// One frame in `keep_every`, as recorded.
    pub fn keeping(keep_every: usize) -> Self {
        Self {
            keep_every,
            ..Self::AS_RECORDED
        }
    }

    /// Every frame, from a camera pitched `tilt_deg` further down.
    pub fn tilted(tilt_deg: f64) -> Self {
        Self {
            tilt_deg,
            ..Self::AS_RECORDED
        }
    }

    /// The up estimate a camera played this way starts with: when
    /// [`Playback::up_learnt_first`], what a session resumed after a restart starts from once `frames`
    /// (the source's people, seen through this camera) have decided it (the recognizer's
    /// `UpEstimate::resumed` from the robot's record); else one that knows nothing.
    pub fn starting_up<'s>(&self, frames: impl IntoIterator<Item = &'s Skeleton>) -> UpEstimate {
        if let Some(deg) = self.recorded_tilt_deg {
            // what the camera's record was learnt from: the same people, pitched `deg` more
            let then = Playback {
                tilt_deg: self.tilt_deg + deg,
                up_learnt_first: true,
                recorded_tilt_deg: None,
                ..*self
            };
            return then.starting_up(frames);
        }
        if !self.up_learnt_first {
            return UpEstimate::default();
        }
        let learnt = learn_up(
            frames
                .into_iter()
                .step_by(self.step())
                .map(|s| self.view(s)),
        );
        match learnt.decision().found() {
            Some(found) => UpEstimate::resumed(LevelParams::default(), found.up),
            None => learnt,
        }
    }

    /// The step between the frames played.
    pub fn step(&self) -> usize {
        self.keep_every.max(1)
    }

    /// A pose as this camera reports it: its coordinates along the tilted camera's up axis
    /// (0, cos, sin) and forward axis (0, −sin, cos).
    pub fn view<'s>(&self, s: &'s Skeleton) -> std::borrow::Cow<'s, Skeleton> {
        if self.tilt_deg == 0.0 {
            std::borrow::Cow::Borrowed(s)
        } else {
            std::borrow::Cow::Owned(self.tilt(s))
        }
    }

    /// As [`Playback::view`], for a pose the caller owns.
    pub fn view_owned(&self, s: Skeleton) -> Skeleton {
        if self.tilt_deg == 0.0 {
            s
        } else {
            self.tilt(&s)
        }
    }

    fn tilt(&self, s: &Skeleton) -> Skeleton {
        pitch_down(s, self.tilt_deg.to_radians())
    }
}

/// The posture net and the skeleton model it reads.
#[derive(Debug, Clone, Copy)]
pub struct PostureNet<'a> {
    /// The classifier.
    pub clf: &'a PostureClassifier,
    /// Its skeleton model (frames are converted to it).
    pub model: SkeletonModel,
}

impl PostureNet<'_> {
    /// The posture of one pose.
    pub fn posture(&self, s: &Skeleton) -> Posture {
        if s.model() == self.model {
            self.clf.classify(s).0
        } else {
            self.clf.classify(&s.convert(self.model)).0
        }
    }
}

/// An up estimate fed `frames` (legs tracked) until a full block of evidence has decided (not
/// only its first look), or they run out.
pub fn learn_up<S: std::ops::Deref<Target = Skeleton>>(
    frames: impl IntoIterator<Item = S>,
) -> UpEstimate {
    let mut up = UpEstimate::default();
    for s in frames {
        if up.decision() != UpDecision::Learning && !up.is_provisional() {
            break;
        }
        up.observe(&s, true);
    }
    up
}

/// One camera's recording played through the detectors: an up estimate and a floor shared by
/// its bodies, and a fall detector per body.
#[derive(Debug)]
pub struct CameraRun<'a> {
    net: PostureNet<'a>,
    settings: FallSettings,
    up: UpEstimate,
    floor: FloorEstimate,
    monitors: Vec<FallMonitor>,
}

impl<'a> CameraRun<'a> {
    /// A run for `bodies` bodies.
    pub fn new(net: PostureNet<'a>, settings: FallSettings, bodies: usize) -> Self {
        Self {
            net,
            settings,
            up: UpEstimate::default(),
            floor: FloorEstimate::default(),
            monitors: (0..bodies).map(|_| FallMonitor::new(&settings)).collect(),
        }
    }

    /// The settings it runs.
    pub fn settings(&self) -> &FallSettings {
        &self.settings
    }

    /// The same run, its camera's up estimate starting as `up` (a camera that has watched people
    /// before; its decision, if made, applies from the first frame).
    pub fn with_up(mut self, up: UpEstimate) -> Self {
        self.up = up;
        self
    }

    /// What the camera's up estimate decided.
    pub fn up_decision(&self) -> UpDecision {
        self.up.decision()
    }

    /// How long body `i` has been down on the floor at `t`, as its detector reads it.
    pub fn down_for(&self, i: usize, t: f64) -> Option<f64> {
        self.monitors.get(i)?.down_since().map(|since| t - since)
    }

    /// One frame: per body, its pose (`None` when not tracked) and whether its legs are tracked.
    /// Returns the events, with the body's index.
    pub fn step(
        &mut self,
        t: f64,
        bodies: &[Option<(&Skeleton, bool)>],
    ) -> Vec<(usize, FallEvent)> {
        let mut out = Vec::new();
        for (i, body) in bodies.iter().enumerate() {
            if i >= self.monitors.len() {
                continue;
            }
            if let Some((s, legs)) = body {
                if self.up.observe(s, *legs).is_some() {
                    // heights learnt in the old frame mean nothing in the level one
                    self.floor = self.floor.restarted_on(&self.up.level(s));
                    for m in self.monitors.iter_mut().filter(|m| m.level().is_none()) {
                        *m = FallMonitor::new(&self.settings);
                    }
                }
            }
            let body = body.map(|(s, legs)| (self.up.level(s), legs));
            let monitor = &mut self.monitors[i];
            let posture = body.as_ref().map(|(s, _)| self.net.posture(s));
            if let (Some((s, legs)), Some(p)) = (&body, posture) {
                self.floor.observe(s, Some(p), *legs);
            }
            if let Some(e) =
                monitor.update(t, body.as_ref().map(|(s, _)| &**s), posture, &self.floor)
            {
                out.push((i, e));
            }
        }
        out
    }
}

/// The events of one body's timed frames, each with the time it was emitted.
pub fn detect_one(
    net: PostureNet<'_>,
    settings: FallSettings,
    frames: impl IntoIterator<Item = (f64, Option<Skeleton>, bool)>,
) -> Vec<(f64, FallEvent)> {
    detect_one_seen_by(net, settings, UpEstimate::default(), frames)
}

/// As [`detect_one`], the camera's up estimate starting as `up`.
pub fn detect_one_seen_by(
    net: PostureNet<'_>,
    settings: FallSettings,
    up: UpEstimate,
    frames: impl IntoIterator<Item = (f64, Option<Skeleton>, bool)>,
) -> Vec<(f64, FallEvent)> {
    let mut run = CameraRun::new(net, settings, 1).with_up(up);
    let mut out = Vec::new();
    for (t, s, legs) in frames {
        for (_, e) in run.step(t, &[s.as_ref().map(|s| (s, legs))]) {
            out.push((t, e));
        }
    }
    out
}

/// Write a fall report folder: `report.json` (of `value`), then each named text.
fn write_report(
    dir: &std::path::Path,
    value: &impl serde::Serialize,
    texts: [(&str, String); 2],
) -> crate::Result<()> {
    use crate::error::{format_err, io_err};
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    let json =
        serde_json::to_string_pretty(value).map_err(|e| format_err(dir, 0, e.to_string()))?;
    for (name, text) in std::iter::once(("report.json", json)).chain(texts) {
        let p = dir.join(name);
        std::fs::write(&p, text).map_err(io_err(&p))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use carebridge_har::skeleton::vec3;
    use carebridge_har::Joint;

    #[test]
    fn a_tilted_camera_sees_an_upright_body_lean_by_its_tilt() {
        let m = SkeletonModel::KinectV1_20;
        let upright = Skeleton::new(
            m,
            m.joints()
                .iter()
                .map(|j| match j {
                    Joint::Head => [0.0, 0.7, 3.0],
                    Joint::LeftFoot | Joint::RightFoot => [0.0, -0.9, 3.0],
                    _ => [0.0, 0.0, 3.0],
                })
                .collect(),
        )
        .unwrap();
        let as_recorded = Playback::keeping(2);
        assert!(matches!(
            as_recorded.view(&upright),
            std::borrow::Cow::Borrowed(_)
        ));
        assert_eq!(as_recorded.step(), 2);
        let seen = Playback::tilted(20.0).view_owned(upright.clone());
        let body = vec3::sub(
            seen.joint(Joint::Head).unwrap(),
            seen.joint(Joint::LeftFoot).unwrap(),
        );
        // 1.6 m long still, leaning 20° towards the camera's forward axis
        assert!((vec3::norm(body) - 1.6).abs() < 1e-9);
        let lean = body[2].atan2(body[1]).to_degrees();
        assert!((lean + 20.0).abs() < 1e-9, "{lean}");
    }
}
