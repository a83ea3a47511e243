//! Skeleton, wearable and room on real recordings: UTD-MHAD's wearable read beside its skeleton
//! and kept by the generic format, the multimodal protocol (fusion above either modality, and
//! graceful when the skeleton is lost), and the room prior on CAD-60.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly on purpose

use carebridge_datasets::multimodal::{
    self, location, CalibrationData, CompleteExpert, FusionLevel, MultimodalReport,
    MultimodalSettings, TrainingData, LIVE_WINDOWS, METHODS,
};
use carebridge_datasets::protocol::Protocol;
use carebridge_datasets::readers::generic;
use carebridge_datasets::{Dataset, DatasetError, DatasetSpec};
use carebridge_har::activity::ActivityParams;
use carebridge_har::timebase::MODEL_FPS;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

fn data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data")
}

fn utd() -> &'static Dataset {
    static UTD: OnceLock<Dataset> = OnceLock::new();
    UTD.get_or_init(|| DatasetSpec::parse("utd", &data()).unwrap().read().unwrap())
}

#[test]
fn utd_mhad_carries_its_wearable_on_the_skeletons_clock_and_the_generic_format_keeps_it() {
    let d = utd();
    assert_eq!(d.recordings.len(), 861);
    let samples: usize = d
        .recordings
        .iter()
        .map(|r| r.wearables[0].samples.len())
        .sum();
    assert_eq!(samples, 155_638, "SOURCE.md: 155,638 inertial samples");
    for r in &d.recordings {
        assert_eq!(r.wearables.len(), 1, "{}", r.id);
        let action: u32 = r.extra["action_id"].parse().unwrap();
        let worn = if action <= 21 {
            "right_wrist"
        } else {
            "right_thigh"
        };
        assert_eq!(r.wearables[0].worn, worn, "{}", r.id);
        // both streams cover one interval: frames / real rate against samples / 50 Hz
        let skeleton_s = r.frames() as f64 / r.fps(d.fps);
        let inertial_s = r.wearables[0].samples.len() as f64 / 50.0;
        assert!(
            (skeleton_s - inertial_s).abs() < 0.05,
            "{}: {skeleton_s} s against {inertial_s} s",
            r.id
        );
    }
    // one subject through the generic format and back: every sample the same
    let mut one = d.clone();
    one.recordings.retain(|r| r.subject == "s3");
    let dir = tempfile::tempdir().unwrap();
    generic::write(&one, dir.path()).unwrap();
    let back = generic::read(dir.path()).unwrap();
    assert_eq!(back.recordings.len(), one.recordings.len());
    for (a, b) in back.recordings.iter().zip(&one.recordings) {
        assert_eq!(a.wearables, b.wearables, "{}", b.id);
        assert_eq!(a.fps(back.fps), b.fps(one.fps));
        // `t` is written at the recording's own rate, which the reader takes as its clock
        assert_eq!(a.frames(), b.frames(), "{}", b.id);
    }
}

/// UTD-MHAD's cross-subject protocol with `settings`.
fn cross_subject(settings: &MultimodalSettings) -> MultimodalReport {
    let d = utd().clone().at_rate(MODEL_FPS);
    multimodal::evaluate(&d, &Protocol::CrossSubject, settings, &|_| {}).unwrap()
}

/// The protocol with the default settings, run once for the tests that read it.
fn default_cross_subject() -> &'static MultimodalReport {
    static REPORT: OnceLock<MultimodalReport> = OnceLock::new();
    REPORT.get_or_init(|| cross_subject(&MultimodalSettings::default()))
}

#[test]
fn fusing_skeleton_and_wearable_beats_either_alone_and_survives_a_lost_skeleton() {
    let r = default_cross_subject();
    assert_eq!(r.tested, 430, "subjects 2, 4, 6, 8 are tested");
    let acc = |cond: usize, method: &str| {
        let k = METHODS.iter().position(|m| *m == method).unwrap();
        r.conditions[cond].methods[k].accuracy
    };
    let (skel, desc, iner, decision, feature) = (
        "skeleton (key poses)",
        "skeleton (sequence descriptor)",
        "inertial",
        "decision-level fusion",
        "feature-level fusion",
    );
    assert_eq!(r.conditions[0].condition.name, "both");
    assert!(
        acc(0, skel) > 0.75 && acc(0, iner) > 0.75,
        "each modality alone works"
    );
    assert!(acc(0, decision) > acc(0, skel).max(acc(0, iner)) + 0.02);
    assert!(acc(0, feature) > acc(0, desc).max(acc(0, iner)) + 0.02);
    // the skeleton lost for 30 % and 60 % of the frames, in runs of 1 to 3 s
    for (cond, share) in [(1, 0.3), (2, 0.6)] {
        let c = &r.conditions[cond];
        assert!(
            (c.condition.skeleton_lost - share).abs() < 0.05,
            "{:?}",
            c.condition
        );
        assert!(
            acc(cond, skel) < acc(0, skel) - 0.1,
            "the outage hurts the skeleton"
        );
        assert_eq!(acc(cond, iner), acc(0, iner), "and not the wearable");
        assert!(
            acc(cond, decision) > acc(cond, iner),
            "fused stays above the wearable alone"
        );
        assert!(acc(cond, decision) > acc(cond, skel));
    }
    assert!(
        acc(1, decision) >= acc(2, decision),
        "and degrades with the outage"
    );
    // no wearable: decision-level fusion is the skeleton's answer, on every recording
    let none = r
        .conditions
        .iter()
        .position(|c| !c.condition.inertial)
        .unwrap();
    assert_eq!(acc(none, iner), 0.0);
    assert_eq!(acc(none, decision), acc(none, skel));
    let k = METHODS.iter().position(|m| *m == decision).unwrap();
    assert_eq!(r.conditions[none].answered[k], 430);
    assert!(r.skeleton_weights.iter().all(|w| (0.0..=1.0).contains(w)));
    // the test subjects' live windows: calibrated on whole recordings the fused answers are
    // surer than they are right; calibrated on live windows they are about as sure as right
    let live = &r.live_windows[0];
    let (on_recordings, on_windows) = (&live[0], &live[1]);
    assert_eq!(on_recordings.calibrated_on, CalibrationData::Recordings);
    assert_eq!(on_windows.calibrated_on, LIVE_WINDOWS);
    assert!(on_recordings.windows > 2000, "{on_recordings:?}");
    assert!(
        on_recordings.mean_confidence > on_recordings.accuracy + 0.2,
        "{on_recordings:?}"
    );
    assert!(on_windows.ece < 0.1 && on_windows.ece < on_recordings.ece / 3.0);
    assert!(on_windows.wrong_above_0_9 * 4 < on_recordings.wrong_above_0_9);
}

#[test]
fn feature_level_fusion_chooses_its_complete_data_expert_in_the_fold_and_uses_it_on_whole_data() {
    let chosen = default_cross_subject();
    let never = cross_subject(&MultimodalSettings {
        complete_expert: CompleteExpert::Never,
        ..MultimodalSettings::default()
    });
    // the choice is made on the training subjects, and recorded with what it saw
    let kinds = &chosen.classifiers[0];
    let [by_dropout, by_whole] = kinds.whole_right_held_out.unwrap();
    // each of the 431 training recordings is held out once, and most are right either way
    assert!(
        (350..=431).contains(&by_whole) && (350..=431).contains(&by_dropout),
        "{kinds:?}"
    );
    assert_eq!(kinds.complete_expert, by_whole > by_dropout);
    assert_eq!(never.classifiers[0].whole_right_held_out, None);
    assert!(!never.classifiers[0].complete_expert);
    assert_eq!(
        never.classifiers[0].fused, kinds.fused,
        "the same C either way"
    );
    let feature = METHODS
        .iter()
        .position(|m| *m == "feature-level fusion")
        .unwrap();
    // the expert answers only recordings whose two streams are whole: with no wearable every
    // answer is the dropout-trained model's (with the skeleton lost for stretches, a short
    // recording that happened to lose no frame is whole, and the expert answers it)
    let none = chosen.conditions.len() - 1;
    assert_eq!(chosen.conditions[none].condition.name, "no wearable");
    assert_eq!(
        chosen.conditions[none].confusions[feature],
        never.conditions[none].confusions[feature]
    );
    for (a, b) in chosen.conditions.iter().zip(&never.conditions) {
        assert_eq!(a.condition, b.condition);
        assert_eq!(a.answered, b.answered, "{}", a.condition.name);
    }
    // and with both streams whole it answers, as well as its held-out subjects said it would
    assert!(
        kinds.complete_expert,
        "UTD-MHAD's held-out subjects prefer it: {kinds:?}"
    );
    let both = |r: &MultimodalReport| r.conditions[0].methods[feature].accuracy;
    assert_ne!(
        chosen.conditions[0].confusions[feature],
        never.conditions[0].confusions[feature]
    );
    assert!(
        both(chosen) >= both(&never),
        "{} against {}",
        both(chosen),
        both(&never)
    );
}

#[test]
fn models_trained_on_live_windows_answer_live_windows_right() {
    // subjects 1 and 3 train, 2 and 4 test (cross-subject on half the data, to keep it short)
    let mut d = utd().clone().at_rate(MODEL_FPS);
    d.recordings
        .retain(|r| ["s1", "s2", "s3", "s4"].contains(&r.subject.as_str()));
    let run = |training| {
        let s = MultimodalSettings {
            calibration: LIVE_WINDOWS,
            training,
            ..MultimodalSettings::default()
        };
        multimodal::evaluate(&d, &Protocol::CrossSubject, &s, &|_| {}).unwrap()
    };
    let recordings = run(TrainingData::Recordings);
    let windows = run(TrainingData::WithLiveWindows {
        window_s: 4.0,
        step_s: 0.5,
    });
    let live = |r: &multimodal::MultimodalReport| r.live_windows[0][1].clone();
    let (before, after) = (live(&recordings), live(&windows));
    assert_eq!(before.windows, after.windows);
    assert!(
        after.accuracy > before.accuracy + 0.1,
        "fused: {before:?} {after:?}"
    );
    assert!(
        after.wearable_alone_accuracy > before.wearable_alone_accuracy + 0.2,
        "the wearable alone: {before:?} {after:?}"
    );
    assert!(after.ece < 0.1, "{after:?}");
    // the whole recordings of the protocol still fuse above either stream alone
    let k = |m: &str| METHODS.iter().position(|x| *x == m).unwrap();
    let both = &windows.conditions[0].methods;
    assert!(
        both[k("decision-level fusion")].accuracy
            > both[k("skeleton (key poses)")]
                .accuracy
                .max(both[k("inertial")].accuracy)
    );
}

#[test]
fn the_fusion_chosen_per_case_answers_each_state_of_the_streams_as_its_training_subjects_chose() {
    let r = default_cross_subject();
    let k = |m: &str| METHODS.iter().position(|x| *x == m).unwrap();
    let (feature, decision, chosen, inertial) = (
        k("feature-level fusion"),
        k("decision-level fusion"),
        k("fusion chosen per case"),
        k("inertial"),
    );
    let routes = r.routes[0].as_ref().expect("four training subjects");
    let names: Vec<&str> = routes.cases.iter().map(|c| c.case.as_str()).collect();
    let conditions: Vec<&str> = r
        .conditions
        .iter()
        .map(|c| c.condition.name.as_str())
        .collect();
    assert_eq!(names, conditions, "one case per condition tested");
    for c in &routes.cases {
        // each of the 431 training recordings is held out once in every state
        assert_eq!(c.held_out, 431, "{c:?}");
        assert!(c.right.iter().all(|&n| n <= c.held_out && n > 300), "{c:?}");
        let by = if c.right[0] > c.right[1] {
            FusionLevel::Feature
        } else {
            FusionLevel::Decision
        };
        assert_eq!(c.answered_by, by, "{c:?}");
    }
    // with both streams whole, and with no wearable, every test recording is in one state: the
    // chosen fusion's answers are exactly the chosen one's
    for (cond, case) in [(0, &routes.cases[0]), (3, &routes.cases[3])] {
        let from = match case.answered_by {
            FusionLevel::Feature => feature,
            FusionLevel::Decision => decision,
        };
        assert_eq!(
            r.conditions[cond].confusions[chosen], r.conditions[cond].confusions[from],
            "{}",
            case.case
        );
    }
    // the held-out subjects prefer each fusion somewhere: feature-level with both whole,
    // decision-level with the skeleton lost for 60 % of the frames
    assert_eq!(routes.cases[0].answered_by, FusionLevel::Feature);
    assert_eq!(routes.cases[2].answered_by, FusionLevel::Decision);
    let acc = |cond: usize, m: usize| r.conditions[cond].methods[m].accuracy;
    assert!(acc(0, chosen) >= 0.95, "{}", acc(0, chosen));
    for cond in [1, 2] {
        assert!(
            acc(cond, chosen) > acc(cond, inertial),
            "{}: the skeleton partly lost, above the wearable alone",
            r.conditions[cond].condition.name
        );
    }
}

#[test]
fn the_multimodal_protocol_refuses_what_it_cannot_run() {
    let cad = DatasetSpec::parse("cad60", &data())
        .unwrap()
        .read()
        .unwrap();
    let e = multimodal::evaluate(
        &cad.clone().at_rate(MODEL_FPS),
        &Protocol::Loso,
        &MultimodalSettings::default(),
        &|_| {},
    )
    .unwrap_err();
    assert!(
        matches!(e, DatasetError::Protocol(ref m) if m.contains("no wearable")),
        "{e}"
    );
    let e = multimodal::evaluate(
        utd(),
        &Protocol::CrossSubject,
        &MultimodalSettings::default(),
        &|_| {},
    )
    .unwrap_err();
    assert!(e.to_string().contains("30 fps"), "{e}");
    let e = location::evaluate(
        &cad,
        &Protocol::Loso,
        &ActivityParams::improved(),
        "room",
        &|_| {},
    )
    .unwrap_err();
    assert!(e.to_string().contains("column 'room'"), "{e}");
}

#[test]
fn the_room_prior_on_pooled_cad60_is_learned_inside_the_folds() {
    let cad = DatasetSpec::parse("cad60", &data())
        .unwrap()
        .read()
        .unwrap()
        .at_rate(MODEL_FPS);
    let r = location::evaluate(
        &cad,
        &Protocol::Loso,
        &ActivityParams::improved(),
        "environment",
        &|_| {},
    )
    .unwrap();
    // 12 activities with a room, each recording tested once in each of its rooms
    assert_eq!(r.confusion_without.classes.len(), 12);
    assert_eq!(
        r.tested, 92,
        "environments.csv lists 92 (room, recording) pairs"
    );
    assert_eq!(r.strengths.len(), 4);
    assert!(r.without.accuracy > 0.8);
    // the prior never makes the pooled answer much worse (EVALUATION.md: it adds nothing here)
    assert!(
        r.with.accuracy >= r.without.accuracy - 0.02,
        "{:?} {:?}",
        r.with,
        r.without
    );
    // the live windows: 4 s every 2 s of each test recording, in each of its rooms
    assert!(r.windows_tested > 10 * r.tested, "{}", r.windows_tested);
    let (alone, with) = (r.windows_without.unwrap(), r.windows_with.unwrap());
    assert!(with.accuracy >= alone.accuracy - 0.02, "{with:?} {alone:?}");
    assert!(r.sharpness.iter().all(Option::is_some), "votes calibrated");
}

/// The shipped configuration (an open set on 4 s segments) carries its room prior in the
/// model: the five rooms, the activities of no room as likely in each, the strength chosen on
/// held-out training subjects; and a column without rooms is refused by name.
#[test]
fn an_activity_model_trained_with_rooms_carries_its_prior() {
    use carebridge_datasets::evaluate::rooms::train_with_rooms;
    use carebridge_har::activity::OpenSetChoice;
    let cad = DatasetSpec::parse("cad60", &data())
        .unwrap()
        .read()
        .unwrap()
        .at_rate(MODEL_FPS);
    let recs: Vec<&carebridge_datasets::Recording> = cad.recordings.iter().collect();
    let mut classes: Vec<String> = recs.iter().map(|r| r.label.clone()).collect();
    classes.sort();
    classes.dedup();
    // the shipped model's settings (README: `train --dataset cad60 --k 4 --open-set segments:120`)
    let params = ActivityParams {
        clusters: carebridge_har::activity::ClusterChoice::Fixed { k: 4 },
        open_set: OpenSetChoice::Segments { frames: 120 },
        ..ActivityParams::improved()
    };
    let e = train_with_rooms(&params, &recs, &classes, "room").unwrap_err();
    assert!(e.to_string().contains("column 'room'"), "{e}");
    let m = train_with_rooms(&params, &recs, &classes, "environment").unwrap();
    assert!(m.open_set.is_some());
    let room = m.room.as_ref().unwrap();
    assert!(room.calibration.is_none(), "the open set's probabilities");
    let rooms: Vec<&str> = room.prior.rooms().collect();
    assert_eq!(
        rooms,
        ["bathroom", "bedroom", "kitchen", "livingroom", "office"]
    );
    let still = classes.iter().position(|c| c == "still").unwrap();
    for r in &rooms {
        let d = room.prior.room(r).unwrap();
        assert!((d[still] - 1.0 / classes.len() as f64).abs() < 1e-12, "{r}");
    }
    let brushing = classes.iter().position(|c| c == "brushing teeth").unwrap();
    assert!(
        room.prior.room("bathroom").unwrap()[brushing]
            > room.prior.room("kitchen").unwrap()[brushing]
    );
    assert!(carebridge_har::fusion::location::STRENGTH_GRID.contains(&room.strength));
}

#[test]
fn the_trained_model_fuses_live_windows_and_answers_from_either_stream_alone() {
    use carebridge_datasets::multimodal::train_model;
    use carebridge_har::fusion::SkeletonPart;
    let d = utd().clone().at_rate(MODEL_FPS);
    let mut train = d.clone();
    train
        .recordings
        .retain(|r| ["s1", "s3", "s5", "s7"].contains(&r.subject.as_str()));
    let model = train_model(&train, &MultimodalSettings::default()).unwrap();
    assert_eq!(model.classes.len(), 27);
    assert_eq!(
        model.worn, "right_wrist",
        "21 of 27 actions are worn on the wrist"
    );
    let (mut both, mut skeleton, mut inertial, mut n) = (0, 0, 0, 0);
    for r in d.recordings.iter().filter(|r| r.subject == "s2") {
        let label = model.classes.iter().position(|c| *c == r.label).unwrap();
        let part = SkeletonPart {
            frames: &r.bodies[0],
            coverage: 1.0,
        };
        let samples = r.wearables[0].samples.as_slice();
        let f = model.decide(Some(part), Some(samples)).unwrap();
        assert_eq!(f.modalities.name(), "skeleton+inertial");
        assert!((f.probabilities.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        let s = model.decide(Some(part), None).unwrap();
        assert_eq!(s.modalities.name(), "skeleton");
        let i = model.decide(None, Some(samples)).unwrap();
        assert_eq!(i.modalities.name(), "inertial");
        both += usize::from(f.class == label);
        skeleton += usize::from(s.class == label);
        inertial += usize::from(i.class == label);
        n += 1;
    }
    assert!(n > 100);
    assert!(
        both > skeleton.max(inertial),
        "{both} {skeleton} {inertial} of {n}"
    );
    assert!(
        model.decide(None, None).is_err(),
        "nothing to go on is an error"
    );
}
