//! The posture report folder (`eval --task posture`): report.json (the `PostureReport`),
//! report.md (the variants, calibration and stability, across sensors) and a confusion matrix
//! per variant and test set as SVG.

use super::confusion_svg;
use crate::error::{io_err, DatasetError, Result};
use crate::metrics::Summary;
use crate::posture_eval::PostureReport;
use std::fmt::Write as _;
use std::path::Path;

/// Writes report.json, report.md and the SVG figures into `dir`.
pub fn write(dir: &Path, r: &PostureReport) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    let put = |name: &str, text: &str| -> Result<()> {
        let p = dir.join(name);
        std::fs::write(&p, text).map_err(io_err(&p))
    };
    let json =
        serde_json::to_string_pretty(r).map_err(|e| DatasetError::Protocol(e.to_string()))?;
    put("report.json", &json)?;
    put("report.md", &markdown(r))?;
    for v in &r.variants {
        for (what, c) in [
            ("msr", &v.msr_confusion),
            ("cad60", &v.cad60_confusion),
            ("utd", &v.utd_confusion),
            ("sbu", &v.sbu_confusion),
        ] {
            put(
                &format!("confusion-{}-{what}.svg", v.name.replace('+', "-")),
                &confusion_svg(&format!("posture {} on {what}", v.name), c),
            )?;
        }
    }
    Ok(())
}

/// report.md.
pub fn markdown(r: &PostureReport) -> String {
    let mark = |v: &crate::posture_eval::PostureVariant| {
        if v.name == r.shipped {
            " (shipped)"
        } else if !v.augmentation.may_ship() {
            " (reported, not a candidate)"
        } else {
            ""
        }
    };
    let mut md = String::new();
    let _ = writeln!(md, "# Posture net\n\nCommand: `{}`\n", r.command);
    let _ = writeln!(
        md,
        "Samples: {} train, {} validation (four set-ups: MSRDailyActivity3D s01-s05 / s06-s07, CAD-60 data1 / data2, UTD-MHAD 1, 3, 5 / 7, SBU fold 1 / 2); tests: {} MSRDailyActivity3D (s08-s10), {} CAD-60 (data3, data4), {} UTD-MHAD (2, 4, 6, 8), {} SBU (folds 3-5).\n\n\
         The variant shipped has the best accuracy on a set-up held out of its training (each of the four held out in turn, a net trained on the other three, scored on the held-out one's validation people; MSRDailyActivity3D's lying is not scored when it is held out, as no other set-up has it).\n",
        r.samples.train, r.samples.validation, r.samples.test, r.samples.cad60, r.samples.utd, r.samples.sbu
    );
    let _ = writeln!(md, "| variant | epochs | validation acc. | on a held-out set-up: mean (MSR / CAD-60 / UTD-MHAD / SBU) | MSR test acc. | MSR macro P / R | CAD-60 acc. | CAD-60 macro P / R | synthetic falls warned | emergencies | mean / max latency (s) | false warnings on real lie-down / sit-down / stand-up |\n|---|---|---|---|---|---|---|---|---|---|---|---|");
    for v in &r.variants {
        let folds: Vec<String> = v
            .cross_set_up
            .iter()
            .map(|(_, a)| format!("{:.1}", 100.0 * a))
            .collect();
        let held_out = if folds.is_empty() {
            "not measured".to_string()
        } else {
            format!(
                "{:.1} ({})",
                100.0 * v.cross_set_up_accuracy,
                folds.join(" / ")
            )
        };
        let _ = writeln!(
            md,
            "| {}{} | {} | {:.1} | {} | {:.1} | {:.1} / {:.1} | {:.1} | {:.1} / {:.1} | {}/{} | {}/{} | {:.2} / {:.2} | {}/{} |",
            v.name,
            mark(v),
            v.epochs,
            100.0 * v.validation_accuracy,
            held_out,
            100.0 * v.msr_test.accuracy,
            100.0 * v.msr_test.macro_precision,
            100.0 * v.msr_test.macro_recall,
            100.0 * v.cad60.accuracy,
            100.0 * v.cad60.macro_precision,
            100.0 * v.cad60.macro_recall,
            v.falls.warned,
            v.falls.synthetic,
            v.falls.emergencies,
            v.falls.synthetic,
            v.falls.mean_latency_s,
            v.falls.max_latency_s,
            v.falls.false_warnings,
            v.falls.real.len()
        );
    }
    let _ = writeln!(
        md,
        "\n## Calibrated probabilities, unknown and the posture filter\n\n\
         Temperature and unknown threshold fitted on the validation people; expected \
         calibration error (10 bins) on MSRDailyActivity3D's test subjects (s08-s10) and on CAD-60's \
         test people's unambiguous frames. Stability: every frame of CAD-60's test people's \
         unambiguous recordings, frame by frame \
         (argmax) and through the posture filter (`har::posture::filter`, defaults).\n"
    );
    let _ = writeln!(md, "| variant | temperature | unknown below | ECE MSR test raw → calibrated | ECE CAD-60 raw → calibrated | unknown (MSR test / CAD-60) | CAD-60 minutes | per-frame acc. argmax → filtered | filtered unknown | changes per minute argmax → filtered |\n|---|---|---|---|---|---|---|---|---|---|");
    for v in &r.variants {
        let st = &v.cad60_stability;
        let _ = writeln!(
            md,
            "| {} | {:.2} | {:.2} | {:.3} → {:.3} | {:.3} → {:.3} | {:.1} % / {:.1} % | {:.1} | {:.1} → {:.1} | {:.1} % | {:.1} → {:.2} |",
            v.name,
            v.calibration.temperature,
            v.calibration.unknown_below,
            v.msr_test_calibration.ece_raw,
            v.msr_test_calibration.ece_calibrated,
            v.cad60_calibration.ece_raw,
            v.cad60_calibration.ece_calibrated,
            100.0 * v.msr_test_calibration.unknown_share,
            100.0 * v.cad60_calibration.unknown_share,
            st.minutes,
            100.0 * st.raw_accuracy,
            100.0 * st.filtered_accuracy,
            100.0 * st.filtered_unknown,
            st.raw_changes_per_min,
            st.filtered_changes_per_min,
        );
    }
    let _ = writeln!(
        md,
        "\n## Across sensors\n\n\
         Trained on four set-ups' training people; tested on each one's test people: \
         MSRDailyActivity3D (Kinect v1, s08-s10), CAD-60 (NiTE's 15 joints; {} \
         frames), UTD-MHAD (Kinect v1 at about 19 fps; {} frames of standing and \
         sitting) and SBU Kinect Interaction (two people at a time, all standing, the camera at \
         about head height 2 m away; {} frames; see `posture_data`). Only MSRDailyActivity3D has \
         lying people: the other matrices have no lying row. SBU has only standing people, so its precision and recall are averaged \
         over the one class it holds and those the net answered.\n\n\
         | variant | MSR test acc. / macro P / R | CAD-60 acc. / macro P / R | UTD-MHAD acc. / macro P / R | SBU acc. | ECE calibrated MSR / CAD-60 / UTD-MHAD / SBU |\n|---|---|---|---|---|---|",
        r.samples.cad60, r.samples.utd, r.samples.sbu
    );
    let f = |s: &Summary| {
        format!(
            "{:.1} / {:.1} / {:.1}",
            100.0 * s.accuracy,
            100.0 * s.macro_precision,
            100.0 * s.macro_recall
        )
    };
    for v in &r.variants {
        let _ = writeln!(
            md,
            "| {}{} | {} | {} | {} | {:.1} | {:.3} / {:.3} / {:.3} / {:.3} |",
            v.name,
            mark(v),
            f(&v.msr_test),
            f(&v.cad60),
            f(&v.utd),
            100.0 * v.sbu.accuracy,
            v.msr_test_calibration.ece_calibrated,
            v.cad60_calibration.ece_calibrated,
            v.utd_calibration.ece_calibrated,
            v.sbu_calibration.ece_calibrated
        );
    }
    md
}
