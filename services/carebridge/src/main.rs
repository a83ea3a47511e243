//! The `carebridge` binary: parses the command line and runs it (`carebridge::run`).

use clap::Parser;

/// mimalloc instead of glibc's allocator: under the stream's load, glibc's arena locks were a
/// visible share of the time and of the futex wake-ups (BENCHMARKS.md, "The robot stream").
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    let cli = carebridge::cli::Cli::parse();
    if let Err(e) = carebridge::run(cli) {
        // One line: the error and its causes.
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
