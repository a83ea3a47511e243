//! `carebridge admin`, run as an operator would: persons, accounts, assignments, robots with
//! their token printed once, SSH keys and ports, on a real SQLite file; then a portal served on
//! that file lets the new caregiver in and shows her the person, and the audit log names the CLI.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::*;
use std::io::Write;
use std::process::Stdio;

const KEY: &str =
    "ssh-ed25519 AAAAC3NzaC1lZDI1NTE5AAAAIOMqqnkVzrm0SdG6UOoqKLsabgH5C9okWi0dh2l9GKJl robot@home";

#[test]
fn an_operator_sets_up_a_home_and_the_caregiver_can_log_in() {
    let dir = tempfile::tempdir().unwrap();
    let db = format!("sqlite://{}", dir.path().join("cb.db").display());
    let env = [("CAREBRIDGE_DATABASE_URL", db.as_str())];
    let ok = |args: &[&str]| {
        let out = run(dir.path(), &env, args);
        assert!(out.status.success(), "{args:?}: {}", text(&out.stderr));
        text(&out.stdout)
    };
    assert!(ok(&["migrate"]).contains("schema at version"));
    assert!(ok(&["admin", "person", "add", "Grandma Rose"]).contains("person 1 \"Grandma Rose\""));

    // The password comes on standard input, never on the command line.
    let add = |password: &str| {
        let mut child = carebridge(
            dir.path(),
            &env,
            &[
                "admin",
                "caregiver",
                "add",
                "alice",
                "--display-name",
                "Alice",
            ],
        )
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
        writeln!(child.stdin.take().unwrap(), "{password}").unwrap();
        child.wait_with_output().unwrap()
    };
    let short = add("short");
    assert!(!short.status.success());
    assert!(
        text(&short.stderr).contains("password"),
        "{}",
        text(&short.stderr)
    );
    assert!(add("a long enough password").status.success());
    ok(&["admin", "assign", "alice", "1"]);
    let missing = run(dir.path(), &env, &["admin", "assign", "nobody", "1"]);
    assert!(
        text(&missing.stderr).contains("no account \"nobody\""),
        "{}",
        text(&missing.stderr)
    );

    let robot = ok(&[
        "admin", "robot", "add", "rosebot", "--person", "1", "--port", "9090",
    ]);
    let token = robot
        .lines()
        .find(|l| l.starts_with("cbr_"))
        .expect("the token is printed")
        .to_string();
    let listed = ok(&["admin", "robot", "list"]);
    assert!(
        listed.contains("rosebot") && listed.contains("[9090]"),
        "{listed}"
    );
    assert!(!listed.contains(&token), "the token is shown once only");
    assert!(!listed.contains("camera"), "{listed}");
    // the recognizer found the robot's camera 20° off level: the list says so
    tokio::runtime::Runtime::new().unwrap().block_on(async {
        let store = carebridge_store::open(&db, 1).unwrap();
        let robot = store.robot_by_name("rosebot").await.unwrap().unwrap();
        let camera = carebridge_proto::rest::RobotCamera {
            tilt_deg: 20.4,
            up: [0.0, 0.9373, 0.3486],
            turned: true,
            found_at: 0,
        };
        store
            .set_robot_camera(robot.robot.id, &camera)
            .await
            .unwrap();
    });
    let listed = ok(&["admin", "robot", "list"]);
    assert!(
        listed.contains("rosebot") && listed.contains("camera 20° off level, levelled"),
        "{listed}"
    );
    std::fs::write(dir.path().join("robot.pub"), KEY).unwrap();
    assert!(ok(&["admin", "robot", "add-key", "rosebot", "robot.pub"]).contains("SHA256:"));
    ok(&["admin", "robot", "ports", "rosebot", "9090", "8080"]);
    let bad = run(
        dir.path(),
        &env,
        &["admin", "robot", "ports", "rosebot", "0"],
    );
    assert!(!bad.status.success());
    let rotated = ok(&["admin", "robot", "rotate-token", "rosebot"]);
    assert!(!rotated.contains(&token));

    // The portal on the same file: Alice logs in and sees Grandma Rose and her robot.
    let portal = Server::start(dir.path(), &env, &["serve", "--role", "portal"]);
    let client = reqwest::blocking::Client::new();
    let login: serde_json::Value = client
        .post(format!("{}/v1/login", portal.base))
        .json(&serde_json::json!({"username": "alice", "password": "a long enough password"}))
        .send()
        .unwrap()
        .json()
        .unwrap();
    let bearer = login["token"].as_str().expect("logged in").to_string();
    let persons: serde_json::Value = client
        .get(format!("{}/v1/persons", portal.base))
        .bearer_auth(&bearer)
        .send()
        .unwrap()
        .json()
        .unwrap();
    assert_eq!(persons[0]["name"], "Grandma Rose");
    let robots: serde_json::Value = client
        .get(format!("{}/v1/robots", portal.base))
        .bearer_auth(&bearer)
        .send()
        .unwrap()
        .json()
        .unwrap();
    assert_eq!(robots[0]["allowed_ports"], serde_json::json!([8080, 9090]));
    assert!(portal.terminate().success());

    let audit = ok(&["admin", "audit"]);
    for action in [
        "person_created",
        "caregiver_created",
        "assigned",
        "robot_created",
        "robot_key_added",
        "robot_ports_set",
        "robot_token_rotated",
        "login",
    ] {
        assert!(
            audit.contains(action),
            "{action} not in the audit log:\n{audit}"
        );
    }
    assert!(audit.contains("admin-cli"));
}
