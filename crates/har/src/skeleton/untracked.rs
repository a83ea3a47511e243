//! Joints a tracker reported without a position: which reported positions are none, and how a
//! pose with some joints missing is completed from the nearest joints it has.

use super::{check_count, Point, Skeleton, SkeletonModel};
use crate::error::Result;

/// Whether a reported joint position is no position at all: a coordinate that is not a number,
/// or a depth of exactly 0 (the camera's own plane, where nothing can be seen). The Kinect SDKs
/// and many exporters write a joint they could not place as 0, 0, 0 (MSRDailyActivity3D's
/// untracked joints have z = 0), and a pose with a head at the camera is what a tracker's blink
/// looks like, not where the person is.
pub fn is_no_position(p: Point) -> bool {
    p.iter().any(|v| v.is_nan()) || p[2] == 0.0
}

impl Skeleton {
    /// A pose from a frame in which some joints are missing (`None`). Each missing joint goes
    /// with the joint the frame has that is closest to it in a standing reference body (a lost
    /// foot with its ankle, a lost head with the neck): at the offset from it that it had in
    /// `previous` (the same body's pose a frame earlier, if there is one), else at its position.
    /// A tracker's blink thus leaves the joint where it was, and a joint lost for longer moves
    /// with the body. `Ok(None)` when the frame has no joint at all.
    pub fn from_partial(
        model: SkeletonModel,
        joints: &[Option<Point>],
        previous: Option<&Skeleton>,
    ) -> Result<Option<Self>> {
        check_count(model, joints.len())?;
        let previous = previous.filter(|p| p.model == model);
        let names = model.joints();
        let mut out = Vec::with_capacity(joints.len());
        for (i, p) in joints.iter().enumerate() {
            if let Some(p) = p {
                out.push(*p);
                continue;
            }
            let wanted = names[i].template();
            let nearest = joints
                .iter()
                .enumerate()
                .filter_map(|(j, q)| q.map(|q| (j, q, names[j].template())))
                .map(|(j, q, t)| {
                    (
                        j,
                        q,
                        (0..3).map(|k| (t[k] - wanted[k]).powi(2)).sum::<f64>(),
                    )
                })
                .min_by(|a, b| a.2.total_cmp(&b.2));
            let Some((j, q, _)) = nearest else {
                return Ok(None);
            };
            out.push(match previous {
                Some(prev) => {
                    let (was, anchor) = (prev.joints[i], prev.joints[j]);
                    [0, 1, 2].map(|k| q[k] + was[k] - anchor[k])
                }
                None => q,
            });
        }
        Self::new(model, out).map(Some)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Joint;

    #[test]
    fn no_position_is_a_nan_or_a_depth_of_zero() {
        assert!(is_no_position([0.0, 0.0, 0.0]));
        assert!(is_no_position([0.3, -0.2, 0.0]));
        assert!(is_no_position([f64::NAN, 1.0, 2.0]));
        assert!(!is_no_position([0.0, 0.0, 2.4]));
        assert!(!is_no_position([0.0, 0.0, -0.0001]));
    }

    #[test]
    fn a_missing_joint_takes_its_nearest_present_joint() {
        let model = SkeletonModel::KinectV1_20;
        let mut joints = template_body(model);
        let foot = model.index_of(Joint::LeftFoot).unwrap();
        let ankle = model.index_of(Joint::LeftAnkle).unwrap();
        let head = model.index_of(Joint::Head).unwrap();
        let neck = model.index_of(Joint::Neck).unwrap();
        joints[foot] = None;
        joints[head] = None;
        let full = Skeleton::from_tracked(model, &template_body(model)).unwrap();
        let s = Skeleton::from_partial(model, &joints, None)
            .unwrap()
            .unwrap();
        assert_eq!(s.joints()[foot], joints[ankle].unwrap());
        assert_eq!(s.joints()[head], joints[neck].unwrap());
        for (i, p) in joints.iter().enumerate() {
            if let Some(p) = p {
                assert_eq!(s.joints()[i], *p, "joint {i} kept");
            }
        }
        // a frame earlier the body was whole: the lost joints keep their offsets from their
        // nearest joints, so a body that has since moved 1 m to the side takes them along
        let moved: Vec<Option<Point>> = joints
            .iter()
            .map(|p| p.map(|p| [p[0] + 1.0, p[1], p[2]]))
            .collect();
        let s = Skeleton::from_partial(model, &moved, Some(&full))
            .unwrap()
            .unwrap();
        let want = full.map_points(|p| [p[0] + 1.0, p[1], p[2]]);
        for (got, want) in s.joints().iter().zip(want.joints()) {
            for k in 0..3 {
                assert!((got[k] - want[k]).abs() < 1e-12, "{got:?} {want:?}");
            }
        }
        assert_eq!(
            Skeleton::from_partial(model, &[None; 20], Some(&full)),
            Ok(None)
        );
        assert!(Skeleton::from_partial(model, &[None; 19], None).is_err());
    }

    fn template_body(model: SkeletonModel) -> Vec<Option<Point>> {
        model
            .joints()
            .iter()
            .map(|j| {
                let t = j.template();
                Some([t[0], t[1], t[2] + 2.5])
            })
            .collect()
    }
}
