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
