//! The evaluation report folder: report.json (top-level `accuracy`, `macro_precision`,
//! `macro_recall`, then per class and per fold), report.md, and SVG figures. `posture` writes
//! the posture net's report.

pub mod posture;

use crate::error::{io_err, Result};
use crate::evaluate::{Method, RunReport};
use crate::metrics::Summary;
use crate::svg;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::Path;

/// One point of the frames-needed curve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FramesPoint {
    /// Frames used from the start of each sample (`None`: the whole sample).
    pub frames: Option<usize>,
    /// Figures with that many frames.
    pub summary: Summary,
}

/// The frames-needed curve of one way of choosing K (thesis ch. 3.2): the protocol run on the
/// first N frames of every sample, for each N, and on the whole samples (the last point).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FramesCurve {
    /// How K is chosen (`K=4`, `K=2..4` for X-means).
    pub k: String,
    /// Its points, the whole samples last.
    pub points: Vec<FramesPoint>,
}

impl FramesCurve {
    /// The fewest frames whose accuracy reaches 90 % of the whole samples' accuracy, if a point
    /// of the curve does.
    pub fn reaches_90_percent(&self) -> Option<usize> {
        let whole = self
            .points
            .iter()
            .find(|p| p.frames.is_none())?
            .summary
            .accuracy;
        self.points
            .iter()
            .filter_map(|p| Some((p.frames?, p.summary.accuracy)))
            .filter(|(_, a)| *a >= 0.9 * whole)
            .map(|(n, _)| n)
            .min()
    }
}

/// Everything one `carebridge eval` produced.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EvalReport {
    /// Overall accuracy.
    pub accuracy: f64,
    /// Overall macro precision.
    pub macro_precision: f64,
    /// Overall macro recall.
    pub macro_recall: f64,
    /// Dataset name.
    pub dataset: String,
    /// Protocol name.
    pub protocol: String,
    /// Group column, if results are averaged over groups.
    pub grouped_by: Option<String>,
    /// What was trained (the starting point when selection ran).
    pub method: Method,
    /// Whether hyperparameters were chosen inside the training folds.
    pub selection: crate::evaluate::Selection,
    /// The command line that produced it.
    pub command: String,
    /// Seed.
    pub seed: u64,
    /// Seconds taken, reading included.
    pub elapsed_s: f64,
    /// Of those, seconds spent reading the dataset (the rest is the protocol).
    #[serde(default)]
    pub read_s: f64,
    /// Per class, per group, per fold, and the confusion matrices.
    pub run: RunReport,
    /// The frames-needed curves (fixed K and dynamic K), when computed.
    #[serde(default)]
    pub frames_needed: Vec<FramesCurve>,
}

fn pct(v: f64) -> String {
    format!("{:.1}", 100.0 * v)
}

fn file_safe(s: &str) -> String {
    s.chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
        .collect()
}

/// Write report.json, report.md and the SVG figures into `dir`.
pub fn write(dir: &Path, r: &EvalReport) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    let json = serde_json::to_string_pretty(r)
        .map_err(|e| crate::error::DatasetError::Protocol(e.to_string()))?;
    let put = |name: &str, text: &str| -> Result<()> {
        let p = dir.join(name);
        std::fs::write(&p, text).map_err(io_err(&p))
    };
    put("report.json", &json)?;
    put("report.md", &markdown(r))?;
    put(
        "confusion.svg",
        &svg::confusion(
            &format!("{} {} (all groups pooled)", r.dataset, r.protocol),
            &r.run.confusion.classes,
            &r.run.confusion.counts,
        ),
    )?;
    if r.run.groups.len() > 1 {
        for g in &r.run.groups {
            put(
                &format!("confusion-{}.svg", file_safe(&g.name)),
                &svg::confusion(
                    &format!("{} {}: {}", r.dataset, r.protocol, g.name),
                    &g.confusion.classes,
                    &g.confusion.counts,
                ),
            )?;
        }
    }
    if !r.frames_needed.is_empty() {
        let longest = r
            .frames_needed
            .iter()
            .flat_map(|c| c.points.iter().filter_map(|p| p.frames))
            .max()
            .unwrap_or(0) as f64;
        let whole = longest * 1.25;
        let series: Vec<(String, Vec<(f64, f64)>)> = r
            .frames_needed
            .iter()
            .map(|c| {
                let pts = c
                    .points
                    .iter()
                    .map(|p| (p.frames.map_or(whole, |n| n as f64), p.summary.accuracy))
                    .collect();
                (format!("accuracy, {}", c.k), pts)
            })
            .collect();
        let named: Vec<(&str, Vec<(f64, f64)>)> = series
            .iter()
            .map(|(n, p)| (n.as_str(), p.clone()))
            .collect();
        put(
            "frames-needed.svg",
            &svg::line_chart(
                &format!(
                    "{} {}: frames needed (last point: whole sequence)",
                    r.dataset, r.protocol
                ),
                "frames from the start of each sample",
                &named,
            ),
        )?;
    }
    Ok(())
}

/// The report as Markdown.
pub fn markdown(r: &EvalReport) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# {} — {}\n", r.dataset, r.protocol);
    let _ = writeln!(s, "Command: `{}`\n", r.command);
    let _ = writeln!(
        s,
        "Method: `{}`  \nSettings chosen inside each training fold: {}  \nSeed: {} · {:.1} s ({:.1} s reading the data)\n",
        serde_json::to_string(&r.method).unwrap_or_default(),
        if r.selection == crate::evaluate::Selection::Inner {
            "yes (the fold table says which)"
        } else {
            "no"
        },
        r.seed,
        r.elapsed_s,
        r.read_s
    );
    let _ = writeln!(
        s,
        "**Accuracy {} % · macro precision {} % · macro recall {} %**{}\n",
        pct(r.accuracy),
        pct(r.macro_precision),
        pct(r.macro_recall),
        r.grouped_by
            .as_ref()
            .map(|g| format!(" (mean over {g})"))
            .unwrap_or_default()
    );
    if r.run.groups.len() > 1 {
        let _ = writeln!(
            s,
            "| group | accuracy | precision | recall |\n|---|---|---|---|"
        );
        for g in &r.run.groups {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} |",
                g.name,
                pct(g.summary.accuracy),
                pct(g.summary.macro_precision),
                pct(g.summary.macro_recall)
            );
        }
        s.push('\n');
    }
    let _ = writeln!(
        s,
        "| class | precision | recall | samples |\n|---|---|---|---|"
    );
    for c in &r.run.per_class {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} |",
            c.class,
            pct(c.precision),
            pct(c.recall),
            c.support
        );
    }
    s.push('\n');
    let _ = writeln!(
        s,
        "| group | fold | settings | tested | accuracy | precision | recall |\n|---|---|---|---|---|---|---|"
    );
    for g in &r.run.groups {
        for f in &g.folds {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {} |",
                g.name,
                f.name,
                f.chosen.as_deref().unwrap_or("as given"),
                f.tested,
                pct(f.summary.accuracy),
                pct(f.summary.macro_precision),
                pct(f.summary.macro_recall)
            );
        }
    }
    s.push('\n');
    if let Some(first) = r.frames_needed.first() {
        let ks: Vec<&str> = r.frames_needed.iter().map(|c| c.k.as_str()).collect();
        let _ = writeln!(
            s,
            "Frames needed (accuracy %, the first N frames of every sample):\n\n| frames | {} |\n|---|{}",
            ks.join(" | "),
            "---|".repeat(ks.len())
        );
        for (i, p) in first.points.iter().enumerate() {
            let cells: Vec<String> = r
                .frames_needed
                .iter()
                .map(|c| {
                    c.points
                        .get(i)
                        .map_or("–".into(), |q| pct(q.summary.accuracy))
                })
                .collect();
            let _ = writeln!(
                s,
                "| {} | {} |",
                p.frames.map_or("all".to_string(), |n| n.to_string()),
                cells.join(" | ")
            );
        }
        s.push('\n');
        for c in &r.frames_needed {
            let _ = writeln!(
                s,
                "- {}: 90 % of the whole-sequence accuracy {}",
                c.k,
                c.reaches_90_percent()
                    .map_or("is not reached by any shorter point".into(), |n| format!(
                        "from {n} frames on"
                    ))
            );
        }
        s.push('\n');
    }
    let _ = writeln!(
        s,
        "Confusion matrix (rows actual, columns predicted): `confusion.svg`\n"
    );
    let c = &r.run.confusion;
    let _ = writeln!(s, "| | {} |", c.classes.join(" | "));
    let _ = writeln!(s, "|---|{}", "---|".repeat(c.classes.len()));
    for (i, row) in c.counts.iter().enumerate() {
        let cells: Vec<String> = row.iter().map(usize::to_string).collect();
        let _ = writeln!(s, "| {} | {} |", c.classes[i], cells.join(" | "));
    }
    s
}

/// A confusion matrix as SVG.
pub fn confusion_svg(title: &str, c: &crate::metrics::Confusion) -> String {
    svg::confusion(title, &c.classes, &c.counts)
}
