//! How the activity model looks at a sample: its views (mirrored, persons swapped; for the
//! sequence heads' training, also tilted or cut) and the frame features of each view after the
//! window split and smoothing.

use super::features::frame_features;
use super::params::{ActivityParams, CUT_COPY_SHARE, TILT_COPY_DEG};
use crate::cluster::{cluster_uncached, memoised_frames, ClusterMethod, Clustering};
use crate::error::Result;
use crate::normalize::pitch_down;
use crate::skeleton::Skeleton;
use ndarray::Array2;

/// How a sample is looked at: mirrored or not, (two persons) in swapped order or not, and (a
/// sequence head's training copy, [`ActivityParams::tilt_cut_copies`]) tilted or cut.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct View {
    pub(super) mirror: bool,
    pub(super) swap: bool,
    pub(super) tilt: Tilt,
    pub(super) cut: Cut,
}

/// A view's turn about the camera's left-right axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Tilt {
    /// As recorded.
    Level = 0,
    /// As a camera pitched [`TILT_COPY_DEG`] further up sees it.
    Up = 1,
    /// As a camera pitched [`TILT_COPY_DEG`] further down sees it.
    Down = 2,
}

/// Which of a sample's frames a view reads (after the window split).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Cut {
    /// Every frame.
    Whole = 0,
    /// The first [`CUT_COPY_SHARE`] of them.
    First = 1,
    /// The last [`CUT_COPY_SHARE`] of them.
    Last = 2,
}

impl View {
    /// The memo's settings for this view: mirror, swap, tilt, cut.
    pub(super) fn key(self) -> [u64; 4] {
        [
            u64::from(self.mirror),
            u64::from(self.swap),
            self.tilt as u64,
            self.cut as u64,
        ]
    }
}

/// The views of a sample: mirrored too when `mirror`, and (two persons) in both orders when
/// `swap`. Training uses `mirror_augment` (each sample's mirrored copy is another training
/// sample); testing adds the votes of `test_mirror`'s views. Who is "first" of two persons in a
/// recording is arbitrary, so with `swap_persons` both train and test see both orders.
fn views(mirror: bool, swap: bool) -> Vec<View> {
    let mirrors: &[bool] = if mirror { &[false, true] } else { &[false] };
    let swaps: &[bool] = if swap { &[false, true] } else { &[false] };
    mirrors
        .iter()
        .flat_map(|&mirror| {
            swaps.iter().map(move |&swap| View {
                mirror,
                swap,
                tilt: Tilt::Level,
                cut: Cut::Whole,
            })
        })
        .collect()
}

pub(super) fn training_views(params: &ActivityParams, bodies: usize) -> Vec<View> {
    views(params.mirror_augment, params.swap_persons && bodies == 2)
}

/// The sequence heads' training views: [`training_views`], and with
/// [`ActivityParams::tilt_cut_copies`] each of them tilted up, tilted down, cut to the first and
/// cut to the last frames too.
pub(super) fn sequence_training_views(params: &ActivityParams, bodies: usize) -> Vec<View> {
    let plain = training_views(params, bodies);
    if !params.tilt_cut_copies {
        return plain;
    }
    let copies = [
        (Tilt::Level, Cut::Whole),
        (Tilt::Up, Cut::Whole),
        (Tilt::Down, Cut::Whole),
        (Tilt::Level, Cut::First),
        (Tilt::Level, Cut::Last),
    ];
    copies
        .iter()
        .flat_map(|&(tilt, cut)| plain.iter().map(move |&v| View { tilt, cut, ..v }))
        .collect()
}

pub(super) fn test_views(params: &ActivityParams, bodies: usize) -> Vec<View> {
    views(params.test_mirror, params.swap_persons && bodies == 2)
}

/// One view of a sample's bodies: in the view's order, cut to the window split, mirrored when
/// the view is, and smoothed when the settings say so.
pub(super) fn oriented(
    bodies: &[Vec<Skeleton>],
    params: &ActivityParams,
    view: View,
) -> Vec<Vec<Skeleton>> {
    let mirror = view.mirror;
    let ordered: Vec<&Vec<Skeleton>> = if view.swap {
        bodies.iter().rev().collect()
    } else {
        bodies.iter().collect()
    };
    let n = bodies.iter().map(Vec::len).min().unwrap_or(0);
    let n = params.first_frames.map_or(n, |f| f.min(n));
    let frames = cut_frames(n, view.cut);
    let pitch = match view.tilt {
        Tilt::Level => None,
        Tilt::Up => Some(-TILT_COPY_DEG.to_radians()),
        Tilt::Down => Some(TILT_COPY_DEG.to_radians()),
    };
    let prepared: Vec<Vec<Skeleton>> = ordered
        .iter()
        .map(|b| {
            b[frames.clone()]
                .iter()
                .map(|s| {
                    let s = if mirror { s.mirrored() } else { s.clone() };
                    match pitch {
                        Some(angle) => pitch_down(&s, angle),
                        None => s,
                    }
                })
                .collect()
        })
        .collect();
    if params.smooth_frames > 1 {
        prepared
            .iter()
            .map(|b| smooth(b, params.smooth_frames))
            .collect()
    } else {
        prepared
    }
}

/// The frames of `n` that a view with `cut` reads: all, or the first or last
/// [`CUT_COPY_SHARE`] of them (at least one, when there are any).
fn cut_frames(n: usize, cut: Cut) -> std::ops::Range<usize> {
    // truncation, as the share's frames: 80 % of 12 frames is 9
    let keep = ((n as f64 * CUT_COPY_SHARE) as usize).clamp(n.min(1), n);
    match cut {
        Cut::Whole => 0..n,
        Cut::First => 0..keep,
        Cut::Last => n - keep..n,
    }
}

/// Frame features of a sample after the window split and (optionally) mirroring.
pub(super) fn sample_features(
    bodies: &[Vec<Skeleton>],
    params: &ActivityParams,
    view: View,
) -> Array2<f64> {
    let prepared = oriented(bodies, params, view);
    let views: Vec<&[Skeleton]> = prepared.iter().map(Vec::as_slice).collect();
    let features = frame_features(
        &views,
        params.joints,
        params.align_heading,
        params.hand_to_head,
        params.pair_distances,
    );
    if params.motion {
        super::features::with_motion(&features)
    } else {
        features
    }
}

/// The key poses of one view of a sample by `method`, or `None` when it has no frames. Inside a
/// [`KeyPoseMemo`](crate::cluster::KeyPoseMemo) scope the answer is keyed by the frames and
/// every setting that shapes the features, so that a repeat builds no features either.
pub(super) fn key_poses(
    bodies: &[Vec<Skeleton>],
    params: &ActivityParams,
    view: View,
    method: ClusterMethod,
) -> Result<Option<Clustering>> {
    let n = bodies.iter().map(Vec::len).min().unwrap_or(0);
    let n = params.first_frames.map_or(n, |f| f.min(n));
    if n == 0 || bodies.is_empty() {
        return Ok(None);
    }
    let frames: Vec<&[Skeleton]> = bodies.iter().map(|b| &b[..n]).collect();
    let joints = JOINT_SUBSETS
        .iter()
        .position(|j| *j == params.joints)
        .unwrap_or(usize::MAX);
    let [mirror, swap, tilt, cut] = view.key();
    let settings = [
        mirror,
        swap,
        tilt,
        cut,
        joints as u64,
        u64::from(params.align_heading),
        params.smooth_frames as u64,
        u64::from(params.hand_to_head),
        u64::from(params.pair_distances),
        u64::from(params.motion),
    ];
    // on a miss, cluster directly: the features need no second, feature-keyed memo entry
    memoised_frames(&frames, &settings, method, || {
        cluster_uncached(&sample_features(bodies, params, view), method)
    })
    .map(Some)
}

const JOINT_SUBSETS: [crate::normalize::JointSubset; 3] = crate::normalize::JointSubset::ALL;

/// Centred moving average of every joint over `window` frames (shorter at the ends).
fn smooth(frames: &[Skeleton], window: usize) -> Vec<Skeleton> {
    let half = window / 2;
    (0..frames.len())
        .map(|i| {
            let lo = i.saturating_sub(half);
            let hi = (i + half + 1).min(frames.len());
            let n = (hi - lo) as f64;
            let mut k = 0;
            frames[i].map_points(|_| {
                let mut p = [0.0; 3];
                for f in &frames[lo..hi] {
                    let q = f.joints()[k];
                    for d in 0..3 {
                        p[d] += q[d] / n;
                    }
                }
                k += 1;
                p
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use crate::skeleton::SkeletonModel;

    /// Ten frames of a body whose every joint stands at (0, 1 + f/100, 2), f the frame.
    fn body() -> Vec<Skeleton> {
        let m = SkeletonModel::Nite15;
        (0..10)
            .map(|f| Skeleton::new(m, vec![[0.0, 1.0 + f as f64 / 100.0, 2.0]; 15]).unwrap())
            .collect()
    }

    #[test]
    fn the_tilted_and_cut_copies_turn_and_cut_each_plain_view() {
        let copies = ActivityParams {
            head: super::super::HeadChoice::Fourier,
            tilt_cut_copies: true,
            ..ActivityParams::improved()
        };
        let plain = training_views(&copies, 1);
        let all = sequence_training_views(&copies, 1);
        assert_eq!(plain.len(), 2, "mirrored or not");
        assert_eq!(all.len(), 5 * plain.len());
        assert_eq!(all[..plain.len()], plain[..]);
        assert_eq!(
            sequence_training_views(&ActivityParams::improved(), 1),
            plain
        );
        // every view differs, and so do their memo keys
        for (i, a) in all.iter().enumerate() {
            for b in &all[i + 1..] {
                assert_ne!(a.key(), b.key());
            }
        }
        // two persons: each of the four plain views (mirrored, swapped) gets its copies too
        assert_eq!(sequence_training_views(&copies, 2).len(), 20);

        let bodies = vec![body()];
        let view = |tilt, cut| View {
            mirror: false,
            swap: false,
            tilt,
            cut,
        };
        let up = oriented(&bodies, &copies, view(Tilt::Up, Cut::Whole));
        let (sin, cos) = 10f64.to_radians().sin_cos();
        let [x, y, z] = up[0][0].joints()[0];
        assert!(x.abs() < 1e-12);
        assert!((y - (cos - 2.0 * sin)).abs() < 1e-12, "{y}");
        assert!((z - (sin + 2.0 * cos)).abs() < 1e-12, "{z}");
        let down = oriented(&bodies, &copies, view(Tilt::Down, Cut::Whole));
        assert!((down[0][0].joints()[0][1] - (cos + 2.0 * sin)).abs() < 1e-12);
        // 80 % of ten frames: the first eight, the last eight
        let first = oriented(&bodies, &copies, view(Tilt::Level, Cut::First));
        let last = oriented(&bodies, &copies, view(Tilt::Level, Cut::Last));
        assert_eq!(first[0].len(), 8);
        assert_eq!(last[0].len(), 8);
        assert_eq!(first[0][0], bodies[0][0]);
        assert_eq!(first[0][7], bodies[0][7]);
        assert_eq!(last[0][0], bodies[0][2]);
        assert_eq!(last[0][7], bodies[0][9]);
        // the window split first, then the cut: 80 % of the first five frames is four
        let split = ActivityParams {
            first_frames: Some(5),
            ..copies
        };
        let last = oriented(&bodies, &split, view(Tilt::Level, Cut::Last));
        assert_eq!(last[0], bodies[0][1..5]);
        // a single frame stays
        assert_eq!(cut_frames(1, Cut::First), 0..1);
        assert_eq!(cut_frames(1, Cut::Last), 0..1);
        assert_eq!(cut_frames(0, Cut::Last), 0..0);
    }
}
