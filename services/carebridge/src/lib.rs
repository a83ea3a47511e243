//! carebridge: every role of the service and every command, as a library. `main.rs` parses the
//! command line and calls [`run`]; the end-to-end tests start the stack with [`serve`], the
//! composition users run.
//!
//! `serve` is the composition (the roles on one bound listener, one store and one shutdown
//! signal); `settings` the layered settings; `cli` the command enum; `commands` each command
//! with its arguments; `bench` the load and speed measurements; `demo` the demo; `models` the
//! built-in model set; `replay` recordings as a robot streams them; `progress` spinners and the
//! command line for reports.

pub mod bench;
pub mod cli;
pub mod commands;
pub mod demo;
pub mod models;
pub mod progress;
pub mod replay;
pub mod serve;
pub mod settings;

pub use serve::{serve, Role};
pub use settings::Settings;

use anyhow::{Context, Result};
use cli::{Cli, Command};
use settings::LogFormat;

/// Runs one command line.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Eval(args) => commands::eval::run(&args),
        Command::Train(args) => commands::train::run(&args),
        command => {
            let settings = Settings::load(cli.config.as_deref())?;
            if let Command::PrintConfig = command {
                print!("{}", settings.to_redacted_toml()?);
                return Ok(());
            }
            init_logs(&settings);
            let runtime = tokio::runtime::Runtime::new().context("starting the async runtime")?;
            runtime.block_on(run_async(command, settings))
        }
    }
}

async fn run_async(command: Command, settings: Settings) -> Result<()> {
    match command {
        Command::Serve(args) => commands::serve::run(settings, &args).await,
        Command::Migrate => commands::migrate::run(&settings).await,
        Command::Admin { command } => {
            let store = serve::open_store(&settings, true).await?;
            commands::admin::run(store.as_ref(), command, settings.portal.online_window_s).await
        }
        Command::Robot { command } => commands::robot::run(command).await,
        Command::Demo(args) => demo::run(settings, &args).await,
        Command::Bench { command } => bench::run(settings, command).await,
        Command::Eval(_) | Command::Train(_) | Command::PrintConfig => Ok(()),
    }
}

fn init_logs(settings: &Settings) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(&settings.log.filter));
    let ansi = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(ansi)
        .with_writer(std::io::stderr);
    match settings.log.format {
        LogFormat::Json => builder.json().init(),
        LogFormat::Text => builder.init(),
    }
}
