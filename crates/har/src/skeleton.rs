//! Skeleton models (15, 20 and 25 joints), validated frames, and conversion between models.

use crate::error::{HarError, Result};
use serde::{Deserialize, Serialize};
use std::fmt;

pub mod untracked;

/// A 3-D point in metres, camera frame: x right, y up, z away from the camera.
pub type Point = [f64; 3];

/// Anatomical joints: the union of the joints of every skeleton model we read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[allow(missing_docs)]
pub enum Joint {
    Head,
    /// Kinect v2's own neck joint, between the head and the shoulders' centre.
    UpperNeck,
    /// The centre of the shoulders (NiTE "neck", Kinect v1 ShoulderCenter, v2 SpineShoulder).
    Neck,
    /// The middle of the spine (NiTE "torso", Kinect v1 Spine, v2 SpineMid).
    Torso,
    HipCenter,
    LeftShoulder,
    LeftElbow,
    LeftWrist,
    LeftHand,
    LeftHandTip,
    LeftThumb,
    RightShoulder,
    RightElbow,
    RightWrist,
    RightHand,
    RightHandTip,
    RightThumb,
    LeftHip,
    LeftKnee,
    LeftAnkle,
    LeftFoot,
    RightHip,
    RightKnee,
    RightAnkle,
    RightFoot,
}

impl Joint {
    /// Position in a standing reference body (metres, x towards the person's left), used to
    /// find the closest available joint when converting between models.
    pub(crate) fn template(self) -> Point {
        use Joint::*;
        let left = |p: Point| p;
        let right = |p: Point| [-p[0], p[1], p[2]];
        match self {
            Head => [0.0, 1.65, 0.0],
            UpperNeck => [0.0, 1.52, 0.0],
            Neck => [0.0, 1.45, 0.0],
            Torso => [0.0, 1.2, 0.0],
            HipCenter => [0.0, 1.0, 0.0],
            LeftShoulder => left([0.18, 1.45, 0.0]),
            LeftElbow => left([0.45, 1.45, 0.0]),
            LeftWrist => left([0.7, 1.45, 0.0]),
            LeftHand => left([0.78, 1.45, 0.0]),
            LeftHandTip => left([0.86, 1.45, 0.0]),
            LeftThumb => left([0.76, 1.48, 0.03]),
            LeftHip => left([0.1, 0.95, 0.0]),
            LeftKnee => left([0.1, 0.5, 0.0]),
            LeftAnkle => left([0.1, 0.08, 0.0]),
            LeftFoot => left([0.1, 0.02, 0.08]),
            RightShoulder => right([0.18, 1.45, 0.0]),
            RightElbow => right([0.45, 1.45, 0.0]),
            RightWrist => right([0.7, 1.45, 0.0]),
            RightHand => right([0.78, 1.45, 0.0]),
            RightHandTip => right([0.86, 1.45, 0.0]),
            RightThumb => right([0.76, 1.48, 0.03]),
            RightHip => right([0.1, 0.95, 0.0]),
            RightKnee => right([0.1, 0.5, 0.0]),
            RightAnkle => right([0.1, 0.08, 0.0]),
            RightFoot => right([0.1, 0.02, 0.08]),
        }
    }

    /// The same joint on the other side of the body (itself for joints on the midline).
    pub fn mirrored(self) -> Joint {
        use Joint::*;
        match self {
            LeftShoulder => RightShoulder,
            LeftElbow => RightElbow,
            LeftWrist => RightWrist,
            LeftHand => RightHand,
            LeftHandTip => RightHandTip,
            LeftThumb => RightThumb,
            LeftHip => RightHip,
            LeftKnee => RightKnee,
            LeftAnkle => RightAnkle,
            LeftFoot => RightFoot,
            RightShoulder => LeftShoulder,
            RightElbow => LeftElbow,
            RightWrist => LeftWrist,
            RightHand => LeftHand,
            RightHandTip => LeftHandTip,
            RightThumb => LeftThumb,
            RightHip => LeftHip,
            RightKnee => LeftKnee,
            RightAnkle => LeftAnkle,
            RightFoot => LeftFoot,
            other => other,
        }
    }

    /// A stable snake_case name.
    pub fn name(self) -> &'static str {
        use Joint::*;
        match self {
            Head => "head",
            UpperNeck => "upper_neck",
            Neck => "neck",
            Torso => "torso",
            HipCenter => "hip_center",
            LeftShoulder => "left_shoulder",
            LeftElbow => "left_elbow",
            LeftWrist => "left_wrist",
            LeftHand => "left_hand",
            LeftHandTip => "left_hand_tip",
            LeftThumb => "left_thumb",
            RightShoulder => "right_shoulder",
            RightElbow => "right_elbow",
            RightWrist => "right_wrist",
            RightHand => "right_hand",
            RightHandTip => "right_hand_tip",
            RightThumb => "right_thumb",
            LeftHip => "left_hip",
            LeftKnee => "left_knee",
            LeftAnkle => "left_ankle",
            LeftFoot => "left_foot",
            RightHip => "right_hip",
            RightKnee => "right_knee",
            RightAnkle => "right_ankle",
            RightFoot => "right_foot",
        }
    }
}

use Joint as J;

const NITE15: [Joint; 15] = [
    J::Head,
    J::Neck,
    J::Torso,
    J::LeftShoulder,
    J::LeftElbow,
    J::RightShoulder,
    J::RightElbow,
    J::LeftHip,
    J::LeftKnee,
    J::RightHip,
    J::RightKnee,
    J::LeftHand,
    J::RightHand,
    J::LeftFoot,
    J::RightFoot,
];

const KINECT_V1_20: [Joint; 20] = [
    J::HipCenter,
    J::Torso,
    J::Neck,
    J::Head,
    J::LeftShoulder,
    J::LeftElbow,
    J::LeftWrist,
    J::LeftHand,
    J::RightShoulder,
    J::RightElbow,
    J::RightWrist,
    J::RightHand,
    J::LeftHip,
    J::LeftKnee,
    J::LeftAnkle,
    J::LeftFoot,
    J::RightHip,
    J::RightKnee,
    J::RightAnkle,
    J::RightFoot,
];

const KINECT_V2_25: [Joint; 25] = [
    J::HipCenter,
    J::Torso,
    J::UpperNeck,
    J::Head,
    J::LeftShoulder,
    J::LeftElbow,
    J::LeftWrist,
    J::LeftHand,
    J::RightShoulder,
    J::RightElbow,
    J::RightWrist,
    J::RightHand,
    J::LeftHip,
    J::LeftKnee,
    J::LeftAnkle,
    J::LeftFoot,
    J::RightHip,
    J::RightKnee,
    J::RightAnkle,
    J::RightFoot,
    J::Neck,
    J::LeftHandTip,
    J::LeftThumb,
    J::RightHandTip,
    J::RightThumb,
];

/// A body tracker's skeleton layout: which joints, in which order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SkeletonModel {
    /// OpenNI / NiTE, 15 joints (CAD-60, SBU).
    Nite15,
    /// Kinect SDK v1, 20 joints (MSRDailyActivity3D).
    KinectV1_20,
    /// Kinect SDK v2, 25 joints.
    KinectV2_25,
}

impl SkeletonModel {
    /// Every model.
    pub const ALL: [SkeletonModel; 3] = [Self::Nite15, Self::KinectV1_20, Self::KinectV2_25];

    /// The joints in the model's own order.
    pub fn joints(self) -> &'static [Joint] {
        match self {
            Self::Nite15 => &NITE15,
            Self::KinectV1_20 => &KINECT_V1_20,
            Self::KinectV2_25 => &KINECT_V2_25,
        }
    }

    /// Number of joints.
    pub fn joint_count(self) -> usize {
        self.joints().len()
    }

    /// Index of a joint in this model, if the model has it.
    pub fn index_of(self, joint: Joint) -> Option<usize> {
        self.joints().iter().position(|j| *j == joint)
    }

    /// The wire name (`nite15`, `kinect_v1_20`, `kinect_v2_25`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Nite15 => "nite15",
            Self::KinectV1_20 => "kinect_v1_20",
            Self::KinectV2_25 => "kinect_v2_25",
        }
    }

    /// Parse a wire name.
    pub fn parse(name: &str) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|m| m.name() == name)
            .ok_or_else(|| HarError::UnknownSkeletonModel(name.to_string()))
    }

    /// For each joint of `target`, the index of the joint of `self` that stands for it: the same
    /// joint where `self` has it, otherwise the closest one in a standing reference body.
    pub fn mapping_to(self, target: SkeletonModel) -> Vec<usize> {
        target
            .joints()
            .iter()
            .map(|&wanted| {
                self.index_of(wanted)
                    .unwrap_or_else(|| closest_index(self, wanted))
            })
            .collect()
    }
}

impl fmt::Display for SkeletonModel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One validated body pose: every joint present and finite, in the model's order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Skeleton {
    model: SkeletonModel,
    joints: Vec<Point>,
}

impl Skeleton {
    /// Validate a pose with every joint given.
    pub fn new(model: SkeletonModel, joints: Vec<Point>) -> Result<Self> {
        check_count(model, joints.len())?;
        for (i, p) in joints.iter().enumerate() {
            if p.iter().any(|v| !v.is_finite()) {
                return Err(HarError::NonFiniteJoint {
                    index: i,
                    joint: model.joints()[i].name(),
                });
            }
        }
        Ok(Self { model, joints })
    }

    /// Validate a pose in which a tracker may have lost joints (`None`); a lost joint is an error
    /// that names it.
    pub fn from_tracked(model: SkeletonModel, joints: &[Option<Point>]) -> Result<Self> {
        check_count(model, joints.len())?;
        let mut out = Vec::with_capacity(joints.len());
        for (i, p) in joints.iter().enumerate() {
            match p {
                Some(p) => out.push(*p),
                None => {
                    return Err(HarError::MissingJoint {
                        index: i,
                        joint: model.joints()[i].name(),
                    })
                }
            }
        }
        Self::new(model, out)
    }

    /// The skeleton model.
    pub fn model(&self) -> SkeletonModel {
        self.model
    }

    /// Joint positions in the model's order.
    pub fn joints(&self) -> &[Point] {
        &self.joints
    }

    /// Position of an anatomical joint, if this model has it.
    pub fn joint(&self, joint: Joint) -> Option<Point> {
        self.model.index_of(joint).map(|i| self.joints[i])
    }

    /// Position of a joint, or of the closest joint this model has.
    pub fn joint_or_closest(&self, joint: Joint) -> Point {
        self.joint(joint)
            .unwrap_or_else(|| self.joints[closest_index(self.model, joint)])
    }

    /// The same pose in another skeleton model.
    pub fn convert(&self, target: SkeletonModel) -> Skeleton {
        if target == self.model {
            return self.clone();
        }
        let map = self.model.mapping_to(target);
        Skeleton {
            model: target,
            joints: map.iter().map(|&i| self.joints[i]).collect(),
        }
    }

    /// The pose seen in a mirror (x negated, left and right swapped): a left-handed person's
    /// movement becomes a right-handed one's.
    pub fn mirrored(&self) -> Skeleton {
        let joints = self
            .model
            .joints()
            .iter()
            .map(|j| {
                let src = self.model.index_of(j.mirrored()).unwrap_or(0);
                let p = self.joints[src];
                [-p[0], p[1], p[2]]
            })
            .collect();
        Skeleton {
            model: self.model,
            joints,
        }
    }

    /// Apply a function to every joint position (the result stays finite if `f` keeps it so).
    pub fn map_points(&self, mut f: impl FnMut(Point) -> Point) -> Skeleton {
        Skeleton {
            model: self.model,
            joints: self.joints.iter().map(|&p| f(p)).collect(),
        }
    }
}

fn closest_index(model: SkeletonModel, joint: Joint) -> usize {
    let w = joint.template();
    let mut best = (f64::INFINITY, 0);
    for (i, j) in model.joints().iter().enumerate() {
        let t = j.template();
        let d = (0..3).map(|k| (t[k] - w[k]).powi(2)).sum::<f64>();
        if d < best.0 {
            best = (d, i);
        }
    }
    best.1
}

fn check_count(model: SkeletonModel, got: usize) -> Result<()> {
    if got != model.joint_count() {
        return Err(HarError::WrongJointCount {
            model: model.name(),
            expected: model.joint_count(),
            got,
        });
    }
    Ok(())
}

/// Vector helpers on points.
pub mod vec3 {
    use super::Point;
    /// a - b
    pub fn sub(a: Point, b: Point) -> Point {
        [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
    }
    /// Euclidean norm.
    pub fn norm(a: Point) -> f64 {
        (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
    }
    /// Euclidean distance.
    pub fn dist(a: Point, b: Point) -> f64 {
        norm(sub(a, b))
    }
    /// Midpoint.
    pub fn mid(a: Point, b: Point) -> Point {
        [
            (a[0] + b[0]) / 2.0,
            (a[1] + b[1]) / 2.0,
            (a[2] + b[2]) / 2.0,
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joint_counts_match_the_models() {
        assert_eq!(SkeletonModel::Nite15.joint_count(), 15);
        assert_eq!(SkeletonModel::KinectV1_20.joint_count(), 20);
        assert_eq!(SkeletonModel::KinectV2_25.joint_count(), 25);
        for m in SkeletonModel::ALL {
            assert_eq!(SkeletonModel::parse(m.name()), Ok(m));
        }
        assert!(SkeletonModel::parse("kinect").is_err());
    }

    #[test]
    fn wrong_count_and_non_finite_are_named() {
        let err = Skeleton::new(SkeletonModel::Nite15, vec![[0.0; 3]; 14]).unwrap_err();
        assert_eq!(
            err,
            HarError::WrongJointCount {
                model: "nite15",
                expected: 15,
                got: 14
            }
        );
        let mut j = vec![[0.0; 3]; 15];
        j[12][1] = f64::NAN;
        let err = Skeleton::new(SkeletonModel::Nite15, j.clone()).unwrap_err();
        assert_eq!(
            err,
            HarError::NonFiniteJoint {
                index: 12,
                joint: "right_hand"
            }
        );
        j[12][1] = f64::INFINITY;
        assert!(Skeleton::new(SkeletonModel::Nite15, j).is_err());
        let mut t: Vec<Option<Point>> = vec![Some([0.0; 3]); 20];
        t[3] = None;
        let err = Skeleton::from_tracked(SkeletonModel::KinectV1_20, &t).unwrap_err();
        assert_eq!(
            err,
            HarError::MissingJoint {
                index: 3,
                joint: "head"
            }
        );
    }

    #[test]
    fn conversion_keeps_shared_joints_and_fills_the_closest() {
        let joints: Vec<Point> = (0..15).map(|i| [i as f64, 0.0, 0.0]).collect();
        let s = Skeleton::new(SkeletonModel::Nite15, joints).unwrap();
        let v1 = s.convert(SkeletonModel::KinectV1_20);
        assert_eq!(v1.joints().len(), 20);
        // shared joints keep their position
        assert_eq!(v1.joint(Joint::Head), s.joint(Joint::Head));
        assert_eq!(v1.joint(Joint::RightFoot), s.joint(Joint::RightFoot));
        // wrists take the hands, ankles the feet
        assert_eq!(v1.joint(Joint::LeftWrist), s.joint(Joint::LeftHand));
        assert_eq!(v1.joint(Joint::RightAnkle), s.joint(Joint::RightFoot));
        // and back: NiTE's joints are all in Kinect v1
        let back = v1.convert(SkeletonModel::Nite15);
        assert_eq!(back, s);
        let v2 = v1.convert(SkeletonModel::KinectV2_25);
        assert_eq!(v2.joint(Joint::LeftHandTip), s.joint(Joint::LeftHand));
        assert_eq!(v2.joint(Joint::UpperNeck), s.joint(Joint::Neck));
    }

    #[test]
    fn mirroring_swaps_sides_and_is_an_involution() {
        let joints: Vec<Point> = (0..15).map(|i| [i as f64, 1.0, 2.0]).collect();
        let s = Skeleton::new(SkeletonModel::Nite15, joints).unwrap();
        let m = s.mirrored();
        let lh = s.joint(Joint::LeftHand).unwrap();
        assert_eq!(m.joint(Joint::RightHand).unwrap(), [-lh[0], lh[1], lh[2]]);
        assert_eq!(m.mirrored(), s);
    }
}
