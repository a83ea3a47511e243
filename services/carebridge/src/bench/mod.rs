//! `carebridge bench`: the load and speed measurements (BENCHMARKS.md gives each one's command
//! and figures).

pub mod portal;
pub mod stream;
pub mod teleop;
pub mod tunnel;

use crate::settings::Settings;
use anyhow::Result;
use clap::Subcommand;

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// N simulated robots over real WebSockets on loopback, each asking for the posture on
    /// every frame; prints sustained frames/s, latency percentiles, shed and lost.
    Stream(stream::BenchStreamArgs),
    /// A month of stored results, then concurrent clients asking for day timelines and daily
    /// summaries; prints requests/s and latency percentiles per endpoint.
    Portal(portal::BenchPortalArgs),
    /// Throughput through a reverse tunnel: our gateway against OpenSSH's sshd, same run.
    Tunnel(tunnel::BenchTunnelArgs),
    /// The latency the teleoperation relay adds to a command, and video to 10 viewers.
    Teleop(teleop::BenchTeleopArgs),
}

/// Runs one bench.
pub async fn run(settings: Settings, command: BenchCommand) -> Result<()> {
    match command {
        BenchCommand::Stream(args) => stream::run(settings, &args).await,
        BenchCommand::Portal(args) => portal::run(settings, &args).await,
        BenchCommand::Tunnel(args) => tunnel::run(&args).await,
        BenchCommand::Teleop(args) => teleop::run(&args).await,
    }
}
