//! What every protocol run shares: the method (activity or interaction model), training it on
//! recordings (with its open set), testing one fold, and grouping recordings (CAD-60's
//! environments).

use crate::dataset::Recording;
use crate::error::{DatasetError, Result};
use crate::metrics::Confusion;
use carebridge_har::activity::{
    ActivityModel, ActivityParams, Evidence, FusionScheme, InteractionModel, OpenSet,
    OpenSetChoice, Prediction, SampleRef,
};
use serde::{Deserialize, Serialize};
use std::borrow::Borrow;

/// What is trained and tested.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Method {
    /// One body: the key-pose activity model.
    Activity {
        /// Its settings.
        params: ActivityParams,
    },
    /// Two bodies: an interaction model.
    Interaction {
        /// Per-person (or joint) settings.
        params: ActivityParams,
        /// How the persons are combined.
        scheme: FusionScheme,
    },
}

impl Method {
    /// The activity settings.
    pub fn params(&self) -> ActivityParams {
        match self {
            Self::Activity { params } | Self::Interaction { params, .. } => *params,
        }
    }

    /// The same method with other settings.
    pub fn with_params(&self, params: ActivityParams) -> Self {
        match *self {
            Self::Activity { .. } => Self::Activity { params },
            Self::Interaction { scheme, .. } => Self::Interaction { params, scheme },
        }
    }

    /// The candidates that selection tries ([`ActivityParams::selection_grid`]); for two
    /// persons without the tilted and cut training copies: a two-person sample already trains
    /// as four views (mirrored, swapped), the copies make twenty and each Gram matrix 25 times
    /// larger (SBU's selection took 25 min instead of 2.3, BENCHMARKS.md, session 39).
    pub fn selection_grid(&self) -> Vec<ActivityParams> {
        let grid = self.params().selection_grid();
        match self {
            Self::Activity { .. } => grid,
            Self::Interaction { .. } => grid.into_iter().filter(|p| !p.tilt_cut_copies).collect(),
        }
    }
}

/// A trained model of either kind.
#[derive(Debug)]
pub enum Trained {
    /// Activity.
    Activity(ActivityModel),
    /// Interaction.
    Interaction(InteractionModel),
}

impl Trained {
    /// What the model says about a recording.
    pub fn classify(&self, r: &Recording) -> Result<Prediction> {
        Ok(match self {
            Self::Activity(m) => m.classify(&r.bodies)?,
            Self::Interaction(m) => m.classify(&r.bodies)?,
        })
    }

    /// Predicted class index of a recording: `classes.len()` (the `unknown` column of
    /// [`confusion_classes`]) when the model does not know it.
    pub fn predict(&self, r: &Recording) -> Result<usize> {
        let p = self.classify(r)?;
        Ok(if p.unknown {
            match self {
                Self::Activity(m) => m.classes.len(),
                Self::Interaction(m) => m.classes.len(),
            }
        } else {
            p.class
        })
    }
}

pub use carebridge_har::activity::UNKNOWN;

/// The confusion matrix's columns for `method`: the classes, and `unknown` after them when the
/// method has an open set (a column with no samples of its own, so that the macro figures stay
/// over the real classes and an `unknown` answer counts as a miss).
pub fn confusion_classes(method: &Method, classes: &[String]) -> Vec<String> {
    let mut out = classes.to_vec();
    if method.params().open_set != OpenSetChoice::Off {
        out.push(UNKNOWN.to_string());
    }
    out
}

/// Train `method` on recordings, with `classes` as the label set. With an open set
/// ([`OpenSetChoice`]) its confidence temperature and `unknown` limit are fitted by holding each
/// training subject out in turn ([`fit_open_set`]).
pub fn train(method: &Method, recordings: &[&Recording], classes: &[String]) -> Result<Trained> {
    if let Method::Interaction { params, scheme } = method {
        if params.open_set != OpenSetChoice::Off && *scheme != FusionScheme::FeatureLevel {
            return Err(DatasetError::Protocol(format!(
                "an interaction model's open set needs the feature-level scheme (one model over \
                 both persons), not {}",
                scheme.name()
            )));
        }
    }
    let trained = train_closed(method, recordings, classes)?;
    match (method, trained) {
        (Method::Activity { params }, Trained::Activity(mut m))
            if params.open_set != OpenSetChoice::Off =>
        {
            m.open_set = fit_open_set(params, recordings, classes)?;
            Ok(Trained::Activity(m))
        }
        // feature level is one key-pose model over both persons: its open set is fitted the
        // same way, on the two-body recordings
        (Method::Interaction { params, .. }, Trained::Interaction(mut m))
            if params.open_set != OpenSetChoice::Off =>
        {
            m.set_open_set(fit_open_set(params, recordings, classes)?)?;
            Ok(Trained::Interaction(m))
        }
        (_, t) => Ok(t),
    }
}

/// [`train`] for one-body activities: the key-pose model itself.
pub(crate) fn train_activity(
    params: &ActivityParams,
    recordings: &[&Recording],
    classes: &[String],
) -> Result<ActivityModel> {
    match train(&Method::Activity { params: *params }, recordings, classes)? {
        Trained::Activity(m) => Ok(m),
        // train(Method::Activity) only ever returns an activity model
        Trained::Interaction(_) => Err(DatasetError::Protocol(
            "an activity method trained an interaction model".into(),
        )),
    }
}

/// Fit the open set of `params` on `recordings` alone: each subject is held out in turn, a model
/// is trained on the others, and the held-out samples (whole, or cut into segments) give their
/// evidence and true class to [`OpenSet::fit`]. `None` with fewer than two subjects.
pub fn fit_open_set(
    params: &ActivityParams,
    recordings: &[&Recording],
    classes: &[String],
) -> Result<Option<OpenSet>> {
    Ok(held_out_evidence(params, recordings, classes)?
        .and_then(|(held, _)| OpenSet::fit(&held, classes.len())))
}

/// The held-out samples [`fit_open_set`] fits on: per sample its evidence and class, and
/// beside them the recording each came from.
pub(crate) type HeldOut<'a> = (Vec<(Evidence, usize)>, Vec<&'a Recording>);

/// Each subject of `recordings` held out in turn from a model trained on the others: the
/// held-out samples' evidence ([`HeldOut`]).
pub(crate) fn held_out_evidence<'a>(
    params: &ActivityParams,
    recordings: &[&'a Recording],
    classes: &[String],
) -> Result<Option<HeldOut<'a>>> {
    let subjects = subjects_of(recordings);
    if subjects.len() < 2 {
        return Ok(None);
    }
    let with_index = Method::Activity { params: *params };
    let mut held: Vec<(Evidence, usize)> = Vec::new();
    let mut from = Vec::new();
    for s in subjects {
        let (out, rest): (Vec<&Recording>, Vec<&Recording>) =
            recordings.iter().partition(|r| r.subject == s);
        if rest.is_empty() {
            continue;
        }
        // the closed model, with its training instances kept for the class distances
        let Trained::Activity(model) = train_closed(&with_index, &rest, classes)? else {
            continue;
        };
        for r in out {
            let Some(label) = classes.iter().position(|c| *c == r.label) else {
                continue;
            };
            for bodies in segments(r, params.open_set) {
                let (_, evidence) = model.evidence(&bodies)?;
                held.push((evidence, label));
                from.push(r);
            }
        }
    }
    Ok(Some((held, from)))
}

/// The subjects of `recordings`, sorted, each once.
pub(crate) fn subjects_of<'a>(recordings: &[&'a Recording]) -> Vec<&'a str> {
    let mut subjects: Vec<&str> = recordings.iter().map(|r| r.subject.as_str()).collect();
    subjects.sort();
    subjects.dedup();
    subjects
}

/// A recording's frames as the open set is fitted on them: whole, or in segments of `frames`
/// half a segment apart (a recording shorter than one segment is one).
pub(crate) fn segments(
    r: &Recording,
    choice: OpenSetChoice,
) -> Vec<Vec<Vec<carebridge_har::Skeleton>>> {
    let n = r.frames();
    match choice {
        OpenSetChoice::Segments { frames } if frames > 0 && n > frames => {
            let hop = (frames / 2).max(1);
            (0..=(n - frames))
                .step_by(hop)
                .map(|start| {
                    r.bodies
                        .iter()
                        .map(|b| b[start..start + frames].to_vec())
                        .collect()
                })
                .collect()
        }
        _ => vec![r.bodies.clone()],
    }
}

/// Train `method` as given (no open set fitted).
pub(crate) fn train_closed(
    method: &Method,
    recordings: &[&Recording],
    classes: &[String],
) -> Result<Trained> {
    let samples: Vec<SampleRef<'_>> = recordings
        .iter()
        .map(|r| {
            let label = classes.iter().position(|c| *c == r.label).ok_or_else(|| {
                DatasetError::Protocol(format!("label '{}' is not among the classes", r.label))
            })?;
            Ok(SampleRef {
                bodies: &r.bodies,
                label,
            })
        })
        .collect::<Result<_>>()?;
    Ok(match method {
        Method::Activity { params } => {
            Trained::Activity(ActivityModel::train(&samples, classes, params)?)
        }
        Method::Interaction { params, scheme } => {
            Trained::Interaction(InteractionModel::train(&samples, classes, params, *scheme)?)
        }
    })
}

/// Train `method` on `train_set` and test it on `recordings[test]`: the fold's confusion matrix.
pub(crate) fn test_fold(
    method: &Method,
    train_set: &[&Recording],
    recordings: &[impl Borrow<Recording>],
    test: &[usize],
    classes: &[String],
) -> Result<Confusion> {
    let model = train(method, train_set, classes)?;
    let mut c = Confusion::new(confusion_classes(method, classes));
    for &j in test {
        let recording: &Recording = recordings[j].borrow();
        let actual = classes
            .iter()
            .position(|x| *x == recording.label)
            .unwrap_or(0);
        c.add(actual, model.predict(recording)?);
    }
    Ok(c)
}

/// Recordings by group: one per distinct value of `group_column` (a recording may list several,
/// `;`-separated), or all of them as `all` without one; borrowed, in dataset order.
pub fn grouped<'a>(
    recordings: &'a [Recording],
    group_column: Option<&str>,
) -> Vec<(String, Vec<&'a Recording>)> {
    let Some(col) = group_column else {
        return vec![("all".into(), recordings.iter().collect())];
    };
    let mut names: Vec<String> = recordings
        .iter()
        .filter_map(|r| r.extra.get(col))
        .flat_map(|v| v.split(';').map(str::to_string).collect::<Vec<_>>())
        .filter(|v| !v.is_empty())
        .collect();
    names.sort();
    names.dedup();
    names
        .into_iter()
        .map(|g| {
            let members = recordings
                .iter()
                .filter(|r| {
                    r.extra
                        .get(col)
                        .is_some_and(|v| v.split(';').any(|x| x == g))
                })
                .collect();
            (g, members)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_persons_select_without_the_tilted_and_cut_copies() {
        let params = ActivityParams::improved();
        let one = Method::Activity { params }.selection_grid();
        assert_eq!(one, params.selection_grid());
        assert!(one.iter().any(|p| p.tilt_cut_copies));
        for scheme in FusionScheme::ALL {
            let two = Method::Interaction { params, scheme }.selection_grid();
            assert!(!two.iter().any(|p| p.tilt_cut_copies));
            let without: Vec<_> = one.iter().filter(|p| !p.tilt_cut_copies).copied().collect();
            assert_eq!(two, without);
        }
    }
}
