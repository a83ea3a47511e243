//! How the activity model looks at a sample: its views (mirrored, persons swapped) and the
//! frame features of each view after the window split and smoothing.

use super::features::frame_features;
use super::params::ActivityParams;
use crate::cluster::{cluster_uncached, memoised_frames, ClusterMethod, Clustering};
use crate::error::Result;
use crate::skeleton::Skeleton;
use ndarray::Array2;

/// How a sample is looked at: mirrored or not, and (two persons) in swapped order or not.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct View {
    pub(super) mirror: bool,
    pub(super) swap: bool,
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
        .flat_map(|&mirror| swaps.iter().map(move |&swap| View { mirror, swap }))
        .collect()
}

pub(super) fn training_views(params: &ActivityParams, bodies: usize) -> Vec<View> {
    views(params.mirror_augment, params.swap_persons && bodies == 2)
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
    let prepared: Vec<Vec<Skeleton>> = ordered
        .iter()
        .map(|b| {
            b[..n]
                .iter()
                .map(|s| if mirror { s.mirrored() } else { s.clone() })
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
    let settings = [
        u64::from(view.mirror),
        u64::from(view.swap),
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
