//! `carebridge eval --task multimodal` (skeleton and wearable: each alone, decision-level and
//! feature-level fusion, with the skeleton lost for stretches and with the wearable missing) and
//! `--task location` (every activity pooled, without and with the room prior), written as report
//! folders (`carebridge_datasets::multimodal`).

use super::EvalArgs;
use crate::progress::{command_line, spinner};
use anyhow::Result;
use carebridge_datasets::multimodal::{self, location, report, MultimodalSettings, METHODS};
use carebridge_datasets::protocol::Protocol;
use carebridge_datasets::DatasetSpec;

fn read(args: &EvalArgs) -> Result<(DatasetSpec, carebridge_datasets::Dataset)> {
    let spec = DatasetSpec::parse(&args.data.dataset, &args.data.data)?;
    let bar = spinner(&format!("reading {}", spec.path().display()));
    let dataset = args.data.read_at_model_rate(&spec)?;
    bar.finish_with_message(format!(
        "{}: {} recordings, {} with a wearable",
        dataset.name,
        dataset.recordings.len(),
        dataset
            .recordings
            .iter()
            .filter(|r| !r.wearables.is_empty())
            .count()
    ));
    Ok((spec, dataset))
}

fn protocol(args: &EvalArgs, spec: &DatasetSpec) -> Result<Protocol> {
    Ok(match &args.protocol {
        Some(p) => Protocol::parse(p)?,
        None => match spec {
            DatasetSpec::Utd(_) | DatasetSpec::Msr(_) => Protocol::CrossSubject,
            DatasetSpec::Sbu(_) => Protocol::ColumnFolds("fold".into()),
            _ => Protocol::Loso,
        },
    })
}

/// `--task multimodal`.
pub fn eval(args: &EvalArgs) -> Result<()> {
    let (spec, dataset) = read(args)?;
    let protocol = protocol(args, &spec)?;
    let settings = MultimodalSettings {
        skeleton: args.method.params(1)?,
        seed: args.method.seed,
        training: args.train_on.training(),
        complete_expert: args.complete_expert.setting(),
        ..MultimodalSettings::default()
    };
    let bar = spinner("skeleton and wearable");
    let r = multimodal::evaluate(&dataset, &protocol, &settings, &|m: &str| {
        bar.set_message(m.to_string())
    })?;
    bar.finish_with_message(format!(
        "protocol run in {:.1} s (reading excluded)",
        r.seconds
    ));
    for c in &r.conditions {
        let figures: Vec<String> = METHODS
            .iter()
            .zip(&c.methods)
            .map(|(m, s)| format!("{m} {:.1} %", 100.0 * s.accuracy))
            .collect();
        println!("{}: {}", c.condition.name, figures.join(", "));
    }
    report::write_multimodal(&r, &args.report, &command_line())?;
    println!("report written to {}", args.report.display());
    Ok(())
}

/// `--task location`: the room column is `--group`'s (CAD-60: `environment`).
pub fn eval_location(args: &EvalArgs) -> Result<()> {
    let (spec, dataset) = read(args)?;
    let protocol = protocol(args, &spec)?;
    let column = args.group.clone().unwrap_or_else(|| match spec {
        DatasetSpec::Cad60(_) => "environment".into(),
        _ => "location".into(),
    });
    let params = args.method.params(1)?;
    let bar = spinner("every activity pooled, with and without the room");
    let r = location::evaluate(&dataset, &protocol, &params, &column, &|m: &str| {
        bar.set_message(m.to_string())
    })?;
    bar.finish_with_message(format!(
        "protocol run in {:.1} s (reading excluded)",
        r.seconds
    ));
    println!(
        "skeleton alone: accuracy {:.1} %, macro P/R {:.1} / {:.1}; with the room: {:.1} %, {:.1} / {:.1}; strengths {:?}",
        100.0 * r.without.accuracy,
        100.0 * r.without.macro_precision,
        100.0 * r.without.macro_recall,
        100.0 * r.with.accuracy,
        100.0 * r.with.macro_precision,
        100.0 * r.with.macro_recall,
        r.strengths
    );
    report::write_location(&r, &args.report, &command_line())?;
    println!("report written to {}", args.report.display());
    Ok(())
}
