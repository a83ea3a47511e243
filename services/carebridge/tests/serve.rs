//! `carebridge serve`, `migrate`, `print-config` and `admin model`, run as an operator would:
//! the real binary, a real SQLite file or a real Postgres server, real sockets.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly on purpose

mod common;

use common::*;
use std::path::Path;

#[test]
fn serve_all_in_one_migrates_its_file_answers_health_and_stops_on_sigterm() {
    let dir = tempfile::tempdir().unwrap();
    let server = Server::start(dir.path(), &[], &["serve"]);
    let (status, body) = server.get("/healthz");
    assert_eq!((status, body.contains("ok")), (200, true), "{body}");
    let (status, body) = server.get("/readyz");
    assert_eq!(status, 200, "{body}");
    let ready: serde_json::Value = serde_json::from_str(&body).unwrap();
    assert_eq!(ready["checks"]["store"], "ok");
    assert_eq!(ready["checks"]["models"], "ok");
    let (status, metrics) = server.get("/metrics");
    assert_eq!(status, 200);
    assert!(metrics.ends_with("# EOF\n"), "OpenMetrics text: {metrics}");
    assert!(server.terminate().success(), "a clean exit after SIGTERM");
    assert!(
        dir.path().join("carebridge.db").exists(),
        "the default store is ./carebridge.db"
    );
    // the default models were installed and activated, and the registry lists them
    let list = run(dir.path(), &[], &["admin", "model", "list"]);
    let out = text(&list.stdout);
    for kind in ["posture", "activity", "interaction"] {
        assert!(
            out.lines()
                .any(|l| l.starts_with(kind) && l.contains("yes")),
            "{out}"
        );
    }
}

#[test]
fn a_role_refuses_a_store_whose_schema_is_behind_until_migrated() {
    let dir = tempfile::tempdir().unwrap();
    let url = format!("sqlite://{}", dir.path().join("role.db").display());
    let env = [("CAREBRIDGE_DATABASE_URL", url.as_str())];
    let out = run(dir.path(), &env, &["serve", "--role", "portal"]);
    let err = text(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("schema is behind") && err.contains("carebridge migrate"),
        "{err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "one clear line: {err}");
    let migrated = run(dir.path(), &env, &["migrate"]);
    assert!(migrated.status.success(), "{}", text(&migrated.stderr));
    let expected = std::fs::read_dir(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../migrations/sqlite"),
    )
    .unwrap()
    .count();
    assert!(
        text(&migrated.stdout).contains(&format!("applied {expected} migration")),
        "{}",
        text(&migrated.stdout)
    );
    let server = Server::start(dir.path(), &env, &["serve", "--role", "portal"]);
    assert_eq!(server.get("/readyz").0, 200);
    assert!(server.terminate().success());
}

/// With `database_wait_s` (as compose and Kubernetes set it), a role started before the migrate
/// step waits for the schema instead of exiting, and serves once it is current.
#[test]
fn a_role_told_to_wait_serves_once_the_migrate_step_has_run() {
    let dir = tempfile::tempdir().unwrap();
    let url = format!("sqlite://{}", dir.path().join("role.db").display());
    let env = [
        ("CAREBRIDGE_DATABASE_URL", url.as_str()),
        ("CAREBRIDGE_DATABASE_WAIT_S", "60"),
        ("RUST_LOG", "warn"),
    ];
    let migrate = {
        let (dir, url) = (dir.path().to_path_buf(), url.clone());
        std::thread::spawn(move || {
            std::thread::sleep(std::time::Duration::from_millis(2500));
            run(
                &dir,
                &[("CAREBRIDGE_DATABASE_URL", url.as_str())],
                &["migrate"],
            )
        })
    };
    let started = std::time::Instant::now();
    let server = Server::start(dir.path(), &env, &["serve", "--role", "portal"]);
    assert!(
        started.elapsed() >= std::time::Duration::from_secs(2),
        "it served before the schema was current"
    );
    assert!(migrate.join().unwrap().status.success());
    assert_eq!(server.get("/readyz").0, 200);
    assert!(server.terminate().success());
}

#[test]
fn roles_run_on_postgres_after_migrate() {
    let rt = tokio::runtime::Runtime::new().unwrap();
    let url = rt.block_on(carebridge_store::testing::postgres_url());
    let dir = tempfile::tempdir().unwrap();
    let env = [("CAREBRIDGE_DATABASE_URL", url.as_str())];
    let refused = run(dir.path(), &env, &["serve", "--role", "recognizer"]);
    assert!(
        text(&refused.stderr).contains("carebridge migrate"),
        "{}",
        text(&refused.stderr)
    );
    assert!(run(dir.path(), &env, &["migrate"]).status.success());
    let recognizer = Server::start(dir.path(), &env, &["serve", "--role", "recognizer"]);
    let (status, body) = recognizer.get("/readyz");
    assert_eq!(status, 200, "{body}");
    let portal = Server::start(dir.path(), &env, &["serve", "--role", "portal"]);
    assert_eq!(portal.get("/healthz").0, 200);
    // Each role serves its own routes only.
    let relay = Server::start(dir.path(), &env, &["serve", "--role", "relay"]);
    assert_eq!(
        relay.get("/v1/teleop/rosebot").0,
        401,
        "the relay asks who you are"
    );
    assert_eq!(
        portal.get("/v1/teleop/rosebot").0,
        404,
        "the portal has no relay"
    );
    assert_eq!(relay.get("/v1/me").0, 404, "the relay has no portal");
    assert!(recognizer.terminate().success());
    assert!(portal.terminate().success());
    assert!(relay.terminate().success());
}

#[test]
fn settings_layer_defaults_then_file_then_environment_with_secrets_redacted() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("carebridge.toml");
    std::fs::write(&file, "database_max_connections = 3\n[http]\nlisten = \"0.0.0.0:9000\"\n[log]\nformat = \"json\"\n").unwrap();
    let env = [
        ("CAREBRIDGE_DATABASE_MAX_CONNECTIONS", "7"),
        (
            "CAREBRIDGE_DATABASE_URL",
            "postgres://cb:hunter2@db:5432/cb",
        ),
        ("CAREBRIDGE_GATEWAY__LISTEN", "0.0.0.0:2200"),
        // the command line's own variables (a robot's token, the data folders) are no settings
        ("CAREBRIDGE_ROBOT_TOKEN", "rt_not_a_setting"),
        ("CAREBRIDGE_DATA", "/srv/data"),
        ("CAREBRIDGE_DATASET_CACHE", "/srv/cache"),
    ];
    let out = run(
        dir.path(),
        &env,
        &["--config", file.to_str().unwrap(), "print-config"],
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let shown: toml::Value = toml::from_str(&text(&out.stdout)).unwrap();
    assert_eq!(
        shown["database_max_connections"].as_integer(),
        Some(7),
        "environment over file"
    );
    assert_eq!(
        shown["http"]["listen"].as_str(),
        Some("0.0.0.0:9000"),
        "file over defaults"
    );
    assert_eq!(shown["log"]["format"].as_str(), Some("json"));
    assert_eq!(
        shown["log"]["filter"].as_str(),
        Some("info"),
        "defaults where nothing else says"
    );
    assert_eq!(
        shown["gateway"]["listen"].as_str(),
        Some("0.0.0.0:2200"),
        "nested keys with __"
    );
    assert_eq!(
        shown["database_url"].as_str(),
        Some("postgres://cb:***@db:5432/cb")
    );
    assert!(!text(&out.stdout).contains("hunter2"));
    assert!(!text(&out.stdout).contains("rt_not_a_setting"));
}

#[test]
fn bad_configuration_ends_with_one_clear_line_and_a_failure() {
    let dir = tempfile::tempdir().unwrap();
    let busy = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let busy_addr = busy.local_addr().unwrap().to_string();
    let bad_toml = dir.path().join("bad.toml");
    std::fs::write(&bad_toml, "[http]\nlisten = 12\n").unwrap();
    let typo = dir.path().join("typo.toml");
    std::fs::write(&typo, "databse_url = \"sqlite://x.db\"\n").unwrap();
    // (environment, arguments, what the one line must say)
    type Case<'a> = (Vec<(&'a str, &'a str)>, Vec<&'a str>, &'a str);
    let cases: Vec<Case> = vec![
        (
            vec![("CAREBRIDGE_DATABASE_URL", "mysql://nope")],
            vec!["serve"],
            "bad database URL",
        ),
        (
            vec![("CAREBRIDGE_DATABASE_URL", "postgres://u:pw@127.0.0.1:1/x")],
            vec!["serve", "--role", "portal"],
            "store unavailable",
        ),
        (
            vec![("CAREBRIDGE_HTTP__LISTEN", busy_addr.as_str())],
            vec!["serve"],
            "cannot listen on",
        ),
        (
            vec![("CAREBRIDGE_HTTP__LISTEN", "not-an-address")],
            vec!["serve"],
            "bad configuration",
        ),
        (
            vec![],
            vec!["--config", "/nonexistent/carebridge.toml", "serve"],
            "cannot read config file",
        ),
        (
            vec![],
            vec!["--config", bad_toml.to_str().unwrap(), "serve"],
            "bad configuration",
        ),
        (
            vec![],
            vec!["--config", typo.to_str().unwrap(), "serve"],
            "databse_url",
        ),
        (
            vec![],
            vec!["admin", "model", "push", "/nonexistent/model.json"],
            "cannot read /nonexistent/model.json",
        ),
        (
            vec![],
            vec!["admin", "model", "activate", "no-such-version"],
            "no model with version no-such-version",
        ),
    ];
    for (env, args, expected) in cases {
        let out = run(dir.path(), &env, &args);
        let err = text(&out.stderr);
        assert!(!out.status.success(), "{args:?} {env:?} should fail");
        assert!(
            err.contains(expected),
            "{args:?} {env:?}: expected {expected:?} in {err:?}"
        );
        assert_eq!(
            err.trim().lines().count(),
            1,
            "{args:?}: one line, got {err:?}"
        );
        assert!(
            !err.contains("hunter2") && !err.contains(":pw@"),
            "secrets stay out of errors: {err}"
        );
    }
    drop(busy);
}

#[test]
fn model_push_list_and_activate() {
    let dir = tempfile::tempdir().unwrap();
    // A second posture model: the committed default with a new version.
    let xz =
        std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/posture.json.xz"))
            .unwrap();
    let mut json = Vec::new();
    lzma_rs::xz_decompress(&mut std::io::Cursor::new(xz), &mut json).unwrap();
    let mut model: serde_json::Value = serde_json::from_slice(&json).unwrap();
    model["version"] = "posture-test-v2".into();
    let file = dir.path().join("posture-v2.json");
    std::fs::write(&file, model.to_string()).unwrap();
    let not_a_model = dir.path().join("junk.json");
    std::fs::write(&not_a_model, "{\"hello\": 1}").unwrap();

    let pushed = run(
        dir.path(),
        &[],
        &["admin", "model", "push", file.to_str().unwrap()],
    );
    assert!(pushed.status.success(), "{}", text(&pushed.stderr));
    assert!(text(&pushed.stdout).contains("pushed posture model posture-test-v2"));
    let again = run(
        dir.path(),
        &[],
        &["admin", "model", "push", file.to_str().unwrap()],
    );
    assert!(
        text(&again.stderr).contains("already exists"),
        "{}",
        text(&again.stderr)
    );
    let junk = run(
        dir.path(),
        &[],
        &["admin", "model", "push", not_a_model.to_str().unwrap()],
    );
    assert!(
        text(&junk.stderr).contains("not a carebridge model file"),
        "{}",
        text(&junk.stderr)
    );

    let list = text(&run(dir.path(), &[], &["admin", "model", "list"]).stdout);
    let line = list
        .lines()
        .find(|l| l.contains("posture-test-v2"))
        .unwrap();
    assert!(!line.contains("yes"), "pushed without --activate: {line}");
    let activated = run(
        dir.path(),
        &[],
        &["admin", "model", "activate", "posture-test-v2"],
    );
    assert!(activated.status.success(), "{}", text(&activated.stderr));
    let list = text(&run(dir.path(), &[], &["admin", "model", "list"]).stdout);
    let active: Vec<&str> = list
        .lines()
        .filter(|l| l.starts_with("posture") && l.contains("yes"))
        .collect();
    assert_eq!(active.len(), 1, "{list}");
    assert!(active[0].contains("posture-test-v2"), "{list}");
    // serve keeps the activated model, it does not reinstall the default
    let server = Server::start(dir.path(), &[], &["serve"]);
    assert_eq!(server.get("/readyz").0, 200);
    assert!(server.terminate().success());
    let list = text(&run(dir.path(), &[], &["admin", "model", "list"]).stdout);
    assert!(
        list.lines()
            .any(|l| l.contains("posture-test-v2") && l.contains("yes")),
        "{list}"
    );
}

/// A first start that pushed the built-in posture model and died before activating it (a
/// lost connection, a kill: seen as a recognizer container's crash loop under compose) is
/// completed by the next start: the same model activated, not pushed twice, and the service
/// ready, where it used to exit at once with "no active posture model" on every restart.
#[test]
fn a_start_that_died_between_pushing_and_activating_the_default_is_completed() {
    let dir = tempfile::tempdir().unwrap();
    let committed = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/posture.json.xz");
    let mut json = Vec::new();
    lzma_rs::xz_decompress(
        &mut std::io::Cursor::new(std::fs::read(&committed).unwrap()),
        &mut json,
    )
    .unwrap();
    let model: serde_json::Value = serde_json::from_slice(&json).unwrap();
    let version = model["version"].as_str().unwrap();
    // what the dead start left: the default pushed, nothing active
    let pushed = run(
        dir.path(),
        &[],
        &["admin", "model", "push", committed.to_str().unwrap()],
    );
    assert!(pushed.status.success(), "{}", text(&pushed.stderr));
    let list = text(&run(dir.path(), &[], &["admin", "model", "list"]).stdout);
    assert!(
        !list.lines().any(|l| l.contains("yes")),
        "nothing active yet: {list}"
    );

    let server = Server::start(dir.path(), &[], &["serve"]);
    assert_eq!(server.get("/readyz").0, 200);
    assert!(server.terminate().success());
    let list = text(&run(dir.path(), &[], &["admin", "model", "list"]).stdout);
    let posture: Vec<&str> = list.lines().filter(|l| l.starts_with("posture")).collect();
    assert_eq!(posture.len(), 1, "pushed once: {list}");
    assert!(
        posture[0].contains(version) && posture[0].contains("yes"),
        "the pushed default is the active one: {list}"
    );
    for kind in ["activity", "interaction", "multimodal"] {
        assert!(
            list.lines()
                .any(|l| l.starts_with(kind) && l.contains("yes")),
            "{kind}: {list}"
        );
    }
}

/// Runs `carebridge demo --exit` in an empty folder (with `--data` when given) and checks what
/// it printed: the recognised activity, interaction and fall, the stored alert the robot heard
/// of, and how to reach the service.
fn demo_recognises_and_stores(data: Option<&Path>) -> String {
    // run from a folder inside a fresh one, so that the default `../shared/data` is inside the
    // fresh one too (and missing), whatever sits beside the system's temporary folder
    let dir = tempfile::tempdir().unwrap();
    let cwd = dir.path().join("clone");
    std::fs::create_dir(&cwd).unwrap();
    let mut args = vec!["demo", "--exit", "--speed", "20"];
    if let Some(d) = data {
        args.extend(["--data", d.to_str().unwrap()]);
    }
    let out = carebridge(&cwd, &[("CAREBRIDGE_HTTP__LISTEN", "127.0.0.1:0")], &args)
        .env_remove("CAREBRIDGE_DATA")
        .output()
        .unwrap();
    let stdout = text(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", text(&out.stderr));
    for expected in [
        "activity \"drinking water\"",
        "interaction \"hugging\"",
        "FALL Warning",
        "FALL Emergency",
        "Emergency Open",
        "carebridge demo is serving on http://127.0.0.1:",
        "drive robot-ada (simulated, through the SSH gateway): http://127.0.0.1:",
    ] {
        assert!(
            stdout.contains(expected),
            "missing {expected:?} in:\n{stdout}"
        );
    }
    let warning = stdout.find("FALL Warning").unwrap();
    let emergency = stdout.find("FALL Emergency").unwrap();
    assert!(warning < emergency, "warning first");
    let stored = stdout
        .lines()
        .find(|l| l.trim_start().starts_with("alert "))
        .unwrap();
    let id = stored.split_whitespace().nth(1).unwrap();
    assert!(
        stdout[warning..].contains(id),
        "the robot heard of the stored alert {id}"
    );
    stdout
}

#[test]
fn demo_streams_real_recordings_and_a_fall_and_stores_the_alert() {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
    let stdout = demo_recognises_and_stores(Some(&data));
    assert!(stdout.contains("reading the recordings in "), "{stdout}");
}

/// A person who cloned the repository alone: no dataset anywhere, the demo started from an
/// empty folder, and it runs on the committed sample built into the binary.
#[test]
fn demo_runs_from_any_folder_on_the_committed_sample() {
    let stdout = demo_recognises_and_stores(None);
    assert!(
        stdout.contains("the committed sample (no ../shared/data"),
        "{stdout}"
    );
    let dir = tempfile::tempdir().unwrap();
    let missing = run(
        dir.path(),
        &[],
        &["demo", "--exit", "--data", "/nowhere/datasets"],
    );
    assert!(!missing.status.success());
    assert!(
        text(&missing.stderr).contains("--data /nowhere/datasets: no such folder"),
        "{}",
        text(&missing.stderr)
    );
}
