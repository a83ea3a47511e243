//! `carebridge eval --task falls`: the fall benchmark (`carebridge_datasets::falls::report`)
//! with the shipped posture model, on every dataset under `--data`.

use super::EvalArgs;
use crate::progress::{command_line, spinner};
use anyhow::{bail, Context, Result};
use carebridge_datasets::falls::report::{self, FallData};
use carebridge_datasets::falls::PostureNet;
use carebridge_datasets::modelfile::Payload;
use carebridge_datasets::DatasetSpec;
use carebridge_har::fall::FallRule;

/// Falls per kind and source of frames.
const PER_KIND: usize = 20;

pub fn eval(args: &EvalArgs) -> Result<()> {
    let read = |name: &str| -> Result<carebridge_datasets::Dataset> {
        let bar = spinner(&format!("reading {name}"));
        let ds = args
            .data
            .read(&DatasetSpec::parse(name, &args.data.data)?)
            .with_context(|| format!("reading {name}"))?;
        bar.finish_with_message(format!("{}: {} recordings", ds.name, ds.recordings.len()));
        Ok(ds)
    };
    let (msr, cad60, sbu, utd) = (read("msr")?, read("cad60")?, read("sbu")?, read("utd")?);
    let model = crate::models::default_model("posture")?;
    let Payload::Posture(clf) = &model.payload else {
        bail!("the built-in posture model is not a posture net");
    };
    let net = PostureNet {
        clf,
        model: model.skeleton_model,
    };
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
    report::write(&args.report, &evaluation)?;
    for rule in [FallRule::Geometric, FallRule::Thesis] {
        if let Some(r) = evaluation.rule(rule) {
            let kinds = report::by_kind(r);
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
