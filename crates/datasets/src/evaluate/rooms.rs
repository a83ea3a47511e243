//! The room prior an activity model carries (thesis ch. 7): P(activity | room) from the training
//! recordings' room column, and its strength chosen on held-out training subjects, each weighed
//! by a prior fitted without them. The probabilities the prior weighs are the open set's (the
//! same held-out segments it is fitted on) or, without an open set, the votes calibrated on the
//! held-out subjects' whole recordings.

use super::par_map;
use super::training::{held_out_evidence, subjects_of, train_activity, train_closed};
use super::{Method, Trained};
use crate::dataset::Recording;
use crate::error::{DatasetError, Result};
use carebridge_har::activity::{ActivityModel, ActivityParams, OpenSet, OpenSetChoice};
use carebridge_har::fusion::location::{choose_strength, LocationPrior, RoomPrior};
use carebridge_har::fusion::Calibration;

/// Additive smoothing of the prior (Laplace's rule: one imagined recording of every activity in
/// every room).
pub const SMOOTHING: f64 = 1.0;

/// The rooms a recording lists in `column` (`;`-separated, as CAD-60's environments); none for
/// a recording of no room (CAD-60's "still" and "random").
pub fn rooms(r: &Recording, column: &str) -> Vec<String> {
    r.extra
        .get(column)
        .map(|v| {
            v.split(';')
                .map(str::trim)
                .filter(|s| !s.is_empty())
                .map(str::to_string)
                .collect()
        })
        .unwrap_or_default()
}

/// P(activity | room) of `recordings`: every listed (room, activity) pair counts; an activity no
/// recording places in a room is room-neutral ([`LocationPrior::fit`]).
pub fn prior(recs: &[&Recording], classes: &[String], column: &str) -> LocationPrior {
    let pairs: Vec<(String, usize)> = recs
        .iter()
        .filter_map(|r| Some((r, classes.iter().position(|c| *c == r.label)?)))
        .flat_map(|(r, c)| rooms(r, column).into_iter().map(move |room| (room, c)))
        .collect();
    LocationPrior::fit(
        pairs.iter().map(|(r, c)| (r.as_str(), *c)),
        classes.len(),
        SMOOTHING,
    )
}

/// One held-out case: the probabilities, the room it is weighed in, its class, and the subject
/// whose prior (fitted without them) weighs it.
type Case<'a> = (Vec<f64>, Option<String>, usize, &'a str);

/// Train an activity model (its open set too, when `params` has one) that carries a room prior
/// from `column`. Fails when no training recording has a room there, or with fewer than two
/// subjects to choose the strength on.
pub fn train_with_rooms(
    params: &ActivityParams,
    recordings: &[&Recording],
    classes: &[String],
    column: &str,
) -> Result<ActivityModel> {
    if !recordings.iter().any(|r| !rooms(r, column).is_empty()) {
        return Err(DatasetError::Protocol(format!(
            "no training recording has a room in column '{column}'"
        )));
    }
    let too_few = || {
        DatasetError::Protocol(
            "the room prior's strength is chosen on held-out training subjects: it needs two"
                .into(),
        )
    };
    let (mut model, cases, calibration) = if params.open_set == OpenSetChoice::Off {
        let (cases, calibration) = held_out_votes(params, recordings, classes, column)?;
        let model = train_activity(params, recordings, classes)?;
        (model, cases, Some(calibration))
    } else {
        let (held, from) = held_out_evidence(params, recordings, classes)?.ok_or_else(too_few)?;
        let open = OpenSet::fit(&held, classes.len()).ok_or_else(too_few)?;
        let cases = held
            .iter()
            .zip(&from)
            .flat_map(|((evidence, label), r)| {
                let p = evidence.probabilities(open.temperature, classes.len());
                rooms(r, column)
                    .into_iter()
                    .map(move |room| (p.clone(), Some(room), *label, r.subject.as_str()))
            })
            .collect::<Vec<Case>>();
        let Trained::Activity(mut model) =
            train_closed(&Method::Activity { params: *params }, recordings, classes)?
        else {
            return Err(DatasetError::Protocol(
                "an activity method trained an interaction model".into(),
            ));
        };
        model.open_set = Some(open);
        (model, cases, None)
    };
    let subjects = subjects_of(recordings);
    if subjects.len() < 2 {
        return Err(too_few());
    }
    let priors: Vec<LocationPrior> = subjects
        .iter()
        .map(|s| {
            let rest: Vec<&Recording> = recordings
                .iter()
                .copied()
                .filter(|r| r.subject != *s)
                .collect();
            prior(&rest, classes, column)
        })
        .collect();
    let mut samples = Vec::with_capacity(cases.len());
    let mut weighed_by = Vec::with_capacity(cases.len());
    for (p, room, label, subject) in cases {
        let Some(i) = subjects.iter().position(|s| *s == subject) else {
            continue;
        };
        samples.push((p, room, label));
        weighed_by.push(&priors[i]);
    }
    model.room = Some(RoomPrior {
        prior: prior(recordings, classes, column),
        strength: choose_strength(&samples, &weighed_by),
        calibration,
    });
    Ok(model)
}

/// Without an open set: each subject held out from a closed model trained on the others, its
/// whole recordings' vote shares in each of their rooms, and the calibration fitted on them
/// (vote shares are all-or-nothing for a nearest neighbour: calibrated, the room can weigh a
/// class the votes missed); the cases come back calibrated.
fn held_out_votes<'a>(
    params: &ActivityParams,
    recordings: &[&'a Recording],
    classes: &[String],
    column: &str,
) -> Result<(Vec<Case<'a>>, Calibration)> {
    let subjects = subjects_of(recordings);
    let per_subject: Vec<Result<Vec<Case<'a>>>> = par_map(
        &subjects,
        |s| {
            let (out, rest): (Vec<&Recording>, Vec<&Recording>) =
                recordings.iter().partition(|r| r.subject == *s);
            let model = train_activity(params, &rest, classes)?;
            let mut cases = Vec::new();
            for r in out {
                let p = model.classify(&r.bodies)?;
                let label = classes.iter().position(|c| *c == r.label).unwrap_or(0);
                for room in rooms(r, column) {
                    cases.push((p.scores.clone(), Some(room), label, r.subject.as_str()));
                }
            }
            Ok(cases)
        },
        |_, _| {},
    );
    let mut cases = Vec::new();
    for c in per_subject {
        cases.extend(c?);
    }
    let (scores, labels): (Vec<Vec<f64>>, Vec<usize>) =
        cases.iter().map(|(s, _, l, _)| (s.clone(), *l)).unzip();
    let calibration = Calibration::fit(&scores, &labels);
    for case in &mut cases {
        case.0 = calibration.apply(&case.0);
    }
    Ok((cases, calibration))
}
