//! The posture net's evaluation protocol (`carebridge eval --task posture`) and the training of
//! the shipped net (`carebridge train --task posture`): the net's normalisations, with and
//! without yaw augmentation, trained on four set-ups (MSRDailyActivity3D s01-s05, CAD-60's
//! `data1`, UTD-MHAD's 1, 3 and 5, SBU's fold 1: `posture_data::pooled_split`), stopped early
//! and calibrated on their validation people, tested on their other people, plus the fall
//! checks; the variant shipped is the one with the best accuracy on a set-up held out of its
//! training (`cross_set_up`). Variants trained with camera-placement copies are
//! reported and not candidates (they were added after SBU's result was seen). The report is
//! written by `report::posture`.

use crate::falls::{self, FallReport};
use crate::metrics::{Confusion, Summary};
use crate::posture_data::{
    cad60_stability, calibration_report, camera_augment, pooled_split, yaw_augment,
    CalibrationReport, PostureSplit, SetUp, SetUpData, StabilityReport,
};
use crate::Result;
use carebridge_har::fall::{FallRule, FallSettings};
use carebridge_har::normalize::PostureNormalisation;
use carebridge_har::posture::calibrate::Calibration;
use carebridge_har::posture::filter::FilterParams;
use carebridge_har::posture::net::RpropParams;
use carebridge_har::posture::{Posture, PostureClassifier, PostureSample};
use serde::Serialize;

/// Frames per sequence and posture: 2 would be the thesis's 120 samples; 10 gives 600.
pub const PER_SEQUENCE: usize = 10;
/// Yaw-rotated copies per training sample in the augmented variants.
pub const YAW_COPIES: usize = 8;
/// Camera-placement copies per training sample in the `+camera` variants.
pub const CAMERA_COPIES: usize = 8;

/// How a variant's training samples are augmented.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Augmentation {
    None,
    /// [`YAW_COPIES`] copies turned about the vertical ([`yaw_augment`]).
    Yaw,
    /// [`CAMERA_COPIES`] copies turned and seen from another camera ([`camera_augment`]).
    Camera,
}

impl Augmentation {
    /// The variant name's suffix.
    pub fn suffix(self) -> &'static str {
        match self {
            Self::None => "",
            Self::Yaw => "+yaw",
            Self::Camera => "+camera",
        }
    }

    /// Whether a variant trained so may be the one shipped: the `+camera` variants were designed
    /// after SBU's test figure was seen, so they are reported only.
    pub fn may_ship(self) -> bool {
        self != Self::Camera
    }

    fn apply(self, samples: &[PostureSample], seed: u64) -> Vec<PostureSample> {
        match self {
            Self::None => samples.to_vec(),
            Self::Yaw => yaw_augment(samples, YAW_COPIES, seed),
            Self::Camera => camera_augment(samples, CAMERA_COPIES, seed),
        }
    }
}
/// The unknown threshold withholds about this share of the validation samples the net gets
/// right (`PostureClassifier::calibrate`).
const UNKNOWN_QUANTILE: f64 = 0.02;
/// The subjects whose recordings the fall checks play.
const FALL_CHECK_SUBJECTS: [&str; 5] = ["s06", "s07", "s08", "s09", "s10"];
/// Synthesised falls per fall check.
const FALL_CHECK_FALLS: usize = 20;

/// One trained variant and every figure measured on it.
#[derive(Debug, Serialize)]
pub struct PostureVariant {
    /// `thesis`, `thesis+yaw`, ...
    pub name: String,
    pub normalisation: PostureNormalisation,
    pub yaw_copies: usize,
    pub augmentation: Augmentation,
    pub epochs: usize,
    pub validation_accuracy: f64,
    /// The accuracy on a set-up the net was not trained on: for each of the four training
    /// set-ups, a net trained on the other three, scored on the held-out one's validation people
    /// (on the postures its training had), the mean of the four. Only training and validation
    /// people enter. What the shipped variant is chosen by (see [`best_variant`]).
    pub cross_set_up_accuracy: f64,
    /// Each fold's: the held-out set-up and its accuracy.
    pub cross_set_up: Vec<(String, f64)>,
    pub msr_test: Summary,
    pub msr_confusion: Confusion,
    pub cad60: Summary,
    pub cad60_confusion: Confusion,
    pub utd: Summary,
    pub utd_confusion: Confusion,
    pub utd_calibration: CalibrationReport,
    /// SBU Kinect Interaction: everyone standing, the camera at head height.
    pub sbu: Summary,
    pub sbu_confusion: Confusion,
    pub sbu_calibration: CalibrationReport,
    pub falls: FallReport,
    pub calibration: Calibration,
    pub msr_test_calibration: CalibrationReport,
    pub cad60_calibration: CalibrationReport,
    pub cad60_stability: StabilityReport,
}

/// How many samples each part of the protocol has.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct PostureSampleCounts {
    pub train: usize,
    pub validation: usize,
    pub test: usize,
    pub cad60: usize,
    pub utd: usize,
    pub sbu: usize,
}

/// Everything `eval --task posture` measured; report.json is this, serialised.
#[derive(Debug, Serialize)]
pub struct PostureReport {
    /// The shipped variant's MSR test accuracy.
    pub accuracy: f64,
    pub macro_precision: f64,
    pub macro_recall: f64,
    /// The shipped variant's name.
    pub shipped: String,
    /// The command line that produced it.
    pub command: String,
    pub seed: u64,
    pub samples: PostureSampleCounts,
    pub variants: Vec<PostureVariant>,
}

impl PostureReport {
    /// The shipped variant.
    pub fn shipped(&self) -> &PostureVariant {
        self.variants
            .iter()
            .find(|v| v.name == self.shipped)
            .unwrap_or(&self.variants[0])
    }
}

/// What [`evaluate`] reports as it goes.
#[derive(Debug, Clone, Copy)]
pub enum PostureProgress<'a> {
    /// A step begins (training a variant, its fall checks).
    Step(&'a str),
    /// A variant is done: its figures in one line.
    VariantDone(&'a str),
}

/// The confusion matrix of a net on samples (argmax, no unknown).
pub fn confusion(clf: &PostureClassifier, samples: &[PostureSample]) -> Confusion {
    let mut c = Confusion::new(Posture::ALL.iter().map(|p| p.name().to_string()).collect());
    for s in samples {
        c.add(s.posture.index(), clf.classify(&s.skeleton).0.index());
    }
    c
}

/// Trains one variant on the split's training subjects (early stopping and calibration on the
/// validation subjects, never on the test ones); the net and its epochs.
pub fn train_variant(
    split: &PostureSplit,
    norm: PostureNormalisation,
    augmentation: Augmentation,
    seed: u64,
) -> Result<(PostureClassifier, usize)> {
    let train = augmentation.apply(&split.train, seed);
    let validation = augmentation.apply(&split.validation, seed + 1);
    let params = RpropParams {
        seed,
        ..RpropParams::default()
    };
    let (mut clf, log) = PostureClassifier::train(norm, &train, &validation, &params)?;
    clf.calibrate(&validation, UNKNOWN_QUANTILE);
    Ok((clf, log.epochs))
}

/// The cross-set-up accuracy of a variant (see [`PostureVariant::cross_set_up_accuracy`]):
/// each fold's held-out set-up and accuracy.
pub fn cross_set_up(
    set_ups: &[SetUp],
    norm: PostureNormalisation,
    augmentation: Augmentation,
    seed: u64,
) -> Result<Vec<(String, f64)>> {
    use rayon::prelude::*;
    // the folds are independent: one per core (each seeded alike, so the figures do not depend
    // on the order they finish in)
    let fold = |(i, held_out): (usize, &SetUp)| -> Result<(String, f64)> {
        let others = || set_ups.iter().enumerate().filter(move |(k, _)| *k != i);
        let split = PostureSplit {
            train: others()
                .flat_map(|(_, u)| u.train.iter().cloned())
                .collect(),
            validation: others()
                .flat_map(|(_, u)| u.validation.iter().cloned())
                .collect(),
            test: vec![],
        };
        let (clf, _) = train_variant(&split, norm, augmentation, seed)?;
        // MSRDailyActivity3D alone has people lying: held out, its lying is not scored
        let trained: Vec<Posture> = Posture::ALL
            .into_iter()
            .filter(|p| split.train.iter().any(|s| s.posture == *p))
            .collect();
        let scored: Vec<PostureSample> = held_out
            .validation
            .iter()
            .filter(|s| trained.contains(&s.posture))
            .cloned()
            .collect();
        Ok((
            held_out.name.to_string(),
            confusion(&clf, &scored).summary().accuracy,
        ))
    };
    set_ups.par_iter().enumerate().map(fold).collect()
}

/// Runs the protocol: every variant trained, tested and checked; `progress` hears of each step
/// and each finished variant.
pub fn evaluate(
    data: SetUpData<'_>,
    seed: u64,
    command: &str,
    progress: &(dyn Fn(PostureProgress<'_>) + Sync),
) -> Result<PostureReport> {
    use rayon::prelude::*;
    let msr = data.msr;
    let pooled = pooled_split(data, PER_SEQUENCE);
    let split = &pooled.split;
    let cad_samples = &pooled.cad60_test_samples;
    let utd_samples = &pooled.utd_test_samples;
    let sbu_samples = &pooled.sbu_test_samples;
    // yaw copies are skipped where they cannot change the inputs (body_angles)
    let runs = PostureNormalisation::ALL
        .iter()
        .flat_map(|&n| [(n, Augmentation::None), (n, Augmentation::Yaw)])
        .chain(
            PostureNormalisation::ALL
                .iter()
                .map(|&n| (n, Augmentation::Camera)),
        )
        .filter(|(n, a)| n.sees_yaw() || *a != Augmentation::Yaw);
    // the variants are independent (each seeded alike): trained on every core, reported in order
    let runs: Vec<_> = runs.collect();
    let variants: Vec<PostureVariant> = runs
        .par_iter()
        .map(|&(norm, augmentation)| -> Result<PostureVariant> {
            let name = format!("{}{}", norm.name(), augmentation.suffix());
            progress(PostureProgress::Step(&format!("training {name}")));
            let (clf, epochs) = train_variant(split, norm, augmentation, seed)?;
            let val = confusion(&clf, &split.validation).summary().accuracy;
            let cross = if augmentation.may_ship() {
                progress(PostureProgress::Step(&format!(
                    "{name}: cross-set-up folds"
                )));
                cross_set_up(&pooled.set_ups, norm, augmentation, seed)?
            } else {
                vec![]
            };
            let cross_mean = cross.iter().map(|(_, a)| a).sum::<f64>() / cross.len().max(1) as f64;
            let msr_c = confusion(&clf, &split.test);
            let cad_c = confusion(&clf, cad_samples);
            let utd_c = confusion(&clf, utd_samples);
            let sbu_c = confusion(&clf, sbu_samples);
            progress(PostureProgress::Step(&format!("{name}: fall checks")));
            // the variants' own check runs the thesis's rule on the posture labels alone
            // (`eval --task falls` measures the detectors)
            let fr = falls::evaluate(
                msr,
                falls::PostureNet {
                    clf: &clf,
                    model: msr.skeleton_model,
                },
                FallSettings {
                    rule: FallRule::Thesis,
                    ..FallSettings::default()
                },
                &FALL_CHECK_SUBJECTS,
                FALL_CHECK_FALLS,
                seed,
            );
            let variant = PostureVariant {
                name,
                normalisation: norm,
                yaw_copies: if augmentation == Augmentation::Yaw {
                    YAW_COPIES
                } else {
                    0
                },
                augmentation,
                epochs,
                validation_accuracy: val,
                cross_set_up_accuracy: cross_mean,
                cross_set_up: cross,
                msr_test: msr_c.summary(),
                msr_confusion: msr_c,
                cad60: cad_c.summary(),
                cad60_confusion: cad_c,
                utd: utd_c.summary(),
                utd_confusion: utd_c,
                utd_calibration: calibration_report(&clf, utd_samples),
                sbu: sbu_c.summary(),
                sbu_confusion: sbu_c,
                sbu_calibration: calibration_report(&clf, sbu_samples),
                falls: fr,
                calibration: clf.calibration,
                msr_test_calibration: calibration_report(&clf, &split.test),
                cad60_calibration: calibration_report(&clf, cad_samples),
                cad60_stability: cad60_stability(
                    &pooled.cad60_test,
                    &clf,
                    carebridge_har::SkeletonModel::KinectV1_20,
                    FilterParams::default(),
                ),
            };
            progress(PostureProgress::VariantDone(&format!(
                "{}: validation {:.1} %, on an unseen set-up {:.1} %, MSR test {:.1} %, CAD-60 {:.1} %, falls {}/{}, false warnings {}/{}",
                variant.name,
                100.0 * val,
                100.0 * cross_mean,
                100.0 * variant.msr_test.accuracy,
                100.0 * variant.cad60.accuracy,
                variant.falls.warned,
                variant.falls.synthetic,
                variant.falls.false_warnings,
                variant.falls.real.len()
            )));
            Ok(variant)
        })
        .collect::<Result<_>>()?;
    let shipped = &variants[best_variant(&variants)];
    Ok(PostureReport {
        accuracy: shipped.msr_test.accuracy,
        macro_precision: shipped.msr_test.macro_precision,
        macro_recall: shipped.msr_test.macro_recall,
        shipped: shipped.name.clone(),
        command: command.to_string(),
        seed,
        samples: PostureSampleCounts {
            train: split.train.len(),
            validation: split.validation.len(),
            test: split.test.len(),
            cad60: cad_samples.len(),
            utd: utd_samples.len(),
            sbu: sbu_samples.len(),
        },
        variants,
    })
}

/// The best cross-set-up accuracy (a set-up the net was not trained on); ties go to the better
/// validation accuracy, then to fewer false warnings, then to the later variant. Chosen so in
/// session 18, after SBU showed that validation people of the training set-ups cannot see a
/// net that reads the camera's placement (EVALUATION.md).
fn best_variant(variants: &[PostureVariant]) -> usize {
    let key = |v: &PostureVariant| {
        (
            v.cross_set_up_accuracy,
            v.validation_accuracy,
            -(v.falls.false_warnings as f64),
        )
    };
    let mut best = 0;
    for (i, v) in variants
        .iter()
        .enumerate()
        .filter(|(_, v)| v.augmentation.may_ship())
    {
        if key(v) >= key(&variants[best]) {
            best = i;
        }
    }
    best
}

/// The variant shipped: the one the protocol chose (EVALUATION.md, "Posture across sensors";
/// a test checks the report agrees).
pub const SHIPPED: (PostureNormalisation, Augmentation) =
    (PostureNormalisation::BodyAngles, Augmentation::None);

/// The shipped net (chosen on validation accuracy, then false warnings: EVALUATION.md), trained
/// on the four set-ups' training people, with its MSRDailyActivity3D test figures and the
/// number of training samples.
pub fn train_shipped(
    data: SetUpData<'_>,
    seed: u64,
) -> Result<(PostureClassifier, Summary, usize)> {
    let split = pooled_split(data, PER_SEQUENCE).split;
    let (clf, _) = train_variant(&split, SHIPPED.0, SHIPPED.1, seed)?;
    let test = confusion(&clf, &split.test).summary();
    Ok((clf, test, split.train.len()))
}
