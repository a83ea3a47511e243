//! The classifiers of one fold, chosen by holding each of its training subjects out in turn:
//! each SVM's C ([`C_GRID`]) and whether feature-level fusion answers whole recordings from a
//! model trained on whole recordings alone.

use super::fused_rows::FusedParts;
use super::inputs::{CompleteExpert, MultimodalSettings, Prepared};
use crate::error::Result;
use carebridge_har::activity::sequence;
use carebridge_har::classify::{argmax, ClassifierKind};
use carebridge_har::fusion::{column_means, join_features, VectorModel};
use serde::{Deserialize, Serialize};

/// A training recording's descriptor, inertial features, class and subject.
type VectorRow<'p> = (Vec<f64>, Vec<f64>, usize, &'p str);

/// The soft-margin penalties tried for the vector classifiers (inertial, sequence descriptor,
/// feature-level fusion), each chosen by holding each training subject out in turn.
pub const C_GRID: [f64; 4] = [0.1, 1.0, 10.0, 100.0];

/// The classifier kind for `rows` (one per training item, `subjects` beside them): `kind` as
/// given unless it is an SVM, whose C is then the one of [`C_GRID`] that classifies the most
/// held-out subjects' rows right (ties to the smaller C).
fn choose_kind(
    rows: &[Vec<f64>],
    labels: &[usize],
    subjects: &[&str],
    n_classes: usize,
    kind: ClassifierKind,
    seed: u64,
) -> Result<ClassifierKind> {
    let ClassifierKind::Svm { .. } = kind else {
        return Ok(kind);
    };
    let mut distinct: Vec<&str> = subjects.to_vec();
    distinct.sort();
    distinct.dedup();
    if distinct.len() < 2 {
        return Ok(kind);
    }
    let jobs: Vec<(f64, &str)> = C_GRID
        .iter()
        .flat_map(|&c| distinct.iter().map(move |&s| (c, s)))
        .collect();
    let correct: Vec<Result<usize>> = crate::evaluate::par_map(
        &jobs,
        |&(c, held)| {
            let mut tr = (Vec::new(), Vec::new());
            let mut te = Vec::new();
            for ((r, &l), &s) in rows.iter().zip(labels).zip(subjects) {
                if s == held {
                    te.push((r, l));
                } else {
                    tr.0.push(r.clone());
                    tr.1.push(l);
                }
            }
            let m = VectorModel::train(&tr.0, &tr.1, n_classes, ClassifierKind::Svm { c }, seed)?;
            let mut n = 0;
            for (r, l) in te {
                n += usize::from(argmax(&m.scores(r)?) == l);
            }
            Ok(n)
        },
        |_, _| {},
    );
    let correct: Vec<usize> = correct.into_iter().collect::<Result<_>>()?;
    let mut best = (0usize, C_GRID[0]);
    for (i, &c) in C_GRID.iter().enumerate() {
        let total: usize = correct[i * distinct.len()..(i + 1) * distinct.len()]
            .iter()
            .sum();
        if total > best.0 {
            best = (total, c);
        }
    }
    Ok(ClassifierKind::Svm { c: best.1 })
}

/// The classifiers of one fold, chosen on its training subjects ([`choose_kind`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FoldKinds {
    /// The inertial classifier.
    pub inertial: ClassifierKind,
    /// The sequence descriptor's.
    pub descriptor: ClassifierKind,
    /// Feature-level fusion's.
    pub fused: ClassifierKind,
    /// Whether feature-level fusion answers a recording whose two streams are whole from a model
    /// trained on whole recordings alone (its dropout-trained model answering the rest), chosen
    /// on the training subjects ([`held_out_whole_right`]). Reports made before it have none.
    #[serde(default)]
    pub complete_expert: bool,
    /// What that choice saw: the held-out training subjects' whole recordings classified right
    /// by the dropout-trained model and by the whole-only one (none when not chosen).
    #[serde(default)]
    pub whole_right_held_out: Option<[usize; 2]>,
}

/// Rows of the training items that have a wearable: (descriptor, inertial features, label,
/// subject).
fn vector_rows<'p>(
    train: &[&'p Prepared<'_>],
    joints: carebridge_har::normalize::JointSubset,
) -> Result<Vec<VectorRow<'p>>> {
    let mut out = Vec::new();
    for p in train {
        if let Some(f) = &p.inertial {
            let d = sequence::descriptor(&p.recording.bodies[0], joints)?;
            out.push((d, f.clone(), p.label, p.recording.subject.as_str()));
        }
    }
    Ok(out)
}

pub(super) fn choose_kinds(
    train: &[&Prepared<'_>],
    n_classes: usize,
    s: &MultimodalSettings,
) -> Result<FoldKinds> {
    let rows = vector_rows(train, s.skeleton.joints)?;
    let labels: Vec<usize> = rows.iter().map(|r| r.2).collect();
    let subjects: Vec<&str> = rows.iter().map(|r| r.3).collect();
    let desc: Vec<Vec<f64>> = rows.iter().map(|r| r.0.clone()).collect();
    let iner: Vec<Vec<f64>> = rows.iter().map(|r| r.1.clone()).collect();
    let fused: Vec<Vec<f64>> = rows
        .iter()
        .map(|r| [r.0.as_slice(), r.1.as_slice()].concat())
        .collect();
    let pick = |x: &[Vec<f64>], kind| choose_kind(x, &labels, &subjects, n_classes, kind, s.seed);
    let fused_kind = pick(&fused, s.descriptor)?;
    let whole_right_held_out = match s.complete_expert {
        CompleteExpert::Never => None,
        CompleteExpert::Chosen => held_out_whole_right(train, &rows, n_classes, s, fused_kind)?,
    };
    Ok(FoldKinds {
        inertial: pick(&iner, s.inertial)?,
        descriptor: pick(&desc, s.descriptor)?,
        fused: fused_kind,
        complete_expert: whole_right_held_out.is_some_and(|[dropout, whole]| whole > dropout),
        whole_right_held_out,
    })
}

/// Whether feature-level fusion should answer whole recordings from a model trained on whole
/// recordings alone: each training subject is held out in turn, both models (dropout-trained and
/// whole-only, of classifier `kind`) are trained on the others, and this counts the held-out
/// subjects' whole recordings each classifies right, `[dropout-trained, whole-only]`. The
/// whole-only model is chosen if it has more (ties keep the dropout-trained model alone). None
/// with fewer than two subjects.
/// `rows` are `train`'s [`vector_rows`].
fn held_out_whole_right(
    train: &[&Prepared<'_>],
    rows: &[VectorRow<'_>],
    n_classes: usize,
    s: &MultimodalSettings,
    kind: ClassifierKind,
) -> Result<Option<[usize; 2]>> {
    let mut subjects: Vec<&str> = rows.iter().map(|r| r.3).collect();
    subjects.sort();
    subjects.dedup();
    if subjects.len() < 2 {
        return Ok(None);
    }
    let with_wearable: Vec<&Prepared<'_>> = train
        .iter()
        .copied()
        .filter(|p| p.inertial.is_some())
        .collect();
    let correct: Vec<Result<(usize, usize)>> = crate::evaluate::par_map(
        &subjects,
        |&held| {
            let keep: Vec<usize> = (0..rows.len()).filter(|&i| rows[i].3 != held).collect();
            let items: Vec<&Prepared<'_>> = keep.iter().map(|&i| with_wearable[i]).collect();
            let descriptors: Vec<Vec<f64>> = keep.iter().map(|&i| rows[i].0.clone()).collect();
            let inertial: Vec<Vec<f64>> = keep.iter().map(|&i| rows[i].1.clone()).collect();
            let labels: Vec<usize> = keep.iter().map(|&i| rows[i].2).collect();
            let descriptor_fill = column_means(&descriptors);
            let inertial_fill = column_means(&inertial);
            let parts = FusedParts {
                items: &items,
                descriptors: &descriptors,
                inertial: &inertial,
                labels: &labels,
                descriptor_fill: &descriptor_fill,
                inertial_fill: &inertial_fill,
            };
            let (dr, dl) = parts.dropout_rows(s)?;
            let dropout = VectorModel::train(&dr, &dl, n_classes, kind, s.seed)?;
            let whole = VectorModel::train(&parts.whole_rows(), &labels, n_classes, kind, s.seed)?;
            let (mut by_dropout, mut by_whole) = (0, 0);
            for (d, f, l, _) in rows.iter().filter(|r| r.3 == held) {
                let row = join_features(&[(Some(d), &descriptor_fill), (Some(f), &inertial_fill)]);
                by_dropout += usize::from(argmax(&dropout.scores(&row)?) == *l);
                by_whole += usize::from(argmax(&whole.scores(&row)?) == *l);
            }
            Ok((by_dropout, by_whole))
        },
        |_, _| {},
    );
    let (mut by_dropout, mut by_whole) = (0, 0);
    for c in correct {
        let (d, w) = c?;
        by_dropout += d;
        by_whole += w;
    }
    Ok(Some([by_dropout, by_whole]))
}
