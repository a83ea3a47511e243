//! Model selection inside the training folds ([`Selection::Inner`](super::Selection)): every
//! candidate of [`ActivityParams::selection_grid`] is scored by an inner cross-validation on
//! training recordings only, and the best is kept.
//!
//! Under leave-one-subject-out with groups (CAD-60 "new person"), the inner runs for two held-out
//! subjects share work: without subject s, the inner fold that tests t trains on everyone but s
//! and t, and so does the inner fold that tests s without t. Each such training set is trained
//! once and tested on both, which halves the trainings and gives the same scores.

use super::parallel::par_map;
use super::training::{confusion_classes, grouped, test_fold, train, Method};
use crate::dataset::Recording;
use crate::error::Result;
use crate::metrics::{mean_summary, Confusion};
use crate::protocol::{folds, Protocol};
use carebridge_har::activity::{ActivityParams, OpenSetChoice};
use std::collections::BTreeMap;

/// Most folds of the inner cross-validation.
pub const INNER_FOLDS: usize = 4;

/// Choose the settings for one training set: its subjects dealt round-robin into at most
/// [`INNER_FOLDS`] groups, each held out in turn, when there are 3 or more subjects, else 3
/// stratified folds; the candidate with the best mean of macro precision and recall.
pub fn select(
    method: &Method,
    train_set: &[&Recording],
    classes: &[String],
    seed: u64,
) -> Result<Method> {
    // the folds are made on the recordings' columns alone (no frames copied), with each
    // subject's inner fold as one more column
    let mut columns: Vec<Recording> = train_set
        .iter()
        .map(|r| Recording {
            id: r.id.clone(),
            label: r.label.clone(),
            subject: r.subject.clone(),
            extra: r.extra.clone(),
            bodies: Vec::new(),
            wearables: Vec::new(),
        })
        .collect();
    let mut subjects: Vec<String> = columns.iter().map(|r| r.subject.clone()).collect();
    subjects.sort();
    subjects.dedup();
    for r in &mut columns {
        let i = subjects.iter().position(|s| *s == r.subject).unwrap_or(0);
        r.extra
            .insert("inner_fold".into(), (i % INNER_FOLDS).to_string());
    }
    let inner = if subjects.len() >= 3 {
        Protocol::ColumnFolds("inner_fold".into())
    } else {
        Protocol::KFold(3)
    };
    // too few recordings for an inner cross-validation: keep the settings given
    let Ok(inner_folds) = folds(&columns, &inner, seed) else {
        return Ok(*method);
    };
    let mut best: Option<(f64, Method)> = None;
    for params in method.selection_grid() {
        let candidate = method.with_params(closed(params));
        let per_fold = par_map(
            &inner_folds,
            |fold| {
                let tr: Vec<&Recording> = fold.train.iter().map(|&j| train_set[j]).collect();
                test_fold(&candidate, &tr, train_set, &fold.test, classes)
            },
            |_, _| {},
        );
        let mut c = Confusion::new(confusion_classes(&candidate, classes));
        for fold in per_fold {
            c.merge(&fold?);
        }
        let s = c.summary();
        let score = (s.macro_precision + s.macro_recall) / 2.0;
        if best.as_ref().is_none_or(|(b, _)| score > *b) {
            best = Some((score, candidate));
        }
    }
    Ok(best.map_or(*method, |(_, m)| with_open_set_of(method, m)))
}

/// Settings without an open set: selection compares candidates by their closed-set answers (an
/// open-set fit per candidate would multiply its cost by the subjects) and the chosen one gets
/// the open set back ([`with_open_set_of`]).
fn closed(params: ActivityParams) -> ActivityParams {
    ActivityParams {
        open_set: OpenSetChoice::Off,
        ..params
    }
}

/// `chosen` with the open-set choice of `original`.
fn with_open_set_of(original: &Method, chosen: Method) -> Method {
    chosen.with_params(ActivityParams {
        open_set: original.params().open_set,
        ..chosen.params()
    })
}

/// One training set of the inner runs: a group's recordings without two subjects (or, with one
/// subject left out, without it and one more), and the tests it serves.
struct TrainingJob {
    /// Index into the groups.
    group: usize,
    /// Recordings trained on, in dataset order.
    train: Vec<usize>,
    /// The classes of the inner run (the group's labels without the outer subject).
    classes: Vec<String>,
    /// (outer subject, the inner test subject's recordings) for each inner fold it serves.
    tests: Vec<(usize, Vec<usize>)>,
}

/// For each subject, the candidate of [`ActivityParams::selection_grid`] whose leave-one-subject-
/// out run over the *other* subjects, per group, has the best mean over groups of the mean of
/// macro precision and recall (exactly `run(others, Loso, candidate, Fixed, group)`'s summary).
pub(super) fn select_by_subject(
    recordings: &[Recording],
    method: &Method,
    group_column: &str,
    seed: u64,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<BTreeMap<String, Method>> {
    let mut subjects: Vec<String> = recordings.iter().map(|r| r.subject.clone()).collect();
    subjects.sort();
    subjects.dedup();
    let groups = grouped(recordings, Some(group_column));
    let (jobs, runnable) = inner_jobs(&groups, &subjects, seed);
    let grid = method.selection_grid();
    let mut best: Vec<Option<(f64, Method)>> = vec![None; subjects.len()];
    for (ci, params) in grid.iter().enumerate() {
        let candidate = method.with_params(closed(*params));
        let what = format!("choosing settings: candidate {}/{}", ci + 1, grid.len());
        let results = par_map(
            &jobs,
            |job| run_job(&candidate, &groups[job.group].1, job),
            |_, n| progress(&format!("{what}, training set {n}/{}", jobs.len())),
        );
        // per outer subject, per group: the inner folds' confusions merged
        let mut merged: BTreeMap<(usize, usize), Confusion> = BTreeMap::new();
        for (job, result) in jobs.iter().zip(results) {
            for (outer, c) in result? {
                merged
                    .entry((outer, job.group))
                    .and_modify(|m| m.merge(&c))
                    .or_insert(c);
            }
        }
        for (s, slot) in best.iter_mut().enumerate() {
            if !runnable[s] {
                continue;
            }
            let per_group: Vec<_> = merged
                .iter()
                .filter(|((outer, _), _)| *outer == s)
                .map(|(_, c)| c.summary())
                .collect();
            let m = mean_summary(&per_group);
            let score = (m.macro_precision + m.macro_recall) / 2.0;
            if slot.as_ref().is_none_or(|(b, _)| score > *b) {
                *slot = Some((score, candidate));
            }
        }
    }
    Ok(subjects
        .iter()
        .zip(best)
        .map(|(s, b)| {
            let chosen = b.map_or(*method, |(_, m)| with_open_set_of(method, m));
            (s.clone(), chosen)
        })
        .collect())
}

/// Train `candidate` on one job's training set and test it on each of its inner folds.
fn run_job(
    candidate: &Method,
    members: &[&Recording],
    job: &TrainingJob,
) -> Result<Vec<(usize, Confusion)>> {
    let train_set: Vec<&Recording> = job.train.iter().map(|&i| members[i]).collect();
    let model = train(candidate, &train_set, &job.classes)?;
    job.tests
        .iter()
        .map(|(outer, test)| {
            let mut c = Confusion::new(confusion_classes(candidate, &job.classes));
            for &j in test {
                let actual = job
                    .classes
                    .iter()
                    .position(|x| *x == members[j].label)
                    .unwrap_or(0);
                c.add(actual, model.predict(members[j])?);
            }
            Ok((*outer, c))
        })
        .collect()
}

/// The training sets of every subject's inner leave-one-subject-out run, each once, and per
/// subject whether its inner run exists (every group of the other subjects has two subjects or
/// more; otherwise that subject keeps the settings given).
fn inner_jobs(
    groups: &[(String, Vec<&Recording>)],
    subjects: &[String],
    seed: u64,
) -> (Vec<TrainingJob>, Vec<bool>) {
    let mut jobs: Vec<TrainingJob> = Vec::new();
    let mut runnable = vec![true; subjects.len()];
    for (s, outer) in subjects.iter().enumerate() {
        for (g, (_, members)) in groups.iter().enumerate() {
            let rest: Vec<usize> = (0..members.len())
                .filter(|&i| members[i].subject != *outer)
                .collect();
            if rest.is_empty() {
                continue; // the group has no recordings without this subject
            }
            let others: Vec<&Recording> = rest.iter().map(|&i| members[i]).collect();
            let Ok(inner) = folds(&others, &Protocol::Loso, seed) else {
                runnable[s] = false;
                continue;
            };
            let mut classes: Vec<String> = others.iter().map(|r| r.label.clone()).collect();
            classes.sort();
            classes.dedup();
            for fold in inner {
                let train: Vec<usize> = fold.train.iter().map(|&i| rest[i]).collect();
                let test: Vec<usize> = fold.test.iter().map(|&i| rest[i]).collect();
                match jobs
                    .iter_mut()
                    .find(|j| j.group == g && j.train == train && j.classes == classes)
                {
                    Some(job) => job.tests.push((s, test)),
                    None => jobs.push(TrainingJob {
                        group: g,
                        train,
                        classes: classes.clone(),
                        tests: vec![(s, test)],
                    }),
                }
            }
        }
    }
    // a subject alone in every group has no inner run either
    for (s, ok) in runnable.iter_mut().enumerate() {
        *ok = *ok && jobs.iter().any(|j| j.tests.iter().any(|(o, _)| *o == s));
    }
    jobs.retain(|j| j.tests.iter().any(|(s, _)| runnable[*s]));
    (jobs, runnable)
}
