//! The `carebridge` binary's train and eval commands, run as a user would.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly on purpose

use carebridge_datasets::readers::{cad60, generic};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data")
}

fn carebridge(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_carebridge"))
        .args(args)
        .env("CAREBRIDGE_DATA", data())
        .output()
        .expect("the binary runs")
}

fn report_json(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// CAD-60's kitchen in the generic format.
fn kitchen(dir: &Path) -> String {
    let mut d = cad60::read(&data().join("CAD-60")).unwrap();
    d.recordings
        .retain(|r| r.extra["environment"].split(';').any(|e| e == "kitchen"));
    generic::write(&d, dir).unwrap();
    format!("generic:{}", dir.display())
}

#[test]
fn unknown_datasets_bad_paths_and_protocols_fail_with_a_clear_message() {
    let out = tempfile::tempdir().unwrap();
    let report = out.path().join("r");
    let r = report.to_str().unwrap();
    let o = carebridge(&["eval", "--dataset", "kinetics", "--report", r]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("unknown dataset 'kinetics'"),
        "{}",
        stderr(&o)
    );
    let o = carebridge(&[
        "eval",
        "--dataset",
        "generic:/no/such/folder",
        "--report",
        r,
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("/no/such/folder"), "{}", stderr(&o));
    let o = carebridge(&[
        "eval",
        "--dataset",
        "cad60",
        "--protocol",
        "holdout",
        "--report",
        r,
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("unknown protocol 'holdout'"),
        "{}",
        stderr(&o)
    );
    // a --relabel that a task would ignore is refused, one that it applies is checked
    let o = carebridge(&[
        "eval",
        "--task",
        "falls",
        "--dataset",
        "msr",
        "--relabel",
        "drink=d",
        "--report",
        r,
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("not to --task falls"), "{}", stderr(&o));
    let o = carebridge(&[
        "eval",
        "--task",
        "open-set",
        "--dataset",
        "cad60",
        "--relabel",
        "juggling=j",
        "--report",
        r,
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("has no class 'juggling'"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn train_is_deterministic_and_a_model_answers_another_sensors_skeletons() {
    let tmp = tempfile::tempdir().unwrap();
    let ds = kitchen(&tmp.path().join("kitchen"));
    let a = tmp.path().join("a.json");
    let b = tmp.path().join("b.json");
    for out in [&a, &b] {
        let o = carebridge(&[
            "train",
            "--dataset",
            &ds,
            "--seed",
            "3",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let (ta, tb) = (
        std::fs::read_to_string(&a).unwrap(),
        std::fs::read_to_string(&b).unwrap(),
    );
    // same seed, same model (the command line differs only in the output path)
    let strip = |t: &str| {
        t.replace(a.to_str().unwrap(), "")
            .replace(b.to_str().unwrap(), "")
    };
    assert_eq!(strip(&ta), strip(&tb));
    let v: serde_json::Value = serde_json::from_str(&ta).unwrap();
    assert_eq!(v["format"], "carebridge-model");
    assert_eq!(v["skeleton_model"], "nite15");
    assert_eq!(v["trained_on"]["classes"].as_array().unwrap().len(), 4);
    // the model tested on its own training data recognises it
    let report = tmp.path().join("self");
    let o = carebridge(&[
        "eval",
        "--dataset",
        &ds,
        "--model",
        a.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value = report_json(&report);
    assert!(r["accuracy"].as_f64().unwrap() > 0.9, "{r}");
    // on Kinect v1 skeletons (MSRDailyActivity3D) it answers through the skeleton conversion,
    // for the class the two datasets share under one name
    let o = carebridge(&[
        "eval",
        "--dataset",
        "msr",
        "--relabel",
        "drink=drinking water",
        "--model",
        a.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value = report_json(&report);
    assert_eq!(
        r["skeleton"], "kinect_v1_20 converted to the model's nite15",
        "{r}"
    );
    assert_eq!(
        (r["tested"].as_u64(), r["skipped"].as_u64()),
        (Some(20), Some(0))
    );
    // a class the dataset does not have is named
    let o = carebridge(&[
        "eval",
        "--dataset",
        "msr",
        "--relabel",
        "juggling=drinking water",
        "--model",
        a.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("has no class 'juggling'"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn eval_on_a_generic_dataset_writes_the_report_folder() {
    let tmp = tempfile::tempdir().unwrap();
    let ds = kitchen(&tmp.path().join("kitchen"));
    let report = tmp.path().join("report");
    let o = carebridge(&[
        "eval",
        "--no-select",
        "--dataset",
        &ds,
        "--protocol",
        "loso",
        "--report",
        report.to_str().unwrap(),
        "--frames-curve",
        "100",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value = report_json(&report);
    for key in ["accuracy", "macro_precision", "macro_recall"] {
        let v = r[key].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&v), "{key} = {v}");
    }
    assert!(
        r["accuracy"].as_f64().unwrap() > 0.5,
        "kitchen accuracy {}",
        r["accuracy"]
    );
    assert_eq!(r["run"]["groups"][0]["folds"].as_array().unwrap().len(), 4);
    // the defaults' K ensemble, fixed K and dynamic K, each at 100 frames and on the whole
    // samples
    let curves = r["frames_needed"].as_array().unwrap();
    assert_eq!(curves.len(), 3);
    assert!(
        curves[1]["k"].as_str().unwrap().contains("fixed K=4"),
        "{curves:?}"
    );
    assert!(
        curves[2]["k"].as_str().unwrap().contains("dynamic"),
        "{curves:?}"
    );
    for c in curves {
        assert_eq!(c["points"].as_array().unwrap().len(), 2, "{c}");
    }
    assert!(std::fs::read_to_string(report.join("report.md"))
        .unwrap()
        .contains("90 % of the whole-sequence accuracy"));
    for f in ["report.md", "confusion.svg", "frames-needed.svg"] {
        let text = std::fs::read_to_string(report.join(f)).unwrap();
        assert!(!text.is_empty(), "{f} is empty");
    }
    assert!(std::fs::read_to_string(report.join("confusion.svg"))
        .unwrap()
        .starts_with("<svg"));
}

#[test]
fn in_fold_selection_works_on_a_tiny_dataset() {
    // two persons' bathroom: each training fold has one person, too few for leave-one-out inside
    let tmp = tempfile::tempdir().unwrap();
    let mut d = cad60::read(&data().join("CAD-60")).unwrap();
    d.recordings.retain(|r| {
        r.extra["environment"].split(';').any(|e| e == "bathroom")
            && (r.subject == "data1" || r.subject == "data2")
    });
    let dir = tmp.path().join("tiny");
    generic::write(&d, &dir).unwrap();
    let report = tmp.path().join("report");
    let ds = format!("generic:{}", dir.display());
    let o = carebridge(&[
        "eval",
        "--dataset",
        &ds,
        "--protocol",
        "loso",
        "--report",
        report.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value = report_json(&report);
    let folds = r["run"]["groups"][0]["folds"].as_array().unwrap();
    assert_eq!(folds.len(), 2);
    assert!(folds.iter().all(|f| f["chosen"].is_string()), "{folds:?}");
}

/// MSRDailyActivity3D's test people in the generic format, as someone who recorded falls
/// would bring them: falls synthesised from their real frames, each marked with its impact in
/// `fall_t` (one marked early and one late, as a careless annotator might), and real
/// recordings with no fall, unmarked.
fn marked_falls(dir: &Path) -> String {
    use carebridge_datasets::readers::msr;
    use carebridge_datasets::Recording;
    use carebridge_har::synth::{synthesize_fall, FallSynthParams};
    let mut d = msr::read(&data().join("MSRDailyActivity3D")).unwrap();
    let test: Vec<&Recording> = d
        .recordings
        .iter()
        .filter(|r| ["s06", "s07", "s08", "s09", "s10"].contains(&r.subject.as_str()))
        .collect();
    let of = |label: &str| test.iter().filter(|r| r.label == label).collect::<Vec<_>>();
    let (walks, lies) = (of("walk"), of("lie down on sofa"));
    let params = FallSynthParams {
        lying_s: 12.0,
        ..Default::default()
    };
    let mut recordings = Vec::new();
    let falls = (0..6u64).map(|seed| {
        let (w, l) = (
            walks[seed as usize % walks.len()],
            lies[seed as usize % lies.len()],
        );
        let standing = &w.bodies[0][..w.frames().min(90)];
        let lying = &l.bodies[0][l.frames() * 85 / 100..];
        let fall = synthesize_fall(standing, lying, &params, seed).unwrap();
        (w.subject.clone(), fall)
    });
    // the first four marked right, the fifth 2.5 s early, the sixth 8 s late
    for (i, (subject, fall)) in falls.enumerate() {
        let mark = fall.impact_s
            + match i {
                4 => -2.5,
                5 => 8.0,
                _ => 0.0,
            };
        recordings.push(Recording {
            id: String::new(), // the writer names it seq000N
            label: "fall".into(),
            subject,
            extra: [("fall_t".to_string(), format!("{mark:.3}"))].into(),
            bodies: vec![fall.frames.into_iter().map(|(_, s)| s).collect()],
            wearables: vec![],
        });
    }
    for label in ["sit down", "lie down on sofa", "stand up"] {
        for r in of(label).into_iter().take(2) {
            let mut r = (*r).clone();
            r.extra = [("fall_t".to_string(), String::new())].into();
            recordings.push(r);
        }
    }
    d.recordings = recordings;
    generic::write(&d, dir).unwrap();
    format!("generic:{}", dir.display())
}

fn eval_falls(dataset: &str, report: &Path) -> Output {
    carebridge(&[
        "eval",
        "--task",
        "falls",
        "--dataset",
        dataset,
        "--report",
        report.to_str().unwrap(),
    ])
}

#[test]
fn eval_falls_scores_the_falls_marked_in_a_generic_dataset() {
    let tmp = tempfile::tempdir().unwrap();
    let ds = marked_falls(&tmp.path().join("falls"));
    let report = tmp.path().join("report");
    let o = eval_falls(&ds, &report);
    assert!(o.status.success(), "{}", stderr(&o));
    let r = report_json(&report);
    let rules = r["rules"].as_array().unwrap();
    assert_eq!(rules[0]["rule"], "geometric");
    assert_eq!(rules[1]["rule"], "thesis");
    let geo = &rules[0];
    assert_eq!(geo["falls"], 6);
    let runs = geo["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 12);
    let run = |id: &str| runs.iter().find(|x| x["id"] == id).unwrap();
    // the four marked right are warned within 2 s of the impact, each by its descent
    for id in ["seq0000", "seq0001", "seq0002", "seq0003"] {
        let after = run(id)["warned_after_s"].as_f64().unwrap();
        assert!((-3.0..=2.0).contains(&after), "{id}: {after}");
        assert_eq!(run(id)["false_warnings"], 0, "{id}");
        assert_eq!(run(id)["warnings"][0][1], "sudden_descent", "{id}");
        assert_eq!(run(id)["warned_cause"], "sudden_descent", "{id}");
    }
    // marked 2.5 s early: warned, but not in time
    let early = run("seq0004")["warned_after_s"].as_f64().unwrap();
    assert!(early > 2.0 && early < 5.0, "{early}");
    // marked 8 s late: its warning came 8 s before the mark, a false alarm, and it is missed
    assert!(run("seq0005")["warned_after_s"].is_null());
    assert!(run("seq0005")["warned_cause"].is_null());
    assert_eq!(run("seq0005")["false_warnings"], 1);
    assert_eq!(geo["warned"], 5);
    assert_eq!(geo["warned_in_time"], 4);
    // the real recordings with no fall raise nothing, so the one false alarm is fall5's
    for x in runs.iter().filter(|x| x["fall_t"].is_null()) {
        assert_eq!(x["warnings"].as_array().unwrap().len(), 0, "{x}");
    }
    assert_eq!(geo["false_warnings"], 1);
    assert_eq!(geo["causes"]["sudden_descent"], 5);
    assert!(geo["hours_without_fall"].as_f64().unwrap() > 0.0);
    let md = std::fs::read_to_string(report.join("report.md")).unwrap();
    assert!(
        md.contains("| seq0005 | fall |") && md.contains("**missed**"),
        "{md}"
    );
    let svg = std::fs::read_to_string(report.join("timeline.svg")).unwrap();
    assert!(
        svg.starts_with("<svg") && svg.contains("seq0003 (fall)"),
        "{svg}"
    );
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("geometric: 5/6 marked falls warned (4 within 2 s"),
        "{out}"
    );

    // a mark that is not a time inside the recording is refused, naming the recording
    let index = tmp.path().join("falls/index.csv");
    let text = std::fs::read_to_string(&index).unwrap();
    let first = text.lines().nth(1).unwrap().to_string();
    let bad = first.rsplit_once(',').unwrap().0.to_string() + ",soon";
    std::fs::write(&index, text.replace(&first, &bad)).unwrap();
    let o = eval_falls(&ds, &report);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("recording seq0000: fall_t 'soon' is not a time inside its"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn the_fall_thresholds_the_service_ships_are_the_ones_the_benchmark_chooses() {
    let tmp = tempfile::tempdir().unwrap();
    let report = tmp.path().join("falls");
    let o = eval_falls("all", &report);
    assert!(o.status.success(), "{}", stderr(&o));
    let r = report_json(&report);
    // chosen on MSRDailyActivity3D's training subjects only; what the recognizer runs by default
    let shipped = serde_json::to_value(carebridge_har::fall::GeometricParams::default()).unwrap();
    assert_eq!(r["selected"], shipped);
    let geometric = r["rules"]
        .as_array()
        .unwrap()
        .iter()
        .find(|x| x["rule"] == "geometric")
        .unwrap();
    for real in geometric["real"].as_array().unwrap() {
        assert_eq!(real["false_warnings"], 0, "{}", real["dataset"]);
    }
    // the same test falls from a tracker at 15 and 10 fps: still 95 % warned in time
    let rates = r["lower_rates"].as_array().unwrap();
    assert_eq!(rates.len(), 2);
    for (rate, keep_every) in rates.iter().zip([2, 3]) {
        assert_eq!(rate["keep_every"], keep_every);
        let (mut warned, mut falls) = (0, 0);
        for source in rate["sources"].as_array().unwrap() {
            for kind in source["kinds"].as_array().unwrap() {
                warned += kind["warned_in_time"].as_u64().unwrap();
                falls += kind["falls"].as_u64().unwrap();
            }
        }
        assert_eq!(falls, 660);
        // and the real recordings at that rate still raise nothing
        for real in rate["real"].as_array().unwrap() {
            assert_eq!(
                real["false_warnings"], 0,
                "1 in {keep_every}: {}",
                real["dataset"]
            );
        }
        assert!(
            warned * 100 >= falls * 95,
            "1 in {keep_every}: {warned}/{falls}"
        );
    }
    // from a camera whose frame nobody levelled. To a fresh camera (a fall 3 s into the
    // session, before a full block of evidence; levelled after a first look at 1 s of someone
    // standing straight, if there was one): at 10° off level 98 % in time with at most one
    // false warning in the 2.30 h (96.7 % before the first look); at 20° 85 % (71.7 % before),
    // and falls from a chair are lost. To a camera that has watched the same
    // people first (its up learnt from them and the frame levelled): at 0°, 10° and 20°, 97 %
    // in time and at most one false warning (EVALUATION.md, "A camera that is not levelled")
    let tilts = r["unlevelled"].as_array().unwrap();
    let tally = |x: &serde_json::Value| {
        let (mut warned, mut falls, mut false_warnings) = (0, 0, 0);
        for source in x["sources"].as_array().unwrap() {
            for kind in source["kinds"].as_array().unwrap() {
                warned += kind["warned_in_time"].as_u64().unwrap();
                falls += kind["falls"].as_u64().unwrap();
            }
        }
        for real in x["real"].as_array().unwrap() {
            false_warnings += real["false_warnings"].as_u64().unwrap();
        }
        (warned, falls, false_warnings)
    };
    let runs: Vec<(f64, bool)> = tilts
        .iter()
        .map(|x| {
            (
                x["tilt_deg"].as_f64().unwrap(),
                x["up_learnt_first"].as_bool().unwrap(),
            )
        })
        .collect();
    assert_eq!(
        runs,
        [
            (0.0, true),
            (10.0, false),
            (10.0, true),
            (20.0, false),
            (20.0, true),
            (0.0, false)
        ]
    );
    // the last is a level camera whose record still says 20°: what a new session would risk
    // if it started from the record (it does not: only a resumed session does)
    assert_eq!(tilts[5]["recorded_tilt_deg"].as_f64(), Some(20.0));
    let (stale, _, _) = tally(&tilts[5]);
    let (own, _, _) = tally(&tilts[0]);
    assert!(
        stale < own,
        "a stale record costs falls: {stale} against {own}"
    );
    let (warned, falls, false_warnings) = tally(&tilts[1]);
    assert_eq!(falls, 660);
    assert!(warned * 100 >= falls * 98, "10°, fresh: {warned}/{falls}");
    assert!(false_warnings <= 1, "10°, fresh: {false_warnings}");
    let (warned_at_20, _, false_at_20) = tally(&tilts[3]);
    assert!(
        warned_at_20 < warned && warned_at_20 * 100 >= falls * 85,
        "20°, fresh: {warned_at_20} against {warned} at 10°"
    );
    assert!(false_at_20 <= 1, "20°, fresh: {false_at_20}");
    for i in [0, 2, 4] {
        let (warned, falls, false_warnings) = tally(&tilts[i]);
        let (deg, _) = runs[i];
        assert_eq!(falls, 660);
        assert!(
            warned * 100 >= falls * 97,
            "{deg}°, watched: {warned}/{falls}"
        );
        assert!(false_warnings <= 1, "{deg}°, watched: {false_warnings}");
        // every camera had decided before its recordings were played
        for real in tilts[i]["real"].as_array().unwrap() {
            let up = &real["up"];
            assert_eq!(
                up["decided"], real["recordings"],
                "{deg}°: {}",
                real["dataset"]
            );
        }
    }
    // at 20° every dataset's camera is levelled (found 12° to 23° off: the datasets' own
    // cameras are a few degrees off either way)
    for real in tilts[4]["real"].as_array().unwrap() {
        assert_eq!(
            real["up"]["levelled"], real["recordings"],
            "{}",
            real["dataset"]
        );
    }
}

#[test]
fn eval_falls_on_a_tracker_at_half_its_rate_keeps_the_clock_and_the_falls() {
    // the same marked dataset with every other frame gone, each kept frame with its true `t`,
    // while dataset.toml still says 30 fps (a tracker slowed down in poor light)
    let tmp = tempfile::tempdir().unwrap();
    let ds = marked_falls(&tmp.path().join("falls"));
    for entry in std::fs::read_dir(tmp.path().join("falls")).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        if !(name.starts_with("seq") && name.ends_with(".csv")) {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        let kept: Vec<&str> = text
            .lines()
            .enumerate()
            .filter(|(i, _)| *i == 0 || (i - 1) % 2 == 0)
            .map(|(_, l)| l)
            .collect();
        std::fs::write(&path, kept.join("\n") + "\n").unwrap();
    }
    let report = tmp.path().join("report");
    let o = eval_falls(&ds, &report);
    assert!(o.status.success(), "{}", stderr(&o));
    let r = report_json(&report);
    let geo = &r["rules"][0];
    assert_eq!(geo["rule"], "geometric");
    let runs = geo["runs"].as_array().unwrap();
    let run = |id: &str| runs.iter().find(|x| x["id"] == id).unwrap();
    // the four marked right are warned within 2 s of their impact, on the recorder's clock
    // (read as 30 fps frames, as before session 33, every mark would be twice too late)
    for id in ["seq0000", "seq0001", "seq0002", "seq0003"] {
        let after = run(id)["warned_after_s"].as_f64().unwrap();
        assert!((-3.0..=2.0).contains(&after), "{id}: {after}");
    }
    for x in runs.iter().filter(|x| x["fall_t"].is_null()) {
        assert_eq!(x["warnings"].as_array().unwrap().len(), 0, "{x}");
    }
}
