//! `carebridge eval --task falls`: with `--dataset all`, the fall benchmark
//! (`carebridge_datasets::falls::report`) on every dataset under `--data`; with one dataset,
//! its recordings as they are, each real fall marked in the index's `fall_t` column
//! (`carebridge_datasets::falls::marked`). Both with the shipped posture model.

use super::EvalArgs;
use crate::progress::{command_line, spinner};
use anyhow::{bail, Context, Result};
use carebridge_datasets::falls::marked;
use carebridge_datasets::falls::report::{self, FallData};
use carebridge_datasets::falls::written;
use carebridge_datasets::falls::PostureNet;
use carebridge_datasets::modelfile::Payload;
use carebridge_datasets::DatasetSpec;
use carebridge_har::fall::FallRule;

/// Falls per kind and source of frames.
const PER_KIND: usize = 20;

pub fn eval(args: &EvalArgs) -> Result<()> {
    if args.data.dataset != "all" {
        return eval_marked(args);
    }
    let read = |name| read(args, name);
    let (msr, cad60, sbu, utd) = (read("msr")?, read("cad60")?, read("sbu")?, read("utd")?);
    let model = crate::models::default_model("posture")?;
    let net = posture_net(&model)?;
    let bar = spinner("fall benchmark");
    let progress = |m: &str| bar.set_message(m.to_string());
    let evaluation = report::evaluate(
        FallData {
            msr: &msr,
            cad60: &cad60,
            sbu: &sbu,
            utd: &utd,
        },
        net,
        PER_KIND,
        args.method.seed,
        &command_line(),
        &progress,
    );
    bar.finish_with_message("fall benchmark done");
    written::write(&args.report, &evaluation)?;
    for rule in [FallRule::Geometric, FallRule::Thesis] {
        if let Some(r) = evaluation.rule(rule) {
            let kinds = written::by_kind(r);
            let (w, n) = kinds
                .iter()
                .fold((0, 0), |(w, n), k| (w + k.warned_in_time, n + k.falls));
            let fw: usize = r.real.iter().map(|n| n.false_warnings).sum();
            let hours: f64 = r.real.iter().map(|n| n.hours).sum();
            println!(
                "{}: {w}/{n} synthesised falls warned in time (within 2 s of the impact, or of {:.0} s down for those not seen as falls); {fw} false warnings in {hours:.2} h of real recordings",
                rule.name(),
                evaluation.selected.still_down_s
            );
        }
    }
    println!("report written to {}", args.report.display());
    Ok(())
}

/// One dataset named as `--dataset` names it, with a spinner.
fn read(args: &EvalArgs, name: &str) -> Result<carebridge_datasets::Dataset> {
    let bar = spinner(&format!("reading {name}"));
    let ds = args
        .data
        .read(&DatasetSpec::parse(name, &args.data.data)?)
        .with_context(|| format!("reading {name}"))?;
    bar.finish_with_message(format!("{}: {} recordings", ds.name, ds.recordings.len()));
    Ok(ds)
}

/// The built-in posture model's net.
fn posture_net(model: &carebridge_datasets::modelfile::ModelFile) -> Result<PostureNet<'_>> {
    let Payload::Posture(clf) = &model.payload else {
        bail!("the built-in posture model is not a posture net");
    };
    Ok(PostureNet {
        clf,
        model: model.skeleton_model,
    })
}

/// One dataset's recordings, its falls marked by `fall_t`, through both rules.
fn eval_marked(args: &EvalArgs) -> Result<()> {
    let ds = read(args, &args.data.dataset)?;
    let model = crate::models::default_model("posture")?;
    let net = posture_net(&model)?;
    let bar = spinner("falls");
    let progress = |m: &str| bar.set_message(m.to_string());
    let evaluation = marked::evaluate(&ds, net, &command_line(), &progress)?;
    bar.finish_with_message("falls done");
    marked::write(&args.report, &evaluation)?;
    for r in &evaluation.rules {
        println!(
            "{}: {}/{} marked falls warned ({} within {:.0} s of the impact); {} false warnings in {:.2} h without a fall",
            r.rule.name(),
            r.warned,
            r.falls,
            r.warned_in_time,
            carebridge_datasets::falls::bench::WARN_WITHIN_S,
            r.false_warnings,
            r.hours_without_fall
        );
    }
    println!("report written to {}", args.report.display());
    Ok(())
}
