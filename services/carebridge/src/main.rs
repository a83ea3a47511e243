//! The `carebridge` binary: parses the command line and runs the chosen command.

mod cli;
mod eval_cmd;
mod posture_cmd;
mod train_cmd;

use clap::Parser;

fn main() {
    let cli = cli::Cli::parse();
    let result = match cli.command {
        cli::Command::Eval(args) => eval_cmd::run(&args),
        cli::Command::Train(args) => train_cmd::run(&args),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
