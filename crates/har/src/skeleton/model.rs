//! Skeleton models: which joints a body tracker sends, in which order, and which joint of one
//! model stands for a joint of another.

use super::joint::Joint;
use crate::error::{HarError, Result};
use serde::{Deserialize, Serialize};
use std::fmt;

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

/// The Azure Kinect Body Tracking SDK's joints (`k4abt_joint_id_t`), in its order; Orbbec's
/// K4ABT-compatible trackers use the same.
const K4ABT_32: [Joint; 32] = [
    J::HipCenter,  // PELVIS
    J::Torso,      // SPINE_NAVEL (Kinect v1's Spine sits as low)
    J::SpineChest, // SPINE_CHEST
    J::Neck,       // NECK: the base of the neck, between the shoulders
    J::LeftClavicle,
    J::LeftShoulder,
    J::LeftElbow,
    J::LeftWrist,
    J::LeftHand,
    J::LeftHandTip,
    J::LeftThumb,
    J::RightClavicle,
    J::RightShoulder,
    J::RightElbow,
    J::RightWrist,
    J::RightHand,
    J::RightHandTip,
    J::RightThumb,
    J::LeftHip,
    J::LeftKnee,
    J::LeftAnkle,
    J::LeftFoot,
    J::RightHip,
    J::RightKnee,
    J::RightAnkle,
    J::RightFoot,
    J::Head,
    J::Nose,
    J::LeftEye,
    J::LeftEar,
    J::RightEye,
    J::RightEar,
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
    /// Azure Kinect Body Tracking SDK (and Orbbec's K4ABT-compatible trackers), 32 joints.
    #[serde(rename = "k4abt_32")]
    K4abt32,
}

impl SkeletonModel {
    /// Every model.
    pub const ALL: [SkeletonModel; 4] = [
        Self::Nite15,
        Self::KinectV1_20,
        Self::KinectV2_25,
        Self::K4abt32,
    ];

    /// The joints in the model's own order.
    pub fn joints(self) -> &'static [Joint] {
        match self {
            Self::Nite15 => &NITE15,
            Self::KinectV1_20 => &KINECT_V1_20,
            Self::KinectV2_25 => &KINECT_V2_25,
            Self::K4abt32 => &K4ABT_32,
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

    /// The wire name (`nite15`, `kinect_v1_20`, `kinect_v2_25`, `k4abt_32`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Nite15 => "nite15",
            Self::KinectV1_20 => "kinect_v1_20",
            Self::KinectV2_25 => "kinect_v2_25",
            Self::K4abt32 => "k4abt_32",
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

/// The joint of `model` closest to `joint` in the standing reference body.
pub(super) fn closest_index(model: SkeletonModel, joint: Joint) -> usize {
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
