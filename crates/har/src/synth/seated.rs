//! A real sitting pose put on the floor: how a fall onto the buttocks ends (the trunk upright,
//! as the person sat on a chair, the legs stretched out in front).

use crate::floor::pelvis;
use crate::skeleton::{vec3, Joint, Point, Skeleton};

/// How far the pelvis is above the standing feet joints' height when seated on the floor: the
/// hip joints are about 0.1 m above the floor, a tracker's foot joints about 0.05 m.
pub const PELVIS_ABOVE_FEET_M: f64 = 0.05;

/// The legs on the floor: a shin's length (knee to ankle) and a foot's (ankle to the foot
/// joint), and how high the knee (at least), the ankle and the foot joint are above the floor
/// (the leg's thickness; the toes point up).
const SHIN_M: f64 = 0.4;
const FOOT_M: f64 = 0.07;
const KNEE_ABOVE_FLOOR_M: f64 = 0.08;
const ANKLE_ABOVE_FLOOR_M: f64 = 0.07;
const FOOT_ABOVE_FLOOR_M: f64 = 0.1;

/// `sit` (a real pose seated on a chair) moved by `shift` ([`seat_shift`]; one shift for a whole
/// clip, so that its frames keep their own motion): the upper body as recorded, the thighs as
/// recorded but resting on the floor at worst, the shins and feet laid forward along the thighs
/// on the floor, nothing below it.
pub fn seated_on_floor(sit: &Skeleton, shift: Point, floor_y: f64) -> Skeleton {
    let moved = sit.map_points(|p| [p[0] + shift[0], p[1] + shift[1], p[2] + shift[2]]);
    let model = moved.model();
    let joints = model.joints();
    let hip = |left: bool| {
        moved.joint_or_closest(if left {
            Joint::LeftHip
        } else {
            Joint::RightHip
        })
    };
    let knee_of = |left: bool| {
        let k = moved.joint_or_closest(if left {
            Joint::LeftKnee
        } else {
            Joint::RightKnee
        });
        [k[0], k[1].max(floor_y + KNEE_ABOVE_FLOOR_M), k[2]]
    };
    // forward along the thigh, on the floor
    let forward = |left: bool| {
        let (h, k) = (hip(left), knee_of(left));
        let d = [k[0] - h[0], 0.0, k[2] - h[2]];
        let n = vec3::norm(d);
        if n < 1e-6 {
            [0.0, 0.0, 0.0]
        } else {
            [d[0] / n, 0.0, d[2] / n]
        }
    };
    let mut i = 0;
    moved.map_points(|p| {
        let j = joints[i];
        i += 1;
        let left = j.name().starts_with("left");
        let (k, f) = (knee_of(left), forward(left));
        match j {
            Joint::LeftKnee | Joint::RightKnee => k,
            Joint::LeftAnkle | Joint::RightAnkle => [
                k[0] + f[0] * SHIN_M,
                floor_y + ANKLE_ABOVE_FLOOR_M,
                k[2] + f[2] * SHIN_M,
            ],
            Joint::LeftFoot | Joint::RightFoot => [
                k[0] + f[0] * (SHIN_M + FOOT_M),
                floor_y + FOOT_ABOVE_FLOOR_M,
                k[2] + f[2] * (SHIN_M + FOOT_M),
            ],
            _ => [p[0], p[1].max(floor_y + 0.02), p[2]],
        }
    })
}

/// The shift that seats `sit` on the floor with its pelvis below `at`, `feet_y` being the height
/// of a standing person's foot joints there (the median, not the lowest: one glitch below the
/// floor would seat the body too high).
pub fn seat_shift(sit: &Skeleton, at: Point, feet_y: f64) -> Point {
    let p = pelvis(sit);
    [
        at[0] - p[0],
        feet_y + PELVIS_ABOVE_FEET_M - p[1],
        at[2] - p[2],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::SkeletonModel;

    #[test]
    fn a_chair_pose_sits_on_the_floor_with_the_legs_in_front() {
        let m = SkeletonModel::KinectV1_20;
        // seated on a chair: hips at 0.5 m, knees forward (−z), feet below the knees
        let sit = Skeleton::new(
            m,
            m.joints()
                .iter()
                .map(|j| {
                    let x = if j.name().starts_with("left") {
                        0.1
                    } else {
                        -0.1
                    };
                    match j {
                        Joint::Head => [0.0, 1.2, 3.0],
                        Joint::LeftHip | Joint::RightHip => [x, 0.5, 3.0],
                        Joint::LeftKnee | Joint::RightKnee => [x, 0.5, 2.55],
                        Joint::LeftAnkle | Joint::RightAnkle => [x, 0.1, 2.55],
                        Joint::LeftFoot | Joint::RightFoot => [x, 0.05, 2.5],
                        _ => [x, 0.9, 3.0],
                    }
                })
                .collect(),
        )
        .unwrap();
        // standing feet joints 0.05 m above the floor
        let shift = seat_shift(&sit, [1.0, 0.0, 2.0], 0.05);
        let s = seated_on_floor(&sit, shift, 0.0);
        let pv = pelvis(&s);
        assert!(
            (pv[1] - 0.1).abs() < 1e-9 && (pv[0] - 1.0).abs() < 1e-9,
            "{pv:?}"
        );
        // the head as high above the pelvis as on the chair; nothing below the floor
        assert!((s.joint_or_closest(Joint::Head)[1] - 0.8).abs() < 1e-9);
        assert!(s.joints().iter().all(|p| p[1] >= 0.0));
        // the feet lie forward of the knees, along the thighs, on the floor
        let (k, f) = (
            s.joint_or_closest(Joint::LeftKnee),
            s.joint_or_closest(Joint::LeftFoot),
        );
        assert!(f[2] < k[2] - 0.4 && f[1] < 0.15, "{k:?} {f:?}");
    }
}
