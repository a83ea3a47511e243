//! `carebridge eval`: run an evaluation protocol for a task and write its report folder.

mod activity;
mod args;
mod falls;
mod multimodal;
mod open_set;
mod posture;

pub use args::EvalArgs;

use crate::commands::method::Task;
use anyhow::{bail, Result};

/// Runs the task's protocol.
pub fn run(args: &EvalArgs) -> Result<()> {
    match args.task {
        Task::Activity => activity::eval(args),
        Task::Posture => no_relabel(args, "posture").and_then(|()| posture::eval(args)),
        Task::Falls => no_relabel(args, "falls").and_then(|()| falls::eval(args)),
        Task::OpenSet => open_set::eval(args),
        Task::Multimodal => multimodal::eval(args),
        Task::Location => multimodal::eval_location(args),
    }
}

/// The posture and fall protocols read fixed datasets of their own and have no classes to
/// rename: a `--relabel` there is refused rather than silently ignored.
fn no_relabel(args: &EvalArgs, task: &str) -> Result<()> {
    if !args.data.relabel.is_empty() {
        bail!(
            "--relabel applies to the activity, open-set, multimodal and location tasks, not to --task {task}"
        );
    }
    Ok(())
}
