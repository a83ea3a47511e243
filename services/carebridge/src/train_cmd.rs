//! `carebridge train`: train on a whole dataset (or one CAD-60 environment) and write a model
//! file with its parameters, training data and, when given, evaluation figures.

use crate::cli::{Task, TrainArgs};
use crate::eval_cmd::{command_line, spinner};
use anyhow::{Context, Result};
use carebridge_datasets::evaluate::{self, Method, Trained};
use carebridge_datasets::modelfile::{
    ModelFile, ModelFileIo, Payload, TrainedOn, FORMAT, FORMAT_VERSION,
};
use carebridge_datasets::DatasetSpec;
use carebridge_har::activity::OpenSetChoice;

pub fn run(args: &TrainArgs) -> Result<()> {
    match args.task {
        Task::Posture => return crate::posture_cmd::train(args),
        Task::OpenSet => anyhow::bail!(
            "the open set is trained with the activity model: `carebridge train --open-set samples` \
             (or segments:N)"
        ),
        Task::Falls => anyhow::bail!(
            "fall detection has no model to train: its thresholds are settings (fall.geometric), \
             chosen by `carebridge eval --task falls`"
        ),
        Task::Activity => {}
    }
    let spec = DatasetSpec::parse(&args.data.dataset, &args.data.data)?;
    let dataset = spec
        .read()
        .with_context(|| format!("reading dataset {}", args.data.dataset))?;
    let recordings: Vec<&carebridge_datasets::Recording> = dataset
        .recordings
        .iter()
        .filter(|r| match &args.environment {
            Some(env) => r
                .extra
                .get("environment")
                .is_some_and(|v| v.split(';').any(|e| e == env)),
            None => true,
        })
        .collect();
    if recordings.is_empty() {
        anyhow::bail!("no recordings to train on (check --environment)");
    }
    let mut classes: Vec<String> = recordings.iter().map(|r| r.label.clone()).collect();
    classes.sort();
    classes.dedup();
    let params = args.method.params(dataset.bodies)?;
    let method = if dataset.bodies == 2 {
        Method::Interaction {
            params,
            scheme: args.method.fusion.into(),
        }
    } else {
        Method::Activity { params }
    };
    let bar = spinner(&format!(
        "training on {} recordings, {} classes",
        recordings.len(),
        classes.len()
    ));
    let trained = evaluate::train(&method, &recordings, &classes)?;
    bar.finish_with_message("trained");
    let metrics = match &args.metrics {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            let v: serde_json::Value = serde_json::from_str(&text)
                .with_context(|| format!("{} is not JSON", p.display()))?;
            serde_json::json!({
                "accuracy": v["accuracy"], "macro_precision": v["macro_precision"],
                "macro_recall": v["macro_recall"], "protocol": v["protocol"], "report_command": v["command"],
            })
        }
        None => serde_json::Value::Null,
    };
    let (payload, kind) = match trained {
        Trained::Activity(m) => (Payload::Activity(m), "activity"),
        Trained::Interaction(m) => (Payload::Interaction(m), "interaction"),
    };
    let mut subjects: Vec<String> = recordings.iter().map(|r| r.subject.clone()).collect();
    subjects.sort();
    subjects.dedup();
    let slug: String = dataset
        .name
        .to_lowercase()
        .chars()
        .filter(char::is_ascii_alphanumeric)
        .collect();
    let env = args
        .environment
        .as_deref()
        .map(|e| format!("-{e}"))
        .unwrap_or_default();
    let file = ModelFile {
        format: FORMAT.into(),
        format_version: FORMAT_VERSION,
        version: format!(
            "{kind}-{slug}{env}{}-s{}",
            if params.open_set == OpenSetChoice::Off {
                ""
            } else {
                "-open"
            },
            args.method.seed
        ),
        skeleton_model: dataset.skeleton_model,
        command: command_line(),
        trained_on: TrainedOn {
            dataset: dataset.name.clone(),
            samples: recordings.len(),
            subjects,
            classes,
        },
        metrics,
        payload,
    };
    file.save(&args.out)
        .with_context(|| format!("writing {}", args.out.display()))?;
    println!(
        "{} model {} written to {}",
        kind,
        file.version,
        args.out.display()
    );
    Ok(())
}
