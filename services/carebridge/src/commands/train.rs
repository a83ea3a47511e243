//! `carebridge train`: train on a whole dataset (or one CAD-60 environment) and write a model
//! file with its parameters, training data and, when given, evaluation figures.

use crate::commands::method::{DataArgs, MethodArgs, Task};
use crate::progress::{command_line, spinner};
use anyhow::{Context, Result};
use carebridge_datasets::evaluate::{self, Method, Trained};
use carebridge_datasets::modelfile::{
    ModelFile, ModelFileIo, Payload, TrainedOn, FORMAT, FORMAT_VERSION,
};
use carebridge_datasets::DatasetSpec;
use carebridge_har::activity::OpenSetChoice;
use carebridge_har::posture::Posture;
use clap::Args;
use std::path::PathBuf;

#[derive(Debug, Clone, Args)]
pub struct TrainArgs {
    /// What to train.
    #[arg(long, value_enum, default_value = "activity")]
    pub task: Task,
    #[command(flatten)]
    pub data: DataArgs,
    /// Model file to write.
    #[arg(long)]
    pub out: PathBuf,
    /// A report.json whose top-level figures are stored in the model file as its metrics.
    #[arg(long)]
    pub metrics: Option<PathBuf>,
    /// Only recordings whose `environment` lists this value (CAD-60).
    #[arg(long)]
    pub environment: Option<String>,
    /// An activity model that weighs its answers by the room the robot reports: the recordings'
    /// room column (CAD-60: `environment`) gives P(activity | room), and the prior's strength is
    /// chosen on held-out training subjects (EVALUATION.md, "CAD-60, every activity pooled, and
    /// the room").
    #[arg(long, value_name = "COLUMN")]
    pub room: Option<String>,
    /// `--task multimodal`: fit decision-level fusion's calibrations and weight on the held-out
    /// subjects' live windows (their trials back to back, cut into 4 s windows every 0.5 s, as
    /// a robot's stream is) or on their whole recordings (what the offline protocol tests).
    #[arg(long, value_enum, default_value = "live-windows")]
    pub calibrate_on: CalibrateOn,
    /// `--task multimodal`: train decision-level fusion's two models on the whole recordings
    /// and their live windows (trials back to back, cut into 4 s windows every 0.5 s), or on the
    /// whole recordings alone.
    #[arg(long, value_enum, default_value = "with-live-windows")]
    pub train_on: TrainOn,
    #[command(flatten)]
    pub method: MethodArgs,
}

/// What a multimodal model's calibrations are fitted on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum CalibrateOn {
    /// Live windows (the live recognizer's answers).
    LiveWindows,
    /// Whole segmented recordings.
    Recordings,
}

/// What a multimodal model's skeleton and wearable classifiers are trained on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TrainOn {
    /// Whole segmented recordings.
    Recordings,
    /// Whole recordings and their live windows.
    WithLiveWindows,
}

impl TrainOn {
    /// The settings' value.
    pub fn training(self) -> carebridge_datasets::multimodal::TrainingData {
        use carebridge_datasets::multimodal::{TrainingData, LIVE_STEP_S, LIVE_WINDOW_S};
        match self {
            Self::WithLiveWindows => TrainingData::WithLiveWindows {
                window_s: LIVE_WINDOW_S,
                step_s: LIVE_STEP_S,
            },
            Self::Recordings => TrainingData::Recordings,
        }
    }
}

/// Trains the task's model and writes its model file.
pub fn run(args: &TrainArgs) -> Result<()> {
    match args.task {
        Task::Posture => return train_posture(args),
        Task::OpenSet => anyhow::bail!(
            "the open set is trained with the activity model: `carebridge train --open-set samples` \
             (or segments:N)"
        ),
        Task::Falls => anyhow::bail!(
            "fall detection has no model to train: its thresholds are settings (fall.geometric), \
             chosen by `carebridge eval --task falls`"
        ),
        Task::Multimodal => return train_multimodal(args),
        Task::Location => anyhow::bail!(
            "the room prior is part of the activity model: `carebridge train --room environment` \
             (measured by `carebridge eval --task location`)"
        ),
        Task::Activity => {}
    }
    let spec = DatasetSpec::parse(&args.data.dataset, &args.data.data)?;
    let dataset = args
        .data
        .with_strangers(args.data.read_at_model_rate(&spec)?, None)?;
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
    let trained = match (&args.room, method) {
        (None, _) => evaluate::train(&method, &recordings, &classes)?,
        (Some(column), Method::Activity { params }) => Trained::Activity(
            evaluate::rooms::train_with_rooms(&params, &recordings, &classes, column)?,
        ),
        (Some(_), Method::Interaction { .. }) => {
            anyhow::bail!("--room is for one person's activities, not interactions")
        }
    };
    if let Trained::Activity(m) = &trained {
        if let Some(r) = &m.room {
            let rooms: Vec<&str> = r.prior.rooms().collect();
            println!(
                "room prior over {} rooms ({}), strength {} chosen on held-out training subjects",
                rooms.len(),
                rooms.join(", "),
                r.strength
            );
        }
    }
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
    let (subjects, slug) = (subjects(&recordings), slug(&dataset.name));
    let env = args
        .environment
        .as_deref()
        .map(|e| format!("-{e}"))
        .unwrap_or_default();
    let file = ModelFile {
        format: FORMAT.into(),
        format_version: FORMAT_VERSION,
        version: format!(
            "{kind}-{slug}{env}{}{}{}-s{}",
            if args.data.strangers.is_empty() {
                ""
            } else {
                "-strangers"
            },
            if params.open_set == OpenSetChoice::Off {
                ""
            } else {
                "-open"
            },
            if args.room.is_some() { "-room" } else { "" },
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

/// The recordings' subjects, sorted, each once.
fn subjects(recordings: &[&carebridge_datasets::Recording]) -> Vec<String> {
    let mut subjects: Vec<String> = recordings.iter().map(|r| r.subject.clone()).collect();
    subjects.sort();
    subjects.dedup();
    subjects
}

/// A dataset's name as it goes into a model version: lower case, letters and digits only.
fn slug(name: &str) -> String {
    name.to_lowercase()
        .chars()
        .filter(char::is_ascii_alphanumeric)
        .collect()
}

/// The skeleton-and-wearable model (decision-level fusion, `multimodal::train_model`) of every
/// recording with a wearable.
fn train_multimodal(args: &TrainArgs) -> Result<()> {
    let spec = DatasetSpec::parse(&args.data.dataset, &args.data.data)?;
    let bar = spinner(&format!("reading {}", spec.path().display()));
    let dataset = args.data.read_at_model_rate(&spec)?;
    let recordings: Vec<&carebridge_datasets::Recording> = dataset
        .recordings
        .iter()
        .filter(|r| !r.wearables.is_empty())
        .collect();
    bar.set_message(format!(
        "training skeleton and wearable on {} recordings",
        recordings.len()
    ));
    let settings = carebridge_datasets::multimodal::MultimodalSettings {
        skeleton: args.method.params(1)?,
        seed: args.method.seed,
        calibration: match args.calibrate_on {
            CalibrateOn::LiveWindows => carebridge_datasets::multimodal::LIVE_WINDOWS,
            CalibrateOn::Recordings => carebridge_datasets::multimodal::CalibrationData::Recordings,
        },
        training: args.train_on.training(),
        ..Default::default()
    };
    let model = carebridge_datasets::multimodal::train_model(&dataset, &settings)?;
    bar.finish_with_message(format!(
        "trained: worn at {}, skeleton weight {:.2}",
        model.worn, model.skeleton_weight
    ));
    let (subjects, slug) = (subjects(&recordings), slug(&dataset.name));
    let file = ModelFile {
        format: FORMAT.into(),
        format_version: FORMAT_VERSION,
        version: format!("multimodal-{slug}-s{}", args.method.seed),
        skeleton_model: dataset.skeleton_model,
        command: command_line(),
        trained_on: TrainedOn {
            dataset: dataset.name.clone(),
            samples: recordings.len(),
            subjects,
            classes: model.classes.clone(),
        },
        metrics: match &args.metrics {
            Some(p) => multimodal_metrics(p)?,
            None => serde_json::Value::Null,
        },
        payload: Payload::Multimodal(Box::new(model)),
    };
    file.save(&args.out)
        .with_context(|| format!("writing {}", args.out.display()))?;
    println!(
        "multimodal model {} written to {}",
        file.version,
        args.out.display()
    );
    Ok(())
}

/// The decision-level fusion's figures of a `carebridge eval --task multimodal` report.json:
/// its accuracy with both streams, and per condition (the skeleton lost, no wearable).
fn multimodal_metrics(path: &std::path::Path) -> Result<serde_json::Value> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{} is not JSON", path.display()))?;
    let decision = carebridge_datasets::multimodal::METHODS
        .iter()
        .position(|m| m.starts_with("decision"))
        .context("the multimodal methods name decision-level fusion")?;
    let conditions = v["conditions"]
        .as_array()
        .with_context(|| format!("{} is not a multimodal report", path.display()))?;
    let by_condition: serde_json::Map<String, serde_json::Value> = conditions
        .iter()
        .map(|c| {
            let name = c["condition"]["name"]
                .as_str()
                .unwrap_or_default()
                .to_string();
            (name, c["methods"][decision]["accuracy"].clone())
        })
        .collect();
    Ok(serde_json::json!({
        "accuracy": conditions.first().map(|c| c["methods"][decision]["accuracy"].clone()),
        "macro_precision": conditions.first().map(|c| c["methods"][decision]["macro_precision"].clone()),
        "macro_recall": conditions.first().map(|c| c["methods"][decision]["macro_recall"].clone()),
        "protocol": v["protocol"],
        "method": "decision-level fusion",
        "by_condition": by_condition,
    }))
}

/// The shipped posture net (`datasets::posture_eval::train_shipped`) as a model file.
fn train_posture(args: &TrainArgs) -> Result<()> {
    use carebridge_datasets::posture_data::{SetUpData, CAD60_TRAIN, SBU_TRAIN_FOLD, UTD_TRAIN};
    use carebridge_datasets::posture_eval::{train_shipped, SHIPPED};
    let msr = args.data.read_msr()?;
    let read = |name: &str| -> Result<carebridge_datasets::Dataset> {
        args.data
            .read(&DatasetSpec::parse(name, &args.data.data)?)
            .with_context(|| format!("reading {name}"))
    };
    let (cad60, utd, sbu) = (read("cad60")?, read("utd")?, read("sbu")?);
    let seed = args.method.seed;
    let data = SetUpData {
        msr: &msr,
        cad60: &cad60,
        utd: &utd,
        sbu: &sbu,
    };
    let (clf, test, samples) = train_shipped(data, seed)?;
    let file = ModelFile {
        format: FORMAT.into(),
        format_version: FORMAT_VERSION,
        version: format!(
            "posture-pooled-{}{}-cal-s{seed}",
            SHIPPED.0.name(),
            SHIPPED.1.suffix().replace('+', "-")
        ),
        skeleton_model: carebridge_har::SkeletonModel::KinectV1_20,
        command: command_line(),
        trained_on: TrainedOn {
            dataset: format!(
                "{} + {} + {} + {}",
                msr.name, cad60.name, utd.name, sbu.name
            ),
            samples,
            subjects: (1..=5)
                .map(|s| format!("s{s:02}"))
                .chain(CAD60_TRAIN.iter().chain(&UTD_TRAIN).map(|s| s.to_string()))
                .chain([format!("sbu fold {SBU_TRAIN_FOLD}")])
                .collect(),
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
