//! Pose normalisations: the posture net's input encodings and the key-pose feature of ch. 3.

use crate::skeleton::{vec3, Joint, Point, Skeleton, SkeletonModel};
use serde::{Deserialize, Serialize};

/// The most posture-net inputs an encoding has: 20 joints (Kinect v1 layout) × 3, and twelve.
pub const POSTURE_INPUTS: usize = 72;
/// The inputs of [`PostureNormalisation::BodyAngles`].
pub const BODY_ANGLE_INPUTS: usize = 12;

/// How a pose becomes the posture net's inputs (the first [`PostureNormalisation::input_len`]
/// of [`POSTURE_INPUTS`] slots). Every model is first converted to the 20-joint Kinect v1 layout
/// (missing joints take the closest available one).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PostureNormalisation {
    /// The thesis's: each joint vector (camera frame) divided by its Euclidean norm.
    Thesis,
    /// Ours: origin at the torso joint, divided by the trunk length (neck → torso → mid-hips),
    /// so that it is invariant to where the person stands and to body size.
    TorsoCentred,
    /// Ours, since session 18: twelve numbers that carry the trunk's and the legs' shape and
    /// nothing of where the camera is ([`body_angles`]). Added after SBU's camera placement
    /// showed the other two read the camera as much as the body (EVALUATION.md, "Posture across
    /// sensors").
    BodyAngles,
    /// Both: the torso-centred joints and the body angles.
    TorsoAndAngles,
}

impl PostureNormalisation {
    /// Every variant, for evaluation.
    pub const ALL: [PostureNormalisation; 4] = [
        Self::Thesis,
        Self::TorsoCentred,
        Self::BodyAngles,
        Self::TorsoAndAngles,
    ];

    /// How many of the [`POSTURE_INPUTS`] slots the encoding fills.
    pub fn input_len(self) -> usize {
        match self {
            Self::Thesis | Self::TorsoCentred => 3 * 20,
            Self::BodyAngles => BODY_ANGLE_INPUTS,
            Self::TorsoAndAngles => 3 * 20 + BODY_ANGLE_INPUTS,
        }
    }

    /// Whether turning the body about the vertical changes the inputs (so that copies turned
    /// so teach the net something).
    pub fn sees_yaw(self) -> bool {
        self != Self::BodyAngles
    }

    /// A stable name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Thesis => "thesis",
            Self::TorsoCentred => "torso_centred",
            Self::BodyAngles => "body_angles",
            Self::TorsoAndAngles => "torso_and_angles",
        }
    }

    /// The inputs for one pose (the first [`Self::input_len`] slots; the rest stay zero).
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
            Self::TorsoCentred | Self::TorsoAndAngles => {
                let (origin, scale) = trunk_frame(&s);
                for (i, p) in s.joints().iter().enumerate() {
                    for k in 0..3 {
                        out[3 * i + k] = ((p[k] - origin[k]) / scale) as f32;
                    }
                }
                if self == Self::TorsoAndAngles {
                    for (o, v) in out[60..].iter_mut().zip(body_angles(&s)) {
                        *o = v as f32;
                    }
                }
            }
            Self::BodyAngles => {
                for (o, v) in out.iter_mut().zip(body_angles(&s)) {
                    *o = v as f32;
                }
            }
        }
        out
    }
}

/// The unit vector along `v` (zero for a vanishing one).
fn unit(v: Point) -> Point {
    let n = vec3::norm(v);
    if n < 1e-9 {
        [0.0; 3]
    } else {
        [v[0] / n, v[1] / n, v[2] / n]
    }
}

fn dot(a: Point, b: Point) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// A pair's values, lower first: the net does not learn which leg is which.
fn sorted(a: f64, b: f64) -> [f64; 2] {
    [a.min(b), a.max(b)]
}

/// The trunk's and the legs' shape in [`BODY_ANGLE_INPUTS`] numbers, with the stream's up axis
/// (y, gravity-aligned by the contract) as the vertical. What standing, sitting and lying are:
/// - the trunk's uprightness (cosine of its angle to the vertical, neck over pelvis);
/// - each thigh's and each shin's downwardness (cosine to the downward vertical);
/// - each knee's straightness (cosine between thigh and shin) and each hip's (between the trunk
///   and the thigh, 1 when the leg continues the trunk);
/// - the head's height above the lower ankle over the body's length (head–neck, trunk, thigh
///   and shin), the pelvis's over the leg's length, and the head's over the pelvis's over the
///   trunk's length.
///
/// Nothing depends on where the camera stands, how far the person is, how tall they are or which
/// way they face, and the arms never enter: a standing person waving is still standing. Only the
/// camera's tilt would move the angles, and by its own size (a few degrees), where sitting and
/// standing thighs differ by about 80°. Pairs are given lower first, so left and right are alike.
pub fn body_angles(s: &Skeleton) -> [f64; BODY_ANGLE_INPUTS] {
    const UP: Point = [0.0, 1.0, 0.0];
    const DOWN: Point = [0.0, -1.0, 0.0];
    let j = |joint| s.joint_or_closest(joint);
    let (head, neck) = (j(Joint::Head), j(Joint::Neck));
    let (hip_l, hip_r) = (j(Joint::LeftHip), j(Joint::RightHip));
    let (knee_l, knee_r) = (j(Joint::LeftKnee), j(Joint::RightKnee));
    let (ankle_l, ankle_r) = (j(Joint::LeftAnkle), j(Joint::RightAnkle));
    let pelvis = vec3::mid(hip_l, hip_r);
    let trunk = vec3::sub(neck, pelvis);
    let (thigh_l, thigh_r) = (vec3::sub(knee_l, hip_l), vec3::sub(knee_r, hip_r));
    let (shin_l, shin_r) = (vec3::sub(ankle_l, knee_l), vec3::sub(ankle_r, knee_r));
    let trunk_up = unit(trunk);
    let down = |v: Point| dot(unit(v), DOWN);
    let straight = |a: Point, b: Point| dot(unit(a), unit(b));
    let thigh_len = (vec3::norm(thigh_l) + vec3::norm(thigh_r)) / 2.0;
    let shin_len = (vec3::norm(shin_l) + vec3::norm(shin_r)) / 2.0;
    let (trunk_len, neck_len) = (vec3::norm(trunk), vec3::dist(head, neck));
    let ankle_y = ankle_l[1].min(ankle_r[1]);
    let per = |h: f64, len: f64| h / len.max(0.01);
    let [thigh_lo, thigh_hi] = sorted(down(thigh_l), down(thigh_r));
    let [shin_lo, shin_hi] = sorted(down(shin_l), down(shin_r));
    let [knee_lo, knee_hi] = sorted(straight(thigh_l, shin_l), straight(thigh_r, shin_r));
    let trunk_down = [-trunk_up[0], -trunk_up[1], -trunk_up[2]];
    let hip = |thigh: Point| dot(unit(thigh), trunk_down);
    let [hip_lo, hip_hi] = sorted(hip(thigh_l), hip(thigh_r));
    [
        dot(trunk_up, UP),
        thigh_lo,
        thigh_hi,
        shin_lo,
        shin_hi,
        knee_lo,
        knee_hi,
        hip_lo,
        hip_hi,
        per(
            head[1] - ankle_y,
            neck_len + trunk_len + thigh_len + shin_len,
        ),
        per(pelvis[1] - ankle_y, thigh_len + shin_len),
        per(head[1] - pelvis[1], neck_len + trunk_len),
    ]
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

/// A pose as a camera pitched `angle` radians further down sees it: turned about the camera's
/// left-right (x) axis, z towards y (a negative `angle`: a camera pitched up).
pub fn pitch_down(s: &Skeleton, angle: f64) -> Skeleton {
    let (sin, cos) = angle.sin_cos();
    s.map_points(|[x, y, z]| [x, y * cos + z * sin, -y * sin + z * cos])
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

    /// A Kinect v1 body: standing straight, or seated on a chair (thighs forward, shins down).
    fn kinect_body(seated: bool) -> Skeleton {
        let model = SkeletonModel::KinectV1_20;
        let joints: Vec<Point> = model
            .joints()
            .iter()
            .map(|&j| {
                let p = j.template();
                let knee_y = 0.5;
                match (seated, j) {
                    (true, Joint::LeftKnee | Joint::RightKnee) => [p[0], knee_y, 0.45],
                    (true, Joint::LeftAnkle | Joint::RightAnkle) => [p[0], 0.08, 0.45],
                    (true, Joint::LeftFoot | Joint::RightFoot) => [p[0], 0.02, 0.53],
                    (true, _) if p[1] >= 0.9 => [p[0], p[1] - 0.45, p[2]],
                    _ => p,
                }
            })
            .collect();
        Skeleton::new(model, joints).unwrap()
    }

    #[test]
    fn body_angles_read_the_legs_and_not_the_camera_or_the_arms() {
        let standing = body_angles(&kinect_body(false));
        let seated = body_angles(&kinect_body(true));
        // upright trunk both; thighs down standing, level seated; shins down both
        assert!(
            standing[0] > 0.99 && seated[0] > 0.99,
            "{standing:?} {seated:?}"
        );
        assert!(
            standing[1] > 0.99 && seated[2].abs() < 0.1,
            "{standing:?} {seated:?}"
        );
        assert!(seated[3] > 0.99, "{seated:?}");
        assert!(
            seated[10] < standing[10] - 0.3,
            "the pelvis is lower seated"
        );
        // the camera higher and farther, the person turned and taller: the same numbers
        for s in [kinect_body(false), kinect_body(true)] {
            let a = body_angles(&s);
            let moved = rotate_yaw(&s, 1.1)
                .map_points(|p| [1.2 * p[0] + 0.5, 1.2 * p[1] - 0.9, 1.2 * p[2] + 2.5]);
            let b = body_angles(&moved);
            assert!(
                a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-9),
                "{a:?} {b:?}"
            );
        }
        // an arm raised changes nothing
        let s = kinect_body(false);
        let hand = SkeletonModel::KinectV1_20
            .index_of(Joint::RightHand)
            .unwrap();
        let mut joints = s.joints().to_vec();
        joints[hand] = [0.2, 2.1, 0.0];
        let waving = Skeleton::new(SkeletonModel::KinectV1_20, joints).unwrap();
        assert_eq!(body_angles(&waving), body_angles(&s));
        let inputs = PostureNormalisation::BodyAngles.inputs(&s);
        assert!(inputs[BODY_ANGLE_INPUTS..].iter().all(|&v| v == 0.0));
        assert_eq!(
            PostureNormalisation::BodyAngles.input_len(),
            BODY_ANGLE_INPUTS
        );
        assert_eq!(PostureNormalisation::TorsoAndAngles.input_len(), 72);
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
