//! Azure Kinect Body Tracking (K4ABT) joints as the stream wants them. The SDK (and Orbbec's
//! K4ABT-compatible trackers) gives 32 joints in millimetres in the depth camera's own frame
//! (x right and y down as the image shows them, z forward) with a confidence level; the wire
//! (`k4abt_32`) wants metres in a gravity-aligned frame with y up and z away from the camera.
//!
//! The frame is turned, not mirrored: the wire's x is `up × forward`, which on a level camera is
//! K4ABT's −x (the Kinect SDKs' camera space, x towards the camera's left), so the person's left
//! stays their left. A camera tilted on its robot (commonly 10 to 20° down) must be levelled with
//! the direction of gravity in the depth camera's frame ([`K4abtToWire::with_down`]): left as
//! the camera sees it, a person 3 m away at 15° of tilt stands 0.8 m higher than one at the
//! robot's feet, and heights above the floor, which fall detection reads, mean nothing.

use crate::RobotError;

/// Joints in a K4ABT skeleton (`K4ABT_JOINT_COUNT`).
pub const JOINTS: usize = 32;

/// K4ABT's confidence levels (`k4abt_joint_confidence_level_t`) and the wire confidence each
/// becomes. The recognizer takes 0.5 or more as tracked: the floor under the camera is learnt
/// only from frames whose knees and feet are tracked, so a joint K4ABT only predicted (`LOW`: out
/// of sight, likely occluded) is sent below it, and its position is still used for the pose.
pub const WIRE_CONFIDENCE: [f64; 4] = [
    0.0,  // K4ABT_JOINT_CONFIDENCE_NONE: out of the depth camera's range
    0.25, // K4ABT_JOINT_CONFIDENCE_LOW: not observed, predicted
    1.0,  // K4ABT_JOINT_CONFIDENCE_MEDIUM: observed
    1.0,  // K4ABT_JOINT_CONFIDENCE_HIGH (reserved by the SDK)
];

/// Metres per millimetre.
const M_PER_MM: f64 = 1e-3;

/// The turn from a K4ABT depth camera's frame to the wire's: rows are the wire's x, y and z
/// axes written in the depth camera's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct K4abtToWire {
    axes: [[f64; 3]; 3],
}

impl K4abtToWire {
    /// A level camera: gravity along the depth camera's +y.
    pub fn level() -> Self {
        Self {
            axes: [[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]],
        }
    }

    /// A camera tilted on its robot: `down` is the direction of gravity in the depth camera's
    /// frame, any length (from the robot's transforms, or the Azure Kinect's accelerometer
    /// reading negated and turned into the depth camera's frame by the device calibration's
    /// accelerometer-to-depth extrinsics). The wire's z is the camera's forward direction laid
    /// level, so a camera must not look straight up or down.
    pub fn with_down(down: [f64; 3]) -> Result<Self, RobotError> {
        let length = norm(down);
        if !length.is_finite() || length < 1e-9 {
            return Err(RobotError::InvalidDown(format!(
                "{down:?} has no direction"
            )));
        }
        let up = down.map(|v| -v / length);
        // the camera's optical axis (0, 0, 1) with its component along `up` taken out
        let forward = [-up[2] * up[0], -up[2] * up[1], 1.0 - up[2] * up[2]];
        let level_length = norm(forward);
        // sin of the angle between the optical axis and the vertical below 0.1: within 6°
        if level_length < 0.1 {
            return Err(RobotError::InvalidDown(format!(
                "{down:?} is within 6° of the camera's optical axis: a camera looking straight \
                 up or down has no forward direction"
            )));
        }
        let forward = forward.map(|v| v / level_length);
        Ok(Self {
            axes: [cross(up, forward), up, forward],
        })
    }

    /// One joint on the wire: `[x, y, z, confidence]` in metres, from K4ABT's position in
    /// millimetres and its confidence level (a level above 3 counts as 3).
    pub fn joint(&self, position_mm: [f32; 3], confidence_level: u32) -> [f64; 4] {
        let p = position_mm.map(|v| f64::from(v) * M_PER_MM);
        let [x, y, z] = self.axes.map(|axis| dot(axis, p));
        let level = (confidence_level as usize).min(WIRE_CONFIDENCE.len() - 1);
        [x, y, z, WIRE_CONFIDENCE[level]]
    }

    /// A whole K4ABT skeleton on the wire, in K4ABT's joint order (the order of `k4abt_32`).
    pub fn skeleton(&self, joints: &[([f32; 3], u32); JOINTS]) -> Vec<[f64; 4]> {
        joints
            .iter()
            .map(|&(position, level)| self.joint(position, level))
            .collect()
    }
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f64; 4], b: [f64; 4]) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9)
    }

    #[test]
    fn a_level_camera_turns_the_frame_half_round_its_optical_axis() {
        let t = K4abtToWire::level();
        assert!(close(
            t.joint([100.0, -1500.0, 3000.0], 2),
            [-0.1, 1.5, 3.0, 1.0]
        ));
        // gravity along the depth camera's +y is the level camera
        let down = K4abtToWire::with_down([0.0, 9.81, 0.0]).unwrap();
        for p in [[100.0, -1500.0, 3000.0], [-640.0, 200.0, 1200.0]] {
            assert!(close(down.joint(p, 2), t.joint(p, 2)));
        }
    }

    #[test]
    fn the_frame_stays_right_handed_so_the_left_stays_left() {
        // a turn, not a mirror: the determinant of the axes is +1, at any tilt
        for down in [[0.0, 1.0, 0.0], [0.0, 0.9, 0.35], [0.2, 0.95, -0.1]] {
            let a = K4abtToWire::with_down(down).unwrap().axes;
            let det = dot(a[0], cross(a[1], a[2]));
            assert!((det - 1.0).abs() < 1e-9, "{down:?}: {det}");
        }
    }

    #[test]
    fn a_camera_tilted_down_is_levelled() {
        // tilted 20° down: gravity in the camera's frame leans towards its +z (forward)
        let tilt = 20f64.to_radians();
        let down = [0.0, tilt.cos(), tilt.sin()];
        // a standing person's head 1.7 m straight above their feet, 3 m ahead, in that frame
        let feet = [0.0, 0.8, 3.0];
        let head = [0.0, 0.8 - 1.7 * tilt.cos(), 3.0 - 1.7 * tilt.sin()];
        let mm = |p: [f64; 3]| p.map(|v| (v * 1000.0) as f32);
        let levelled = K4abtToWire::with_down(down).unwrap();
        let (h, f) = (levelled.joint(mm(head), 2), levelled.joint(mm(feet), 2));
        assert!((h[1] - f[1] - 1.7).abs() < 1e-3, "{h:?} over {f:?}");
        assert!((h[0] - f[0]).abs() < 1e-3 && (h[2] - f[2]).abs() < 1e-3);
        // read as if level, the same person is 1.6 m tall and leans 0.58 m
        let naive = K4abtToWire::level();
        let (h, f) = (naive.joint(mm(head), 2), naive.joint(mm(feet), 2));
        assert!((h[1] - f[1] - 1.7 * tilt.cos()).abs() < 1e-3);
        assert!((h[2] - f[2] + 1.7 * tilt.sin()).abs() < 1e-3);
    }

    #[test]
    fn confidence_levels_become_wire_confidences() {
        let t = K4abtToWire::level();
        let c = |level| t.joint([0.0, 0.0, 2000.0], level)[3];
        assert_eq!([c(0), c(1), c(2), c(3), c(7)], [0.0, 0.25, 1.0, 1.0, 1.0]);
        let skeleton = t.skeleton(&[([0.0, 0.0, 2000.0], 2); JOINTS]);
        assert_eq!(skeleton.len(), 32);
    }

    #[test]
    fn a_gravity_with_no_direction_or_along_the_optical_axis_is_refused() {
        for down in [[0.0; 3], [f64::NAN, 1.0, 0.0], [0.0, 0.05, 1.0]] {
            let err = K4abtToWire::with_down(down).unwrap_err();
            assert!(matches!(err, RobotError::InvalidDown(_)), "{down:?}: {err}");
        }
    }
}
