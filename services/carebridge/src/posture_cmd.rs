//! `carebridge eval --task posture` and `carebridge train --task posture`: the posture net's two
//! normalisations (with and without yaw augmentation), tested on MSRDailyActivity3D's held-out
//! subjects and on CAD-60, plus the fall checks; the variant with the best *validation*
//! accuracy is the one shipped.

use crate::cli::{EvalArgs, TrainArgs};
use crate::eval_cmd::{command_line, spinner};
use anyhow::{Context, Result};
use carebridge_datasets::falls::{self, FallReport};
use carebridge_datasets::metrics::{Confusion, Summary};
use carebridge_datasets::modelfile::{
    ModelFile, ModelFileIo, Payload, TrainedOn, FORMAT, FORMAT_VERSION,
};
use carebridge_datasets::posture_data::{
    cad60_samples, cad60_stability, calibration_report, msr_split, utd_samples, yaw_augment,
    CalibrationReport, PostureSplit, StabilityReport,
};
use carebridge_datasets::DatasetSpec;
use carebridge_har::fall::{FallRule, FallSettings};
use carebridge_har::normalize::PostureNormalisation;
use carebridge_har::posture::calibrate::Calibration;
use carebridge_har::posture::filter::FilterParams;
use carebridge_har::posture::net::RpropParams;
use carebridge_har::posture::{Posture, PostureClassifier, PostureSample};
use serde::Serialize;
use std::fmt::Write as _;

/// Frames per sequence and posture: 2 would be the thesis's 120 samples; 10 gives 600.
const PER_SEQUENCE: usize = 10;
/// Yaw-rotated copies per training sample in the augmented variants.
const YAW_COPIES: usize = 8;
/// The unknown threshold withholds about this share of the validation samples the net gets
/// right (`PostureClassifier::calibrate`).
const UNKNOWN_QUANTILE: f64 = 0.02;

#[derive(Debug, Serialize)]
struct Variant {
    name: String,
    normalisation: PostureNormalisation,
    yaw_copies: usize,
    epochs: usize,
    validation_accuracy: f64,
    msr_test: Summary,
    msr_confusion: Confusion,
    cad60: Summary,
    cad60_confusion: Confusion,
    utd: Summary,
    utd_confusion: Confusion,
    utd_calibration: CalibrationReport,
    falls: FallReport,
    calibration: Calibration,
    msr_test_calibration: CalibrationReport,
    cad60_calibration: CalibrationReport,
    cad60_stability: StabilityReport,
}

fn confusion(clf: &PostureClassifier, samples: &[PostureSample]) -> Confusion {
    let mut c = Confusion::new(Posture::ALL.iter().map(|p| p.name().to_string()).collect());
    for s in samples {
        c.add(s.posture.index(), clf.classify(&s.skeleton).0.index());
    }
    c
}

fn train_variant(
    split: &PostureSplit,
    norm: PostureNormalisation,
    copies: usize,
    seed: u64,
) -> Result<(PostureClassifier, usize)> {
    let train = yaw_augment(&split.train, copies, seed);
    let validation = yaw_augment(&split.validation, copies, seed + 1);
    let params = RpropParams {
        seed,
        ..RpropParams::default()
    };
    let (mut clf, log) = PostureClassifier::train(norm, &train, &validation, &params)?;
    // calibrated on the validation subjects, never on the test ones
    clf.calibrate(&validation, UNKNOWN_QUANTILE);
    Ok((clf, log.epochs))
}

fn read_msr(args: &crate::cli::DataArgs) -> Result<carebridge_datasets::Dataset> {
    let spec = DatasetSpec::parse(&args.dataset, &args.data)?;
    if !matches!(spec, DatasetSpec::Msr(_)) {
        anyhow::bail!("the posture net is trained on MSRDailyActivity3D: use --dataset msr");
    }
    spec.read().context("reading MSRDailyActivity3D")
}

pub fn eval(args: &EvalArgs) -> Result<()> {
    let msr = read_msr(&args.data)?;
    let cad = DatasetSpec::parse("cad60", &args.data.data)?
        .read()
        .context("reading CAD-60")?;
    let split = msr_split(&msr, PER_SEQUENCE);
    let cad_samples = cad60_samples(&cad, 10);
    let utd = DatasetSpec::parse("utd", &args.data.data)?
        .read()
        .context("reading UTD-MHAD")?;
    let utd_samples = utd_samples(&utd, 3);
    let seed = args.method.seed;
    let mut variants = Vec::new();
    for norm in PostureNormalisation::ALL {
        for copies in [0, YAW_COPIES] {
            let name = format!("{}{}", norm.name(), if copies > 0 { "+yaw" } else { "" });
            let bar = spinner(&format!("training {name}"));
            let (clf, epochs) = train_variant(&split, norm, copies, seed)?;
            let val = confusion(&clf, &split.validation).summary().accuracy;
            let msr_c = confusion(&clf, &split.test);
            let cad_c = confusion(&clf, &cad_samples);
            let utd_c = confusion(&clf, &utd_samples);
            bar.set_message(format!("{name}: fall checks"));
            // the variants' own check runs the thesis's rule on the posture labels alone
            // (`eval --task falls` measures the detectors)
            let fr = falls::evaluate(
                &msr,
                falls::PostureNet {
                    clf: &clf,
                    model: msr.skeleton_model,
                },
                FallSettings {
                    rule: FallRule::Thesis,
                    ..FallSettings::default()
                },
                &["s06", "s07", "s08", "s09", "s10"],
                20,
                seed,
            );
            let msr_cal = calibration_report(&clf, &split.test);
            let cad_cal = calibration_report(&clf, &cad_samples);
            let stability = cad60_stability(
                &cad,
                &clf,
                carebridge_har::SkeletonModel::KinectV1_20,
                FilterParams::default(),
            );
            bar.finish_with_message(format!(
                "{name}: validation {:.1} %, MSR test {:.1} %, CAD-60 {:.1} %, falls {}/{}, false warnings {}/{}",
                100.0 * val,
                100.0 * msr_c.summary().accuracy,
                100.0 * cad_c.summary().accuracy,
                fr.warned,
                fr.synthetic,
                fr.false_warnings,
                fr.real.len()
            ));
            variants.push(Variant {
                name,
                normalisation: norm,
                yaw_copies: copies,
                epochs,
                validation_accuracy: val,
                msr_test: msr_c.summary(),
                msr_confusion: msr_c,
                cad60: cad_c.summary(),
                cad60_confusion: cad_c,
                utd: utd_c.summary(),
                utd_confusion: utd_c,
                utd_calibration: calibration_report(&clf, &utd_samples),
                falls: fr,
                calibration: clf.calibration,
                msr_test_calibration: msr_cal,
                cad60_calibration: cad_cal,
                cad60_stability: stability,
            });
        }
    }
    let best = best_variant(&variants);
    let shipped = &variants[best];
    std::fs::create_dir_all(&args.report)?;
    let json = serde_json::json!({
        "accuracy": shipped.msr_test.accuracy,
        "macro_precision": shipped.msr_test.macro_precision,
        "macro_recall": shipped.msr_test.macro_recall,
        "shipped": shipped.name,
        "command": command_line(),
        "seed": seed,
        "samples": {"train": split.train.len(), "validation": split.validation.len(), "test": split.test.len(), "cad60": cad_samples.len(), "utd": utd_samples.len()},
        "variants": variants,
    });
    std::fs::write(
        args.report.join("report.json"),
        serde_json::to_string_pretty(&json)?,
    )?;
    let mut md = String::new();
    let _ = writeln!(md, "# Posture net\n\nCommand: `{}`\n", command_line());
    let _ = writeln!(
        md,
        "Samples: {} train, {} validation, {} test (MSRDailyActivity3D, split by subject); {} CAD-60 frames.\n",
        split.train.len(),
        split.validation.len(),
        split.test.len(),
        cad_samples.len()
    );
    let _ = writeln!(md, "| variant | epochs | validation acc. | MSR test acc. | MSR macro P / R | CAD-60 acc. | CAD-60 macro P / R | synthetic falls warned | emergencies | mean / max latency (s) | false warnings on real lie-down / sit-down / stand-up |\n|---|---|---|---|---|---|---|---|---|---|---|");
    for v in &variants {
        let _ = writeln!(
            md,
            "| {}{} | {} | {:.1} | {:.1} | {:.1} / {:.1} | {:.1} | {:.1} / {:.1} | {}/{} | {}/{} | {:.2} / {:.2} | {}/{} |",
            v.name,
            if v.name == shipped.name { " (shipped)" } else { "" },
            v.epochs,
            100.0 * v.validation_accuracy,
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
         Temperature and unknown threshold fitted on the validation subjects (s06-s07); expected \
         calibration error (10 bins) on the test subjects (s08-s10) and on CAD-60's unambiguous \
         frames. Stability: every frame of CAD-60's unambiguous recordings, frame by frame \
         (argmax) and through the posture filter (`har::posture::filter`, defaults).\n"
    );
    let _ = writeln!(md, "| variant | temperature | unknown below | ECE MSR test raw → calibrated | ECE CAD-60 raw → calibrated | unknown (MSR test / CAD-60) | CAD-60 minutes | per-frame acc. argmax → filtered | filtered unknown | changes per minute argmax → filtered |\n|---|---|---|---|---|---|---|---|---|---|");
    for v in &variants {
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
    for v in &variants {
        for (what, c) in [
            ("msr", &v.msr_confusion),
            ("cad60", &v.cad60_confusion),
            ("utd", &v.utd_confusion),
        ] {
            let svg = carebridge_datasets::report::confusion_svg(
                &format!("posture {} on {what}", v.name),
                c,
            );
            std::fs::write(
                args.report
                    .join(format!("confusion-{}-{what}.svg", v.name.replace('+', "-"))),
                svg,
            )?;
        }
    }
    let _ = writeln!(
        md,
        "\n## Across sensors\n\n\
         Trained on MSRDailyActivity3D (Kinect v1, s01-s05); tested on its own unseen subjects \
         (s08-s10) and on two other set-ups with other people: CAD-60 (NiTE's 15 joints; {} \
         frames) and UTD-MHAD (Kinect v1 at about 19 fps, 8 people; {} frames of standing and \
         sitting, see `posture_data`). Only MSRDailyActivity3D has lying people, so a net trained \
         on CAD-60 or UTD-MHAD could not learn lying: the matrix has one training row.\n\n\
         | variant | MSR test acc. / macro P / R | CAD-60 acc. / macro P / R | UTD-MHAD acc. / macro P / R | ECE calibrated MSR / CAD-60 / UTD-MHAD |\n|---|---|---|---|---|",
        cad_samples.len(),
        utd_samples.len()
    );
    for v in &variants {
        let f = |s: &Summary| {
            format!(
                "{:.1} / {:.1} / {:.1}",
                100.0 * s.accuracy,
                100.0 * s.macro_precision,
                100.0 * s.macro_recall
            )
        };
        let _ = writeln!(
            md,
            "| {}{} | {} | {} | {} | {:.3} / {:.3} / {:.3} |",
            v.name,
            if v.name == shipped.name {
                " (shipped)"
            } else {
                ""
            },
            f(&v.msr_test),
            f(&v.cad60),
            f(&v.utd),
            v.msr_test_calibration.ece_calibrated,
            v.cad60_calibration.ece_calibrated,
            v.utd_calibration.ece_calibrated
        );
    }
    std::fs::write(args.report.join("report.md"), md)?;
    println!(
        "shipped variant: {}; report written to {}",
        shipped.name,
        args.report.display()
    );
    Ok(())
}

/// The best validation accuracy; ties go to fewer false warnings, then to the later variant.
fn best_variant(variants: &[Variant]) -> usize {
    let mut best = 0;
    for (i, v) in variants.iter().enumerate() {
        let b = &variants[best];
        if (v.validation_accuracy, -(v.falls.false_warnings as f64))
            >= (b.validation_accuracy, -(b.falls.false_warnings as f64))
        {
            best = i;
        }
    }
    best
}

pub fn train(args: &TrainArgs) -> Result<()> {
    let msr = read_msr(&args.data)?;
    let split = msr_split(&msr, PER_SEQUENCE);
    let seed = args.method.seed;
    // the shipped variant, chosen on validation accuracy then false warnings (EVALUATION.md)
    let (clf, _) = train_variant(&split, PostureNormalisation::Thesis, YAW_COPIES, seed)?;
    let test = confusion(&clf, &split.test).summary();
    let file = ModelFile {
        format: FORMAT.into(),
        format_version: FORMAT_VERSION,
        version: format!("posture-msr-thesis-yaw-cal-s{seed}"),
        skeleton_model: carebridge_har::SkeletonModel::KinectV1_20,
        command: command_line(),
        trained_on: TrainedOn {
            dataset: msr.name.clone(),
            samples: split.train.len(),
            subjects: (1..=5).map(|s| format!("s{s:02}")).collect(),
            classes: Posture::ALL.iter().map(|p| p.name().to_string()).collect(),
        },
        metrics: serde_json::json!({"msr_test": test}),
        payload: Payload::Posture(clf),
    };
    file.save(&args.out)?;
    println!(
        "posture model {} written to {} (MSR test accuracy {:.1} %)",
        file.version,
        args.out.display(),
        100.0 * test.accuracy
    );
    Ok(())
}
