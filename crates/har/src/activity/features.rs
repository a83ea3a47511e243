//! Activity features (thesis ch. 3): per-frame posture features, the sequence of key-pose
//! transitions, and windows of L key poses merged into weighted instances.

use crate::cluster::Clustering;
use crate::normalize::{mean_heading, posture_feature, rotate_yaw, JointSubset};
use crate::skeleton::{vec3, Joint, Skeleton};
use ndarray::Array2;
use std::collections::HashMap;

/// The per-frame features of one sample: one row per frame.
///
/// With one body: the key-pose feature of `subset`, after turning the person to face the camera
/// when `align_heading` (the sequence's mean shoulder line is rotated onto the x axis).
/// With two bodies (interactions): both persons' features, then the second person's torso
/// relative to the first's, scaled by the first's neck–torso distance (how far apart they are),
/// and with `pair_distances` the distances between each person's head, torso, hands and feet
/// and the other's (who reaches whom), on the same scale.
pub fn frame_features(
    bodies: &[&[Skeleton]],
    subset: JointSubset,
    align_heading: bool,
    hand_to_head: bool,
    pair_distances: bool,
) -> Array2<f64> {
    let frames = bodies.iter().map(|b| b.len()).min().unwrap_or(0);
    let single = bodies.len() == 1;
    let per_body = subset.dim() + if hand_to_head { 6 } else { 0 };
    let pair_extra = if pair_distances {
        PAIR_JOINTS.len() * PAIR_JOINTS.len()
    } else {
        0
    };
    let dim = if single {
        per_body
    } else {
        2 * per_body + 3 + pair_extra
    };
    let body = |s: &Skeleton, out: &mut Vec<f64>| {
        posture_feature(s, subset, out);
        if hand_to_head {
            hands_to_head(s, out);
        }
    };
    let mut data = Vec::with_capacity(frames * dim);
    let heading = if single && align_heading {
        Some(mean_heading(bodies.first().copied().unwrap_or(&[])))
    } else {
        None
    };
    let first_body = bodies.first().copied().unwrap_or(&[]);
    let second = bodies.get(1).copied().unwrap_or(&[]);
    for (f, first) in first_body.iter().enumerate().take(frames) {
        if single {
            match heading {
                Some(h) => body(&rotate_yaw(first, -h), &mut data),
                None => body(first, &mut data),
            }
        } else {
            let (a, b) = (first, &second[f]);
            body(a, &mut data);
            body(b, &mut data);
            let ta = a.joint_or_closest(Joint::Torso);
            let scale = vec3::dist(a.joint_or_closest(Joint::Neck), ta).max(0.01);
            let rel = vec3::sub(b.joint_or_closest(Joint::Torso), ta);
            data.extend(rel.iter().map(|v| v / scale));
            if pair_distances {
                for ja in PAIR_JOINTS {
                    let pa = a.joint_or_closest(ja);
                    for jb in PAIR_JOINTS {
                        data.push(vec3::dist(pa, b.joint_or_closest(jb)) / scale);
                    }
                }
            }
        }
    }
    Array2::from_shape_vec((frames, dim), data).unwrap_or_else(|_| Array2::zeros((0, dim)))
}

/// The motion feature's span: each value's change from this long before the frame to this long
/// after it (at [`MODEL_FPS`](crate::timebase::MODEL_FPS), 3 frames either side).
pub const MOTION_SPAN_S: f64 = 0.1;

/// The motion feature's scale: a change per second is expressed as the change over this long,
/// so that a hand moving at an everyday speed weighs about as much as its position does.
pub const MOTION_HORIZON_S: f64 = 1.0 / 3.0;

/// `features` with each row's motion appended: per value, (row t+d − row t−d) / (2d frames),
/// per second, times [`MOTION_HORIZON_S`], with d the frames in [`MOTION_SPAN_S`] at
/// [`MODEL_FPS`](crate::timebase::MODEL_FPS) (clamped at the ends of the sequence).
pub fn with_motion(features: &Array2<f64>) -> Array2<f64> {
    let (rows, dim) = features.dim();
    let fps = crate::timebase::MODEL_FPS;
    let d = (MOTION_SPAN_S * fps).round().max(1.0) as usize;
    let mut out = Array2::zeros((rows, 2 * dim));
    for t in 0..rows {
        let (before, after) = (t.saturating_sub(d), (t + d).min(rows.saturating_sub(1)));
        let span = (after - before).max(1) as f64 / fps;
        for j in 0..dim {
            out[[t, j]] = features[[t, j]];
            out[[t, dim + j]] =
                (features[[after, j]] - features[[before, j]]) / span * MOTION_HORIZON_S;
        }
    }
    out
}

/// Joints whose distances across the two persons enter the interaction feature: the thesis's 11
/// joints for two persons (ch. 4).
const PAIR_JOINTS: [Joint; 11] = [
    Joint::Head,
    Joint::Neck,
    Joint::Torso,
    Joint::LeftElbow,
    Joint::RightElbow,
    Joint::LeftHand,
    Joint::RightHand,
    Joint::LeftKnee,
    Joint::RightKnee,
    Joint::LeftFoot,
    Joint::RightFoot,
];

/// Each hand relative to the head, scaled by the neck–torso distance.
fn hands_to_head(s: &Skeleton, out: &mut Vec<f64>) {
    let head = s.joint_or_closest(Joint::Head);
    let scale = vec3::dist(
        s.joint_or_closest(Joint::Neck),
        s.joint_or_closest(Joint::Torso),
    )
    .max(0.01);
    for hand in [Joint::LeftHand, Joint::RightHand] {
        let d = vec3::sub(s.joint_or_closest(hand), head);
        out.extend(d.iter().map(|v| v / scale));
    }
}

/// Key-pose labels with flicker removed: a run shorter than `min_run` frames takes the label of
/// the run before it (the first run keeps its own), so that tracker jitter between two nearby
/// key poses does not count as movement.
pub fn debounce_runs(labels: &[usize], min_run: usize) -> Vec<usize> {
    if min_run <= 1 {
        return labels.to_vec();
    }
    let mut out = Vec::with_capacity(labels.len());
    let mut i = 0;
    while i < labels.len() {
        let mut j = i;
        while j < labels.len() && labels[j] == labels[i] {
            j += 1;
        }
        let label = match out.last() {
            Some(&prev) if j - i < min_run => prev,
            _ => labels[i],
        };
        out.extend(std::iter::repeat_n(label, j - i));
        i = j;
    }
    out
}

/// The sequence of key poses with consecutive repeats dropped (the transitions).
pub fn transitions(labels: &[usize]) -> Vec<usize> {
    let mut out: Vec<usize> = Vec::new();
    for &l in labels {
        if out.last() != Some(&l) {
            out.push(l);
        }
    }
    out
}

/// Windows of `window` consecutive key poses over the transitions, each one instance made of
/// the concatenated centroids; identical instances are merged and counted (the weight).
/// A sequence with fewer transitions than `window` gives one instance, padded by repeating its
/// last key pose (the person stayed in it).
pub fn window_instances(
    clustering: &Clustering,
    window: usize,
    min_run: usize,
    dwell: bool,
) -> Vec<(Vec<f64>, f64)> {
    let labels = debounce_runs(&clustering.labels, min_run);
    // (key pose, dwell class) per run; the dwell class is ⌊log2(run length)⌋ when asked, else 0
    let mut runs: Vec<(usize, usize)> = Vec::new();
    for &l in &labels {
        match runs.last_mut() {
            Some((c, n)) if *c == l => *n += 1,
            _ => runs.push((l, 1)),
        }
    }
    let seq: Vec<(usize, usize)> = runs
        .iter()
        .map(|&(c, n)| (c, if dwell { n.max(1).ilog2() as usize } else { 0 }))
        .collect();
    let window = window.max(1);
    let padded: Vec<(usize, usize)>;
    let windows: Vec<&[(usize, usize)]> = if seq.len() < window {
        let last = seq.last().copied().unwrap_or((0, 0));
        padded = seq
            .iter()
            .copied()
            .chain(std::iter::repeat(last))
            .take(window)
            .collect();
        vec![padded.as_slice()]
    } else {
        seq.windows(window).collect()
    };
    // each distinct window once, in the order of its first occurrence, with its count
    let mut counts: HashMap<&[(usize, usize)], usize> = HashMap::with_capacity(windows.len());
    let mut order: Vec<&[(usize, usize)]> = Vec::new();
    for k in windows {
        let c = counts.entry(k).or_insert(0);
        if *c == 0 {
            order.push(k);
        }
        *c += 1;
    }
    let dims = clustering.centroids.ncols();
    order
        .into_iter()
        .map(|k| {
            let mut x = Vec::with_capacity(k.len() * (dims + 1));
            for &(c, d) in k {
                let centroid = clustering.centroids.row(c);
                match centroid.as_slice() {
                    Some(values) => x.extend_from_slice(values),
                    None => x.extend(centroid.iter()),
                }
                if dwell {
                    x.push(d as f64);
                }
            }
            let w = counts.get(k).copied().unwrap_or(1) as f64;
            (x, w)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::arr2;

    #[test]
    fn short_runs_are_absorbed_by_the_run_before() {
        let labels = [0, 0, 0, 1, 0, 0, 0, 2, 2, 2, 3, 3, 2];
        assert_eq!(debounce_runs(&labels, 1), labels.to_vec());
        assert_eq!(
            debounce_runs(&labels, 2),
            vec![0, 0, 0, 0, 0, 0, 0, 2, 2, 2, 3, 3, 3]
        );
        assert_eq!(transitions(&debounce_runs(&labels, 3)), vec![0, 2]);
        // a short first run keeps its label
        assert_eq!(debounce_runs(&[5, 1, 1, 1], 3), vec![5, 1, 1, 1]);
    }

    #[test]
    fn dwell_classes_follow_run_lengths() {
        let cl = Clustering {
            centroids: arr2(&[[0.0], [1.0]]),
            // runs: 0 ×1, 1 ×4, 0 ×9
            labels: [vec![0], vec![1; 4], vec![0; 9]].concat(),
        };
        let inst = window_instances(&cl, 3, 1, true);
        assert_eq!(inst.len(), 1);
        // centroid, then ⌊log2 run⌋: 1 → 0, 4 → 2, 9 → 3
        assert_eq!(inst[0].0, vec![0.0, 0.0, 1.0, 2.0, 0.0, 3.0]);
        // without dwell the same windows carry only the centroids
        assert_eq!(window_instances(&cl, 3, 1, false)[0].0, vec![0.0, 1.0, 0.0]);
    }

    #[test]
    fn transitions_drop_repeats() {
        assert_eq!(transitions(&[0, 0, 1, 1, 1, 0, 2, 2]), vec![0, 1, 0, 2]);
        assert!(transitions(&[]).is_empty());
    }

    #[test]
    fn windows_concatenate_centroids_and_merge_duplicates() {
        let cl = Clustering {
            centroids: arr2(&[[0.0, 1.0], [2.0, 3.0]]),
            labels: vec![0, 0, 1, 0, 1, 1, 0, 1],
        };
        // transitions 0 1 0 1 0 1 → windows of 3: 010, 101, 010, 101
        let inst = window_instances(&cl, 3, 1, false);
        assert_eq!(inst.len(), 2);
        assert_eq!(inst[0].0, vec![0.0, 1.0, 2.0, 3.0, 0.0, 1.0]);
        assert_eq!(inst[0].1, 2.0);
        assert_eq!(inst[1].0, vec![2.0, 3.0, 0.0, 1.0, 2.0, 3.0]);
        assert_eq!(inst[1].1, 2.0);
        // too short: one padded instance
        let short = window_instances(&cl, 10, 1, false);
        assert_eq!(short.len(), 1);
        assert_eq!(short[0].0.len(), 20);
        assert_eq!(&short[0].0[18..], &[2.0, 3.0]);
    }
}
