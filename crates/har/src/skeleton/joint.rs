//! Anatomical joints: the union of every skeleton model's joints, with a standing reference
//! body that says which joint stands in for one a model lacks.

use serde::{Deserialize, Serialize};

/// A 3-D point in metres, camera frame: y up, z away from the camera, x across (in the Kinect
/// SDKs' camera space, towards the sensor's own left: a person facing it has it on their right).
pub type Point = [f64; 3];

/// Anatomical joints: the union of the joints of every skeleton model we read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[allow(missing_docs)]
pub enum Joint {
    Head,
    /// Kinect v2's own neck joint, between the head and the shoulders' centre.
    UpperNeck,
    /// The centre of the shoulders (NiTE "neck", Kinect v1 ShoulderCenter, v2 SpineShoulder,
    /// K4ABT NECK: the base of the neck).
    Neck,
    /// The middle of the spine (NiTE "torso", Kinect v1 Spine, v2 SpineMid, K4ABT SPINE_NAVEL).
    Torso,
    HipCenter,
    /// Azure Kinect's chest joint, between the middle of the spine and the shoulders' centre.
    SpineChest,
    /// Azure Kinect's clavicles: the inner end of the shoulder girdle, beside the shoulders'
    /// centre.
    LeftClavicle,
    RightClavicle,
    /// Azure Kinect's face joints.
    Nose,
    LeftEye,
    RightEye,
    LeftEar,
    RightEar,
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
            SpineChest => [0.0, 1.33, 0.0],
            LeftClavicle => left([0.05, 1.43, 0.0]),
            RightClavicle => right([0.05, 1.43, 0.0]),
            Nose => [0.0, 1.63, 0.1],
            LeftEye => left([0.03, 1.67, 0.08]),
            RightEye => right([0.03, 1.67, 0.08]),
            LeftEar => left([0.075, 1.65, 0.0]),
            RightEar => right([0.075, 1.65, 0.0]),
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
            LeftClavicle => RightClavicle,
            LeftEye => RightEye,
            LeftEar => RightEar,
            RightClavicle => LeftClavicle,
            RightEye => LeftEye,
            RightEar => LeftEar,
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
            SpineChest => "spine_chest",
            LeftClavicle => "left_clavicle",
            RightClavicle => "right_clavicle",
            Nose => "nose",
            LeftEye => "left_eye",
            RightEye => "right_eye",
            LeftEar => "left_ear",
            RightEar => "right_ear",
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
