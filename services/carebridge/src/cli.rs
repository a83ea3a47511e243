//! The command line: the `carebridge` commands. Each command's arguments live beside its code
//! (`commands/*`, `bench/*`, `demo`).

use clap::{Parser, Subcommand};
use std::path::PathBuf;

/// carebridge: activity, posture and fall recognition for assistive robots.
#[derive(Debug, Parser)]
#[command(name = "carebridge", version)]
pub struct Cli {
    /// A TOML settings file (layered over the defaults, under the `CAREBRIDGE_*` environment).
    #[arg(long, global = true, env = "CAREBRIDGE_CONFIG")]
    pub config: Option<PathBuf>,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Evaluate a method on a dataset with a protocol, and write a report folder.
    Eval(crate::commands::eval::EvalArgs),
    /// Train a model on a dataset and write a model file.
    Train(crate::commands::train::TrainArgs),
    /// Run the service: every role in one process, or one role.
    Serve(crate::commands::serve::ServeArgs),
    /// Apply the store's missing migrations.
    Migrate,
    /// Print the effective settings (defaults, file, environment), secrets redacted.
    PrintConfig,
    /// The robot side: replay recordings to a recognizer.
    Robot {
        #[command(subcommand)]
        command: crate::commands::robot::RobotCommand,
    },
    /// Start everything on a temporary store, stream real recordings and a fall through a robot,
    /// print what is recognised, then keep serving.
    Demo(crate::demo::DemoArgs),
    /// Load and speed measurements.
    Bench {
        #[command(subcommand)]
        command: crate::bench::BenchCommand,
    },
    /// Operator commands on the store.
    Admin {
        #[command(subcommand)]
        command: crate::commands::admin::AdminCommand,
    },
}
