//! `carebridge eval --task posture`: reads MSRDailyActivity3D, CAD-60 and UTD-MHAD, runs
//! `datasets::posture_eval` and writes its report through `datasets::report::posture`.

use super::EvalArgs;
use crate::progress::{command_line, spinner};
use anyhow::{Context, Result};
use carebridge_datasets::posture_eval::{self, PostureProgress};
use carebridge_datasets::{report, DatasetSpec};

/// Runs the posture protocol and writes the report folder.
pub fn eval(args: &EvalArgs) -> Result<()> {
    let msr = args.data.read_msr()?;
    let cad60 = args
        .data
        .read(&DatasetSpec::parse("cad60", &args.data.data)?)
        .context("reading CAD-60")?;
    let utd = args
        .data
        .read(&DatasetSpec::parse("utd", &args.data.data)?)
        .context("reading UTD-MHAD")?;
    let sbu = args
        .data
        .read(&DatasetSpec::parse("sbu", &args.data.data)?)
        .context("reading SBU Kinect Interaction")?;
    let bar = spinner("posture net");
    let result = posture_eval::evaluate(
        carebridge_datasets::posture_data::SetUpData {
            msr: &msr,
            cad60: &cad60,
            utd: &utd,
            sbu: &sbu,
        },
        args.method.seed,
        &command_line(),
        // a finished variant's figures stay on screen; its steps replace each other
        &|p| match p {
            PostureProgress::Step(step) => bar.set_message(step.to_string()),
            PostureProgress::VariantDone(figures) => bar.println(figures),
        },
    )?;
    bar.finish_and_clear();
    report::posture::write(&args.report, &result)?;
    println!(
        "shipped variant: {}; report written to {}",
        result.shipped,
        args.report.display()
    );
    Ok(())
}
