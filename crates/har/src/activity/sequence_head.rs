//! The activity model's sequence heads (`HeadChoice::Sequence`, `HeadChoice::Fourier`,
//! `HeadChoice::Parts`): one whole-sequence descriptor per sample view ([`super::sequence`]),
//! memoised inside an evaluation, and one classifier over them; with the body's parts, one
//! one-vs-rest SVM for the whole body and one per part, their decision values added.

use super::params::ActivityParams;
use super::sequence::{
    fourier_descriptor, fourier_pair_descriptor, fourier_part_descriptor, spread_descriptor,
    BODY_PARTS,
};
use super::views::{oriented, sequence_training_views, View};
use crate::classify::{ClassifierKind, MinMax, OvrSvm};
use crate::cluster::memoised_vector;
use crate::error::{HarError, Result};
use crate::fusion::VectorModel;
use crate::skeleton::Skeleton;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// The sequence head: one descriptor per sample (its bodies' frames and its class) and training
/// view (mirrored, persons swapped), one classifier of `kind` over them.
pub(super) fn sequence_model<'a>(
    samples: impl IntoIterator<Item = (&'a [Vec<Skeleton>], usize)>,
    classes: &[String],
    params: &ActivityParams,
    kind: ClassifierKind,
    bodies: usize,
) -> Result<VectorModel> {
    // inside an evaluation the rows are the memo's own vectors: the matrix is the one copy
    let mut rows = Vec::new();
    let mut labels = Vec::new();
    for (sample, label) in samples {
        for view in sequence_training_views(params, bodies) {
            rows.push(sequence_vector(sample, params, view)?);
            labels.push(label);
        }
    }
    let rows: Vec<&[f64]> = rows.iter().map(|r| r.as_slice()).collect();
    VectorModel::train(&rows, &labels, classes.len(), kind, params.seed)
}

/// One of the parts' head's models ([`HeadChoice::Parts`](super::HeadChoice)): min-max scaling
/// fitted on the training rows, then a one-vs-rest linear SVM whose decision values the heads
/// add. (One-vs-one votes, added, lost to the whole body alone: EVALUATION.md, "The body's parts
/// voting together".)
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(super) struct PartModel {
    scaler: MinMax,
    svm: OvrSvm,
}

impl PartModel {
    /// Each class's decision value for one view's vector.
    pub(super) fn decisions(&self, row: &[f64]) -> Result<Vec<f64>> {
        Ok(self.svm.decisions(self.scaler.scaled_row(row)?.view()))
    }
}

/// The parts' head's models ([`HeadChoice::Parts`](super::HeadChoice)): the whole body's (over
/// the Fourier head's [`sequence_vector`]) and then one per part of [`BODY_PARTS`] (over its
/// [`part_vector`]s), each a [`PartModel`] with `params.classifier`'s C, which must be an SVM's.
pub(super) fn part_models<'a>(
    samples: impl IntoIterator<Item = (&'a [Vec<Skeleton>], usize)> + Clone,
    classes: &[String],
    params: &ActivityParams,
    bodies: usize,
) -> Result<Vec<PartModel>> {
    let ClassifierKind::Svm { c } = params.classifier else {
        return Err(HarError::InvalidParameter {
            name: "classifier",
            reason: format!(
                "the body parts' head adds linear SVMs' decision values, not {}'s",
                params.classifier.label()
            ),
        });
    };
    (0..=BODY_PARTS.len())
        .map(|head| {
            let mut rows = Vec::new();
            let mut labels = Vec::new();
            for (sample, label) in samples.clone() {
                for view in sequence_training_views(params, bodies) {
                    rows.push(part_head_vector(sample, params, view, head)?);
                    labels.push(label);
                }
            }
            let rows: Vec<&[f64]> = rows.iter().map(|r| r.as_slice()).collect();
            let mut x = crate::fusion::matrix(&rows)?;
            let scaler = MinMax::fit(&x);
            scaler.apply(&mut x);
            let svm = OvrSvm::train(&x, &labels, classes.len(), c)?;
            Ok(PartModel { scaler, svm })
        })
        .collect()
}

/// The vector of the parts' head's model `head` (0: the whole body's [`sequence_vector`],
/// then each part's [`part_vector`]).
pub(super) fn part_head_vector(
    bodies: &[Vec<Skeleton>],
    params: &ActivityParams,
    view: View,
    head: usize,
) -> Result<Arc<Vec<f64>>> {
    match head.checked_sub(1) {
        None => sequence_vector(bodies, params, view),
        Some(part) => part_vector(bodies, params, view, part),
    }
}

/// One body part's vector of one view of a sample: each body's
/// [`fourier_part_descriptor`] of [`BODY_PARTS`]`[part]`, in the view's order, side by side.
pub(super) fn part_vector(
    bodies: &[Vec<Skeleton>],
    params: &ActivityParams,
    view: View,
    part: usize,
) -> Result<Arc<Vec<f64>>> {
    let frames: Vec<&[Skeleton]> = bodies.iter().map(Vec::as_slice).collect();
    // a part's key starts with a number no whole-body vector's key starts with (0 or 1)
    let [mirror, swap, tilt, cut] = view.key();
    let settings = [
        PART_KEY + part as u64,
        params.joints.dim() as u64,
        mirror,
        swap,
        tilt,
        cut,
        params.first_frames.map_or(u64::MAX, |f| f as u64),
        params.smooth_frames as u64,
    ];
    let joints = BODY_PARTS
        .get(part)
        .ok_or_else(|| HarError::InvalidParameter {
            name: "body part",
            reason: format!("part {part} of {}", BODY_PARTS.len()),
        })?;
    memoised_vector(&frames, &settings, || {
        let mut out = Vec::new();
        for body in &oriented(bodies, params, view) {
            out.extend(fourier_part_descriptor(body, params.joints, joints)?);
        }
        Ok(out)
    })
}

/// The first memo setting of a body part's vector (plus the part's index).
const PART_KEY: u64 = 100;

/// The sequence head's vector of one view of a sample: each body's descriptor (with
/// [`HeadChoice::Fourier`](super::HeadChoice), its spread descriptor and then its Fourier
/// pyramid), in the view's order, side by side; with the Fourier pyramid and two persons, then
/// the pyramid of where the second one's joints are from the first's.
pub(super) fn sequence_vector(
    bodies: &[Vec<Skeleton>],
    params: &ActivityParams,
    view: View,
) -> Result<Arc<Vec<f64>>> {
    // an evaluation's settings grid asks for the same view of a sample once per C and per
    // training set it is in: the memo answers the repeats (outside one, this is computed)
    let frames: Vec<&[Skeleton]> = bodies.iter().map(Vec::as_slice).collect();
    let [mirror, swap, tilt, cut] = view.key();
    let settings = [
        u64::from(params.head.fourier()),
        params.joints.dim() as u64,
        mirror,
        swap,
        tilt,
        cut,
        params.first_frames.map_or(u64::MAX, |f| f as u64),
        params.smooth_frames as u64,
    ];
    memoised_vector(&frames, &settings, || {
        sequence_vector_uncached(bodies, params, view)
    })
}

fn sequence_vector_uncached(
    bodies: &[Vec<Skeleton>],
    params: &ActivityParams,
    view: View,
) -> Result<Vec<f64>> {
    let (fourier, joints) = (params.head.fourier(), params.joints);
    let mut out = Vec::new();
    let bodies = oriented(bodies, params, view);
    for body in &bodies {
        out.extend(spread_descriptor(body, joints)?);
        if fourier {
            out.extend(fourier_descriptor(body, joints)?);
        }
    }
    if let (true, [first, second]) = (fourier, bodies.as_slice()) {
        out.extend(fourier_pair_descriptor(first, second, joints)?);
    }
    Ok(out)
}
