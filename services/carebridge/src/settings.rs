//! Typed settings, layered: defaults → TOML file (`--config`) → `CAREBRIDGE_*` environment
//! (nested keys with `__`, e.g. `CAREBRIDGE_HTTP__LISTEN`). Secrets are redacted when shown.

use anyhow::{Context, Result};
use figment::providers::{Env, Format, Serialized, Toml};
use figment::Figment;
use serde::{Deserialize, Serialize};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};

/// Environment variables with the prefix that are not settings: the command line's options read
/// from the environment (`CAREBRIDGE_CONFIG`, `CAREBRIDGE_DATA`, `CAREBRIDGE_DATASET_CACHE`,
/// `CAREBRIDGE_ROBOT_TOKEN`; a test keeps the list whole) and the test suites' Postgres. The
/// settings refuse unknown keys, so any of these set would otherwise stop every command that
/// loads them.
const NOT_SETTINGS: &[&str] = &[
    "config",
    "data",
    "dataset_cache",
    "robot_token",
    "test_postgres",
];

/// Every setting of the binary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Settings {
    /// `sqlite://PATH` (the embedded default) or `postgres://USER:PASSWORD@HOST/DB`.
    pub database_url: String,
    /// The store's connection pool size per process.
    pub database_max_connections: u32,
    /// Seconds a role (and `migrate`) waits at start for the database to answer and its schema
    /// to be current, retrying each second, before it gives up with the error; 0 fails at
    /// once. Deployments set it (compose, Kubernetes: 120), so that roles started beside the
    /// database and the migrate step wait for them instead of crash-looping.
    pub database_wait_s: u64,
    pub http: HttpSettings,
    pub gateway: GatewaySettings,
    pub log: LogSettings,
    /// The robot stream: limits, windows, inference pool, result batching.
    pub recognizer: carebridge_recognizer::RecognizerConfig,
    /// The caregiver portal: sessions, login throttling, limits, live streams.
    pub portal: carebridge_portal::PortalConfig,
    /// The teleoperation relay: lease and watchdog timeouts, limits, robot topics.
    pub relay: carebridge_relay::RelayConfig,
}

/// The HTTP listener (every role but the gateway's SSH).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HttpSettings {
    /// Where the HTTP roles (and every role's `/healthz`, `/readyz`, `/metrics`) listen.
    pub listen: SocketAddr,
    /// Seconds in-flight work may take to finish after SIGTERM.
    pub shutdown_grace_s: u64,
}

/// The SSH gateway.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GatewaySettings {
    pub listen: SocketAddr,
    /// The host key file; created on first start, kept across restarts.
    pub host_key_path: PathBuf,
    /// Keepalives, login throttling, forward limits.
    pub ssh: carebridge_gateway::GatewayConfig,
}

/// Logs go to stderr; `RUST_LOG` overrides `filter`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LogSettings {
    /// `text` for people, `json` for log collectors.
    pub format: LogFormat,
    pub filter: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LogFormat {
    Text,
    Json,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            database_url: "sqlite://carebridge.db".into(),
            database_max_connections: 10,
            database_wait_s: 0,
            http: HttpSettings::default(),
            gateway: GatewaySettings::default(),
            log: LogSettings::default(),
            recognizer: Default::default(),
            portal: Default::default(),
            relay: Default::default(),
        }
    }
}

impl Default for HttpSettings {
    fn default() -> Self {
        Self {
            listen: SocketAddr::from(([127, 0, 0, 1], 8080)),
            shutdown_grace_s: 10,
        }
    }
}

impl Default for GatewaySettings {
    fn default() -> Self {
        Self {
            listen: SocketAddr::from(([127, 0, 0, 1], 2222)),
            host_key_path: "carebridge_host_key".into(),
            ssh: Default::default(),
        }
    }
}

impl Default for LogSettings {
    fn default() -> Self {
        Self {
            format: LogFormat::Text,
            filter: "info".into(),
        }
    }
}

impl Settings {
    /// Defaults, then the TOML file if one is given, then the `CAREBRIDGE_*` environment.
    pub fn load(file: Option<&Path>) -> Result<Self> {
        let mut figment = Figment::from(Serialized::defaults(Settings::default()));
        if let Some(path) = file {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read config file {}", path.display()))?;
            figment = figment.merge(Toml::string(&text));
        }
        figment = figment.merge(
            Env::prefixed("CAREBRIDGE_")
                .split("__")
                .ignore(NOT_SETTINGS),
        );
        figment
            .extract()
            .map_err(|e| anyhow::anyhow!("bad configuration: {e}"))
    }

    /// The settings with secrets (the database password) replaced by `***`.
    pub fn redacted(&self) -> Self {
        Self {
            database_url: carebridge_store::redact_url(&self.database_url),
            ..self.clone()
        }
    }

    /// The settings as TOML, redacted.
    pub fn to_redacted_toml(&self) -> Result<String> {
        toml::to_string_pretty(&self.redacted()).context("serialising settings")
    }
}

#[cfg(test)]
mod tests {
    use super::NOT_SETTINGS;
    use clap::CommandFactory;

    /// Every option of any command that reads a `CAREBRIDGE_*` variable is one the settings
    /// leave alone.
    #[test]
    fn the_command_lines_variables_are_not_read_as_settings() {
        fn variables(command: &clap::Command, out: &mut Vec<String>) {
            for arg in command.get_arguments() {
                if let Some(name) = arg.get_env() {
                    out.push(name.to_string_lossy().into_owned());
                }
            }
            for sub in command.get_subcommands() {
                variables(sub, out);
            }
        }
        let mut found = Vec::new();
        variables(&crate::cli::Cli::command(), &mut found);
        assert!(found.len() >= 4, "{found:?}");
        for name in found {
            let key = name
                .strip_prefix("CAREBRIDGE_")
                .map(str::to_lowercase)
                .unwrap_or_default();
            assert!(
                NOT_SETTINGS.contains(&key.as_str()),
                "{name} would be read as a setting"
            );
        }
    }
}
