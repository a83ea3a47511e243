//! Validated body poses, and their conversion between skeleton models (15, 20, 25 and 32
//! joints: `model`).

use crate::error::{HarError, Result};
use serde::{Deserialize, Serialize};

mod joint;
mod model;
pub mod untracked;

pub use joint::{Joint, Point};
use model::closest_index;
pub use model::SkeletonModel;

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
        assert_eq!(SkeletonModel::K4abt32.joint_count(), 32);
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
    fn k4abt_joints_are_in_the_sdks_order_and_convert_to_the_kinects() {
        let m = SkeletonModel::K4abt32;
        // k4abt_joint_id_t: PELVIS 0, NECK 3, CLAVICLE_RIGHT 11, HIP_LEFT 18, HEAD 26, EAR_RIGHT 31
        for (index, joint) in [
            (0, Joint::HipCenter),
            (3, Joint::Neck),
            (11, Joint::RightClavicle),
            (18, Joint::LeftHip),
            (26, Joint::Head),
            (31, Joint::RightEar),
        ] {
            assert_eq!(m.index_of(joint), Some(index), "{joint:?}");
        }
        let joints: Vec<Point> = (0..32).map(|i| [i as f64, 1.0, 2.0]).collect();
        let s = Skeleton::new(m, joints).unwrap();
        // every Kinect v1 joint is a K4ABT joint: the conversion only picks
        let v1 = s.convert(SkeletonModel::KinectV1_20);
        for &joint in SkeletonModel::KinectV1_20.joints() {
            assert_eq!(v1.joint(joint), s.joint(joint), "{joint:?}");
        }
        // Kinect v2's own neck, which K4ABT lacks, stands at the base of the neck
        let v2 = s.convert(SkeletonModel::KinectV2_25);
        assert_eq!(v2.joint(Joint::UpperNeck), s.joint(Joint::Neck));
        // and from NiTE's 15 joints, the face is at the head, the clavicles at the neck
        let nite = Skeleton::new(
            SkeletonModel::Nite15,
            (0..15).map(|i| [i as f64, 0.0, 0.0]).collect(),
        )
        .unwrap();
        let k = nite.convert(m);
        for face in [Joint::Nose, Joint::LeftEye, Joint::RightEar] {
            assert_eq!(k.joint(face), nite.joint(Joint::Head), "{face:?}");
        }
        assert_eq!(k.joint(Joint::LeftClavicle), nite.joint(Joint::Neck));
        let mirrored = s.mirrored();
        let left_ear = s.joint(Joint::LeftEar).unwrap();
        assert_eq!(
            mirrored.joint(Joint::RightEar).unwrap(),
            [-left_ear[0], left_ear[1], left_ear[2]]
        );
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
