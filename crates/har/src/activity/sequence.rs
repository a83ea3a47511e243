//! A whole sequence's skeleton descriptor, for feature-level fusion with a wearable: the
//! key-pose feature of every frame (torso origin, neck–torso scale, the chosen joints,
//! [`crate::normalize::posture_feature`]) summarised over a temporal pyramid (the whole
//! sequence, its halves, quarters and eighths), per segment the mean pose and the displacement across
//! the segment (last minus first frame), so that both where the limbs are and which way they
//! move count. Frames are taken at [`MODEL_FPS`](crate::timebase::MODEL_FPS) by the caller.
//!
//! [`spread_descriptor`] adds each value's standard deviation per segment (how much a limb moves
//! inside it, not only where it is on average): the activity model's sequence head
//! ([`HeadChoice::Sequence`](super::HeadChoice)) classifies it.

use crate::error::{HarError, Result};
use crate::normalize::{posture_feature, JointSubset};
use crate::skeleton::Skeleton;

/// Segments of the pyramid: 1 + 2 + 4 + 8.
pub const SEGMENTS: usize = 15;

/// The fewest frames a descriptor needs (two per finest segment).
pub const MIN_FRAMES: usize = 16;

/// Length of the descriptor for a joint subset.
pub fn descriptor_dim(joints: JointSubset) -> usize {
    SEGMENTS * 2 * joints.dim()
}

/// Length of the [`spread_descriptor`] for a joint subset.
pub fn spread_descriptor_dim(joints: JointSubset) -> usize {
    SEGMENTS * 3 * joints.dim()
}

/// The descriptor of a sequence of one body's frames.
pub fn descriptor(frames: &[Skeleton], joints: JointSubset) -> Result<Vec<f64>> {
    if frames.len() < MIN_FRAMES {
        return Err(HarError::NotEnoughData(format!(
            "a sequence descriptor needs at least {MIN_FRAMES} frames, got {}",
            frames.len()
        )));
    }
    Ok(pyramid(frames, joints, false))
}

/// [`descriptor`] with, per segment, each value's standard deviation after its mean. A sequence
/// shorter than the pyramid's eighths repeats frames between segments, so any non-empty
/// sequence has one (a live window of a few frames is still answered).
pub fn spread_descriptor(frames: &[Skeleton], joints: JointSubset) -> Result<Vec<f64>> {
    if frames.is_empty() {
        return Err(HarError::NotEnoughData(
            "a sequence descriptor needs at least one frame".into(),
        ));
    }
    Ok(pyramid(frames, joints, true))
}

fn pyramid(frames: &[Skeleton], joints: JointSubset, spread: bool) -> Vec<f64> {
    let dim = joints.dim();
    let mut per_frame = Vec::with_capacity(frames.len() * dim);
    for f in frames {
        posture_feature(f, joints, &mut per_frame);
    }
    let row = |i: usize| &per_frame[i * dim..(i + 1) * dim];
    let n = frames.len();
    let mut out = Vec::with_capacity(spread_descriptor_dim(joints));
    let mut mean = vec![0.0; dim];
    for parts in [1usize, 2, 4, 8] {
        for p in 0..parts {
            let from = (p * n / parts).min(n - 1);
            let to = ((p + 1) * n / parts).max(from + 1);
            let len = (to - from) as f64;
            for (k, m) in mean.iter_mut().enumerate() {
                *m = (from..to).map(|i| row(i)[k]).sum::<f64>() / len;
            }
            out.extend_from_slice(&mean);
            if spread {
                for (k, m) in mean.iter().enumerate() {
                    let var = (from..to).map(|i| (row(i)[k] - m).powi(2)).sum::<f64>() / len;
                    out.push(var.sqrt());
                }
            }
            let (first, last) = (row(from), row(to - 1));
            out.extend(last.iter().zip(first).map(|(b, a)| b - a));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::SkeletonModel;

    fn body(raise: f64) -> Skeleton {
        let model = SkeletonModel::Nite15;
        let hand = model.index_of(crate::Joint::RightHand).unwrap();
        let joints = (0..model.joint_count())
            .map(|i| {
                let lift = if i == hand { raise } else { 0.0 };
                [0.05 * i as f64, 1.0 + 0.03 * i as f64 + lift, 2.0]
            })
            .collect();
        Skeleton::new(model, joints).unwrap()
    }

    #[test]
    fn a_raise_and_a_lowering_differ_and_lengths_hold() {
        let up: Vec<Skeleton> = (0..20).map(|i| body(i as f64 * 0.02)).collect();
        let mut down = up.clone();
        down.reverse();
        let (a, b) = (
            descriptor(&up, JointSubset::J15).unwrap(),
            descriptor(&down, JointSubset::J15).unwrap(),
        );
        assert_eq!(a.len(), descriptor_dim(JointSubset::J15));
        let dim = JointSubset::J15.dim();
        // same mean pose over the whole sequence, opposite displacement
        for k in 0..dim {
            assert!((a[k] - b[k]).abs() < 1e-9);
            assert!((a[dim + k] + b[dim + k]).abs() < 1e-9);
        }
        assert!(a[dim..2 * dim].iter().any(|v| v.abs() > 0.1));
        assert!(descriptor(&up[..5], JointSubset::J15).is_err());
    }

    #[test]
    fn the_spread_tells_a_still_hand_from_a_moving_one_and_short_sequences_work() {
        let moving: Vec<Skeleton> = (0..20).map(|i| body((i % 2) as f64 * 0.2)).collect();
        let still: Vec<Skeleton> = (0..20).map(|_| body(0.1)).collect();
        let dim = JointSubset::J15.dim();
        let (a, b) = (
            spread_descriptor(&moving, JointSubset::J15).unwrap(),
            spread_descriptor(&still, JointSubset::J15).unwrap(),
        );
        assert_eq!(a.len(), spread_descriptor_dim(JointSubset::J15));
        // the same mean pose over the whole sequence; only the moving hand has a spread
        for k in 0..dim {
            assert!((a[k] - b[k]).abs() < 1e-9, "mean {k}");
            assert!(b[dim + k].abs() < 1e-12, "still spread {k}");
        }
        assert!(a[dim..2 * dim].iter().any(|v| *v > 0.05));
        // the layout without the spread is the descriptor's
        let plain = descriptor(&moving, JointSubset::J15).unwrap();
        assert_eq!(plain[..dim], a[..dim]);
        assert_eq!(plain[dim..2 * dim], a[2 * dim..3 * dim]);
        for n in 1..4 {
            let d = spread_descriptor(&moving[..n], JointSubset::J15).unwrap();
            assert_eq!(d.len(), spread_descriptor_dim(JointSubset::J15));
            assert!(d.iter().all(|v| v.is_finite()));
        }
        assert!(spread_descriptor(&[], JointSubset::J15).is_err());
    }
}
