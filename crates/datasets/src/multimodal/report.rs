//! The report folders of the multimodal and location protocols: report.json (the whole run),
//! report.md (the tables, the command that made them), and SVG figures (accuracy against the
//! share of skeleton lost; the confusion matrices).

use super::location::LocationReport;
use super::{CalibrationData, MultimodalReport, METHODS};
use crate::error::{io_err, Result};
use crate::svg;
use std::fmt::Write as _;
use std::path::Path;

fn pct(v: f64) -> String {
    format!("{:.1}", 100.0 * v)
}

fn write_file(dir: &Path, name: &str, text: &str) -> Result<()> {
    let p = dir.join(name);
    std::fs::write(&p, text).map_err(io_err(&p))
}

fn json<T: serde::Serialize>(v: &T) -> Result<String> {
    serde_json::to_string_pretty(v).map_err(|e| crate::error::DatasetError::Protocol(e.to_string()))
}

/// Write a multimodal run's folder: report.json, report.md, robustness.svg and one
/// confusion-*.svg per method with both streams.
pub fn write_multimodal(r: &MultimodalReport, dir: &Path, command: &str) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    write_file(dir, "report.json", &json(r)?)?;
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# {} — skeleton and wearable ({})\n",
        r.dataset, r.protocol
    );
    let _ = writeln!(md, "Command: `{command}`  ");
    let _ = writeln!(
        md,
        "Settings: `{}`  ",
        serde_json::to_string(&r.settings).unwrap_or_default()
    );
    let weights: Vec<String> = r
        .skeleton_weights
        .iter()
        .map(|w| format!("{w:.2}"))
        .collect();
    let _ = writeln!(
        md,
        "Skeleton weight in decision-level fusion, chosen on each fold's training subjects: {}  ",
        weights.join(", ")
    );
    let experts: Vec<String> = r
        .classifiers
        .iter()
        .map(|k| match k.whole_right_held_out {
            None => "not tried".into(),
            Some([dropout, whole]) => format!(
                "{} ({whole} held-out whole recordings right against {dropout})",
                if k.complete_expert { "yes" } else { "no" }
            ),
        })
        .collect();
    let _ = writeln!(
        md,
        "Feature-level fusion answers recordings with both streams whole from a model trained on \
         whole recordings alone, chosen per fold on its training subjects: {}  ",
        experts.join(", ")
    );
    for (f, routes) in r.routes.iter().enumerate() {
        let Some(routes) = routes else { continue };
        let cases: Vec<String> = routes
            .cases
            .iter()
            .map(|c| {
                let [feature, decision] = c.right;
                format!(
                    "{} → {} ({feature} and {decision} of {} right)",
                    c.case,
                    match c.answered_by {
                        super::FusionLevel::Feature => "feature-level",
                        super::FusionLevel::Decision => "decision-level",
                    },
                    c.held_out
                )
            })
            .collect();
        let _ = writeln!(
            md,
            "Fusion chosen per case in fold {} (feature-level and decision-level fusion on the \
             held-out training subjects): {}  ",
            f + 1,
            cases.join("; ")
        );
    }
    let _ = writeln!(md, "{} test recordings · {:.1} s\n", r.tested, r.seconds);
    let _ = write!(md, "| condition | skeleton lost |");
    for m in METHODS {
        let _ = write!(md, " {m} |");
    }
    let _ = writeln!(md);
    let _ = writeln!(md, "|---|---|{}", "---|".repeat(METHODS.len()));
    for c in &r.conditions {
        let _ = write!(
            md,
            "| {} | {} % |",
            c.condition.name,
            pct(c.condition.skeleton_lost)
        );
        for (s, n) in c.methods.iter().zip(&c.answered) {
            let _ = write!(md, " {} ({n} answered) |", pct(s.accuracy));
        }
        let _ = writeln!(md);
    }
    let _ = writeln!(
        md,
        "\nAccuracy in % over every test recording; a method with nothing to go on (no skeleton \
         frame left, no wearable) counts as wrong. Macro precision / recall are in report.json."
    );
    if !r.live_windows.is_empty() {
        let _ = writeln!(
            md,
            "\n**Live windows** (decision-level fusion on the test subjects' trials of each action \
             back to back, cut into 4 s windows every 0.5 s, as the live recognizer cuts them; \
             its two models trained on {}; the last column is the wearable's answer alone, as \
             when the camera has lost the person):\n",
            match r.settings.training {
                super::TrainingData::Recordings => "the whole recordings".to_string(),
                super::TrainingData::WithLiveWindows { window_s, step_s } => format!(
                    "the whole recordings and their live windows ({window_s} s every {step_s} s)"
                ),
            }
        );
        let _ = writeln!(
            md,
            "| fold | calibrated on | skeleton weight | fused sharpness | windows | accuracy | \
             mean confidence | mean confidence when wrong | wrong at ≥ 0.9 | ECE | \
             wearable alone |"
        );
        let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|");
        for (f, fold) in r.live_windows.iter().enumerate() {
            for c in fold {
                let on = match c.calibrated_on {
                    CalibrationData::Recordings => "whole recordings".to_string(),
                    CalibrationData::LiveWindows { window_s, step_s } => {
                        format!("live windows ({window_s} s every {step_s} s)")
                    }
                };
                let _ = writeln!(
                    md,
                    "| {} | {on} | {:.2} | {} | {} | {} | {:.3} | {:.3} | {} | {:.3} | {} |",
                    f + 1,
                    c.skeleton_weight,
                    c.fused_sharpness,
                    c.windows,
                    pct(c.accuracy),
                    c.mean_confidence,
                    c.mean_confidence_wrong,
                    c.wrong_above_0_9,
                    c.ece,
                    pct(c.wearable_alone_accuracy)
                );
            }
        }
    }
    write_file(dir, "report.md", &md)?;
    let series: Vec<(&str, Vec<(f64, f64)>)> = METHODS
        .iter()
        .enumerate()
        .map(|(k, name)| {
            let points = r
                .conditions
                .iter()
                .filter(|c| c.condition.inertial)
                .map(|c| (100.0 * c.condition.skeleton_lost, c.methods[k].accuracy))
                .collect();
            (*name, points)
        })
        .collect();
    write_file(
        dir,
        "robustness.svg",
        &svg::line_chart(
            &format!("{}: accuracy as the skeleton is lost", r.dataset),
            "skeleton frames lost (%)",
            &series,
        ),
    )?;
    if let Some(both) = r.conditions.first() {
        for (k, name) in METHODS.iter().enumerate() {
            let c = &both.confusions[k];
            let file = format!("confusion-{}.svg", slug(name));
            write_file(dir, &file, &svg::confusion(name, &c.classes, &c.counts))?;
        }
    }
    Ok(())
}

/// Write a location run's folder: report.json, report.md and the two confusion matrices.
pub fn write_location(r: &LocationReport, dir: &Path, command: &str) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    write_file(dir, "report.json", &json(r)?)?;
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# {} — all activities pooled, and the room ({})\n",
        r.dataset, r.protocol
    );
    let _ = writeln!(md, "Command: `{command}`  ");
    let _ = writeln!(
        md,
        "Skeleton model: `{}`  ",
        serde_json::to_string(&r.params).unwrap_or_default()
    );
    let _ = writeln!(
        md,
        "Prior strength chosen on each fold's training subjects: {:?}  ",
        r.strengths
    );
    let _ = writeln!(
        md,
        "{} test cases, {} live windows ({} s every {} s) · {:.1} s\n",
        r.tested,
        r.windows_tested,
        super::location::WINDOW_S,
        super::location::WINDOW_STEP_S,
        r.seconds
    );
    let _ = writeln!(
        md,
        "| | accuracy | macro precision | macro recall |\n|---|---|---|---|"
    );
    for (name, s) in [
        ("skeleton alone", Some(&r.without)),
        ("with the room prior", Some(&r.with)),
        ("live windows, skeleton alone", r.windows_without.as_ref()),
        ("live windows, with the room prior", r.windows_with.as_ref()),
    ] {
        let Some(s) = s else { continue };
        let _ = writeln!(
            md,
            "| {name} | {} | {} | {} |",
            pct(s.accuracy),
            pct(s.macro_precision),
            pct(s.macro_recall)
        );
    }
    write_file(dir, "report.md", &md)?;
    for (file, title, c) in [
        (
            "confusion-without.svg",
            "skeleton alone",
            &r.confusion_without,
        ),
        (
            "confusion-with.svg",
            "with the room prior",
            &r.confusion_with,
        ),
    ] {
        write_file(dir, file, &svg::confusion(title, &c.classes, &c.counts))?;
    }
    Ok(())
}

fn slug(s: &str) -> String {
    let mut out = String::new();
    for ch in s.chars() {
        if ch.is_ascii_alphanumeric() {
            out.push(ch);
        } else if !out.ends_with('-') {
            out.push('-');
        }
    }
    out.trim_matches('-').to_string()
}
