//! Running a protocol: train and test inside every fold (folds in parallel on the available
//! cores), per group (CAD-60's environments) when asked, with the settings given or chosen
//! inside the training folds ([`selection`]).

use crate::dataset::Recording;
use crate::error::{DatasetError, Result};
use crate::metrics::{mean_summary, ClassFigures, Confusion, Summary};
use crate::protocol::{folds, halves, Fold, Protocol};
use carebridge_har::cluster::KeyPoseMemo;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

mod parallel;
pub(crate) use parallel::par_map;
pub mod rooms;
pub(crate) use training::{segments, train_activity};
mod selection;
mod training;

use selection::select_by_subject;
pub use selection::{select, INNER_FOLDS};
use training::test_fold;
pub use training::{confusion_classes, fit_open_set, grouped, train, Method, Trained, UNKNOWN};

/// Figures of one fold.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FoldReport {
    /// Fold name.
    pub name: String,
    /// The settings that model selection chose on this fold's training data, if it ran.
    pub chosen: Option<String>,
    /// Test recordings.
    pub tested: usize,
    /// Its figures.
    pub summary: Summary,
}

/// Figures of one group (an environment) or of the whole set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroupReport {
    /// Group name (`all` without grouping).
    pub name: String,
    /// Figures over the group's test predictions.
    pub summary: Summary,
    /// Per class.
    pub per_class: Vec<ClassFigures>,
    /// Confusion matrix.
    pub confusion: Confusion,
    /// Per fold.
    pub folds: Vec<FoldReport>,
}

/// The result of one protocol run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunReport {
    /// Overall figures: the mean over groups when grouped, else the single group's.
    pub summary: Summary,
    /// Each group.
    pub groups: Vec<GroupReport>,
    /// Per class over all groups' predictions pooled.
    pub per_class: Vec<ClassFigures>,
    /// All groups' confusion matrices pooled (classes by name).
    pub confusion: Confusion,
}

/// Whether hyperparameters are chosen inside each training fold.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Selection {
    /// Train the method as given.
    Fixed,
    /// Choose among the candidates of
    /// [`ActivityParams::selection_grid`](carebridge_har::activity::ActivityParams::selection_grid)
    /// by an inner cross-validation on the training recordings only. Under leave-one-subject-out with groups (CAD-60 "new person" per
    /// environment), once per held-out subject: leave-one-subject-out over the other subjects,
    /// every group, exactly as the outer protocol. Otherwise per fold, on the fold's
    /// training recordings (their subjects dealt into at most [`INNER_FOLDS`] groups, each
    /// held out in turn, when there are 3 or more subjects, else 3 stratified folds), by the mean
    /// of macro precision and recall; then train on all of them.
    Inner,
}

/// Run `protocol` with `method` over `recordings`, per distinct value of `group_column` when
/// given (a recording may list several values, `;`-separated). `progress` hears of each fold.
pub fn run(
    recordings: &[Recording],
    protocol: &Protocol,
    method: &Method,
    selection: Selection,
    group_column: Option<&str>,
    seed: u64,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<RunReport> {
    // Every run (and the inner runs of selection) clusters the same samples with the same
    // settings many times over; the memo clusters each once (the figures are identical).
    if KeyPoseMemo::current().is_none() {
        return KeyPoseMemo::new().scope(|| {
            run(
                recordings,
                protocol,
                method,
                selection,
                group_column,
                seed,
                progress,
            )
        });
    }
    let groups = grouped(recordings, group_column);
    if groups.is_empty() {
        return Err(DatasetError::Protocol("no recordings to evaluate".into()));
    }
    // Leave-one-subject-out over groups: choose the settings once per held-out subject, on
    // every group of the other subjects (more inner test samples than one group has).
    let by_subject = match (selection, group_column, protocol) {
        (Selection::Inner, Some(col), Protocol::Loso) => {
            Some(select_by_subject(recordings, method, col, seed, progress)?)
        }
        _ => None,
    };
    let settings = match (&by_subject, selection) {
        (Some(map), _) => FoldSettings::BySubject(map),
        (None, Selection::Inner) => FoldSettings::PerFold,
        (None, Selection::Fixed) => FoldSettings::Fixed,
    };
    // "have seen" trains and tests on halves, made once per group; otherwise the group's own
    let halved: Vec<Vec<Recording>> = match protocol {
        Protocol::HaveSeen => groups.iter().map(|(_, m)| halves(m)).collect(),
        _ => Vec::new(),
    };
    let members: Vec<Vec<&Recording>> = match protocol {
        Protocol::HaveSeen => halved.iter().map(|h| h.iter().collect()).collect(),
        _ => groups.iter().map(|(_, m)| m.clone()).collect(),
    };
    let mut plans = Vec::with_capacity(groups.len());
    for ((name, _), members) in groups.iter().zip(&members) {
        let mut classes: Vec<String> = members.iter().map(|r| r.label.clone()).collect();
        classes.sort();
        classes.dedup();
        let fs = folds(members, protocol, seed)?;
        plans.push(GroupPlan {
            name,
            members,
            classes,
            folds: fs,
        });
    }
    let mut per_group = run_folds(&plans, method, settings, seed, progress)?.into_iter();
    let mut reports = Vec::new();
    for plan in &plans {
        let mut confusion = Confusion::new(confusion_classes(method, &plan.classes));
        let mut fold_reports = Vec::new();
        for (fold, (c, chosen)) in plan.folds.iter().zip(per_group.by_ref()) {
            confusion.merge(&c);
            fold_reports.push(FoldReport {
                chosen: (selection == Selection::Inner).then(|| chosen.params().label()),
                name: fold.name.clone(),
                tested: fold.test.len(),
                summary: c.summary(),
            });
        }
        reports.push(GroupReport {
            name: plan.name.to_string(),
            summary: confusion.summary(),
            per_class: confusion.per_class(),
            confusion,
            folds: fold_reports,
        });
    }
    let mut all_classes: Vec<String> = reports
        .iter()
        .flat_map(|g| g.confusion.classes.clone())
        .collect();
    all_classes.sort();
    all_classes.dedup();
    let mut pooled = Confusion::new(all_classes.clone());
    for g in &reports {
        for (a, row) in g.confusion.counts.iter().enumerate() {
            for (p, &n) in row.iter().enumerate() {
                let ai = all_classes
                    .iter()
                    .position(|c| *c == g.confusion.classes[a])
                    .unwrap_or(0);
                let pi = all_classes
                    .iter()
                    .position(|c| *c == g.confusion.classes[p])
                    .unwrap_or(0);
                pooled.counts[ai][pi] += n;
            }
        }
    }
    let summary = mean_summary(&reports.iter().map(|g| g.summary).collect::<Vec<_>>());
    Ok(RunReport {
        summary,
        groups: reports,
        per_class: pooled.per_class(),
        confusion: pooled,
    })
}

/// How each fold gets its settings.
#[derive(Debug, Clone, Copy)]
enum FoldSettings<'a> {
    /// The method as given.
    Fixed,
    /// Chosen on the fold's own training recordings.
    PerFold,
    /// Chosen beforehand per held-out subject (the fold's name under leave-one-subject-out).
    BySubject(&'a BTreeMap<String, Method>),
}

/// One group's part of a run: its members, classes and folds.
struct GroupPlan<'a> {
    name: &'a str,
    members: &'a [&'a Recording],
    classes: Vec<String>,
    folds: Vec<Fold>,
}

/// Train and test every fold of every group, as many at a time as there are cores; each fold's
/// own confusion matrix and the method it used, group after group, in fold order.
///
/// One pool runs the folds of all groups, so no core waits at the end of a group, and it takes
/// them round-robin over the groups (every group's first fold, then every group's second...): two
/// folds of one group share most of their training recordings, so at the same time they would
/// both cluster the same ones, while one after the other the second finds them in the memo.
fn run_folds(
    plans: &[GroupPlan<'_>],
    method: &Method,
    settings: FoldSettings<'_>,
    seed: u64,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<Vec<(Confusion, Method)>> {
    let rounds = plans.iter().map(|p| p.folds.len()).max().unwrap_or(0);
    let jobs: Vec<(usize, usize)> = (0..rounds)
        .flat_map(|f| {
            (0..plans.len())
                .filter(move |&g| f < plans[g].folds.len())
                .map(move |g| (g, f))
        })
        .collect();
    let results = par_map(
        &jobs,
        |&(g, f)| {
            let (plan, fold) = (&plans[g], &plans[g].folds[f]);
            let train_set: Vec<&Recording> = fold.train.iter().map(|&j| plan.members[j]).collect();
            let chosen = match settings {
                FoldSettings::Fixed => *method,
                FoldSettings::PerFold => select(method, &train_set, &plan.classes, seed)?,
                FoldSettings::BySubject(map) => map.get(&fold.name).copied().unwrap_or(*method),
            };
            let c = test_fold(&chosen, &train_set, plan.members, &fold.test, &plan.classes)?;
            Ok((c, chosen))
        },
        |i, n| {
            let (g, f) = jobs[i];
            progress(&format!(
                "{}: fold {} done ({n}/{})",
                plans[g].name,
                plans[g].folds[f].name,
                jobs.len()
            ))
        },
    );
    // back to group after group, fold after fold
    let mut order: Vec<usize> = (0..jobs.len()).collect();
    order.sort_by_key(|&i| jobs[i]);
    let mut results: Vec<Option<Result<(Confusion, Method)>>> =
        results.into_iter().map(Some).collect();
    order
        .into_iter()
        .filter_map(|i| results[i].take())
        .collect()
}
