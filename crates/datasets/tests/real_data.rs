//! Readers on the real files of ../shared/data, fall checks on real recordings, the open set on
//! CAD-60, and a small end-to-end train-then-evaluate through the generic format.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly on purpose

use carebridge_datasets::evaluate::{self, Method, Selection};
use carebridge_datasets::falls;
use carebridge_datasets::modelfile::{
    ModelFile, ModelFileIo, Payload, TrainedOn, FORMAT, FORMAT_VERSION,
};
use carebridge_datasets::posture_data::{msr_split, yaw_augment};
use carebridge_datasets::protocol::Protocol;
use carebridge_datasets::readers::{cad60, generic, msr, read_text, sbu};
use carebridge_datasets::{Dataset, DatasetSpec};
use carebridge_har::activity::{ActivityParams, OpenSetChoice};
use carebridge_har::fall::{FallEvent, FallRule, FallSettings};
use carebridge_har::normalize::PostureNormalisation;
use carebridge_har::posture::net::RpropParams;
use carebridge_har::posture::PostureClassifier;
use carebridge_har::synth::{synthesize_fall, FallSynthParams};
use carebridge_har::SkeletonModel;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

fn data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data")
}

fn msr_data() -> &'static Dataset {
    static MSR: OnceLock<Dataset> = OnceLock::new();
    MSR.get_or_init(|| msr::read(&data().join("MSRDailyActivity3D")).unwrap())
}

fn cad_data() -> &'static Dataset {
    static CAD: OnceLock<Dataset> = OnceLock::new();
    CAD.get_or_init(|| cad60::read(&data().join("CAD-60")).unwrap())
}

#[test]
fn cad60_has_68_sequences_and_80312_frames_of_15_joints() {
    let d = cad_data();
    assert_eq!(d.recordings.len(), 68);
    assert_eq!(d.total_frames(), 80_312);
    assert_eq!(d.subjects().len(), 4);
    assert_eq!(d.classes().len(), 14, "12 activities + still + random");
    let r = &d.recordings[0];
    assert_eq!(r.bodies[0][0].joints().len(), 15);
    // millimetres became metres: people stand 1.4 to 3.8 m from the camera
    let z = r.bodies[0][0].joints()[2][2];
    assert!((1.4..3.8).contains(&z), "torso depth {z}");
    // environments: 60 sequences belong to at least one
    let with_env = d
        .recordings
        .iter()
        .filter(|r| !r.extra["environment"].is_empty())
        .count();
    assert_eq!(with_env, 60);
}

#[test]
fn msr_has_320_sequences_and_61344_frames_of_20_joints() {
    let d = msr_data();
    assert_eq!(d.recordings.len(), 320);
    assert_eq!(d.total_frames(), 61_344);
    assert_eq!(d.classes().len(), 16);
    assert_eq!(d.subjects().len(), 10);
    assert!(d.recordings.iter().all(|r| r.bodies[0]
        .iter()
        .all(|s| s.model() == SkeletonModel::KinectV1_20)));
}

#[test]
fn sbu_has_282_two_person_sequences_and_6822_frames() {
    let d = sbu::read(&data().join("SBU-Kinect-Interaction")).unwrap();
    assert_eq!(d.recordings.len(), 282);
    assert_eq!(d.total_frames(), 6_822);
    assert!(d.recordings.iter().all(|r| r.bodies.len() == 2));
    assert!(
        d.recordings.iter().all(|r| !r.extra["fold"].is_empty()),
        "every set is in a fold"
    );
    let per_class = |c: &str| d.recordings.iter().filter(|r| r.label == c).count();
    assert_eq!(per_class("approaching"), 42);
    assert_eq!(per_class("shaking hands"), 18);
    // y points up after conversion: the head is above the feet
    let s = &d.recordings[0].bodies[0][0];
    assert!(s.joints()[0][1] > s.joints()[14][1]);
}

#[test]
fn a_bad_line_names_the_file_and_line() {
    let path = Path::new("x.txt");
    let err = cad60::parse_sequence(path, "1,2,3,\nEND\n")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("x.txt, line 1") && err.contains("171"),
        "{err}"
    );
    let err = msr::parse_sequence(path, "1 1 0.1 0.2 abc\n")
        .unwrap_err()
        .to_string();
    assert!(err.contains("line 1") && err.contains("abc"), "{err}");
    assert!(read_text(Path::new("/nonexistent/file.txt.xz")).is_err());
    let err = DatasetSpec::parse("kinetics", &data())
        .unwrap_err()
        .to_string();
    assert!(err.contains("unknown dataset 'kinetics'"), "{err}");
}

/// MSRDailyActivity3D's subjects do "sit still" twice, seated on the sofa and standing: its
/// posture samples say so, and every body agrees (its pelvis's height above the lower ankle,
/// over the leg's length, one of the body angles: under 0.8 for each seated sample, over it for
/// each standing one). Until session 27 both repetitions were labelled sitting.
#[test]
fn msr_sit_still_is_done_seated_once_and_standing_once() {
    use carebridge_datasets::posture_data::msr_sits;
    use carebridge_har::normalize::body_angles;
    use carebridge_har::posture::Posture;
    let split = msr_split(msr_data(), 10);
    let samples: Vec<_> = split
        .train
        .iter()
        .chain(&split.validation)
        .chain(&split.test)
        .collect();
    let pelvis = |s: &carebridge_har::posture::PostureSample| {
        body_angles(&s.skeleton.convert(SkeletonModel::KinectV1_20))[10]
    };
    let seated: Vec<f64> = samples
        .iter()
        .filter(|s| s.posture == Posture::Sitting)
        .map(|s| pelvis(s))
        .collect();
    assert_eq!(
        seated.len(),
        10 * 10,
        "one repetition of ten subjects, ten frames each"
    );
    assert!(seated.iter().all(|&h| h < 0.8), "{seated:?}");
    // the standing repetition beside the walkers (two each), every one of its bodies upright
    let standing = samples
        .iter()
        .filter(|s| s.posture == Posture::Standing)
        .count();
    assert_eq!(standing, 2 * 10 * 10 + 10 * 10);
    for r in msr_data()
        .recordings
        .iter()
        .filter(|r| r.label == "sit still" && !msr_sits(&r.id))
    {
        let n = r.bodies[0].len();
        for f in [n / 5, n / 2, 4 * n / 5] {
            let h = body_angles(&r.bodies[0][f].convert(SkeletonModel::KinectV1_20))[10];
            assert!(h > 0.8, "{} frame {f}: {h}", r.id);
        }
    }
}

/// The posture net trained as shipped (thesis normalisation, yaw-augmented) on subjects 1-5.
fn posture_net() -> PostureClassifier {
    let split = msr_split(msr_data(), 10);
    let train = yaw_augment(&split.train, 8, 10);
    let val = yaw_augment(&split.validation, 8, 11);
    PostureClassifier::train(
        PostureNormalisation::Thesis,
        &train,
        &val,
        &RpropParams {
            seed: 10,
            ..RpropParams::default()
        },
    )
    .unwrap()
    .0
}

#[test]
fn synthesised_falls_warn_and_real_lie_downs_and_sit_downs_do_not() {
    let msr = msr_data();
    let clf = posture_net();
    let thesis = FallSettings {
        rule: FallRule::Thesis,
        ..FallSettings::default()
    };
    let net = falls::PostureNet {
        clf: &clf,
        model: msr.skeleton_model,
    };
    let report = falls::evaluate(
        msr,
        net,
        thesis,
        &["s06", "s07", "s08", "s09", "s10"],
        10,
        10,
    );
    assert_eq!(report.synthetic, 10);
    eprintln!(
        "falls warned {}/{}, false warnings {}",
        report.warned, report.synthetic, report.false_warnings
    );
    assert!(
        report.warned >= 7,
        "only {} of 10 synthesised falls warned",
        report.warned
    );
    assert!(
        report.max_latency_s < 2.0,
        "warning came {} s after the fall began",
        report.max_latency_s
    );
    let lie_downs: Vec<_> = report
        .real
        .iter()
        .filter(|r| r.activity == "lie down on sofa")
        .collect();
    let sit_downs: Vec<_> = report
        .real
        .iter()
        .filter(|r| r.activity == "sit down")
        .collect();
    assert_eq!(lie_downs.len(), 20);
    assert_eq!(sit_downs.len(), 20);
    let false_lie = lie_downs.iter().filter(|r| r.warned).count();
    let false_sit = sit_downs.iter().filter(|r| r.warned).count();
    // the thesis's rule (lying within 2 s of standing) takes a brisk lie-down on the sofa for a
    // fall now and then: 2 of 20 since the net learns MSRDailyActivity3D's standing "sit still"
    // people as standing (0 of 20 with session 26's labels, which called them sitting)
    assert!(
        false_lie <= 2 && false_sit == 0,
        "false warnings: {false_lie} lie-downs, {false_sit} sit-downs"
    );
    // the default rule (heights above the learnt floor) raises none on the same recordings
    let geometric = falls::evaluate(
        msr,
        net,
        FallSettings::default(),
        &["s06", "s07", "s08", "s09", "s10"],
        10,
        10,
    );
    let warned: Vec<_> = geometric
        .real
        .iter()
        .filter(|r| r.warned && (r.activity == "lie down on sofa" || r.activity == "sit down"))
        .map(|r| &r.id)
        .collect();
    assert!(warned.is_empty(), "the default rule warned on {warned:?}");
    // one fall, step by step: a warning within 2 s of the fall's start, an emergency after 10 s
    let walk = msr
        .recordings
        .iter()
        .find(|r| r.label == "walk" && r.subject == "s08")
        .unwrap();
    let lie = msr
        .recordings
        .iter()
        .find(|r| r.label == "lie down on sofa" && r.subject == "s08")
        .unwrap();
    let n = lie.frames();
    let fall = synthesize_fall(
        &walk.bodies[0][..60],
        &lie.bodies[0][n * 85 / 100..],
        &FallSynthParams::default(),
        3,
    )
    .unwrap();
    let events = falls::detect(net, thesis, &fall.frames);
    let warning = events.iter().find_map(|e| match e {
        FallEvent::Warning { t, .. } => Some(*t),
        _ => None,
    });
    let w = warning.expect("the fall raised no warning");
    assert!(
        w > fall.fall_start_s && w < fall.fall_start_s + 2.0,
        "warning at {w}"
    );
    assert!(
        events
            .iter()
            .any(|e| matches!(e, FallEvent::Emergency { t, .. } if *t > w + 10.0)),
        "{events:?}"
    );
}

#[test]
fn train_then_evaluate_end_to_end_through_the_generic_format() {
    // the bathroom of CAD-60, written in the generic format, read back, evaluated leave-one-subject-out
    let cad = cad_data();
    let mut subset = cad.clone();
    subset
        .recordings
        .retain(|r| r.extra["environment"].split(';').any(|e| e == "bathroom"));
    assert_eq!(subset.recordings.len(), 16);
    let dir = tempfile::tempdir().unwrap();
    generic::write(&subset, dir.path()).unwrap();
    let back = generic::read(dir.path()).unwrap();
    assert_eq!(back.recordings.len(), 16);
    assert_eq!(back.total_frames(), subset.total_frames());
    let a = back.recordings[3].bodies[0][10].joints()[5];
    let b = subset.recordings[3].bodies[0][10].joints()[5];
    assert!((0..3).all(|k| (a[k] - b[k]).abs() < 1e-4));
    let method = Method::Activity {
        params: ActivityParams::improved(),
    };
    let quiet = |_: &str| {};
    let run_loso = || {
        evaluate::run(
            &back.recordings,
            &Protocol::Loso,
            &method,
            Selection::Fixed,
            None,
            10,
            &quiet,
        )
        .unwrap()
    };
    let run = run_loso();
    assert_eq!(run.groups[0].folds.len(), 4);
    assert_eq!(run.confusion.total(), 16);
    // three activities: chance is 33 %; the method must do far better
    assert!(
        run.summary.accuracy >= 0.6,
        "accuracy {}",
        run.summary.accuracy
    );
    // deterministic for a seed
    assert_eq!(run, run_loso());
    // a model file round-trips, and says which skeletons it is for
    let refs: Vec<_> = back.recordings.iter().collect();
    let classes = back.classes();
    let trained = evaluate::train(&method, &refs, &classes).unwrap();
    let evaluate::Trained::Activity(model) = trained else {
        panic!("one body gives an activity model")
    };
    let file = ModelFile {
        format: FORMAT.into(),
        format_version: FORMAT_VERSION,
        version: "test".into(),
        skeleton_model: back.skeleton_model,
        command: "test".into(),
        trained_on: TrainedOn {
            dataset: back.name.clone(),
            samples: 16,
            subjects: back.subjects(),
            classes,
        },
        metrics: serde_json::Value::Null,
        payload: Payload::Activity(model.clone()),
    };
    let path = dir.path().join("model.json");
    file.save(&path).unwrap();
    let loaded = ModelFile::load(&path).unwrap();
    let Payload::Activity(ref m2) = loaded.payload else {
        panic!("kind changed")
    };
    let r = &back.recordings[0];
    assert_eq!(
        model.classify(&r.bodies).unwrap(),
        m2.classify(&r.bodies).unwrap()
    );
    assert!(loaded
        .check_skeleton(SkeletonModel::KinectV1_20)
        .unwrap_err()
        .contains("nite15"));
    std::fs::write(
        &path,
        r#"{"format":"carebridge-model","format_version":99}"#,
    )
    .unwrap();
    assert!(ModelFile::load(&path)
        .unwrap_err()
        .to_string()
        .contains("version 99"));
}

#[test]
fn a_class_left_out_of_training_comes_back_unknown_and_known_ones_keep_their_answers() {
    let office: Vec<carebridge_datasets::Recording> = cad_data()
        .recordings
        .iter()
        .filter(|r| {
            r.extra
                .get("environment")
                .is_some_and(|e| e.contains("office"))
        })
        .cloned()
        .collect();
    let method = Method::Activity {
        params: ActivityParams {
            open_set: OpenSetChoice::Segments { frames: 120 },
            ..ActivityParams::improved()
        },
    };
    let r = carebridge_datasets::open_set::evaluate(&office, &method, None, &|_| {}).unwrap();
    let left = |class: &str| r.left_out.iter().find(|l| l.class == class).unwrap();
    let computer = left("working on computer");
    assert_eq!((computer.unknown, computer.tested), (4, 4), "{r:#?}");
    assert!(computer.auroc.unwrap() > 0.95, "{computer:?}");
    // drinking and phoning look alike: leaving one out, it is taken for the other, not unknown
    assert_eq!(left("drinking water").unknown, 0, "{r:#?}");
    assert_eq!(r.known_unknown, 0, "no known sample withheld: {r:#?}");
    let c = &r.confidence;
    assert_eq!((c.tested, c.unknown), (16, 0), "{c:?}");
    assert!(c.distinct >= 5, "the confidence varies: {c:?}");
    assert!(c.mean_right > c.mean_wrong || c.mean_wrong == 0.0, "{c:?}");
    let md = carebridge_datasets::open_set::markdown(&r);
    assert!(
        md.contains("| all | working on computer | 4/4 | 1.00 |"),
        "{md}"
    );
}

#[test]
fn the_posture_net_trained_on_msr_holds_on_utd_mhads_people_and_sensor() {
    let utd = DatasetSpec::parse("utd", &data()).unwrap().read().unwrap();
    let samples = carebridge_datasets::posture_data::utd_samples(&utd, 3);
    let count =
        |p: carebridge_har::posture::Posture| samples.iter().filter(|s| s.posture == p).count();
    let (standing, sitting) = (
        count(carebridge_har::posture::Posture::Standing),
        count(carebridge_har::posture::Posture::Sitting),
    );
    assert!(
        standing > 1500 && sitting > 150,
        "{standing} standing, {sitting} sitting"
    );
    assert_eq!(count(carebridge_har::posture::Posture::Lying), 0);
    let net = posture_net();
    for want in [
        carebridge_har::posture::Posture::Standing,
        carebridge_har::posture::Posture::Sitting,
    ] {
        let of: Vec<_> = samples.iter().filter(|s| s.posture == want).collect();
        let right = of
            .iter()
            .filter(|s| net.classify(&s.skeleton).0 == want)
            .count();
        let recall = right as f64 / of.len() as f64;
        assert!(recall > 0.8, "{want:?}: {right}/{}", of.len());
    }
}

#[test]
fn sbus_posture_samples_are_every_person_standing_three_times_a_recording() {
    let sbu = DatasetSpec::parse("sbu", &data()).unwrap().read().unwrap();
    let samples = carebridge_datasets::posture_data::sbu_samples(&sbu, 3);
    assert_eq!(samples.len(), sbu.recordings.len() * 2 * 3);
    assert!(samples
        .iter()
        .all(|s| s.posture == carebridge_har::posture::Posture::Standing));
    // the two people of a frame are both there, and they are two different skeletons
    assert_ne!(samples[0].skeleton, samples[1].skeleton);
    assert_eq!(samples[0].skeleton.model(), samples[1].skeleton.model());
}

/// Issue 16, sensor independence: models work at `MODEL_FPS`, and a recording from a sensor at
/// another rate is brought to it first. A CAD-60 recording taken down to 15 fps (SBU's sensor's
/// rate) and brought back to 30 gets the original's answer for at least 9 in 10 held-out
/// recordings of two environments (measured: 9 of 10; the one that changes sits between two
/// close activities). Fed at 15 fps as if it were 30, these recordings also keep their answers
/// (10 of 10): on CAD-60 the rate barely matters, and what the conversion buys is measured on
/// SBU (EVALUATION.md: 0.848 at its own 15 fps, 0.883 at 30).
#[test]
fn a_recording_at_another_frame_rate_gets_the_same_answer() {
    use carebridge_har::timebase::{resample, MODEL_FPS};
    let d = cad_data();
    let params = ActivityParams::improved();
    let mut same = 0;
    let mut same_raw = 0;
    let mut tested = 0;
    for env in ["kitchen", "office"] {
        let in_env: Vec<&carebridge_datasets::Recording> = d
            .recordings
            .iter()
            .filter(|r| r.extra["environment"].split(';').any(|e| e == env))
            .collect();
        let mut classes: Vec<String> = in_env.iter().map(|r| r.label.clone()).collect();
        classes.sort();
        classes.dedup();
        let (test, train): (Vec<_>, Vec<_>) = in_env.iter().partition(|r| r.subject == "data4");
        let model =
            evaluate::train(&Method::Activity { params }, &train, &classes).expect("trains");
        for r in test {
            let at15: Vec<_> = r.bodies.iter().map(|b| resample(b, 30.0, 15.0)).collect();
            let back: Vec<_> = at15.iter().map(|b| resample(b, 15.0, MODEL_FPS)).collect();
            let original = model.classify(r).unwrap().label;
            // every other frame is now interpolated: the check is not of the same frames
            assert_ne!(back[0], r.bodies[0]);
            let mut converted = (*r).clone();
            converted.bodies = back;
            let mut raw = (*r).clone();
            raw.bodies = at15;
            tested += 1;
            same += usize::from(model.classify(&converted).unwrap().label == original);
            same_raw += usize::from(model.classify(&raw).unwrap().label == original);
        }
    }
    assert!(tested >= 8, "{tested} held-out recordings");
    eprintln!("same answers: {same} of {tested} resampled, {same_raw} unconverted");
    assert!(
        10 * same >= 9 * tested,
        "resampled to the model's rate: {same} of {tested} answers the same"
    );
}

#[test]
fn the_posture_net_learns_from_four_set_ups_and_is_tested_on_their_other_people() {
    use carebridge_datasets::posture_data::{pooled_split, SetUpData};
    let read = |n: &str| DatasetSpec::parse(n, &data()).unwrap().read().unwrap();
    let (cad, utd, sbu) = (read("cad60"), read("utd"), read("sbu"));
    let p = pooled_split(
        SetUpData {
            msr: msr_data(),
            cad60: &cad,
            utd: &utd,
            sbu: &sbu,
        },
        10,
    );
    let names: Vec<&str> = p.set_ups.iter().map(|u| u.name).collect();
    assert_eq!(
        names,
        [
            "MSRDailyActivity3D",
            "CAD-60",
            "UTD-MHAD",
            "SBU Kinect Interaction"
        ]
    );
    let train: usize = p.set_ups.iter().map(|u| u.train.len()).sum();
    assert_eq!(train, p.split.train.len());
    // UTD-MHAD's training share is about MSRDailyActivity3D's, not ten times it
    assert!(
        p.set_ups[2].train.len() <= p.set_ups[0].train.len(),
        "{}",
        p.set_ups[2].train.len()
    );
    let subjects: std::collections::BTreeSet<&str> = p
        .cad60_test
        .recordings
        .iter()
        .map(|r| r.subject.as_str())
        .collect();
    assert_eq!(subjects.into_iter().collect::<Vec<_>>(), ["data3", "data4"]);
    // 12 UTD-MHAD test recordings per subject and action kept: 4 subjects of 8
    assert!(p.utd_test_samples.len() * 2 < 2394 + 10 && p.utd_test_samples.len() * 2 > 2394 - 10);
    assert!(p.sbu_test_samples.len() < 1692 && !p.sbu_test_samples.is_empty());
}

#[test]
fn the_shipped_posture_net_is_the_variant_its_report_chose() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let report: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root.join("evaluation/posture/report.json")).unwrap(),
    )
    .unwrap();
    let (norm, augmentation) = carebridge_datasets::posture_eval::SHIPPED;
    let name = format!("{}{}", norm.name(), augmentation.suffix());
    assert_eq!(report["shipped"], name.as_str());
    use carebridge_datasets::modelfile::{ModelFile, ModelFileIo};
    let file = ModelFile::load(&root.join("models/posture.json.xz")).unwrap();
    assert!(file.version.contains(norm.name()), "{}", file.version);
}
