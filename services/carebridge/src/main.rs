//! The `carebridge` binary: parses the command line, reads the settings and runs the command.

mod admin_cmd;
mod bench_cmd;
mod bench_portal;
mod bench_teleop;
mod bench_tunnel;
mod cli;
mod demo_cmd;
mod demo_sample;
mod eval_cmd;
mod falls_cmd;
mod models_cmd;
mod open_set_cmd;
mod posture_cmd;
mod robot_cmd;
mod serve_cmd;
mod settings;
mod train_cmd;

use anyhow::{Context, Result};
use clap::Parser;
use cli::{BenchCommand, Command, RobotCommand};
use settings::{LogFormat, Settings};

/// mimalloc instead of glibc's allocator: under the stream's load, glibc's arena locks were a
/// visible share of the time and of the futex wake-ups (BENCHMARKS.md, "The robot stream").
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    let cli = cli::Cli::parse();
    if let Err(e) = run(cli) {
        // One line: the error and its causes.
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run(cli: cli::Cli) -> Result<()> {
    match cli.command {
        Command::Eval(args) => eval_cmd::run(&args),
        Command::Train(args) => train_cmd::run(&args),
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
        Command::Serve(args) => serve_cmd::run(settings, args.role).await,
        Command::Migrate => {
            let store = carebridge_store::open(&settings.database_url, 2)?;
            // the database may be starting beside this step (compose, Kubernetes)
            let wait = std::time::Duration::from_secs(settings.database_wait_s);
            serve_cmd::wait_for_store(
                &settings,
                || async { store.schema_status().await.map(|_| ()) },
                wait,
            )
            .await?;
            let applied = store.migrate().await?;
            let status = store.schema_status().await?;
            println!(
                "applied {applied} migration(s); schema at version {}",
                status.applied
            );
            Ok(())
        }
        Command::Admin { command } => {
            let store = serve_cmd::open_store(&settings, true).await?;
            admin_cmd::run(store.as_ref(), command, settings.portal.online_window_s).await
        }
        Command::Robot {
            command: RobotCommand::Replay(args),
        } => robot_cmd::replay(&args).await,
        Command::Robot {
            command: RobotCommand::Tunnel(args),
        } => robot_cmd::tunnel(&args).await,
        Command::Robot {
            command: RobotCommand::Sim(args),
        } => robot_cmd::sim(&args).await,
        Command::Demo(args) => demo_cmd::run(settings, &args).await,
        Command::Bench {
            command: BenchCommand::Stream(args),
        } => bench_cmd::stream(settings, &args).await,
        Command::Bench {
            command: BenchCommand::Portal(args),
        } => bench_portal::portal(settings, &args).await,
        Command::Bench {
            command: BenchCommand::Tunnel(args),
        } => bench_tunnel::tunnel(&args).await,
        Command::Bench {
            command: BenchCommand::Teleop(args),
        } => bench_teleop::teleop(&args).await,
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
