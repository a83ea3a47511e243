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
//!
//! [`fourier_descriptor`] is the Fourier temporal pyramid of the relative joint positions (Wang et
//! al., "Mining actionlet ensemble for action recognition with depth cameras", CVPR 2012): every
//! joint's position relative to the torso and to every other joint, and per segment of a three-level
//! pyramid the magnitudes of the lowest [`FOURIER_COEFFICIENTS`] terms of its discrete Fourier
//! transform (how strongly it changes once, twice, three times across the segment), which a
//! slightly shifted or slower movement hardly changes. [`HeadChoice::Fourier`](super::HeadChoice)
//! classifies it beside the spread descriptor, with two persons also
//! [`fourier_pair_descriptor`] (the same pyramid of where each one's joints are from the other's).

use crate::error::{HarError, Result};
use crate::normalize::{posture_feature, JointSubset};
use crate::skeleton::{vec3, Joint, Skeleton};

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

/// Segments of the Fourier pyramid: 1 + 2 + 4.
pub const FOURIER_SEGMENTS: usize = 7;

/// The Fourier terms kept per value and segment: the mean (0) and 1, 2 and 3 cycles per segment.
pub const FOURIER_COEFFICIENTS: usize = 4;

/// Values per frame of the relative positions: each joint from the torso, and each pair of
/// joints, three coordinates each.
pub fn relative_positions_dim(joints: JointSubset) -> usize {
    let n = joints.joints().len();
    3 * (n + n * n.saturating_sub(1) / 2)
}

/// Length of the [`fourier_descriptor`] for a joint subset.
pub fn fourier_descriptor_dim(joints: JointSubset) -> usize {
    FOURIER_SEGMENTS * FOURIER_COEFFICIENTS * relative_positions_dim(joints)
}

/// The Fourier temporal pyramid of one body's relative joint positions (scaled by the neck–torso
/// distance, as [`posture_feature`]): per segment of the whole sequence, its halves and its
/// quarters, per value, `|X_k| / n` for k = 0 to [`FOURIER_COEFFICIENTS`] − 1, with `X_k` the
/// k-th term of the segment's discrete Fourier transform and `n` its frames (so a segment's
/// length does not scale it; a term a segment is too short to hold is 0). Any non-empty
/// sequence has one.
pub fn fourier_descriptor(frames: &[Skeleton], joints: JointSubset) -> Result<Vec<f64>> {
    let every: Vec<usize> = (0..joints.joints().len()).collect();
    relative_fourier(frames, joints, &every)
}

/// The parts of the body whose [`fourier_part_descriptor`]s vote beside the whole body's
/// ([`HeadChoice::Parts`](super::HeadChoice)), after the actionlet idea (Wang et al. 2012:
/// activities differ in which parts of the body move): each arm with the head and neck, and the
/// legs. Each part's joints are also measured from the torso.
pub const BODY_PARTS: [&[Joint]; 3] = {
    use Joint::*;
    [
        &[Head, Neck, LeftShoulder, LeftElbow, LeftHand],
        &[Head, Neck, RightShoulder, RightElbow, RightHand],
        &[LeftHip, LeftKnee, LeftFoot, RightHip, RightKnee, RightFoot],
    ]
};

/// [`fourier_descriptor`] of the joints of `part` that `joints` holds (in `joints`' order): one
/// body part's positions from the torso and from each other, the same values as the whole
/// body's descriptor has for them. A part none of whose joints `joints` holds has none.
pub fn fourier_part_descriptor(
    frames: &[Skeleton],
    joints: JointSubset,
    part: &[Joint],
) -> Result<Vec<f64>> {
    let held: Vec<usize> = (joints.joints().iter().enumerate())
        .filter(|(_, j)| part.contains(j))
        .map(|(i, _)| i)
        .collect();
    if held.is_empty() {
        return Err(HarError::InvalidParameter {
            name: "body part",
            reason: format!("none of {part:?} is among the joints {joints:?}"),
        });
    }
    relative_fourier(frames, joints, &held)
}

/// The Fourier pyramid of the joints `held` (indices into `joints`' joints): each from the
/// torso, then each pair of them apart.
fn relative_fourier(frames: &[Skeleton], joints: JointSubset, held: &[usize]) -> Result<Vec<f64>> {
    if frames.is_empty() {
        return Err(HarError::NotEnoughData(
            "a Fourier descriptor needs at least one frame".into(),
        ));
    }
    let n = held.len();
    let dim = 3 * (n + n * n.saturating_sub(1) / 2);
    let mut per_frame = Vec::with_capacity(frames.len() * dim);
    let mut pose = Vec::with_capacity(joints.dim());
    for f in frames {
        pose.clear();
        posture_feature(f, joints, &mut pose);
        for &a in held {
            per_frame.extend_from_slice(&pose[3 * a..3 * a + 3]);
        }
        for (i, &a) in held.iter().enumerate() {
            for &b in &held[i + 1..] {
                for k in 0..3 {
                    per_frame.push(pose[3 * a + k] - pose[3 * b + k]);
                }
            }
        }
    }
    Ok(fourier_pyramid(&per_frame, dim, frames.len()))
}

/// Values per frame of the relative positions between two persons: each of the second person's
/// torso and joints from each of the first's, three coordinates each.
pub fn pair_positions_dim(joints: JointSubset) -> usize {
    let n = joints.joints().len() + 1;
    3 * n * n
}

/// Length of the [`fourier_pair_descriptor`] for a joint subset.
pub fn fourier_pair_descriptor_dim(joints: JointSubset) -> usize {
    FOURIER_SEGMENTS * FOURIER_COEFFICIENTS * pair_positions_dim(joints)
}

/// The Fourier temporal pyramid of where two persons' joints are from each other (who reaches
/// whom, and how often): per frame each of the second person's torso and joints from each of
/// the first's, on the first's neck–torso scale; then the pyramid of [`fourier_descriptor`].
/// The order of the two matters (the model trains and tests on both orders). Frames beyond the
/// shorter body's are not read.
pub fn fourier_pair_descriptor(
    first: &[Skeleton],
    second: &[Skeleton],
    joints: JointSubset,
) -> Result<Vec<f64>> {
    let n = first.len().min(second.len());
    if n == 0 {
        return Err(HarError::NotEnoughData(
            "a two-person Fourier descriptor needs at least one frame of each".into(),
        ));
    }
    let dim = pair_positions_dim(joints);
    let points = |s: &Skeleton| -> Vec<[f64; 3]> {
        std::iter::once(Joint::Torso)
            .chain(joints.joints().iter().copied())
            .map(|j| s.joint_or_closest(j))
            .collect()
    };
    let mut per_frame = Vec::with_capacity(n * dim);
    for (a, b) in first.iter().zip(second).take(n) {
        let torso = a.joint_or_closest(Joint::Torso);
        let scale = vec3::dist(a.joint_or_closest(Joint::Neck), torso).max(0.01);
        let (pa, pb) = (points(a), points(b));
        for p in &pa {
            for q in &pb {
                per_frame.extend((0..3).map(|k| (q[k] - p[k]) / scale));
            }
        }
    }
    Ok(fourier_pyramid(&per_frame, dim, n))
}

/// The pyramid of [`fourier_descriptor`] over `n` frames of `dim` values each, row by row.
fn fourier_pyramid(per_frame: &[f64], dim: usize, n: usize) -> Vec<f64> {
    let mut out = Vec::with_capacity(FOURIER_SEGMENTS * FOURIER_COEFFICIENTS * dim);
    let mut re = vec![0.0; dim];
    let mut im = vec![0.0; dim];
    for parts in [1usize, 2, 4] {
        for p in 0..parts {
            let from = (p * n / parts).min(n - 1);
            let to = ((p + 1) * n / parts).max(from + 1);
            let len = to - from;
            for k in 0..FOURIER_COEFFICIENTS {
                if k >= len {
                    out.extend(std::iter::repeat_n(0.0, dim));
                    continue;
                }
                re.fill(0.0);
                im.fill(0.0);
                for (t, i) in (from..to).enumerate() {
                    let angle = -2.0 * std::f64::consts::PI * (k * t) as f64 / len as f64;
                    let (sin, cos) = angle.sin_cos();
                    let row = &per_frame[i * dim..(i + 1) * dim];
                    for ((r, m), v) in re.iter_mut().zip(im.iter_mut()).zip(row) {
                        *r += v * cos;
                        *m += v * sin;
                    }
                }
                out.extend(
                    re.iter()
                        .zip(&im)
                        .map(|(r, m)| (r * r + m * m).sqrt() / len as f64),
                );
            }
        }
    }
    out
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

    /// A body whose right hand is at `lift` above its rest place.
    fn lifted(lifts: impl Iterator<Item = f64>) -> Vec<Skeleton> {
        lifts.map(body).collect()
    }

    #[test]
    fn the_fourier_pyramid_hears_how_often_a_hand_moves_not_how_fast_it_is_filmed() {
        let dim = relative_positions_dim(JointSubset::J15);
        assert_eq!(dim, 3 * (14 + 91));
        let tau = 2.0 * std::f64::consts::PI;
        // the whole sequence (segment 0): twice up and down, against once
        let twice = lifted((0..60).map(|i| 0.2 * (tau * 2.0 * i as f64 / 60.0).sin()));
        let once = lifted((0..60).map(|i| 0.2 * (tau * i as f64 / 60.0).sin()));
        let still = lifted((0..60).map(|_| 0.0));
        let (a, b, c) = (
            fourier_descriptor(&twice, JointSubset::J15).unwrap(),
            fourier_descriptor(&once, JointSubset::J15).unwrap(),
            fourier_descriptor(&still, JointSubset::J15).unwrap(),
        );
        assert_eq!(a.len(), fourier_descriptor_dim(JointSubset::J15));
        let term = |d: &[f64], k: usize| d[k * dim..(k + 1) * dim].iter().sum::<f64>();
        assert!(
            term(&a, 2) > 10.0 * term(&a, 1).max(1e-9),
            "twice: at 2 cycles"
        );
        assert!(
            term(&b, 1) > 10.0 * term(&b, 2).max(1e-9),
            "once: at 1 cycle"
        );
        for k in 1..FOURIER_COEFFICIENTS {
            assert!(
                term(&c, k).abs() < 1e-9,
                "a still body has no motion term {k}"
            );
        }
        // the mean term is the relative positions' mean distance apart, the same for all three
        assert!((term(&a, 0) - term(&c, 0)).abs() < 0.05 * term(&c, 0));
        // the same movement filmed at twice the rate gives the same descriptor, nearly
        let fast = lifted((0..120).map(|i| 0.2 * (tau * 2.0 * i as f64 / 120.0).sin()));
        let f = fourier_descriptor(&fast, JointSubset::J15).unwrap();
        let diff: f64 = a.iter().zip(&f).map(|(x, y)| (x - y).abs()).sum();
        let size: f64 = a.iter().map(|x| x.abs()).sum();
        assert!(diff < 0.02 * size, "{diff} of {size}");
        // a sequence too short for the higher terms has zeros there, never NaN
        let short = fourier_descriptor(&twice[..2], JointSubset::J15).unwrap();
        assert!(short.iter().all(|v| v.is_finite()));
        assert!(fourier_descriptor(&[], JointSubset::J15).is_err());
    }

    #[test]
    fn a_part_descriptor_is_the_whole_bodys_values_for_the_parts_joints() {
        let joints = JointSubset::J15;
        let tau = 2.0 * std::f64::consts::PI;
        let waving = lifted((0..40).map(|i| 0.2 * (tau * i as f64 / 20.0).sin()));
        let whole = fourier_descriptor(&waving, joints).unwrap();
        let all = joints.joints();
        // where each value of the part's frame row sits in the whole body's frame row
        let index = |j: Joint| all.iter().position(|&a| a == j).unwrap();
        let pair_at = |a: usize, b: usize| {
            let n = all.len();
            3 * n + 3 * ((0..a).map(|i| n - 1 - i).sum::<usize>() + (b - a - 1))
        };
        let whole_dim = relative_positions_dim(joints);
        for part in BODY_PARTS {
            // the part's joints in the subset's order
            let mut held: Vec<usize> = part.iter().map(|&j| index(j)).collect();
            held.sort_unstable();
            let mut at: Vec<usize> = held
                .iter()
                .flat_map(|&a| (0..3).map(move |k| 3 * a + k))
                .collect();
            for (i, &a) in held.iter().enumerate() {
                for &b in &held[i + 1..] {
                    at.extend((0..3).map(|k| pair_at(a, b) + k));
                }
            }
            let d = fourier_part_descriptor(&waving, joints, part).unwrap();
            assert_eq!(d.len(), FOURIER_SEGMENTS * FOURIER_COEFFICIENTS * at.len());
            for (block, values) in d.chunks_exact(at.len()).enumerate() {
                let row = &whole[block * whole_dim..(block + 1) * whole_dim];
                for (v, &i) in values.iter().zip(&at) {
                    assert_eq!(*v, row[i], "{part:?}, block {block}");
                }
            }
        }
        // the right hand waves: the right arm's motion terms carry it, the left arm's are still
        let motion = |d: &[f64], dim: usize| d[dim..FOURIER_COEFFICIENTS * dim].iter().sum::<f64>();
        let left = fourier_part_descriptor(&waving, joints, BODY_PARTS[0]).unwrap();
        let right = fourier_part_descriptor(&waving, joints, BODY_PARTS[1]).unwrap();
        let dim = left.len() / (FOURIER_SEGMENTS * FOURIER_COEFFICIENTS);
        assert!(motion(&left, dim).abs() < 1e-9);
        assert!(motion(&right, dim) > 0.1);
        // J7 has no shoulders or elbows: an arm is its hand with the head and neck
        let small = fourier_part_descriptor(&waving, JointSubset::J7, BODY_PARTS[0]).unwrap();
        assert_eq!(
            small.len(),
            FOURIER_SEGMENTS * FOURIER_COEFFICIENTS * 3 * (3 + 3)
        );
        assert!(fourier_part_descriptor(&waving, joints, &[Joint::Torso]).is_err());
        assert!(fourier_part_descriptor(&[], joints, BODY_PARTS[0]).is_err());
    }

    #[test]
    fn the_pair_pyramid_hears_two_persons_coming_together_not_either_alone() {
        let joints = JointSubset::J15;
        let dim = pair_positions_dim(joints);
        assert_eq!(dim, 3 * 15 * 15);
        let at = |dx: f64| body(0.0).map_points(|p| [p[0] + dx, p[1], p[2]]);
        let a: Vec<Skeleton> = (0..40).map(|_| at(0.0)).collect();
        // the second person steps towards the first and back, or stays
        let tau = 2.0 * std::f64::consts::PI;
        let comes: Vec<Skeleton> = (0..40)
            .map(|i| at(1.5 - 0.5 * (tau * i as f64 / 40.0).sin().abs()))
            .collect();
        let stays: Vec<Skeleton> = (0..40).map(|_| at(1.5)).collect();
        let (c, s) = (
            fourier_pair_descriptor(&a, &comes, joints).unwrap(),
            fourier_pair_descriptor(&a, &stays, joints).unwrap(),
        );
        assert_eq!(c.len(), fourier_pair_descriptor_dim(joints));
        let motion = |d: &[f64]| d[dim..FOURIER_COEFFICIENTS * dim].iter().sum::<f64>();
        assert!(motion(&s).abs() < 1e-9, "nobody moves: no motion terms");
        assert!(motion(&c) > 0.1, "{}", motion(&c));
        // each person alone is the same in both: only the pair descriptor tells them apart
        let (alone_c, alone_s) = (
            fourier_descriptor(&comes, joints).unwrap(),
            fourier_descriptor(&stays, joints).unwrap(),
        );
        assert!(alone_c
            .iter()
            .zip(&alone_s)
            .all(|(x, y)| (x - y).abs() < 1e-9));
        // the shorter body decides the frames
        assert_eq!(
            fourier_pair_descriptor(&a[..10], &comes, joints).unwrap(),
            fourier_pair_descriptor(&a[..10], &comes[..10], joints).unwrap()
        );
        assert!(fourier_pair_descriptor(&a, &[], joints).is_err());
    }
}
