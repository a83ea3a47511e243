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
    // the posture and fall protocols read fixed datasets of their own and have no classes to
    // rename: a `--relabel` there would be silently ignored
    if matches!(args.task, Task::Posture | Task::Falls) && !args.data.relabel.is_empty() {
        bail!(
            "--relabel applies to the activity, open-set, multimodal and location tasks, not to --task {}",
            match args.task {
                Task::Posture => "posture",
                _ => "falls",
            }
        );
    }
    match args.task {
        Task::Activity => activity::eval(args),
        Task::Posture => posture::eval(args),
        Task::Falls => falls::eval(args),
        Task::OpenSet => open_set::eval(args),
        Task::Multimodal => multimodal::eval(args),
        Task::Location => multimodal::eval_location(args),
    }
}
