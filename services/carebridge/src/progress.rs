//! What long commands show and record: a spinner with progress messages on stderr, and the
//! command line as typed (for reports and model files).

use indicatif::{ProgressBar, ProgressStyle};

/// A spinner on stderr that shows progress messages.
pub fn spinner(msg: &str) -> ProgressBar {
    let bar = ProgressBar::new_spinner();
    bar.set_style(
        ProgressStyle::with_template("{spinner} [{elapsed}] {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_spinner()),
    );
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    bar.set_message(msg.to_string());
    bar
}

/// The command line as typed (for reports and model files).
pub fn command_line() -> String {
    let args: Vec<String> = std::env::args().collect();
    let mut out = vec!["carebridge".to_string()];
    out.extend(args.into_iter().skip(1));
    out.join(" ")
}
