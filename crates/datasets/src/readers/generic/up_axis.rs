//! The generic format's y points up (DESIGN.md §6). A recording exported in a camera frame with y
//! down (the Azure Kinect Body Tracking SDK's, a ROS optical frame) reads upside down: nobody is
//! ever upright, the floor is never learnt, and every answer is wrong without an error. So a
//! recording whose head is well below its feet in most frames is refused, saying what to do.

use crate::error::{format_err, Result};
use carebridge_har::posture::calibrate::{upside_down, HEAD_BELOW_FEET_M};
use carebridge_har::Skeleton;
use std::path::Path;

/// A recording is refused when more than this share of its frames is upside down.
pub const UPSIDE_DOWN_SHARE: f64 = 0.5;

/// Refuses a recording (its bodies' frames) that reads upside down, naming its file.
pub fn check_up_axis(path: &Path, bodies: &[Vec<Skeleton>]) -> Result<()> {
    let frames: usize = bodies.iter().map(Vec::len).sum();
    let flipped = bodies.iter().flatten().filter(|s| upside_down(s)).count();
    if frames > 0 && flipped as f64 > UPSIDE_DOWN_SHARE * frames as f64 {
        return Err(format_err(
            path,
            0,
            format!(
                "the head is more than {HEAD_BELOW_FEET_M} m below the feet in {flipped} of \
                 {frames} frames: y must point up (a camera frame with y down, such as the Azure \
                 Kinect SDK's, needs its x and y negated)"
            ),
        ));
    }
    Ok(())
}
