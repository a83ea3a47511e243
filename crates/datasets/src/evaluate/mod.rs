//! Running a protocol: train and test inside every fold (folds in parallel on the available
//! cores), per group (CAD-60's environments) when asked, with the settings given or chosen
//! inside the training folds ([`selection`]).

use crate::dataset::Recording;
use crate::error::{DatasetError, Result};
use crate::metrics::{mean_summary, ClassFigures, Confusion, Summary};
use crate::protocol::{folds, halves, Fold, Protocol};
use carebridge_har::activity::{
    ActivityModel, ActivityParams, Evidence, FusionScheme, InteractionModel, OpenSet,
    OpenSetChoice, Prediction, SampleRef,
};
use carebridge_har::cluster::KeyPoseMemo;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

mod parallel;
mod selection;

use parallel::par_map;
use selection::select_by_subject;
pub use selection::{select, INNER_FOLDS};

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
    let trained = train_closed(method, recordings, classes)?;
    match (method, trained) {
        (Method::Activity { params }, Trained::Activity(mut m))
            if params.open_set != OpenSetChoice::Off =>
        {
            m.open_set = fit_open_set(params, recordings, classes)?;
            Ok(Trained::Activity(m))
        }
        (_, t) => Ok(t),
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
    let mut subjects: Vec<&str> = recordings.iter().map(|r| r.subject.as_str()).collect();
    subjects.sort();
    subjects.dedup();
    if subjects.len() < 2 {
        return Ok(None);
    }
    let with_index = Method::Activity { params: *params };
    let mut held: Vec<(Evidence, usize)> = Vec::new();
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
            }
        }
    }
    Ok(OpenSet::fit(&held, classes.len()))
}

/// A recording's frames as the open set is fitted on them: whole, or in segments of `frames`
/// half a segment apart (a recording shorter than one segment is one).
fn segments(r: &Recording, choice: OpenSetChoice) -> Vec<Vec<Vec<carebridge_har::Skeleton>>> {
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
fn train_closed(method: &Method, recordings: &[&Recording], classes: &[String]) -> Result<Trained> {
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

/// Train `method` on `train_set` and test it on `recordings[test]`: the fold's confusion matrix.
fn test_fold(
    method: &Method,
    train_set: &[&Recording],
    recordings: &[Recording],
    test: &[usize],
    classes: &[String],
) -> Result<Confusion> {
    let model = train(method, train_set, classes)?;
    let mut c = Confusion::new(confusion_classes(method, classes));
    for &j in test {
        let actual = classes
            .iter()
            .position(|x| *x == recordings[j].label)
            .unwrap_or(0);
        c.add(actual, model.predict(&recordings[j])?);
    }
    Ok(c)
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

/// Recordings by group: one per distinct value of `group_column` (a recording may list several,
/// `;`-separated), or all of them as `all` without one.
pub fn grouped(
    recordings: &[Recording],
    group_column: Option<&str>,
) -> Vec<(String, Vec<Recording>)> {
    let Some(col) = group_column else {
        return vec![("all".into(), recordings.to_vec())];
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
                .cloned()
                .collect();
            (g, members)
        })
        .collect()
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
