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
    /// Choose among [`ActivityParams::selection_grid`] by an inner cross-validation on the
    /// training recordings only. Under leave-one-subject-out with groups (CAD-60 "new person" per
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
    let mut reports = Vec::new();
    for (name, members) in groups {
        let members = if *protocol == Protocol::HaveSeen {
            halves(&members)
        } else {
            members
        };
        let mut classes: Vec<String> = members.iter().map(|r| r.label.clone()).collect();
        classes.sort();
        classes.dedup();
        let fs = folds(&members, protocol, seed)?;
        let results = run_folds(
            &members, &fs, &classes, method, settings, seed, &name, progress,
        )?;
        let mut confusion = Confusion::new(confusion_classes(method, &classes));
        let mut fold_reports = Vec::new();
        for (fold, (c, chosen)) in fs.iter().zip(results) {
            confusion.merge(&c);
            fold_reports.push(FoldReport {
                chosen: (selection == Selection::Inner).then(|| chosen.params().label()),
                name: fold.name.clone(),
                tested: fold.test.len(),
                summary: c.summary(),
            });
        }
        reports.push(GroupReport {
            name,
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

/// Train and test every fold, as many at a time as there are cores; each fold's own confusion
/// matrix and the method it used.
#[allow(clippy::too_many_arguments)]
fn run_folds(
    members: &[Recording],
    fs: &[Fold],
    classes: &[String],
    method: &Method,
    settings: FoldSettings<'_>,
    seed: u64,
    group: &str,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<Vec<(Confusion, Method)>> {
    par_map(
        fs,
        |fold| {
            let train_set: Vec<&Recording> = fold.train.iter().map(|&j| &members[j]).collect();
            let chosen = match settings {
                FoldSettings::Fixed => *method,
                FoldSettings::PerFold => select(method, &train_set, classes, seed)?,
                FoldSettings::BySubject(map) => map.get(&fold.name).copied().unwrap_or(*method),
            };
            let c = test_fold(&chosen, &train_set, members, &fold.test, classes)?;
            Ok((c, chosen))
        },
        |i, n| {
            progress(&format!(
                "{group}: fold {} done ({n}/{})",
                fs[i].name,
                fs.len()
            ))
        },
    )
    .into_iter()
    .collect()
}
