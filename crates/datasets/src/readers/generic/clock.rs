//! A generic recording's own clock: its `t` column, checked, and its frames brought onto the
//! recording's regular rate when their times say they did not come at it (a tracker that slowed
//! down in poor light, dropped frames, a body lost for a while).

use crate::error::{format_err, Result};
use carebridge_har::timebase::resample_at;
use carebridge_har::Skeleton;
use std::path::Path;

/// How far (in frames) a frame's `t` may be from `i / fps` before the recording is resampled.
const OFF_BEAT_FRAMES: f64 = 0.5;

/// How far the median step between frames may be from `1 / fps` (as a factor either way)
/// before `t` is taken for another unit than seconds and refused.
const RATE_FACTOR: f64 = 4.0;

/// The frames of every body (`bodies[b][k]` at `times[k]`, the frame numbered `numbers[k]`,
/// first written on line `lines[k]`) on a regular time base of `fps` from the first frame's
/// `t`, and that `t`. Without a time for
/// every frame (an empty `t`) the frames are taken as `fps` apart, as they come, and the clock
/// is `None`. Frames whose times are `i / fps` from the first within half a frame are kept as
/// they are; otherwise every body is resampled at `fps` by linear interpolation between the
/// frames around each time (`har::timebase::resample_at`). Times that do not increase, or
/// whose median step is more than four times off `1 / fps`, are refused with the frame.
pub(crate) fn on_time_base(
    path: &Path,
    numbers: &[i64],
    lines: &[usize],
    times: &[Option<f64>],
    bodies: Vec<Vec<Skeleton>>,
    fps: f64,
) -> Result<(Vec<Vec<Skeleton>>, Option<f64>)> {
    let Some(times) = times.iter().copied().collect::<Option<Vec<f64>>>() else {
        return Ok((bodies, None));
    };
    let Some(&first) = times.first() else {
        return Ok((bodies, None));
    };
    for k in 1..times.len() {
        if times[k] <= times[k - 1] {
            return Err(format_err(
                path,
                lines.get(k).copied().unwrap_or(0),
                format!(
                    "frame {}: t {} is not after the previous frame's {}",
                    numbers.get(k).copied().unwrap_or_default(),
                    times[k],
                    times[k - 1]
                ),
            ));
        }
    }
    if times.len() < 2 {
        return Ok((bodies, Some(first)));
    }
    let mut steps: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    steps.sort_by(f64::total_cmp);
    let median = steps[steps.len() / 2];
    let beat = 1.0 / fps;
    if !(beat / RATE_FACTOR..=beat * RATE_FACTOR).contains(&median) {
        return Err(format_err(
            path,
            0,
            format!(
                "t advances {median} a frame (the median), but the recording's rate is {fps} fps \
                 ({beat:.4} s a frame): t must be in seconds"
            ),
        ));
    }
    let steady = times
        .iter()
        .enumerate()
        .all(|(k, t)| ((t - first) * fps - k as f64).abs() <= OFF_BEAT_FRAMES);
    if steady {
        return Ok((bodies, Some(first)));
    }
    let bodies = bodies
        .iter()
        .map(|frames| resample_at(&times, frames, fps))
        .collect();
    Ok((bodies, Some(first)))
}
