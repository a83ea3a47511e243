//! The test kit every suite uses (feature `testing`): throwaway Postgres servers, migrated
//! stores ([`migrated_store`]), and the committed model files pushed and activated
//! ([`install_committed_models`], [`push_active_model`]).
//!
//! [`postgres_url`] gives each caller a fresh, empty database. It uses the server that
//! `CAREBRIDGE_TEST_POSTGRES` names (a URL to its `postgres` database, as `.ci/run` sets), or else
//! starts one cluster per test process with the Debian binaries (`initdb`, `pg_ctl`), as the
//! `postgres` user when running as root. A watcher stops that cluster when the process exits.

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::OnceLock;

static SERVER: OnceLock<Result<String, String>> = OnceLock::new();
static NEXT_DB: AtomicU32 = AtomicU32::new(0);

/// A URL to a new, empty database on a real Postgres server.
///
/// # Panics
/// When no server can be found or started (the message says why).
pub async fn postgres_url() -> String {
    let base = SERVER
        .get_or_init(|| match std::env::var("CAREBRIDGE_TEST_POSTGRES") {
            Ok(url) => Ok(url),
            Err(_) => start_cluster(),
        })
        .clone();
    let base = match base {
        Ok(base) => base,
        Err(e) => panic!("no Postgres for tests: {e}"),
    };
    let name = format!(
        "cb_test_{}_{}",
        std::process::id(),
        NEXT_DB.fetch_add(1, Ordering::SeqCst)
    );
    let admin = sqlx::PgPool::connect(&base)
        .await
        .unwrap_or_else(|e| panic!("connect {base}: {e}"));
    sqlx::query(&format!("CREATE DATABASE {name}"))
        .execute(&admin)
        .await
        .unwrap_or_else(|e| panic!("create database {name}: {e}"));
    admin.close().await;
    match base.rsplit_once('/') {
        Some((server, _db)) => format!("{server}/{name}"),
        None => panic!("CAREBRIDGE_TEST_POSTGRES {base:?} has no database path"),
    }
}

/// A migrated store for a test, and its URL: a fresh database on the test Postgres server, or
/// a SQLite file in a new temporary folder (removed when the returned `TempDir` is dropped).
///
/// # Panics
/// When the store cannot be opened or migrated (the message says why).
pub async fn migrated_store(
    postgres: bool,
) -> (
    std::sync::Arc<dyn crate::Store>,
    Option<tempfile::TempDir>,
    String,
) {
    let (url, dir) = if postgres {
        (postgres_url().await, None)
    } else {
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("a temporary folder: {e}"));
        let url = format!("sqlite://{}", dir.path().join("test.db").display());
        (url, Some(dir))
    };
    let store = crate::open(&url, 8).unwrap_or_else(|e| panic!("open {url}: {e}"));
    store
        .migrate()
        .await
        .unwrap_or_else(|e| panic!("migrate {url}: {e}"));
    (store, dir, url)
}

/// Stores a model file in the registry and makes it the active one of its kind.
///
/// # Panics
/// When the store refuses (the message says why).
pub async fn push_active_model(
    store: &dyn crate::Store,
    kind: &str,
    version: &str,
    artifact: Vec<u8>,
) {
    let new = crate::NewModel {
        kind: kind.into(),
        version: version.into(),
        artifact,
        metrics: serde_json::json!({}),
    };
    store
        .push_model(&new, 0)
        .await
        .unwrap_or_else(|e| panic!("push model {version}: {e}"));
    store
        .activate_model(kind, version)
        .await
        .unwrap_or_else(|e| panic!("activate model {version}: {e}"));
}

/// The committed default model files (`models/{posture,activity,interaction}.json.xz`) as
/// (kind, version, bytes); the version is read from the file's JSON.
///
/// # Panics
/// When a file is missing or not an xz-compressed model file.
pub fn committed_models() -> Vec<(&'static str, String, Vec<u8>)> {
    ["posture", "activity", "interaction"]
        .into_iter()
        .map(committed_file)
        .collect()
}

/// One committed model file `models/{kind}.json.xz` as (kind, version, bytes).
fn committed_file(kind: &'static str) -> (&'static str, String, Vec<u8>) {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models");
    let path = dir.join(format!("{kind}.json.xz"));
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut json = Vec::new();
    lzma_rs::xz_decompress(&mut bytes.as_slice(), &mut json)
        .unwrap_or_else(|e| panic!("{}: not xz: {e}", path.display()));
    let version = serde_json::from_slice::<serde_json::Value>(&json)
        .ok()
        .and_then(|v| v.get("version")?.as_str().map(String::from))
        .unwrap_or_else(|| panic!("{}: a model file has a version", path.display()));
    (kind, version, bytes)
}

/// Pushes and activates the committed default models (the multimodal one is optional, and
/// only the tests of wearables install it: [`install_committed_multimodal`]).
pub async fn install_committed_models(store: &dyn crate::Store) {
    for (kind, version, bytes) in committed_models() {
        push_active_model(store, kind, &version, bytes).await;
    }
}

/// Pushes and activates the committed skeleton-and-wearable model
/// (`models/multimodal.json.xz`); its version.
///
/// # Panics
/// When the file is missing or not an xz-compressed model file.
pub async fn install_committed_multimodal(store: &dyn crate::Store) -> String {
    let (kind, version, bytes) = committed_file("multimodal");
    push_active_model(store, kind, &version, bytes).await;
    version
}

fn bin_dir() -> Result<PathBuf, String> {
    carebridge_testkit::provide(carebridge_testkit::Tool::Postgres);
    let mut versions: Vec<PathBuf> = std::fs::read_dir("/usr/lib/postgresql")
        .map_err(|e| format!("/usr/lib/postgresql: {e} (install postgresql)"))?
        .filter_map(|e| e.ok().map(|e| e.path().join("bin")))
        .filter(|p| p.join("initdb").exists())
        .collect();
    versions.sort();
    versions
        .pop()
        .ok_or_else(|| "no initdb under /usr/lib/postgresql/*/bin".to_string())
}

fn is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .map(|o| o.stdout.starts_with(b"0\n"))
        .unwrap_or(false)
}

fn run_as_postgres(program: PathBuf, args: &[&str]) -> Result<(), String> {
    let mut cmd = if is_root() {
        let mut c = Command::new("runuser");
        c.args(["-u", "postgres", "--"]).arg(&program);
        c
    } else {
        Command::new(&program)
    };
    let out = cmd
        .args(args)
        .stdin(Stdio::null())
        .output()
        .map_err(|e| format!("{}: {e}", program.display()))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "{} {args:?}: {}",
            program.display(),
            String::from_utf8_lossy(&out.stderr)
        ))
    }
}

fn start_cluster() -> Result<String, String> {
    let bin = bin_dir()?;
    let dir = tempfile::Builder::new()
        .prefix("carebridge-pg-")
        .tempdir()
        .map_err(|e| e.to_string())?
        .keep();
    if is_root() {
        let ok = Command::new("chown")
            .args(["-R", "postgres:postgres"])
            .arg(&dir)
            .status();
        if !ok.map(|s| s.success()).unwrap_or(false) {
            return Err(format!("cannot chown {} to postgres", dir.display()));
        }
    }
    let data = dir.join("data");
    let data_s = data.to_string_lossy().to_string();
    let dir_s = dir.to_string_lossy().to_string();
    run_as_postgres(
        bin.join("initdb"),
        &["-D", &data_s, "-A", "trust", "-U", "postgres", "--no-sync"],
    )?;
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map_err(|e| e.to_string())?
        .port();
    let opts = format!(
        "-k {dir_s} -p {port} -c listen_addresses=127.0.0.1 -c fsync=off -c max_connections=300"
    );
    let log = format!("{dir_s}/log");
    run_as_postgres(
        bin.join("pg_ctl"),
        &["-D", &data_s, "-o", &opts, "-l", &log, "-w", "start"],
    )?;
    // Stop the cluster and remove its files when this process ends.
    let pg_ctl = bin.join("pg_ctl").to_string_lossy().to_string();
    let stop = if is_root() {
        format!("runuser -u postgres -- {pg_ctl} -D {data_s} -m immediate stop")
    } else {
        format!("{pg_ctl} -D {data_s} -m immediate stop")
    };
    let watcher = format!(
        "while kill -0 {pid} 2>/dev/null; do sleep 1; done; {stop} >/dev/null 2>&1; rm -rf {dir_s}",
        pid = std::process::id()
    );
    Command::new("sh")
        .args(["-c", &watcher])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .map_err(|e| format!("watcher: {e}"))?;
    Ok(format!("postgres://postgres@127.0.0.1:{port}/postgres"))
}
