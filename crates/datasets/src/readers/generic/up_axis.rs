//! The generic format's y points up (DESIGN.md §6). A recording exported in a camera frame with y
//! down (the Azure Kinect Body Tracking SDK's, a ROS optical frame) reads upside down: nobody is
//! ever upright, the floor is never learnt, and every answer is wrong without an error. So a
//! recording whose head is well below its feet in most frames is refused, saying what to do.

use crate::error::{format_err, Result};
use carebridge_har::{Joint, Skeleton};
use std::path::Path;

/// A head this far below both feet (metres) is upside down: a person lying with their feet up
/// on a sofa's arm has their head at most about 0.5 m below them.
pub const HEAD_BELOW_FEET_M: f64 = 0.6;

/// A recording is refused when more than this share of its frames is upside down.
pub const UPSIDE_DOWN_SHARE: f64 = 0.5;

/// Whether a pose's head is [`HEAD_BELOW_FEET_M`] below both its feet.
pub fn upside_down(s: &Skeleton) -> bool {
    let head = s.joint_or_closest(Joint::Head)[1];
    let feet = s.joint_or_closest(Joint::LeftFoot)[1].min(s.joint_or_closest(Joint::RightFoot)[1]);
    head < feet - HEAD_BELOW_FEET_M
}

/// Refuses a recording (its bodies' frames) that reads upside down, naming its file.
pub fn check_up_axis(path: &Path, bodies: &[Vec<Skeleton>]) -> Result<()> {
    let frames: usize = bodies.iter().map(Vec::len).sum();
    let upside_down = bodies.iter().flatten().filter(|s| upside_down(s)).count();
    if frames > 0 && upside_down as f64 > UPSIDE_DOWN_SHARE * frames as f64 {
        return Err(format_err(
            path,
            0,
            format!(
                "the head is more than {HEAD_BELOW_FEET_M} m below the feet in {upside_down} of \
                 {frames} frames: y must point up (a camera frame with y down, such as the Azure \
                 Kinect SDK's, needs its x and y negated)"
            ),
        ));
    }
    Ok(())
}
