//! `carebridge eval --task activity`: run a protocol (or test a model file) and write the
//! report folder.

use super::EvalArgs;

use crate::progress::{command_line, spinner};
use anyhow::{bail, Context, Result};
use carebridge_datasets::evaluate::{self, Method, Selection};
use carebridge_datasets::protocol::Protocol;
use carebridge_datasets::report::{self, EvalReport, FramesCurve, FramesPoint};
use carebridge_datasets::DatasetSpec;
use carebridge_har::activity::ClusterChoice;
use carebridge_har::timebase::MODEL_FPS;
use std::time::Instant;

/// Runs the protocol on the dataset (or tests `--model` on it) and writes the report folder.
pub fn eval(args: &EvalArgs) -> Result<()> {
    let spec = DatasetSpec::parse(&args.data.dataset, &args.data.data)?;
    let started = Instant::now();
    let progress = spinner(&format!("reading {}", spec.path().display()));
    let dataset = args
        .data
        .read(&spec)
        .with_context(|| format!("reading dataset {}", args.data.dataset))?;
    let dataset = if args.native_rate {
        dataset
    } else {
        dataset.at_rate(MODEL_FPS)
    };
    let dataset = args.data.relabelled(dataset)?;
    let read_s = started.elapsed().as_secs_f64();
    progress.finish_with_message(format!(
        "{}: {} recordings, {} frames, {} classes (read in {read_s:.2} s)",
        dataset.name,
        dataset.recordings.len(),
        dataset.total_frames(),
        dataset.classes().len()
    ));
    if let Some(path) = &args.model {
        return test_model(path, &args.data.with_strangers(dataset, None)?, args);
    }
    let protocol = match &args.protocol {
        Some(p) => Protocol::parse(p)?,
        None => match spec {
            DatasetSpec::Cad60(_) => Protocol::Loso,
            DatasetSpec::Msr(_) | DatasetSpec::Utd(_) => Protocol::CrossSubject,
            DatasetSpec::Sbu(_) => Protocol::ColumnFolds("fold".into()),
            DatasetSpec::Generic(_) => Protocol::Loso,
        },
    };
    let dataset = match &protocol {
        Protocol::ColumnFolds(column) | Protocol::Split(column) => {
            args.data.with_strangers(dataset, Some(column))?
        }
        _ if args.data.strangers.is_empty() => dataset,
        _ => bail!(
            "--strangers needs a protocol whose folds are a column (folds:COLUMN or \
             split:COLUMN), so that each fold's pairs are of people the other folds do not have"
        ),
    };
    let group = group_column(args, &spec);
    let params = args.method.params(dataset.bodies)?;
    let method = match dataset.bodies {
        1 => Method::Activity { params },
        2 => Method::Interaction {
            params,
            scheme: args.method.fusion.into(),
        },
        n => bail!("{n} bodies per recording: only 1 or 2 are supported"),
    };
    // CAD-60's "still" and "random" belong to no environment; without grouping they stay in.
    let recordings = dataset.recordings.clone();
    let selection = if args.no_select {
        Selection::Fixed
    } else {
        Selection::Inner
    };
    let run_once = |method: &Method, what: &str| -> Result<evaluate::RunReport> {
        let bar = spinner(what);
        let report = evaluate::run(
            &recordings,
            &protocol,
            method,
            selection,
            group.as_deref(),
            args.method.seed,
            &|msg: &str| bar.set_message(format!("{what}: {msg}")),
        )?;
        bar.finish_with_message(format!(
            "{what}: accuracy {:.1} %, macro precision {:.1} %, macro recall {:.1} %",
            100.0 * report.summary.accuracy,
            100.0 * report.summary.macro_precision,
            100.0 * report.summary.macro_recall
        ));
        Ok(report)
    };
    let protocol_started = Instant::now();
    let main = run_once(&method, &protocol.name())?;
    println!(
        "protocol run in {:.3} s (reading excluded)",
        protocol_started.elapsed().as_secs_f64()
    );
    let mut frames_needed = Vec::new();
    if !args.frames_curve.is_empty() {
        // the method's own way of choosing K, then fixed K = 4 and X-means 2..4 (thesis ch. 3.2)
        let mut ways = vec![method.params().clusters];
        for other in [
            ClusterChoice::Fixed { k: 4 },
            ClusterChoice::Dynamic { min_k: 2, max_k: 4 },
        ] {
            if !ways.contains(&other) {
                ways.push(other);
            }
        }
        let curve_methods: Vec<Method> = ways
            .iter()
            .map(|&clusters| {
                method.with_params(carebridge_har::activity::ActivityParams {
                    clusters,
                    ..method.params()
                })
            })
            .collect();
        for (i, curve_method) in curve_methods.iter().enumerate() {
            let k = k_label(curve_method.params().clusters);
            let mut points = Vec::new();
            for &n in &args.frames_curve {
                let mut p = curve_method.params();
                p.first_frames = Some(n);
                let r = run_once(
                    &curve_method.with_params(p),
                    &format!("{k}, first {n} frames"),
                )?;
                points.push(FramesPoint {
                    frames: Some(n),
                    summary: r.summary,
                });
            }
            let whole = if i == 0 {
                main.summary
            } else {
                run_once(curve_method, &format!("{k}, whole samples"))?.summary
            };
            points.push(FramesPoint {
                frames: None,
                summary: whole,
            });
            frames_needed.push(FramesCurve { k, points });
        }
    }
    let report = EvalReport {
        accuracy: main.summary.accuracy,
        macro_precision: main.summary.macro_precision,
        macro_recall: main.summary.macro_recall,
        dataset: dataset.name.clone(),
        protocol: protocol.name(),
        grouped_by: group,
        method,
        selection,
        command: command_line(),
        seed: args.method.seed,
        elapsed_s: started.elapsed().as_secs_f64(),
        read_s,
        run: main,
        frames_needed,
    };
    report::write(&args.report, &report)?;
    println!("report written to {}", args.report.display());
    Ok(())
}

/// How a curve chooses K, as its table column says it.
fn k_label(c: ClusterChoice) -> String {
    match c {
        ClusterChoice::Fixed { k } => format!("fixed K={k}"),
        ClusterChoice::Dynamic { min_k, max_k } => format!("dynamic K={min_k}..{max_k} (X-means)"),
        ClusterChoice::Ensemble { min_k, max_k } => format!("K={min_k}+..+{max_k} (all voting)"),
    }
}

/// Test a saved model on every recording of a dataset; write report.md and report.json.
fn test_model(
    path: &std::path::Path,
    dataset: &carebridge_datasets::Dataset,
    args: &EvalArgs,
) -> Result<()> {
    use carebridge_datasets::metrics::Confusion;
    use carebridge_datasets::modelfile::Payload;
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let file = crate::models::parse_model(&bytes)
        .with_context(|| format!("{} is not a carebridge model file", path.display()))?;
    // another sensor's skeletons are converted to the model's (Skeleton::convert), as the live
    // recognizer does
    let converted = file.check_skeleton(dataset.skeleton_model).is_err();
    let to_model =
        |bodies: &[Vec<carebridge_har::Skeleton>]| -> Vec<Vec<carebridge_har::Skeleton>> {
            bodies
                .iter()
                .map(|b| b.iter().map(|s| s.convert(file.skeleton_model)).collect())
                .collect()
        };
    let classes = file.trained_on.classes.clone();
    let mut confusion = Confusion::new(classes.clone());
    let bar = spinner(&format!("testing {} on {}", file.version, dataset.name));
    let mut skipped = 0;
    for r in &dataset.recordings {
        let Some(actual) = classes.iter().position(|c| *c == r.label) else {
            skipped += 1;
            continue;
        };
        let bodies = if converted {
            to_model(&r.bodies)
        } else {
            r.bodies.clone()
        };
        let predicted = match &file.payload {
            Payload::Activity(m) => m.classify(&bodies)?.class,
            Payload::Interaction(m) => m.classify(&bodies)?.class,
            Payload::Posture(_) => bail!("{} is a posture model: use --task posture", file.version),
            // the whole recording: its skeleton and, when it has one, its wearable
            Payload::Multimodal(m) => {
                let frames = bodies.first().map(Vec::as_slice).unwrap_or_default();
                let skeleton = carebridge_har::fusion::SkeletonPart {
                    frames,
                    coverage: 1.0,
                };
                let wearable = r.wearables.first().map(|w| w.samples.as_slice());
                m.decide(Some(skeleton), wearable)?.class
            }
        };
        confusion.add(actual, predicted);
    }
    let s = confusion.summary();
    bar.finish_with_message(format!(
        "{}: accuracy {:.1} %, macro precision {:.1} %, macro recall {:.1} % ({} recordings of unknown classes skipped)",
        file.version,
        100.0 * s.accuracy,
        100.0 * s.macro_precision,
        100.0 * s.macro_recall,
        skipped
    ));
    std::fs::create_dir_all(&args.report)?;
    let json = serde_json::json!({
        "accuracy": s.accuracy, "macro_precision": s.macro_precision, "macro_recall": s.macro_recall,
        "model": file.version, "dataset": dataset.name, "command": command_line(),
        "skeleton": if converted {
            format!("{} converted to the model's {}", dataset.skeleton_model, file.skeleton_model)
        } else {
            dataset.skeleton_model.to_string()
        },
        "tested": dataset.recordings.len() - skipped, "skipped": skipped,
        "per_class": confusion.per_class(), "confusion": confusion,
    });
    std::fs::write(
        args.report.join("report.json"),
        serde_json::to_string_pretty(&json)?,
    )?;
    std::fs::write(
        args.report.join("report.md"),
        format!(
            "# {} on {}\n\nCommand: `{}`\n\n**Accuracy {:.1} % · macro precision {:.1} % · macro recall {:.1} %**\n",
            file.version,
            dataset.name,
            command_line(),
            100.0 * s.accuracy,
            100.0 * s.macro_precision,
            100.0 * s.macro_recall
        ),
    )?;
    println!("report written to {}", args.report.display());
    Ok(())
}

/// The column whose values group the recordings: `--group` (`none` for no grouping), or by
/// default CAD-60's environments.
pub fn group_column(args: &EvalArgs, spec: &DatasetSpec) -> Option<String> {
    match (&args.group, spec) {
        (Some(g), _) if g == "none" => None,
        (Some(g), _) => Some(g.clone()),
        (None, DatasetSpec::Cad60(_)) => Some("environment".to_string()),
        (None, _) => None,
    }
}
