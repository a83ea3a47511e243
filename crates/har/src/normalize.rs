//! Pose normalisations: the posture net's two input encodings and the key-pose feature of ch. 3.

use crate::skeleton::{vec3, Joint, Point, Skeleton, SkeletonModel};
use serde::{Deserialize, Serialize};

/// Number of posture-net inputs: 20 joints (Kinect v1 layout) × 3.
pub const POSTURE_INPUTS: usize = 60;

/// How a pose becomes the posture net's 60 inputs. Every model is first converted to the
/// 20-joint Kinect v1 layout (missing joints take the closest available one).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PostureNormalisation {
    /// The thesis's: each joint vector (camera frame) divided by its Euclidean norm.
    Thesis,
    /// Ours: origin at the torso joint, divided by the trunk length (neck → torso → mid-hips),
    /// so that it is invariant to where the person stands and to body size.
    TorsoCentred,
}

impl PostureNormalisation {
    /// Both variants, for evaluation.
    pub const ALL: [PostureNormalisation; 2] = [Self::Thesis, Self::TorsoCentred];

    /// A stable name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Thesis => "thesis",
            Self::TorsoCentred => "torso_centred",
        }
    }

    /// The 60 inputs for one pose.
    pub fn inputs(self, skeleton: &Skeleton) -> [f32; POSTURE_INPUTS] {
        let s = skeleton.convert(SkeletonModel::KinectV1_20);
        let mut out = [0f32; POSTURE_INPUTS];
        match self {
            Self::Thesis => {
                for (i, p) in s.joints().iter().enumerate() {
                    let n = vec3::norm(*p).max(1e-9);
                    for k in 0..3 {
                        out[3 * i + k] = (p[k] / n) as f32;
                    }
                }
            }
            Self::TorsoCentred => {
                let (origin, scale) = trunk_frame(&s);
                for (i, p) in s.joints().iter().enumerate() {
                    for k in 0..3 {
                        out[3 * i + k] = ((p[k] - origin[k]) / scale) as f32;
                    }
                }
            }
        }
        out
    }
}

/// The torso joint and the trunk length (neck–torso plus torso–mid-hips, at least 1 cm).
fn trunk_frame(s: &Skeleton) -> (Point, f64) {
    let torso = s.joint_or_closest(Joint::Torso);
    let neck = s.joint_or_closest(Joint::Neck);
    let hips = vec3::mid(
        s.joint_or_closest(Joint::LeftHip),
        s.joint_or_closest(Joint::RightHip),
    );
    let scale = (vec3::dist(neck, torso) + vec3::dist(torso, hips)).max(0.01);
    (torso, scale)
}

/// Which joints enter the key-pose feature (the torso is the origin and never enters).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JointSubset {
    /// Head, neck, hands, feet (7 joints with the torso; the thesis's smallest configuration).
    J7,
    /// J7 plus elbows and knees (11 joints with the torso).
    J11,
    /// All 15 NiTE joints.
    J15,
}

impl JointSubset {
    /// Every configuration, for the sweeps.
    pub const ALL: [JointSubset; 3] = [Self::J7, Self::J11, Self::J15];

    /// The joints used (never the torso).
    pub fn joints(self) -> &'static [Joint] {
        use Joint::*;
        const J7: [Joint; 6] = [Head, Neck, LeftHand, RightHand, LeftFoot, RightFoot];
        const J11: [Joint; 10] = [
            Head, Neck, LeftHand, RightHand, LeftFoot, RightFoot, LeftElbow, RightElbow, LeftKnee,
            RightKnee,
        ];
        const J15: [Joint; 14] = [
            Head,
            Neck,
            LeftShoulder,
            LeftElbow,
            RightShoulder,
            RightElbow,
            LeftHip,
            LeftKnee,
            RightHip,
            RightKnee,
            LeftHand,
            RightHand,
            LeftFoot,
            RightFoot,
        ];
        match self {
            Self::J7 => &J7,
            Self::J11 => &J11,
            Self::J15 => &J15,
        }
    }

    /// A stable name.
    pub fn name(self) -> &'static str {
        match self {
            Self::J7 => "j7",
            Self::J11 => "j11",
            Self::J15 => "j15",
        }
    }

    /// Parse a name (`j7`, `j11`, `j15`).
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|j| j.name() == s)
    }

    /// Feature dimension: 3 per joint.
    pub fn dim(self) -> usize {
        3 * self.joints().len()
    }
}

/// The thesis's key-pose feature of one frame: origin at the torso, scaled by the neck–torso
/// distance, the chosen joints' coordinates concatenated.
pub fn posture_feature(s: &Skeleton, subset: JointSubset, out: &mut Vec<f64>) {
    let torso = s.joint_or_closest(Joint::Torso);
    let neck = s.joint_or_closest(Joint::Neck);
    let scale = vec3::dist(neck, torso).max(0.01);
    for &j in subset.joints() {
        let p = s.joint_or_closest(j);
        for k in 0..3 {
            out.push((p[k] - torso[k]) / scale);
        }
    }
}

/// The mean heading of a sequence: the angle, about the vertical axis, of the line from the right
/// to the left shoulder. Rotating by its negative makes the person's shoulders face the camera.
pub fn mean_heading(seq: &[Skeleton]) -> f64 {
    let (mut sx, mut sz) = (0.0, 0.0);
    for s in seq {
        let d = vec3::sub(
            s.joint_or_closest(Joint::LeftShoulder),
            s.joint_or_closest(Joint::RightShoulder),
        );
        let n = (d[0] * d[0] + d[2] * d[2]).sqrt();
        if n > 1e-6 {
            sx += d[0] / n;
            sz += d[2] / n;
        }
    }
    sz.atan2(sx)
}

/// Rotate a pose about the vertical axis through its torso by `angle` radians.
pub fn rotate_yaw(s: &Skeleton, angle: f64) -> Skeleton {
    let c = s.joint_or_closest(Joint::Torso);
    let (sin, cos) = angle.sin_cos();
    s.map_points(|p| {
        let (x, z) = (p[0] - c[0], p[2] - c[2]);
        [c[0] + cos * x - sin * z, p[1], c[2] + sin * x + cos * z]
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn body() -> Skeleton {
        let joints: Vec<Point> = (0..15)
            .map(|i| {
                let f = i as f64;
                [0.1 * f.sin(), 1.0 + 0.05 * f, 2.0 + 0.03 * f.cos()]
            })
            .collect();
        Skeleton::new(SkeletonModel::Nite15, joints).unwrap()
    }

    fn close(a: &[f64], b: &[f64]) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9)
    }

    #[test]
    fn key_pose_feature_is_translation_and_scale_invariant() {
        let s = body();
        let moved = s.map_points(|p| [p[0] + 0.7, p[1] - 0.3, p[2] + 1.5]);
        let scaled = s.map_points(|p| [p[0] * 1.3, p[1] * 1.3, p[2] * 1.3]);
        for subset in JointSubset::ALL {
            let (mut a, mut b, mut c) = (vec![], vec![], vec![]);
            posture_feature(&s, subset, &mut a);
            posture_feature(&moved, subset, &mut b);
            posture_feature(&scaled, subset, &mut c);
            assert_eq!(a.len(), subset.dim());
            assert!(close(&a, &b), "translation changed the feature");
            assert!(close(&a, &c), "scale changed the feature");
        }
        // but a real change of pose does change it
        let other = s.map_points(|p| [p[0], p[1] * 0.5, p[2]]);
        let (mut a, mut d) = (vec![], vec![]);
        posture_feature(&s, JointSubset::J15, &mut a);
        posture_feature(&other, JointSubset::J15, &mut d);
        assert!(!close(&a, &d));
    }

    #[test]
    fn torso_centred_inputs_are_invariant_and_thesis_inputs_are_unit_vectors() {
        let s = body();
        let moved = s.map_points(|p| [p[0] * 0.8 + 0.4, p[1] * 0.8 + 0.1, p[2] * 0.8 - 0.2]);
        let a = PostureNormalisation::TorsoCentred.inputs(&s);
        let b = PostureNormalisation::TorsoCentred.inputs(&moved);
        assert!(a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-5));
        let t = PostureNormalisation::Thesis.inputs(&s);
        for j in 0..20 {
            let n: f32 = (0..3).map(|k| t[3 * j + k].powi(2)).sum();
            assert!((n - 1.0).abs() < 1e-5);
        }
        // thesis inputs are scale invariant (a direction), not translation invariant
        let scaled = s.map_points(|p| [p[0] * 2.0, p[1] * 2.0, p[2] * 2.0]);
        let ts = PostureNormalisation::Thesis.inputs(&scaled);
        assert!(t.iter().zip(&ts).all(|(x, y)| (x - y).abs() < 1e-5));
    }

    #[test]
    fn yaw_rotation_undoes_a_heading() {
        let s = body();
        let h = mean_heading(std::slice::from_ref(&s));
        let turned = rotate_yaw(&s, 0.6);
        let h2 = mean_heading(std::slice::from_ref(&turned));
        let diff = (h2 - h + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI)
            - std::f64::consts::PI;
        assert!((diff - 0.6).abs() < 1e-9, "diff {diff}");
        let aligned = rotate_yaw(&turned, -h2);
        assert!(mean_heading(std::slice::from_ref(&aligned)).abs() < 1e-9);
    }
}
