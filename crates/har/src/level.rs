//! The camera's up direction, learnt from the people it sees standing straight: for a robot
//! that sends its camera's own frame (pitched down, or with y down as the Azure Kinect SDK and
//! ROS optical frames have it) where the stream's contract asks for a gravity-aligned one.
//!
//! Heights above the floor are read along the frame's y axis ([`crate::floor`]). In a frame
//! tilted by θ, a body's height grows by sin θ per metre of distance (0.34 m per metre at 20°),
//! and the fall benchmark lost 28 % of its falls at 20° (EVALUATION.md, "A camera that is not
//! levelled"). A person standing straight is the one plumb line a camera sees: the line from
//! the feet to the base of the neck, with both legs straight and the trunk in line with them.
//! One person leans a few degrees (forward, back, to a side), which is why the floor does not
//! learn its up from trunks (`floor.rs`); the mean over [`LevelParams::evidence_frames`] such
//! frames, of whoever stands in view, finds the datasets' own cameras 2° (UTD-MHAD), 3°
//! (CAD-60), 5.5° (MSRDailyActivity3D, whose standing feet also sink 4.8° per metre of depth)
//! and 8° (SBU) off level, and 10° or 20° more when they are pitched so (EVALUATION.md, "A
//! camera that is not levelled").
//!
//! The estimate decides first after a short look ([`LevelParams::first_decision_frames`], 1 s
//! at 30 fps: a fall 3 s into a session comes before a full block), then again once the first
//! block of evidence is in: a camera found more than [`LevelParams::adopt_tilt_deg`] off level
//! is levelled from then on ([`Levelling`], a rotation), one within it is left exactly as it
//! is. It goes on learning in blocks, and two
//! blocks in a row that agree with each other and not with the decision (a robot that tilted
//! its head) decide again; one block alone does not (one person's block can be 14° off, on
//! CAD-60). The caller restarts its floor whenever what is done to the frames changes: heights
//! learnt in the old frame mean nothing in the new.
//! Written here: no crate estimates a camera's tilt from body-tracker skeletons.

use crate::skeleton::{vec3, Joint, Point, Skeleton};
use serde::{Deserialize, Serialize};
use std::borrow::Cow;

/// How the up direction is learnt, and when it is acted on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LevelParams {
    /// Frames of people standing straight in one block of evidence: blocks confirm a first
    /// decision and decide again.
    pub evidence_frames: u32,
    /// Frames of people standing straight after which a fresh estimate decides for the first
    /// time, provisionally: the first full block, which holds these frames, then decides (a turn
    /// it changes by more than a degree is told and restarts the floor again). At least
    /// `evidence_frames` waits for the full block.
    #[serde(default = "default_first_decision_frames")]
    pub first_decision_frames: u32,
    /// A leg counts as straight when its hip–knee–foot angle is at least this (degrees).
    pub straight_leg_deg: f64,
    /// The trunk (pelvis to neck) must be within this of the legs' line (degrees).
    pub trunk_in_line_deg: f64,
    /// The body line must be within this of the frame's y axis, up or down (degrees): a body
    /// further off is lying or bent, and a camera further off level than this is not learnt.
    pub max_off_axis_deg: f64,
    /// A camera whose estimated up is further than this from y (degrees) is levelled; one
    /// nearer is left as it is (a person's lean, and the datasets' cameras, stay within it).
    pub adopt_tilt_deg: f64,
}

impl Default for LevelParams {
    fn default() -> Self {
        Self {
            evidence_frames: 150,
            first_decision_frames: default_first_decision_frames(),
            straight_leg_deg: 160.0,
            trunk_in_line_deg: 15.0,
            max_off_axis_deg: 40.0,
            adopt_tilt_deg: 8.0,
        }
    }
}

fn default_first_decision_frames() -> u32 {
    30
}

/// A rotation that takes a camera's frame to a level one (y up).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Levelling {
    /// Row-major rotation matrix: a level point is `rotation · p`.
    pub rotation: [[f64; 3]; 3],
    /// How far the camera's up was from its frame's y (degrees; over 90: y pointed down).
    pub tilt_deg: f64,
    /// The camera's up, in its own frame (a unit vector).
    pub up: Point,
}

impl Levelling {
    /// The rotation that takes the unit vector `up` to +y: a turn about the z axis by 180°
    /// first when `up` points down (as negating x and y does: the person's left stays their
    /// left), then the shortest turn (Rodrigues' formula).
    pub fn taking_to_y(up: Point) -> Self {
        let n = vec3::norm(up);
        let u = [up[0] / n, up[1] / n, up[2] / n];
        let tilt_deg = u[1].clamp(-1.0, 1.0).acos().to_degrees();
        let flip = if u[1] < 0.0 {
            [[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]]
        } else {
            IDENTITY
        };
        let v = apply(&flip, u);
        // axis k = v × y, sin = |k|, cos = v·y
        let k = [-v[2], 0.0, v[0]];
        let sin = vec3::norm(k);
        let cos = v[1];
        let turn = if sin < 1e-12 {
            IDENTITY
        } else {
            let k = [k[0] / sin, k[1] / sin, k[2] / sin];
            let kx = [[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]];
            let kx2 = matmul(&kx, &kx);
            let mut r = IDENTITY;
            for i in 0..3 {
                for j in 0..3 {
                    r[i][j] += sin * kx[i][j] + (1.0 - cos) * kx2[i][j];
                }
            }
            r
        };
        Self {
            rotation: matmul(&turn, &flip),
            tilt_deg,
            up: u,
        }
    }

    /// A point in the level frame.
    pub fn point(&self, p: Point) -> Point {
        apply(&self.rotation, p)
    }

    /// A pose in the level frame.
    pub fn skeleton(&self, s: &Skeleton) -> Skeleton {
        s.map_points(|p| self.point(p))
    }

    /// A level pose back in the camera's own frame (the inverse turn: the transpose).
    pub fn unlevelled(&self, s: &Skeleton) -> Skeleton {
        let r = &self.rotation;
        let rt = [
            [r[0][0], r[1][0], r[2][0]],
            [r[0][1], r[1][1], r[2][1]],
            [r[0][2], r[1][2], r[2][2]],
        ];
        s.map_points(|p| apply(&rt, p))
    }
}

const IDENTITY: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

fn apply(r: &[[f64; 3]; 3], p: Point) -> Point {
    [
        r[0][0] * p[0] + r[0][1] * p[1] + r[0][2] * p[2],
        r[1][0] * p[0] + r[1][1] * p[1] + r[1][2] * p[2],
        r[2][0] * p[0] + r[2][1] * p[1] + r[2][2] * p[2],
    ]
}

fn matmul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut r = [[0.0; 3]; 3];
    for (i, row) in r.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    r
}

/// The full block takes over from a first look that was further than this from it (degrees);
/// nearer, the first look stands (turning the frames by less would restart the floor for a
/// height change under 2 cm per metre).
const REFINED_BEYOND_DEG: f64 = 1.0;

/// What a decision rests on before the first full block of evidence.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
enum Provisional {
    /// The robot's record (a session resumed after a restart): kept unless the first block
    /// disagrees, which then decides alone.
    Record,
    /// The first [`LevelParams::first_decision_frames`] of the first block: the whole block,
    /// once in, decides, unless both turn the frames and within [`REFINED_BEYOND_DEG`] of each
    /// other.
    FirstLook,
}

/// What the estimate has decided.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum UpDecision {
    /// Still gathering evidence: frames pass as they are.
    Learning,
    /// Within [`LevelParams::adopt_tilt_deg`] of level (what was found): frames pass as they
    /// are.
    Level(Levelling),
    /// Turned level.
    Levelled(Levelling),
}

impl UpDecision {
    /// The camera's up found, if decided.
    pub fn found(&self) -> Option<Levelling> {
        match self {
            Self::Learning => None,
            Self::Level(l) | Self::Levelled(l) => Some(*l),
        }
    }

    /// A pose as this decision has frames turned (the pose itself unless levelled).
    pub fn level<'s>(&self, s: &'s Skeleton) -> Cow<'s, Skeleton> {
        match self {
            Self::Levelled(l) => Cow::Owned(l.skeleton(s)),
            _ => Cow::Borrowed(s),
        }
    }

    /// A pose this decision turned, back as the camera sent it.
    pub fn unlevel<'s>(&self, s: &'s Skeleton) -> Cow<'s, Skeleton> {
        match self {
            Self::Levelled(l) => Cow::Owned(l.unlevelled(s)),
            _ => Cow::Borrowed(s),
        }
    }

    /// The up direction frames are treated as having (in the camera's frame).
    fn acted_up(&self) -> Point {
        match self {
            Self::Levelled(l) => l.up,
            _ => [0.0, 1.0, 0.0],
        }
    }
}

/// One camera's up estimate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UpEstimate {
    params: LevelParams,
    /// Sum of the unit body lines of the block being gathered (in the camera's frame).
    sum: Point,
    frames: u32,
    /// The last full block, when it disagreed with the decision: a change needs two in a row.
    pending: Option<Point>,
    decision: UpDecision,
    /// Never learns (the robot vouches for its frame).
    trusted: bool,
    /// What the decision rests on until a full block has spoken.
    provisional: Option<Provisional>,
}

impl Default for UpEstimate {
    fn default() -> Self {
        Self::new(LevelParams::default())
    }
}

impl UpEstimate {
    /// An estimate that knows nothing yet.
    pub fn new(params: LevelParams) -> Self {
        Self {
            params,
            sum: [0.0; 3],
            frames: 0,
            pending: None,
            decision: UpDecision::Learning,
            trusted: false,
            provisional: None,
        }
    }

    /// An estimate already decided that the frame is level (a robot that says where its floor
    /// is knows its own transforms): frames always pass as they are.
    pub fn trusted_level(params: LevelParams) -> Self {
        Self {
            decision: UpDecision::Level(Levelling::taking_to_y([0.0, 1.0, 0.0])),
            trusted: true,
            ..Self::new(params)
        }
    }

    /// An estimate that starts from what was decided before for the same camera (its `up`, in
    /// the camera's frame; the recognizer's record, for a session resumed after a restart):
    /// levelled at once if that is further than the margin from y, passed as sent otherwise.
    /// It is a prior, not evidence: the first block decides alone if it disagrees (a camera
    /// levelled since is passed as sent again after one block, as a fresh camera is turned
    /// after one); after that it learns as after any decision.
    pub fn resumed(params: LevelParams, up: Point) -> Self {
        Self {
            decision: decide(&params, up),
            provisional: Some(Provisional::Record),
            ..Self::new(params)
        }
    }

    /// What it has decided.
    pub fn decision(&self) -> UpDecision {
        self.decision
    }

    /// The decision rests on a record or a first short look, not yet on a full block.
    pub fn is_provisional(&self) -> bool {
        self.provisional.is_some()
    }

    /// The frames of evidence in the block being gathered.
    pub fn evidence(&self) -> u32 {
        self.frames
    }

    /// Learn from one raw pose (as the camera sent it) whose legs are tracked or not. Evidence
    /// comes in blocks of [`LevelParams::evidence_frames`]. A fresh estimate decides
    /// provisionally once [`LevelParams::first_decision_frames`] of the first block are in,
    /// and the whole block, once in, decides (one resumed from a record keeps the record
    /// unless the first block disagrees). After it,
    /// two blocks in a row that agree with each other and not with what is done to the frames
    /// (more than [`LevelParams::adopt_tilt_deg`] apart: a robot that tilted its head, say)
    /// decide again, from both. Returns the new decision on the frame it changes what is done
    /// to frames (turned level, or turned otherwise, or passed as they are again): the caller
    /// restarts what it learnt in the old frame (the floor, each body's fall history).
    pub fn observe(&mut self, s: &Skeleton, legs_tracked: bool) -> Option<UpDecision> {
        if self.trusted || !legs_tracked {
            return None;
        }
        let line = body_line(s, &self.params)?;
        for (total, v) in self.sum.iter_mut().zip(line) {
            *total += v;
        }
        self.frames += 1;
        if self.decision == UpDecision::Learning
            && self.frames == self.params.first_decision_frames
            && self.frames < self.params.evidence_frames
        {
            // a first look: the block goes on gathering, and its end confirms or overturns it
            self.decision = decide(&self.params, self.sum);
            self.provisional = Some(Provisional::FirstLook);
            return matches!(self.decision, UpDecision::Levelled(_)).then_some(self.decision);
        }
        if self.frames < self.params.evidence_frames {
            return None;
        }
        let block = std::mem::take(&mut self.sum);
        self.frames = 0;
        let decide = |sum: Point| decide(&self.params, sum);
        if self.decision == UpDecision::Learning {
            self.decision = decide(block);
            return matches!(self.decision, UpDecision::Levelled(_)).then_some(self.decision);
        }
        let margin = self.params.adopt_tilt_deg;
        let disagrees = angle_deg(block, self.decision.acted_up()) > margin;
        match self.provisional.take() {
            // the block holds the first look's frames and more: it decides
            Some(Provisional::FirstLook) => {
                let next = decide(block);
                return match (self.decision, next) {
                    // frames passed as sent either way: the block's finding, nothing to tell
                    (UpDecision::Level(_), UpDecision::Level(_)) => {
                        self.decision = next;
                        None
                    }
                    // the first look's turn stands when the block's is within a degree of it
                    (UpDecision::Levelled(a), UpDecision::Levelled(b))
                        if angle_deg(a.up, b.up) <= REFINED_BEYOND_DEG =>
                    {
                        None
                    }
                    _ => self.adopt(next),
                };
            }
            Some(Provisional::Record) if disagrees => return self.adopt(decide(block)),
            _ => {}
        }
        if !disagrees {
            self.pending = None;
            return None;
        }
        match self.pending.take() {
            Some(previous) if angle_deg(previous, block) <= margin => {
                let next = decide([0, 1, 2].map(|k| previous[k] + block[k]));
                // both blocks may still fall within the margin of what is done now
                if angle_deg(next.found()?.up, self.decision.acted_up()) <= margin {
                    return None;
                }
                self.adopt(next)
            }
            _ => {
                self.pending = Some(block);
                None
            }
        }
    }

    /// Takes `next` as the decision; it is returned when it changes what is done to frames.
    fn adopt(&mut self, next: UpDecision) -> Option<UpDecision> {
        let changed = matches!(next, UpDecision::Levelled(_))
            || matches!(self.decision, UpDecision::Levelled(_));
        self.decision = next;
        changed.then_some(next)
    }

    /// A pose as the camera sent it, from one [`UpEstimate::level`] returned.
    pub fn unlevel<'s>(&self, s: &'s Skeleton) -> Cow<'s, Skeleton> {
        self.decision.unlevel(s)
    }

    /// A pose in the level frame (the pose itself unless a levelling is adopted).
    pub fn level<'s>(&self, s: &'s Skeleton) -> Cow<'s, Skeleton> {
        self.decision.level(s)
    }
}

/// What a camera whose up is along `up` gets: turned level beyond the margin, left within it.
fn decide(params: &LevelParams, up: Point) -> UpDecision {
    let found = Levelling::taking_to_y(up);
    if found.tilt_deg > params.adopt_tilt_deg {
        UpDecision::Levelled(found)
    } else {
        UpDecision::Level(found)
    }
}

/// The unit line from the feet to the base of the neck of a body standing straight (both legs
/// straight, the trunk in line with them, the line within `max_off_axis_deg` of ±y), or `None`.
pub fn body_line(s: &Skeleton, p: &LevelParams) -> Option<Point> {
    let j = |joint| s.joint_or_closest(joint);
    for (hip, knee, foot) in [
        (Joint::LeftHip, Joint::LeftKnee, Joint::LeftFoot),
        (Joint::RightHip, Joint::RightKnee, Joint::RightFoot),
    ] {
        if angle_deg(vec3::sub(j(hip), j(knee)), vec3::sub(j(foot), j(knee))) < p.straight_leg_deg {
            return None;
        }
    }
    let feet = vec3::mid(j(Joint::LeftFoot), j(Joint::RightFoot));
    let pelvis = vec3::mid(j(Joint::LeftHip), j(Joint::RightHip));
    let neck = j(Joint::Neck);
    let legs = vec3::sub(pelvis, feet);
    let trunk = vec3::sub(neck, pelvis);
    if angle_deg(legs, trunk) > p.trunk_in_line_deg {
        return None;
    }
    let line = vec3::sub(neck, feet);
    let n = vec3::norm(line);
    if !(0.5..=2.5).contains(&n) {
        return None;
    }
    let u = [line[0] / n, line[1] / n, line[2] / n];
    let off_axis = u[1].abs().clamp(0.0, 1.0).acos().to_degrees();
    (off_axis <= p.max_off_axis_deg).then_some(u)
}

fn angle_deg(a: Point, b: Point) -> f64 {
    let (na, nb) = (vec3::norm(a), vec3::norm(b));
    if na == 0.0 || nb == 0.0 {
        return 0.0;
    }
    let c = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) / (na * nb);
    c.clamp(-1.0, 1.0).acos().to_degrees()
}

#[cfg(test)]
mod tests;
