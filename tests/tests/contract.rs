//! The portal's contract, checked from outside by schemathesis (PyPI): it reads the served
//! OpenAPI document and fuzzes every operation with an admin session, and must find no server
//! error and no response that breaks the document (status, content type, schema).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use carebridge_e2e::{Stack, PASSWORD};
use std::time::Duration;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn schemathesis_finds_no_server_error_and_no_schema_violation() {
    carebridge_testkit::provide(carebridge_testkit::Tool::Schemathesis);
    let stack = Stack::start(false).await;
    let client = reqwest::Client::new();
    let login: serde_json::Value = client
        .post(format!("{}/v1/login", stack.base))
        .json(&serde_json::json!({"username": "root", "password": PASSWORD}))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let token = login["token"].as_str().unwrap().to_string();
    let report = tempfile::tempdir().unwrap();
    let run = tokio::process::Command::new("st")
        .arg("run")
        .arg(format!("{}/v1/openapi.json", stack.base))
        .args(["--header", &format!("Authorization: Bearer {token}")])
        .args(["--checks", "not_a_server_error,status_code_conformance,content_type_conformance,response_schema_conformance"])
        // Logging out would end the session the run uses; the live stream never ends (it is
        // tested over real sockets in services/portal/tests/live.rs).
        .args(["--exclude-path", "/v1/logout", "--exclude-path", "/v1/alerts/stream"])
        // One worker: with two, hypothesis's description cache races inside schemathesis
        // (a KeyError in `get_pretty_function_description`, reported as a Runtime Error).
        .args(["--max-examples", "25", "--seed", "20261213", "--workers", "1"])
        .args(["--request-timeout", "30", "--no-color"])
        .arg("--report-junit-path")
        .arg(report.path().join("junit.xml"))
        // its example database goes to the working directory: keep it out of the checkout
        .current_dir(report.path())
        .kill_on_drop(true)
        .output();
    let out = tokio::time::timeout(Duration::from_secs(900), run)
        .await
        .expect("schemathesis finished within 15 minutes")
        .expect("schemathesis (`pip install schemathesis`; .ci/run does)");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "schemathesis found problems:\n{stdout}\n{stderr}"
    );
    // It really tested the API: the summary names operations it passed.
    assert!(stdout.contains("passed"), "{stdout}");
    stack.shutdown.cancel();
}
