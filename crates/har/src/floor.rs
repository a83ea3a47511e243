//! The floor under a camera, estimated online from the people it sees: its height along the
//! camera's up axis (y, as the stream's contract says: a tracker on a tilted camera reports in
//! a gravity-aligned frame, as the Kinect SDKs and a robot's own transforms do). Heights above
//! the floor then mean the same for any camera height.
//!
//! One estimate per camera (per robot session), shared by every body it tracks. The update is
//! O(1) per frame: the level is a running low quantile (5 %) of the lower foot's height in every
//! frame whose trunk is upright and whose feet are well below the pelvis (standing, walking,
//! sitting on a chair), moved a bounded step per frame so one bad frame cannot drag it. A low
//! quantile, not the mean, because trackers lose feet behind furniture and put them too high,
//! never through the floor (measured on MSRDailyActivity3D, where standing feet can read 0.2 m
//! above where seated feet rest). Until it has seen enough such frames, the floor is unknown and
//! [`FloorEstimate::height`] says so.
//!
//! The floor does not learn the up direction: tried, standing trunks on MSRDailyActivity3D
//! averaged 12° off the vertical (people lean, and stand up leaning), which puts a body lying a
//! metre away 0.2 m off in height. A frame that is not level is found and turned level before
//! the floor sees it, from the feet-to-neck line of bodies standing straight averaged over many
//! frames ([`crate::level`]).

use crate::posture::Posture;
use crate::skeleton::{vec3, Joint, Point, Skeleton};
use serde::{Deserialize, Serialize};

/// How the floor estimate learns.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FloorParams {
    /// Frames with the feet down needed before the floor is known.
    pub warmup_frames: u32,
    /// The floor is this low quantile of the feet's heights...
    pub level_quantile: f64,
    /// ...moved by at most this per frame (metres).
    pub level_step_m: f64,
    /// A trunk further than this from the vertical (degrees) teaches nothing: bent over, on its
    /// way down, or lying.
    pub max_tilt_deg: f64,
    /// A frame teaches the floor only if both feet are at least this far below the pelvis
    /// (metres): feet on the floor, not tucked up on a sofa or lying level with the body.
    pub feet_below_pelvis_m: f64,
}

impl Default for FloorParams {
    fn default() -> Self {
        Self {
            warmup_frames: 10,
            level_quantile: 0.05,
            level_step_m: 0.01,
            max_tilt_deg: 35.0,
            feet_below_pelvis_m: 0.2,
        }
    }
}

/// The running floor estimate of one camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FloorEstimate {
    params: FloorParams,
    level: f64,
    frames: u32,
}

impl Default for FloorEstimate {
    fn default() -> Self {
        Self::new(FloorParams::default())
    }
}

/// The centre of the hips: the pelvis, in every skeleton model.
pub fn pelvis(s: &Skeleton) -> Point {
    vec3::mid(
        s.joint_or_closest(Joint::LeftHip),
        s.joint_or_closest(Joint::RightHip),
    )
}

impl FloorEstimate {
    /// An estimate that knows nothing yet.
    pub fn new(params: FloorParams) -> Self {
        Self {
            params,
            level: 0.0,
            frames: 0,
        }
    }

    /// An estimate already known, at `level` on the up axis (a robot that knows its camera's
    /// height above the floor says so): heights are read from the first frame, and upright
    /// people still move it, a bounded step per frame, as they would a learnt one.
    pub fn known_at(params: FloorParams, level: f64) -> Self {
        Self {
            params,
            level,
            frames: params.warmup_frames,
        }
    }

    /// The floor learnt again after what is done to the frames changed (turned level, or turned
    /// otherwise): heights learnt in the old frame mean nothing in the new, so it starts over from
    /// `standing`, the pose (in the new frame) of the body whose frame decided the change (one
    /// standing straight with its legs tracked, [`crate::level::UpEstimate::observe`]), at its
    /// lower foot, as a fresh estimate starts from its first frame's feet. It is known at once,
    /// without the warm-up: a body whose legs are lost next (falling, say) is still read against
    /// a floor. Later frames move it a bounded step each, as any estimate.
    pub fn restarted_on(&self, standing: &Skeleton) -> Self {
        let feet = standing.joint_or_closest(Joint::LeftFoot)[1]
            .min(standing.joint_or_closest(Joint::RightFoot)[1]);
        Self::known_at(self.params, feet)
    }

    /// Learn from one body's frame (of a known posture, with tracked legs): only an upright
    /// trunk whose feet are well below its pelvis counts. Returns whether it was used.
    pub fn observe(&mut self, s: &Skeleton, posture: Option<Posture>, legs_tracked: bool) -> bool {
        if posture.is_none() || !legs_tracked {
            return false;
        }
        let p = pelvis(s);
        let trunk = vec3::sub(s.joint_or_closest(Joint::Neck), p);
        let n = vec3::norm(trunk);
        if n.is_nan() || n <= 1e-9 || trunk[1] / n < self.params.max_tilt_deg.to_radians().cos() {
            return false;
        }
        let (l, r) = (
            s.joint_or_closest(Joint::LeftFoot)[1],
            s.joint_or_closest(Joint::RightFoot)[1],
        );
        if p[1] - l.max(r) < self.params.feet_below_pelvis_m {
            return false;
        }
        let feet = l.min(r);
        if self.frames == 0 {
            self.level = feet;
        } else {
            // a stochastic-approximation quantile: down by (1 - q) steps, up by q steps
            let (q, step) = (self.params.level_quantile, self.params.level_step_m);
            self.level += if feet < self.level {
                -step * (1.0 - q)
            } else {
                step * q
            };
        }
        self.frames = self.frames.saturating_add(1);
        true
    }

    /// Whether enough frames have been seen.
    pub fn is_known(&self) -> bool {
        self.frames >= self.params.warmup_frames
    }

    /// Height of a point above the floor (metres), once the floor is known.
    pub fn height(&self, p: Point) -> Option<f64> {
        self.is_known().then(|| p[1] - self.level)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::SkeletonModel;

    /// A standing NiTE body, feet at `floor_y`.
    pub(crate) fn standing(floor_y: f64) -> Skeleton {
        let m = SkeletonModel::Nite15;
        let joints = m
            .joints()
            .iter()
            .map(|j| {
                let [x, y, z] = match j {
                    Joint::Head => [0.0, 1.65, 0.0],
                    Joint::Neck => [0.0, 1.45, 0.0],
                    Joint::Torso => [0.0, 1.2, 0.0],
                    Joint::LeftHip => [0.1, 0.95, 0.0],
                    Joint::RightHip => [-0.1, 0.95, 0.0],
                    Joint::LeftKnee => [0.1, 0.5, 0.0],
                    Joint::RightKnee => [-0.1, 0.5, 0.0],
                    Joint::LeftFoot => [0.1, 0.05, 0.0],
                    Joint::RightFoot => [-0.1, 0.05, 0.0],
                    _ => [0.2, 1.2, 0.0],
                };
                [x, y + floor_y, z + 2.5]
            })
            .collect();
        Skeleton::new(m, joints).unwrap()
    }

    #[test]
    fn a_floor_restarted_in_a_turned_frame_is_known_at_once_under_the_standing_body() {
        let params = FloorParams::default();
        let mut old = FloorEstimate::new(params);
        for _ in 0..50 {
            old.observe(&standing(-0.6), Some(Posture::Standing), true);
        }
        // the frame turned: the body that decided it stands with its feet at -1.05 now
        let f = old.restarted_on(&standing(-1.1));
        assert!(
            f.is_known(),
            "no warm-up: a body that loses its legs next is still read"
        );
        let head = [0.0, 0.6, 2.0];
        assert!(
            (f.height(head).unwrap() - 1.65).abs() < 1e-9,
            "{:?}",
            f.height(head)
        );
        assert_eq!(f.params, params);
        // and later frames go on moving it a bounded step at a time, as any estimate
        let mut f = f;
        f.observe(&standing(-1.3), Some(Posture::Standing), true);
        let h = f.height(head).unwrap();
        assert!(h > 1.65 && h <= 1.65 + params.level_step_m + 1e-9, "{h}");
    }

    #[test]
    fn a_floor_the_robot_knows_is_known_from_the_first_frame_and_still_learns() {
        let mut f = FloorEstimate::known_at(FloorParams::default(), -1.0);
        assert!(f.is_known());
        let head = [0.0, 0.7, 2.0];
        assert!((f.height(head).unwrap() - 1.7).abs() < 1e-9);
        // people standing 0.1 m lower than said move it, a bounded step at a time
        for _ in 0..200 {
            f.observe(&standing(-1.1), Some(Posture::Standing), true);
        }
        let h = f.height(head).unwrap();
        assert!(h > 1.7 && h <= 1.8 + 1e-9, "{h}");
    }

    #[test]
    fn the_floor_is_found_under_a_standing_person_at_any_camera_height() {
        for floor_y in [-1.0, -0.6, -1.3] {
            let mut f = FloorEstimate::default();
            let s = standing(floor_y);
            assert_eq!(f.height([0.0, 0.0, 0.0]), None, "unknown at first");
            for _ in 0..600 {
                assert!(f.observe(&s, Some(Posture::Standing), true));
            }
            let head = f.height(s.joint(Joint::Head).unwrap()).unwrap();
            assert!((head - 1.6).abs() < 0.03, "head {head} at {floor_y}");
            let feet = f.height(s.joint(Joint::LeftFoot).unwrap()).unwrap();
            assert!(feet.abs() < 0.02, "feet {feet}");
        }
    }

    #[test]
    fn only_standing_or_seated_poses_with_tracked_legs_teach_it() {
        let mut f = FloorEstimate::default();
        let s = standing(-1.0);
        // feet tucked up level with the pelvis (on a sofa) teach nothing
        let tucked = s.map_points(|p| if p[1] < -0.4 { [p[0], -0.05, p[2]] } else { p });
        assert!(!f.observe(&tucked, Some(Posture::Sitting), true));
        assert!(!f.observe(&s, Some(Posture::Standing), false));
        assert!(!f.observe(&s, None, true));
        assert!(!f.is_known());
        // one wild frame (every point 1 m lower) moves a settled level by at most the step
        for _ in 0..100 {
            f.observe(&s, Some(Posture::Standing), true);
        }
        let before = f.height([0.0, 0.0, 2.5]).unwrap();
        let wild = s.map_points(|p| [p[0], p[1] - 1.0, p[2]]);
        f.observe(&wild, Some(Posture::Standing), true);
        let after = f.height([0.0, 0.0, 2.5]).unwrap();
        assert!((after - before).abs() <= 0.0101, "{before} → {after}");
        // feet that read too high while standing (hidden behind furniture) are corrected by
        // lower ones later
        let mut g = FloorEstimate::default();
        let high = s.map_points(|p| {
            if p[1] < -0.4 {
                [p[0], p[1] + 0.2, p[2]]
            } else {
                p
            }
        });
        for _ in 0..300 {
            g.observe(&high, Some(Posture::Standing), true);
        }
        for _ in 0..300 {
            g.observe(&s, Some(Posture::Sitting), true);
        }
        let feet = g.height(s.joint(Joint::LeftFoot).unwrap()).unwrap();
        assert!(feet.abs() < 0.03, "feet {feet}");
    }
}
