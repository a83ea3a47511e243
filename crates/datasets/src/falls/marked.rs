//! Recordings whose falls are marked (`eval --task falls --dataset generic:PATH`): real falls
//! someone recorded, each with the moment of its impact in the index column [`FALL_T_COLUMN`],
//! played through both rules with the settings the live service ships, as [`super::real`]
//! plays recordings with no fall. Every recording without a mark is a recording with no fall:
//! each warning on it is a false alarm, as is a warning long before a marked impact.

use super::bench::WARN_WITHIN_S;
use super::{CameraRun, PostureNet};
use crate::dataset::Dataset;
use crate::error::{DatasetError, Result};
use carebridge_har::fall::{FallEvent, FallRule, FallSettings};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// The index column that marks a fall: seconds from the recording's first frame to the impact
/// (frame `i` is at `i / fps`); empty for a recording with no fall.
pub const FALL_T_COLUMN: &str = "fall_t";

/// A warning up to this long before the marked impact belongs to the fall (it was raised
/// during the descent, or the mark is a little late); one earlier is a false alarm.
pub const DESCENT_S: f64 = 3.0;

/// The fall marked on each recording of `ds`, in its order: `None` without a mark. A mark that
/// is not a finite, non-negative number of seconds inside the recording is refused, naming it.
pub fn marks(ds: &Dataset) -> Result<Vec<Option<f64>>> {
    ds.recordings
        .iter()
        .map(|r| {
            let Some(v) = r.extra.get(FALL_T_COLUMN).map(|v| v.trim()) else {
                return Ok(None);
            };
            if v.is_empty() {
                return Ok(None);
            }
            let seconds = r.frames() as f64 / r.fps(ds.fps);
            match v.parse::<f64>() {
                Ok(t) if t.is_finite() && (0.0..=seconds).contains(&t) => Ok(Some(t)),
                _ => Err(DatasetError::Annotation {
                    recording: r.id.clone(),
                    reason: format!(
                        "{FALL_T_COLUMN} '{v}' is not a time inside its {seconds:.1} s \
                         (seconds from its first frame, or empty for no fall)"
                    ),
                }),
            }
        })
        .collect()
}

/// One recording through one rule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MarkedRun {
    /// The recording.
    pub id: String,
    /// Its label.
    pub label: String,
    /// Its length (seconds).
    pub seconds: f64,
    /// The marked impact, if it is a fall.
    pub fall_t: Option<f64>,
    /// Every warning: when it was raised (seconds) and why.
    pub warnings: Vec<(f64, String)>,
    /// When the first emergency was raised.
    pub emergency_t: Option<f64>,
    /// The warnings that are false alarms: on a recording with no fall, or more than
    /// [`DESCENT_S`] before the impact.
    pub false_warnings: usize,
    /// A fall's first warning from [`DESCENT_S`] before its impact on, in seconds after the
    /// impact (negative: raised during the descent); `None` if it was never warned.
    pub warned_after_s: Option<f64>,
    /// Why that warning was raised.
    pub warned_cause: Option<String>,
}

/// One rule on every recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MarkedRule {
    /// The rule.
    pub rule: FallRule,
    /// Marked falls.
    pub falls: usize,
    /// Of those, warned at all (from [`DESCENT_S`] before the impact to the recording's end).
    pub warned: usize,
    /// Of those, warned within [`WARN_WITHIN_S`] of the impact.
    pub warned_in_time: usize,
    /// Seconds from the impact to the warning, mean over the warned falls.
    pub mean_warned_after_s: f64,
    /// The longest.
    pub max_warned_after_s: f64,
    /// The falls' first warnings by cause.
    pub causes: BTreeMap<String, usize>,
    /// False alarms, over every recording.
    pub false_warnings: usize,
    /// Hours in which a warning is a false alarm: recordings with no fall, and the falls' time
    /// before their descent.
    pub hours_without_fall: f64,
    /// Per recording.
    pub runs: Vec<MarkedRun>,
}

/// The evaluation of one dataset's marked recordings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MarkedEvaluation {
    /// The command that produced it.
    pub command: String,
    /// The dataset.
    pub dataset: String,
    /// The settings played (the live service's defaults, each rule in turn).
    pub settings: FallSettings,
    /// Both rules, the geometric (the service's) first.
    pub rules: Vec<MarkedRule>,
}

/// Play one recording through `settings`; `fall_t` is its mark.
fn run_one(
    r: &crate::Recording,
    fps: f64,
    fall_t: Option<f64>,
    net: PostureNet<'_>,
    settings: FallSettings,
) -> MarkedRun {
    let frames = r.frames();
    let mut camera = CameraRun::new(net, settings, r.bodies.len());
    let mut warnings = Vec::new();
    let mut emergency_t = None;
    for f in 0..frames {
        let t = f as f64 / fps;
        let bodies: Vec<_> = r.bodies.iter().map(|b| Some((&b[f], true))).collect();
        for (_, e) in camera.step(t, &bodies) {
            match e {
                FallEvent::Warning { cause, .. } => warnings.push((t, cause.name().to_string())),
                FallEvent::Emergency { .. } => {
                    emergency_t.get_or_insert(t);
                }
                FallEvent::Cleared { .. } => {}
            }
        }
    }
    let descent = fall_t.map_or(f64::INFINITY, |t| t - DESCENT_S);
    let first = fall_t.and_then(|impact| {
        warnings
            .iter()
            .find(|(t, _)| *t >= descent)
            .map(|(t, cause)| (t - impact, cause.clone()))
    });
    MarkedRun {
        id: r.id.clone(),
        label: r.label.clone(),
        seconds: frames as f64 / fps,
        fall_t,
        false_warnings: warnings.iter().filter(|(t, _)| *t < descent).count(),
        warned_after_s: first.as_ref().map(|(after, _)| *after),
        warned_cause: first.map(|(_, cause)| cause),
        warnings,
        emergency_t,
    }
}

/// Play every recording of `ds` through both rules with the service's default settings.
/// `progress` hears of each rule.
pub fn evaluate(
    ds: &Dataset,
    net: PostureNet<'_>,
    command: &str,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<MarkedEvaluation> {
    let marks = marks(ds)?;
    let settings = FallSettings::default();
    let rules = [FallRule::Geometric, FallRule::Thesis]
        .into_iter()
        .map(|rule| {
            progress(&format!(
                "{}: {} recordings, {} marked falls",
                rule.name(),
                ds.recordings.len(),
                marks.iter().flatten().count()
            ));
            let settings = FallSettings { rule, ..settings };
            let runs: Vec<MarkedRun> = ds
                .recordings
                .par_iter()
                .zip(marks.par_iter())
                .map(|(r, mark)| run_one(r, r.fps(ds.fps), *mark, net, settings))
                .collect();
            summarise(rule, runs)
        })
        .collect();
    Ok(MarkedEvaluation {
        command: command.into(),
        dataset: ds.name.clone(),
        settings,
        rules,
    })
}

fn summarise(rule: FallRule, runs: Vec<MarkedRun>) -> MarkedRule {
    let falls: Vec<&MarkedRun> = runs.iter().filter(|r| r.fall_t.is_some()).collect();
    let after: Vec<f64> = falls.iter().filter_map(|r| r.warned_after_s).collect();
    let mut causes = BTreeMap::new();
    for cause in falls.iter().filter_map(|r| r.warned_cause.as_ref()) {
        *causes.entry(cause.clone()).or_insert(0) += 1;
    }
    MarkedRule {
        rule,
        falls: falls.len(),
        warned: after.len(),
        warned_in_time: after.iter().filter(|&&a| a <= WARN_WITHIN_S).count(),
        mean_warned_after_s: if after.is_empty() {
            0.0
        } else {
            after.iter().sum::<f64>() / after.len() as f64
        },
        max_warned_after_s: after.iter().copied().reduce(f64::max).unwrap_or(0.0),
        causes,
        false_warnings: runs.iter().map(|r| r.false_warnings).sum(),
        hours_without_fall: runs
            .iter()
            .map(|r| r.fall_t.map_or(r.seconds, |t| (t - DESCENT_S).max(0.0)))
            .sum::<f64>()
            / 3600.0,
        runs,
    }
}

/// The report as Markdown: a summary per rule, then every fall and every false alarm.
pub fn markdown(e: &MarkedEvaluation) -> String {
    let mut s = format!(
        "# Falls marked in {}\n\nCommand: `{}`\n\nThe live service's settings (still down after \
         {:.0} s). A fall is warned in time within {WARN_WITHIN_S:.0} s of its marked impact; a \
         warning more than {DESCENT_S:.0} s before the impact, or on a recording with no fall, \
         is a false alarm.\n\n| rule | falls | warned | in time | after the impact (mean / \
         max s) | false alarms | hours without a fall |\n|---|---|---|---|---|---|---|\n",
        e.dataset, e.command, e.settings.geometric.still_down_s
    );
    for r in &e.rules {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {:.2} / {:.2} | {} | {:.3} |",
            r.rule.name(),
            r.falls,
            r.warned,
            r.warned_in_time,
            r.mean_warned_after_s,
            r.max_warned_after_s,
            r.false_warnings,
            r.hours_without_fall
        );
    }
    for r in &e.rules {
        let _ = write!(s, "\n## {}\n\n", r.rule.name());
        if !r.causes.is_empty() {
            let causes: Vec<String> = r.causes.iter().map(|(c, n)| format!("{c} {n}")).collect();
            let _ = writeln!(s, "First warnings by cause: {}.\n", causes.join(", "));
        }
        s.push_str("| recording | label | impact (s) | warned (s after) | emergency (s) | false alarms |\n|---|---|---|---|---|---|\n");
        for run in r
            .runs
            .iter()
            .filter(|x| x.fall_t.is_some() || x.false_warnings > 0)
        {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} |",
                run.id,
                run.label,
                run.fall_t.map_or("-".into(), |t| format!("{t:.2}")),
                run.warned_after_s.map_or(
                    if run.fall_t.is_some() {
                        "**missed**".into()
                    } else {
                        "-".into()
                    },
                    |a| format!("{a:+.2}")
                ),
                run.emergency_t.map_or("-".into(), |t| format!("{t:.1}")),
                run.false_warnings
            );
        }
    }
    s
}

/// A timeline per recording that is a fall or raised a warning (the geometric rule): its length,
/// the marked impact, each warning and the first emergency.
pub fn chart(e: &MarkedEvaluation) -> String {
    let Some(rule) = e.rules.first() else {
        return String::from(r#"<svg xmlns="http://www.w3.org/2000/svg"/>"#);
    };
    let shown: Vec<&MarkedRun> = rule
        .runs
        .iter()
        .filter(|r| r.fall_t.is_some() || !r.warnings.is_empty())
        .collect();
    let longest = shown.iter().map(|r| r.seconds).fold(1.0, f64::max);
    let (left, top, row, width) = (220.0, 60.0, 16.0, 520.0);
    let x = |t: f64| left + width * t / longest;
    let h = top + shown.len() as f64 * row + 40.0;
    let mut s = format!(
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="{}" height="{h}" font-family="sans-serif" font-size="11"><rect width="100%" height="100%" fill="white"/><text x="10" y="20" font-size="15">{}: falls and warnings ({}, the service's settings)</text><text x="10" y="40" fill="#555">black: impact · orange: warning · red: emergency · grey: the recording ({longest:.0} s wide)</text>"##,
        left + width + 20.0,
        crate::svg::esc(&e.dataset),
        rule.rule.name()
    );
    for (i, r) in shown.iter().enumerate() {
        let y = top + i as f64 * row;
        let _ = write!(
            s,
            r##"<text x="{}" y="{}" text-anchor="end">{}</text><rect x="{left}" y="{}" width="{:.1}" height="{}" fill="#ddd"/>"##,
            left - 6.0,
            y + row - 5.0,
            crate::svg::esc(&format!("{} ({})", r.id, r.label)),
            y + 3.0,
            width * r.seconds / longest,
            row - 6.0
        );
        let mut tick = |t: f64, colour: &str, w: f64| {
            let _ = write!(
                s,
                r#"<rect x="{:.1}" y="{y}" width="{w}" height="{row}" fill="{colour}"/>"#,
                x(t) - w / 2.0
            );
        };
        if let Some(t) = r.fall_t {
            tick(t, "black", 2.0);
        }
        for (t, _) in &r.warnings {
            tick(*t, "#e80", 4.0);
        }
        if let Some(t) = r.emergency_t {
            tick(t, "#d22", 4.0);
        }
    }
    s.push_str("</svg>");
    s
}

/// Write report.md, report.json and timeline.svg into `dir`.
pub fn write(dir: &Path, e: &MarkedEvaluation) -> Result<()> {
    super::write_report(
        dir,
        e,
        [("report.md", markdown(e)), ("timeline.svg", chart(e))],
    )
}
