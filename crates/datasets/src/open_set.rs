//! Activities that can say "I don't know", measured: leave each class out of training in turn
//! (within its group, CAD-60's environments) under leave-one-subject-out, and count how often the
//! left-out class comes back `unknown`, how well the novelty score separates it from the known
//! classes (AUROC), and how often known classes are wrongly withheld; and how well the open set's
//! confidence is calibrated on the ordinary protocol (every class trained).

use crate::dataset::Recording;
use crate::error::{DatasetError, Result};
use crate::evaluate::{grouped, train, Method, Trained};
use carebridge_har::activity::{openset::auroc, OpenSetChoice, Prediction};
use carebridge_har::cluster::KeyPoseMemo;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicUsize, Ordering};

/// One class left out of training (in one group).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LeftOut {
    /// The group (environment), or `all`.
    pub group: String,
    /// The class no model of this run trained on.
    pub class: String,
    /// Its test samples (over all folds).
    pub tested: usize,
    /// Of them, answered `unknown`.
    pub unknown: usize,
    /// Test samples of the trained classes in the same folds.
    pub known_tested: usize,
    /// Of them, answered `unknown`.
    pub known_unknown: usize,
    /// How well novelty ranks the left-out class's samples above the known ones (per fold's
    /// model, pooled over the folds), `None` without both.
    pub auroc: Option<f64>,
}

/// The calibration of the open set's confidence on the ordinary protocol.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConfidenceReport {
    /// Test predictions.
    pub tested: usize,
    /// Expected calibration error of the confidence (10 bins).
    pub ece: f64,
    /// Mean confidence of right answers.
    pub mean_right: f64,
    /// Mean confidence of wrong answers (0 when there are none).
    pub mean_wrong: f64,
    /// Distinct confidences (rounded to 0.01) among the answers: 1 means it never varies.
    pub distinct: usize,
    /// Known test samples answered `unknown`.
    pub unknown: usize,
}

/// The whole leave-one-class-out measurement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OpenSetReport {
    /// Every (group, class) run.
    pub left_out: Vec<LeftOut>,
    /// Left-out samples answered `unknown`, over all runs.
    pub unknown: usize,
    /// Left-out samples, over all runs.
    pub tested: usize,
    /// Known samples answered `unknown`, over all runs.
    pub known_unknown: usize,
    /// Known samples, over all runs.
    pub known_tested: usize,
    /// Mean AUROC over the runs that have one.
    pub mean_auroc: f64,
    /// Every class trained: the confidence's calibration.
    pub confidence: ConfidenceReport,
}

/// One test recording's actual class and what the model said.
type Answer = (String, Prediction);

/// One (group, left-out class or none) run's answers.
type RunAnswers = (String, Option<String>, Vec<Answer>);

/// Leave-one-subject-out over `members`, training only on classes other than `left_out`: every
/// test sample's actual class name and the prediction.
fn loso_predictions(
    members: &[&Recording],
    method: &Method,
    left_out: Option<&str>,
) -> Result<Vec<Answer>> {
    let mut subjects: Vec<&str> = members.iter().map(|r| r.subject.as_str()).collect();
    subjects.sort();
    subjects.dedup();
    let mut classes: Vec<String> = members
        .iter()
        .map(|r| r.label.clone())
        .filter(|l| Some(l.as_str()) != left_out)
        .collect();
    classes.sort();
    classes.dedup();
    let mut out = Vec::new();
    for s in &subjects {
        let train_set: Vec<&Recording> = members
            .iter()
            .copied()
            .filter(|r| r.subject != *s && Some(r.label.as_str()) != left_out)
            .collect();
        if train_set.is_empty() || classes.len() < 2 {
            continue;
        }
        let model = train(method, &train_set, &classes)?;
        for r in members.iter().filter(|r| r.subject == *s) {
            let p = match &model {
                Trained::Activity(m) => m.classify(&r.bodies)?,
                Trained::Interaction(_) => {
                    return Err(DatasetError::Protocol(
                        "the open-set measurement is for one-body activities".into(),
                    ))
                }
            };
            out.push((r.label.clone(), p));
        }
    }
    Ok(out)
}

/// Run the measurement with `method` (its settings fixed; its open set must be on).
pub fn evaluate(
    recordings: &[Recording],
    method: &Method,
    group_column: Option<&str>,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<OpenSetReport> {
    if method.params().open_set == OpenSetChoice::Off {
        return Err(DatasetError::Protocol(
            "the open-set measurement needs a method with an open set".into(),
        ));
    }
    let groups = grouped(recordings, group_column);
    let mut runs: Vec<(String, Option<String>)> = Vec::new();
    for (g, members) in &groups {
        runs.push((g.clone(), None));
        let mut classes: Vec<String> = members.iter().map(|r| r.label.clone()).collect();
        classes.sort();
        classes.dedup();
        runs.extend(classes.into_iter().map(|c| (g.clone(), Some(c))));
    }
    let done = AtomicUsize::new(0);
    // rayon's threads are not the caller's: the key-pose memo goes with each run
    let memo = KeyPoseMemo::current().unwrap_or_default();
    let results: Vec<Result<RunAnswers>> = runs
        .par_iter()
        .map(|(g, left)| {
            memo.scope(|| {
                let members = groups
                    .iter()
                    .find(|(name, _)| name == g)
                    .map(|(_, m)| m.as_slice())
                    .unwrap_or_default();
                let preds = loso_predictions(members, method, left.as_deref())?;
                let n = done.fetch_add(1, Ordering::SeqCst) + 1;
                progress(&format!(
                    "{g}: {} ({n}/{})",
                    left.as_deref()
                        .map_or("every class trained".to_string(), |c| format!(
                            "without {c}"
                        )),
                    runs.len()
                ));
                Ok((g.clone(), left.clone(), preds))
            })
        })
        .collect();
    let mut left_out = Vec::new();
    let mut confident: Vec<(f64, bool)> = Vec::new();
    let mut known_withheld = 0;
    for r in results {
        let (group, left, preds) = r?;
        let Some(class) = left else {
            for (actual, p) in &preds {
                known_withheld += usize::from(p.unknown);
                if !p.unknown {
                    confident.push((p.confidence, p.label == *actual));
                }
            }
            continue;
        };
        let (mut pos, mut neg) = (Vec::new(), Vec::new());
        let mut run = LeftOut {
            group,
            class: class.clone(),
            tested: 0,
            unknown: 0,
            known_tested: 0,
            known_unknown: 0,
            auroc: None,
        };
        for (actual, p) in &preds {
            let novelty = p.novelty.unwrap_or(f64::INFINITY);
            if *actual == class {
                run.tested += 1;
                run.unknown += usize::from(p.unknown);
                pos.push(novelty);
            } else {
                run.known_tested += 1;
                run.known_unknown += usize::from(p.unknown);
                neg.push(novelty);
            }
        }
        run.auroc = auroc(&pos, &neg);
        left_out.push(run);
    }
    let aurocs: Vec<f64> = left_out.iter().filter_map(|r| r.auroc).collect();
    let sum = |f: fn(&LeftOut) -> usize| left_out.iter().map(f).sum::<usize>();
    Ok(OpenSetReport {
        unknown: sum(|r| r.unknown),
        tested: sum(|r| r.tested),
        known_unknown: sum(|r| r.known_unknown),
        known_tested: sum(|r| r.known_tested),
        mean_auroc: aurocs.iter().sum::<f64>() / aurocs.len().max(1) as f64,
        confidence: confidence_report(&confident, known_withheld),
        left_out,
    })
}

/// Calibration figures of (confidence, right) pairs.
fn confidence_report(answers: &[(f64, bool)], unknown: usize) -> ConfidenceReport {
    let bins = 10;
    let mut count = vec![0usize; bins];
    let mut conf = vec![0f64; bins];
    let mut hit = vec![0f64; bins];
    for &(c, right) in answers {
        let b = ((c * bins as f64) as usize).min(bins - 1);
        count[b] += 1;
        conf[b] += c;
        hit[b] += f64::from(u8::from(right));
    }
    let n = answers.len().max(1) as f64;
    let ece = (0..bins)
        .filter(|&b| count[b] > 0)
        .map(|b| (conf[b] - hit[b]).abs() / n)
        .sum();
    let mean = |want: bool| {
        let v: Vec<f64> = answers
            .iter()
            .filter(|a| a.1 == want)
            .map(|a| a.0)
            .collect();
        v.iter().sum::<f64>() / v.len().max(1) as f64
    };
    let mut distinct: Vec<i64> = answers
        .iter()
        .map(|a| (a.0 * 100.0).round() as i64)
        .collect();
    distinct.sort_unstable();
    distinct.dedup();
    ConfidenceReport {
        tested: answers.len() + unknown,
        ece,
        mean_right: mean(true),
        mean_wrong: mean(false),
        distinct: distinct.len(),
        unknown,
    }
}

/// The report as markdown.
pub fn markdown(r: &OpenSetReport) -> String {
    let pct = |a: usize, b: usize| 100.0 * a as f64 / b.max(1) as f64;
    let mut s = String::new();
    s.push_str("| group | left out | its samples `unknown` | AUROC of novelty | known samples `unknown` |\n|---|---|---|---|---|\n");
    for l in &r.left_out {
        s.push_str(&format!(
            "| {} | {} | {}/{} | {} | {}/{} |\n",
            l.group,
            l.class,
            l.unknown,
            l.tested,
            l.auroc.map_or("–".into(), |a| format!("{a:.2}")),
            l.known_unknown,
            l.known_tested
        ));
    }
    s.push_str(&format!(
        "| **all** | | **{}/{} ({:.0} %)** | **{:.2}** (mean) | {}/{} ({:.1} %) |\n",
        r.unknown,
        r.tested,
        pct(r.unknown, r.tested),
        r.mean_auroc,
        r.known_unknown,
        r.known_tested,
        pct(r.known_unknown, r.known_tested)
    ));
    let c = &r.confidence;
    s.push_str(&format!(
        "\nEvery class trained: {} test samples, {} answered `unknown`; confidence ECE {:.3}, mean {:.2} when right and {:.2} when wrong, {} distinct values.\n",
        c.tested, c.unknown, c.ece, c.mean_right, c.mean_wrong, c.distinct
    ));
    s
}

/// Per left-out class, the share of its samples answered `unknown` (and the known samples wrongly
/// withheld beside it), as an SVG bar chart.
pub fn chart(r: &OpenSetReport) -> String {
    use std::fmt::Write as _;
    let (left, top, bar, gap, width) = (260.0, 50.0, 12.0, 8.0, 360.0);
    let h = top + r.left_out.len() as f64 * (2.0 * bar + gap) + 30.0;
    let mut s = format!(
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="{}" height="{h}" font-family="sans-serif" font-size="12"><rect width="100%" height="100%" fill="white"/><text x="10" y="22" font-size="15">A class left out of training: answered unknown</text><rect x="{left}" y="30" width="10" height="10" fill="#2a7"/><text x="{}" y="39">its samples</text><rect x="{}" y="30" width="10" height="10" fill="#d55"/><text x="{}" y="39">known samples withheld</text>"##,
        left + width + 60.0,
        left + 14.0,
        left + 110.0,
        left + 124.0
    );
    for (i, l) in r.left_out.iter().enumerate() {
        let y = top + i as f64 * (2.0 * bar + gap);
        let name = format!("{}: {}", l.group, l.class)
            .replace('&', "&amp;")
            .replace('<', "&lt;");
        let _ = write!(
            s,
            r#"<text x="{}" y="{}" text-anchor="end">{name}</text>"#,
            left - 6.0,
            y + bar + 4.0
        );
        for (j, (a, b, colour)) in [
            (l.unknown, l.tested, "#2a7"),
            (l.known_unknown, l.known_tested, "#d55"),
        ]
        .into_iter()
        .enumerate()
        {
            let share = 100.0 * a as f64 / b.max(1) as f64;
            let yy = y + j as f64 * bar;
            let _ = write!(
                s,
                r#"<rect x="{left}" y="{yy}" width="{:.1}" height="{}" fill="{colour}"/><text x="{:.1}" y="{}">{a}/{b}</text>"#,
                width * share / 100.0,
                bar - 2.0,
                left + width * share / 100.0 + 4.0,
                yy + bar - 3.0
            );
        }
    }
    s.push_str("</svg>");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn calibration_of_a_constant_confidence_is_its_gap_to_the_accuracy() {
        let answers = [(1.0, true), (1.0, true), (1.0, false), (1.0, true)];
        let c = confidence_report(&answers, 1);
        assert!((c.ece - 0.25).abs() < 1e-12, "{c:?}");
        assert_eq!((c.distinct, c.tested, c.unknown), (1, 5, 1));
        assert_eq!(c.mean_wrong, 1.0);
    }
}
