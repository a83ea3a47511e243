//! Frame rates: every activity and interaction model works on frames at one rate,
//! [`MODEL_FPS`], so that each setting counted in frames (the key-pose debouncing, the
//! smoothing, the frames-needed curve) means the same time whatever the sensor's rate. Callers
//! bring their frames to it with [`resample`] (linear interpolation of every joint).

use crate::skeleton::Skeleton;

/// The frame rate of every activity and interaction model: 30 fps, the rate of CAD-60 and
/// MSRDailyActivity3D (so their recordings pass unchanged), and of most depth cameras' trackers.
/// A setting of 5 frames is 1/6 s.
pub const MODEL_FPS: f64 = 30.0;

/// `frames` recorded at `from_fps`, as they would have been recorded at `to_fps` (see
/// [`resample_at`]). Equal rates (or a rate that is not a positive number) return the frames
/// unchanged.
pub fn resample(frames: &[Skeleton], from_fps: f64, to_fps: f64) -> Vec<Skeleton> {
    let valid = |f: f64| f.is_finite() && f > 0.0;
    if frames.len() < 2 || !valid(from_fps) || !valid(to_fps) || from_fps == to_fps {
        return frames.to_vec();
    }
    let times: Vec<f64> = (0..frames.len()).map(|i| i as f64 / from_fps).collect();
    resample_at(&times, frames, to_fps)
}

/// Frames taken at `times` (seconds, increasing; a robot's frames may come at an uneven pace or
/// with gaps) on a regular time base of `to_fps` from the first: output frame j is at time
/// `times[0] + j / to_fps`, up to the last frame's time, each joint linearly interpolated between
/// the two frames around it. Frames out of order or at the same time as the one before are
/// skipped; without two usable frames (or a valid rate) the frames come back as they are.
pub fn resample_at(times: &[f64], frames: &[Skeleton], to_fps: f64) -> Vec<Skeleton> {
    let mut kept: Vec<(f64, &Skeleton)> = Vec::with_capacity(frames.len());
    for (&t, s) in times.iter().zip(frames) {
        if t.is_finite() && kept.last().is_none_or(|(last, _)| t > *last) {
            kept.push((t, s));
        }
    }
    let (Some(&(first, _)), Some(&(last, _))) = (kept.first(), kept.last()) else {
        return frames.to_vec();
    };
    if kept.len() < 2 || !to_fps.is_finite() || to_fps <= 0.0 {
        return frames.to_vec();
    }
    let count = ((last - first) * to_fps + 1e-9).floor() as usize + 1;
    let mut out = Vec::with_capacity(count);
    let mut i = 0;
    for j in 0..count {
        let t = first + j as f64 / to_fps;
        while i + 2 < kept.len() && kept[i + 1].0 <= t {
            i += 1;
        }
        let (t0, a) = kept[i];
        let (t1, b) = kept[(i + 1).min(kept.len() - 1)];
        let w = if t1 > t0 {
            ((t - t0) / (t1 - t0)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        if w <= 1e-12 {
            out.push(a.clone());
        } else if w >= 1.0 - 1e-12 {
            out.push(b.clone());
        } else {
            let mut k = 0;
            out.push(a.map_points(|p| {
                let q = b.joints()[k];
                k += 1;
                [
                    p[0] + w * (q[0] - p[0]),
                    p[1] + w * (q[1] - p[1]),
                    p[2] + w * (q[2] - p[2]),
                ]
            }));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::SkeletonModel;

    fn moving(n: usize, per_frame: f64) -> Vec<Skeleton> {
        let m = SkeletonModel::Nite15;
        (0..n)
            .map(|f| {
                let joints = (0..m.joints().len())
                    .map(|j| [f as f64 * per_frame, j as f64, 2.0])
                    .collect();
                Skeleton::new(m, joints).unwrap()
            })
            .collect()
    }

    #[test]
    fn resampling_keeps_the_time_line() {
        // 31 frames at 30 fps = 1 s; moving 0.03 m per frame = 0.9 m/s
        let at30 = moving(31, 0.03);
        let at15 = resample(&at30, 30.0, 15.0);
        assert_eq!(at15.len(), 16);
        assert!((at15[1].joints()[0][0] - 0.06).abs() < 1e-12);
        let back = resample(&at15, 15.0, 30.0);
        assert_eq!(back.len(), 31);
        for (a, b) in at30.iter().zip(&back) {
            // a straight motion is recovered exactly by linear interpolation
            assert!((a.joints()[3][0] - b.joints()[3][0]).abs() < 1e-12);
        }
        // an odd rate: 19 fps over the same second
        let at19 = resample(&at30, 30.0, 19.0);
        assert_eq!(at19.len(), 20);
        assert!((at19[19].joints()[0][0] - 0.9 * 19.0 / 19.0).abs() < 1e-9);
        assert_eq!(resample(&at30, 30.0, 30.0), at30);
        assert_eq!(resample(&at30, 30.0, f64::NAN), at30);
    }

    #[test]
    fn uneven_frames_land_on_a_regular_time_base() {
        let at30 = moving(31, 0.03);
        // every third frame lost, and one frame sent twice with the same time
        let mut times = Vec::new();
        let mut frames = Vec::new();
        for (i, f) in at30.iter().enumerate() {
            if i % 3 != 1 {
                times.push(i as f64 / 30.0 + 5.0);
                frames.push(f.clone());
            }
        }
        times.insert(4, times[3]);
        frames.insert(4, frames[3].clone());
        let regular = resample_at(&times, &frames, 30.0);
        assert_eq!(regular.len(), 31);
        for (a, b) in at30.iter().zip(&regular) {
            assert!((a.joints()[0][0] - b.joints()[0][0]).abs() < 1e-9);
        }
        assert_eq!(resample_at(&[1.0], &at30[..1], 30.0).len(), 1);
    }
}
