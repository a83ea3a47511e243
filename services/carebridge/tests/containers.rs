//! The deployment as users get it: the project's Dockerfile built with podman (its runtime
//! stage, on a Debian base made from Debian's packages, around the binary this test run built)
//! and run; and the Kubernetes manifests rendered with kustomize and validated offline against
//! the Kubernetes schemas. Every tool is provided when missing (crates/testkit).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use carebridge_testkit::podman::{debian_base, podman, podman_ok};
use carebridge_testkit::{kustomize, provide, repo, Tool};
use common::text;
use std::io::Write;
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// What our layers may add to the base image: the stripped binary (about 43 MB) and curl for
/// the HEALTHCHECK (about 49 MB together; the limit caught the default models compiled in four
/// times over, at 81 MB).
const MAX_OWN_LAYERS_BYTES: u64 = 60_000_000;

/// The image, built once per test run: `podman build --build-arg BINARY_FROM=prebuilt` on a
/// context holding only the stripped binary, the very runtime stage `docker build .` ends in.
fn image() -> &'static str {
    static IMAGE: OnceLock<String> = OnceLock::new();
    IMAGE.get_or_init(|| {
        let base = debian_base();
        let ctx = tempfile::tempdir().unwrap();
        let stripped = Command::new("objcopy")
            .args(["--strip-debug", env!("CARGO_BIN_EXE_carebridge")])
            .arg(ctx.path().join("carebridge"))
            .status()
            .unwrap();
        assert!(stripped.success(), "objcopy --strip-debug");
        // one tag for every run: the previous run's image is replaced, not kept
        let tag = "localhost/carebridge:test".to_string();
        let _ = podman().args(["rmi", "-f", &tag]).output();
        let dockerfile = repo().join("Dockerfile").display().to_string();
        let started = Instant::now();
        podman_ok(&[
            "build",
            "--format",
            "docker", // OCI images have no HEALTHCHECK
            "--build-arg",
            "BINARY_FROM=prebuilt",
            "--build-arg",
            &format!("RUNTIME_IMAGE={base}"),
            "-t",
            &tag,
            "-f",
            &dockerfile,
            ctx.path().to_str().unwrap(),
        ]);
        eprintln!("built {tag} in {:.0?}", started.elapsed());
        tag
    })
}

fn size(image: &str) -> u64 {
    podman_ok(&["image", "inspect", "--format", "{{.Size}}", image])
        .trim()
        .parse()
        .unwrap()
}

/// A container that is removed, with its volume, when the test ends.
struct Container {
    name: String,
    volume: String,
}

impl Drop for Container {
    fn drop(&mut self) {
        let _ = podman().args(["rm", "-f", "-t", "1", &self.name]).output();
        let _ = podman().args(["volume", "rm", "-f", &self.volume]).output();
    }
}

impl Container {
    fn exec(&self, args: &[&str], stdin: Option<&str>) -> String {
        exec_in(&self.name, args, stdin)
    }

    /// The host port published for the container's 8080.
    fn http_port(&self) -> u16 {
        let out = podman_ok(&["port", &self.name, "8080/tcp"]);
        out.trim().rsplit(':').next().unwrap().parse().unwrap()
    }
}

/// Runs `args` in the container `name` (with `stdin` on its standard input); its output.
fn exec_in(name: &str, args: &[&str], stdin: Option<&str>) -> String {
    let mut child = podman()
        .args(["exec", "-i", name])
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    if let Some(s) = stdin {
        writeln!(child.stdin.take().unwrap(), "{s}").unwrap();
    } else {
        drop(child.stdin.take());
    }
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "exec {args:?} in {name}: {}{}",
        text(&out.stdout),
        text(&out.stderr)
    );
    text(&out.stdout)
}

fn wait_healthy(base: &str) {
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        if reqwest::blocking::get(format!("{base}/readyz")).is_ok_and(|r| r.status() == 200) {
            return;
        }
        assert!(Instant::now() < deadline, "{base}/readyz never answered");
        std::thread::sleep(Duration::from_millis(200));
    }
}

fn alerts(base: &str, password: &str) -> serde_json::Value {
    reqwest::blocking::Client::new()
        .get(format!("{base}/v1/alerts"))
        .bearer_auth(login(base, password))
        .send()
        .unwrap()
        .json()
        .unwrap()
}

/// The caregiver's password of the home [`set_up_home`] makes.
const PASSWORD: &str = "a long enough password";

/// What an operator does first, through `exec` (a `carebridge` inside a container): person 1
/// "Grandma Rose", her caregiver alice (password [`PASSWORD`]) and her robot rosebot; the
/// robot's token.
fn set_up_home(exec: impl Fn(&[&str], Option<&str>) -> String) -> String {
    exec(
        &["carebridge", "admin", "person", "add", "Grandma Rose"],
        None,
    );
    exec(
        &[
            "carebridge",
            "admin",
            "caregiver",
            "add",
            "alice",
            "--display-name",
            "Alice",
        ],
        Some(PASSWORD),
    );
    exec(&["carebridge", "admin", "assign", "alice", "1"], None);
    let robot = exec(
        &[
            "carebridge",
            "admin",
            "robot",
            "add",
            "rosebot",
            "--person",
            "1",
        ],
        None,
    );
    robot
        .lines()
        .find(|l| l.starts_with("cbr_"))
        .expect("the token is printed")
        .to_string()
}

/// Through the container, as a user runs it: small, non-root, healthy by its own HEALTHCHECK;
/// a robot on the host streams a fall synthesised from real recordings into it and the
/// caregiver sees the alert over REST; the alert survives a restart (the named volume).
#[test]
fn the_image_is_small_runs_as_non_root_is_healthy_and_recognises_a_fall() {
    let image = image();
    let (total, base) = (size(image), size(debian_base()));
    eprintln!(
        "image {image}: {:.1} MB, of which the base {:.1} MB and ours {:.1} MB",
        total as f64 / 1e6,
        base as f64 / 1e6,
        (total - base) as f64 / 1e6
    );
    assert!(
        total - base < MAX_OWN_LAYERS_BYTES,
        "our layers are {} bytes",
        total - base
    );
    let config = podman_ok(&[
        "image",
        "inspect",
        "--format",
        "{{.Config.User}} {{.Config.Healthcheck.Test}}",
        image,
    ]);
    assert!(config.starts_with("10001:10001 "), "{config}");
    assert!(config.contains("/healthz"), "{config}");

    let name = format!("carebridge-test-{}", std::process::id());
    let c = Container {
        volume: format!("{name}-data"),
        name,
    };
    podman_ok(&[
        "run",
        "-d",
        "--name",
        &c.name,
        "-p",
        "127.0.0.1::8080",
        "-v",
        &format!("{}:/var/lib/carebridge", c.volume),
        // the replay runs faster than real time
        "-e",
        "CAREBRIDGE_RECOGNIZER__LIMITS__MAX_FRAMES_PER_SECOND=400",
        image,
    ]);
    let base_url = format!("http://127.0.0.1:{}", c.http_port());
    wait_healthy(&base_url);
    assert_eq!(c.exec(&["id", "-u"], None).trim(), "10001");
    let health = podman()
        .args(["healthcheck", "run", &c.name])
        .output()
        .unwrap();
    assert!(
        health.status.success(),
        "HEALTHCHECK: {}{}",
        text(&health.stdout),
        text(&health.stderr)
    );

    // the operator sets up a home inside the container
    let password = PASSWORD;
    let token = set_up_home(|args, stdin| c.exec(args, stdin));
    let token = token.as_str();

    // a robot on the host streams a synthesised fall (the first seed the detector sees)
    let data = repo().join("../shared/data");
    let url = format!("ws://127.0.0.1:{}/v1/stream", c.http_port());
    let heard = (0..6).any(|seed| {
        let out = common::run(
            &std::env::temp_dir(),
            &[],
            &[
                "robot",
                "replay",
                "--url",
                &url,
                "--token",
                token,
                "--fall",
                "--speed",
                "8",
                "--seed",
                &seed.to_string(),
                "--data",
                data.to_str().unwrap(),
            ],
        );
        assert!(out.status.success(), "{}", text(&out.stderr));
        text(&out.stdout).contains("FALL Warning")
    });
    assert!(heard, "the robot heard of no fall");
    let before = alerts(&base_url, password);
    let items = before["items"]
        .as_array()
        .unwrap_or_else(|| panic!("{before}"));
    assert!(!items.is_empty(), "{before}");

    // restarted, the container keeps what was stored (the named volume)
    podman_ok(&["restart", "-t", "10", &c.name]);
    let base_url = format!("http://127.0.0.1:{}", c.http_port());
    wait_healthy(&base_url);
    let after = alerts(&base_url, password);
    assert_eq!(
        after["items"], before["items"],
        "the alerts survive a restart"
    );
}

/// Every overlay renders, every rendered manifest validates against the Kubernetes 1.37 schemas
/// (strict: unknown fields are errors), and the properties deploy/README.md promises hold.
#[test]
fn kubernetes_manifests_render_validate_and_keep_their_promises() {
    provide(Tool::Kustomize);
    provide(Tool::KubernetesValidate);
    let overlays = repo().join("deploy/k8s/overlays");
    let mut names: Vec<String> = std::fs::read_dir(&overlays)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert!(names.len() >= 2, "{names:?}");
    for overlay in names {
        let out = Command::new(kustomize())
            .arg("build")
            .arg(overlays.join(&overlay))
            .output()
            .unwrap();
        assert!(out.status.success(), "{overlay}: {}", text(&out.stderr));
        let dir = tempfile::tempdir().unwrap();
        let rendered = dir.path().join(format!("{overlay}.yaml"));
        std::fs::write(&rendered, &out.stdout).unwrap();
        let valid = Command::new("kubernetes-validate")
            .args(["--strict", "--quiet"])
            .arg(&rendered)
            .output()
            .unwrap();
        assert!(
            valid.status.success(),
            "{overlay}: {}{}",
            text(&valid.stdout),
            text(&valid.stderr)
        );
        check_promises(&overlay, &documents(&rendered));
    }
}

/// The rendered YAML documents as JSON (PyYAML comes with kubernetes-validate).
fn documents(rendered: &std::path::Path) -> Vec<serde_json::Value> {
    let out = Command::new("python3")
        .args([
            "-c",
            "import json, sys, yaml; print(json.dumps([d for d in yaml.safe_load_all(open(sys.argv[1])) if d]))",
        ])
        .arg(rendered)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

fn check_promises(overlay: &str, docs: &[serde_json::Value]) {
    let of_kind = |kind: &str| -> Vec<&serde_json::Value> {
        docs.iter().filter(|d| d["kind"] == kind).collect()
    };
    let named = |kind: &str, name: &str| {
        of_kind(kind)
            .into_iter()
            .find(|d| d["metadata"]["name"] == name)
            .unwrap_or_else(|| panic!("{overlay}: no {kind} {name}"))
    };
    assert!(
        of_kind("Secret").is_empty(),
        "{overlay}: secrets are never committed"
    );
    for role in ["recognizer", "portal", "relay", "gateway"] {
        let d = named("Deployment", &format!("carebridge-{role}"));
        let pod = &d["spec"]["template"]["spec"];
        assert_eq!(
            pod["securityContext"]["runAsNonRoot"], true,
            "{overlay} {role}"
        );
        let c = &pod["containers"][0];
        assert_eq!(
            c["securityContext"]["readOnlyRootFilesystem"], true,
            "{overlay} {role}"
        );
        assert_eq!(
            c["readinessProbe"]["httpGet"]["path"], "/readyz",
            "{overlay} {role}"
        );
        assert_eq!(
            c["livenessProbe"]["httpGet"]["path"], "/healthz",
            "{overlay} {role}"
        );
        for kind in ["requests", "limits"] {
            for what in ["cpu", "memory"] {
                assert!(
                    c["resources"][kind][what].is_string(),
                    "{overlay} {role}: resources.{kind}.{what}"
                );
            }
        }
        let url = c["env"]
            .as_array()
            .unwrap()
            .iter()
            .find(|e| e["name"] == "CAREBRIDGE_DATABASE_URL")
            .unwrap_or_else(|| panic!("{overlay} {role}: no database URL"));
        assert_eq!(
            url["valueFrom"]["secretKeyRef"]["name"], "carebridge-database",
            "{overlay} {role}: the URL comes from a Secret"
        );
    }
    for role in ["recognizer", "portal"] {
        let replicas = named("Deployment", &format!("carebridge-{role}"))["spec"]["replicas"]
            .as_u64()
            .unwrap();
        assert!(replicas >= 2, "{overlay} {role}: {replicas} replicas");
        named("PodDisruptionBudget", &format!("carebridge-{role}"));
        let hpa = named("HorizontalPodAutoscaler", &format!("carebridge-{role}"));
        assert!(hpa["spec"]["minReplicas"].as_u64().unwrap() >= 2);
    }
    assert_eq!(
        named("Job", "carebridge-migrate")["spec"]["template"]["spec"]["containers"][0]["args"][0],
        "migrate"
    );
    let ingress = named("Ingress", "carebridge");
    assert_eq!(
        ingress["metadata"]["annotations"]["nginx.ingress.kubernetes.io/proxy-read-timeout"],
        "3600",
        "{overlay}: WebSockets outlive the default 60 s"
    );
    // the tunnels: only the relay reaches the gateway's other ports
    let tunnels = named("NetworkPolicy", "carebridge-tunnels-from-relay");
    assert_eq!(
        tunnels["spec"]["ingress"][0]["from"][0]["podSelector"]["matchLabels"]
            ["app.kubernetes.io/name"],
        "carebridge-relay"
    );
    let db = named("NetworkPolicy", "carebridge-database-from-roles");
    assert_eq!(
        db["spec"]["ingress"][0]["from"][0]["podSelector"]["matchLabels"]
            ["carebridge/database-client"],
        "true"
    );
    named("NetworkPolicy", "carebridge-default-deny");
}

/// A free TCP port on loopback (bound, then let go).
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// `deploy/compose.yaml` under podman-compose, as one project; taken down with its volumes
/// when the test ends.
struct Compose {
    project: String,
    env: Vec<(String, String)>,
}

impl Compose {
    fn command(&self, args: &[&str]) -> Command {
        let mut cmd = Command::new("podman-compose");
        cmd.env(
            "CONTAINERS_CONF",
            repo().join("tests/podman/containers.conf"),
        )
        .args(["-p", &self.project, "-f"])
        .arg(repo().join("deploy/compose.yaml"))
        .args(args)
        .stdin(Stdio::null());
        for (k, v) in &self.env {
            cmd.env(k, v);
        }
        cmd
    }

    fn ok(&self, args: &[&str]) {
        let out = self.command(args).output().unwrap();
        assert!(
            out.status.success(),
            "podman-compose {args:?}: {}{}",
            text(&out.stdout),
            text(&out.stderr)
        );
    }

    fn port(&self, name: &str) -> u16 {
        self.env
            .iter()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.parse().unwrap())
            .unwrap()
    }

    fn container(&self, service: &str) -> String {
        format!("{}_{service}_1", self.project)
    }

    /// Waits for `base/readyz` as long as a role waits for the schema (the compose file's
    /// `CAREBRIDGE_DATABASE_WAIT_S`, 120 s, plus Postgres's first start); if it never answers,
    /// fails with what each container's state and log say.
    fn wait_healthy(&self, base: &str) {
        let deadline = Instant::now() + Duration::from_secs(180);
        loop {
            if reqwest::blocking::get(format!("{base}/readyz")).is_ok_and(|r| r.status() == 200) {
                return;
            }
            if Instant::now() >= deadline {
                let mut why = text(&self.command(&["ps"]).output().unwrap().stdout);
                for service in [
                    "postgres",
                    "migrate",
                    "portal",
                    "recognizer",
                    "relay",
                    "gateway",
                ] {
                    let logs = podman()
                        .args(["logs", "--tail", "40", &self.container(service)])
                        .output()
                        .unwrap();
                    why.push_str(&format!(
                        "\n--- {service}:\n{}{}",
                        text(&logs.stdout),
                        text(&logs.stderr)
                    ));
                }
                panic!("{base}/readyz never answered:\n{why}");
            }
            std::thread::sleep(Duration::from_millis(200));
        }
    }
}

impl Drop for Compose {
    fn drop(&mut self) {
        let volumes =
            anonymous_volumes(&format!("label=io.podman.compose.project={}", self.project));
        let _ = self.command(&["down", "-v", "-t", "2"]).output();
        remove_volumes(&volumes);
    }
}

/// The anonymous volumes (the image's `VOLUME` with nothing mounted there) of the containers
/// that `podman ps --filter filter` lists: `podman-compose down -v` and `podman kube down`
/// remove named volumes only, and the tests left four of these behind on every run.
fn anonymous_volumes(filter: &str) -> Vec<String> {
    let ids = podman()
        .args(["ps", "-a", "-q", "--filter", filter])
        .output()
        .map(|o| text(&o.stdout))
        .unwrap_or_default();
    let ids: Vec<&str> = ids.split_whitespace().collect();
    if ids.is_empty() {
        return Vec::new();
    }
    let mounts = podman()
        .args(["inspect", "--format", "{{range .Mounts}}{{.Name}} {{end}}"])
        .args(&ids)
        .output()
        .map(|o| text(&o.stdout))
        .unwrap_or_default();
    mounts
        .split_whitespace()
        .filter(|name| name.len() == 64 && name.bytes().all(|b| b.is_ascii_hexdigit()))
        .map(str::to_string)
        .collect()
}

fn remove_volumes(names: &[String]) {
    if !names.is_empty() {
        let _ = podman().args(["volume", "rm", "-f"]).args(names).output();
    }
}

/// Reads one alert stream (SSE) and keeps every `data:` line it sends.
fn listen_for_alerts(base: &str, bearer: &str) -> std::sync::Arc<std::sync::Mutex<Vec<String>>> {
    use std::io::BufRead;
    let seen = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    let resp = reqwest::blocking::Client::builder()
        .timeout(None)
        .build()
        .unwrap()
        .get(format!("{base}/v1/alerts/stream"))
        .bearer_auth(bearer)
        .send()
        .unwrap();
    assert_eq!(resp.status(), 200);
    let out = seen.clone();
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(resp).lines() {
            let Ok(line) = line else { break };
            if let Some(data) = line.strip_prefix("data:") {
                out.lock().unwrap().push(data.trim().to_string());
            }
        }
    });
    seen
}

fn login(base: &str, password: &str) -> String {
    let login: serde_json::Value = reqwest::blocking::Client::new()
        .post(format!("{base}/v1/login"))
        .json(&serde_json::json!({"username": "alice", "password": password}))
        .send()
        .unwrap()
        .json()
        .unwrap();
    login["token"].as_str().expect("logged in").to_string()
}

/// The one-VM deployment: `deploy/compose.yaml` up with podman-compose (Postgres, the migrate
/// step, the four roles, each in its own container). From the host: a robot streams a fall
/// synthesised from real recordings into the recognizer container, which is restarted
/// mid-stream; the robot reconnects and resumes, and the caregiver sees exactly one new alert
/// through the portal container's REST and live stream. Taken down and up again, the data is
/// still there (named volume).
#[test]
fn compose_brings_up_the_stack_and_a_fall_reaches_the_caregiver_through_a_restart() {
    let image = image();
    provide(Tool::PodmanCompose);
    let postgres = "localhost/postgres:15-test";
    let base = debian_base();
    podman_ok(&[
        "build",
        "-t",
        postgres,
        "--build-arg",
        &format!("BASE_IMAGE={base}"),
        repo().join("deploy/postgres").to_str().unwrap(),
    ]);
    let mut env = vec![
        (
            "POSTGRES_PASSWORD".to_string(),
            "a compose test password".to_string(),
        ),
        ("CAREBRIDGE_IMAGE".to_string(), image.to_string()),
        ("POSTGRES_IMAGE".to_string(), postgres.to_string()),
        ("CAREBRIDGE_BIND".to_string(), "127.0.0.1".to_string()),
    ];
    for port in [
        "CAREBRIDGE_PORTAL_PORT",
        "CAREBRIDGE_RECOGNIZER_PORT",
        "CAREBRIDGE_RELAY_PORT",
        "CAREBRIDGE_GATEWAY_PORT",
    ] {
        env.push((port.to_string(), free_port().to_string()));
    }
    let stack = Compose {
        project: format!("cbtest{}", std::process::id()),
        env,
    };
    let started = Instant::now();
    stack.ok(&["up", "-d"]);
    let portal = format!("http://127.0.0.1:{}", stack.port("CAREBRIDGE_PORTAL_PORT"));
    let recognizer = format!(
        "http://127.0.0.1:{}",
        stack.port("CAREBRIDGE_RECOGNIZER_PORT")
    );
    let relay = format!("http://127.0.0.1:{}", stack.port("CAREBRIDGE_RELAY_PORT"));
    for base in [&portal, &recognizer, &relay] {
        stack.wait_healthy(base);
    }
    eprintln!("compose up and ready in {:.0?}", started.elapsed());

    // the operator sets up a home through the portal's container
    let portal_container = stack.container("portal");
    let password = PASSWORD;
    let token = set_up_home(|args, stdin| exec_in(&portal_container, args, stdin));
    let bearer = login(&portal, password);
    let live = listen_for_alerts(&portal, &bearer);

    // a fall the detector sees, streamed at twice real time; the recognizer is restarted
    // while the robot streams, before the fall (at about 4.4 s of the recording, 2.2 s here):
    // the detector needs the person standing before the descent, and a restart during the
    // descent itself loses what the old process had seen (a limit the robot client cannot
    // make up for: it does not know which frames the old process read)
    let data = repo().join("../shared/data");
    let url = format!(
        "ws://127.0.0.1:{}/v1/stream",
        stack.port("CAREBRIDGE_RECOGNIZER_PORT")
    );
    let mut robot = common::carebridge(
        &std::env::temp_dir(),
        &[],
        &[
            "robot",
            "replay",
            "--url",
            &url,
            "--token",
            &token,
            "--fall",
            "--speed",
            "2",
            "--seed",
            "0",
            "--data",
            data.to_str().unwrap(),
        ],
    )
    .stdout(Stdio::piped())
    .stderr(Stdio::piped())
    .spawn()
    .unwrap();
    // its lines as they come; the restart once it has been welcomed and streams
    let stdout = robot.stdout.take().unwrap();
    let (welcomed_tx, welcomed) = std::sync::mpsc::channel::<()>();
    let reader = std::thread::spawn(move || {
        use std::io::BufRead;
        let mut said = String::new();
        for line in std::io::BufReader::new(stdout)
            .lines()
            .map_while(Result::ok)
        {
            if line.starts_with("welcome") {
                let _ = welcomed_tx.send(());
            }
            said.push_str(&line);
            said.push('\n');
        }
        said
    });
    welcomed
        .recv_timeout(Duration::from_secs(60))
        .expect("the robot was welcomed");
    std::thread::sleep(Duration::from_millis(300));
    podman_ok(&["restart", "-t", "10", &stack.container("recognizer")]);
    let out = robot.wait_with_output().unwrap();
    let said = reader.join().unwrap();
    eprintln!("the robot said:\n{said}{}", text(&out.stderr));
    assert!(out.status.success(), "{said}{}", text(&out.stderr));
    assert!(
        said.contains("FALL Warning"),
        "the robot heard of the fall:\n{said}"
    );
    let sessions: std::collections::BTreeSet<&str> = said
        .lines()
        .filter_map(|l| l.split("session ").nth(1))
        .map(|s| s.split_whitespace().next().unwrap_or(s))
        .collect();
    assert_eq!(
        sessions.len(),
        1,
        "one session, resumed: {sessions:?}\n{said}"
    );
    assert!(
        said.matches("welcome: session").count() >= 2,
        "the robot reconnected to the restarted recognizer:\n{said}"
    );

    let listed = alerts(&portal, password);
    let items = listed["items"].as_array().unwrap();
    assert_eq!(items.len(), 1, "one fall, one alert: {listed}");
    let id = items[0]["id"].as_str().unwrap().to_string();
    let deadline = Instant::now() + Duration::from_secs(20);
    while !live.lock().unwrap().iter().any(|d| d.contains(&id)) {
        assert!(Instant::now() < deadline, "the live stream never sent {id}");
        std::thread::sleep(Duration::from_millis(100));
    }

    // teleoperation: a simulated robot on the host opens `ssh -R` to the gateway container;
    // the caregiver's command through the relay container reaches it and it moves
    let moved = drive_through_the_tunnel(&stack, &portal_container, &bearer);
    eprintln!("the robot moved {moved:.2} m on the caregiver's command");
    assert!(moved > 0.05, "the robot moved {moved} m");

    // down and up again: the store's volume keeps the alert
    let volumes = anonymous_volumes(&format!(
        "label=io.podman.compose.project={}",
        stack.project
    ));
    stack.ok(&["down", "-t", "5"]);
    remove_volumes(&volumes);
    stack.ok(&["up", "-d"]);
    stack.wait_healthy(&portal);
    let again = alerts(&portal, password);
    assert_eq!(
        again["items"], listed["items"],
        "the data survives down and up"
    );
}

/// The robot's side (`carebridge robot sim` and OpenSSH's `ssh -N -R` to the gateway container)
/// and the caregiver's (a WebSocket to the relay container: take the lease, command 0.3 m/s);
/// how far the robot's odometry says it went.
fn drive_through_the_tunnel(stack: &Compose, portal_container: &str, bearer: &str) -> f64 {
    use futures_util::{SinkExt, StreamExt};
    use tokio_tungstenite::tungstenite::{client::IntoClientRequest, Message};
    provide(Tool::OpensshClient);
    let dir = tempfile::tempdir().unwrap();
    let key = dir.path().join("robot_key");
    let made = Command::new("ssh-keygen")
        .args(["-q", "-t", "ed25519", "-N", "", "-f"])
        .arg(&key)
        .status()
        .unwrap();
    assert!(made.success());
    let public = std::fs::read_to_string(dir.path().join("robot_key.pub")).unwrap();
    exec_in(
        portal_container,
        &["carebridge", "admin", "robot", "add-key", "rosebot", "-"],
        Some(public.trim()),
    );
    exec_in(
        portal_container,
        &["carebridge", "admin", "robot", "ports", "rosebot", "9090"],
        None,
    );
    let sim_port = free_port();
    let sim_listen = format!("127.0.0.1:{sim_port}");
    struct Killed(std::process::Child);
    impl Drop for Killed {
        fn drop(&mut self) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
    let _sim = Killed(
        common::carebridge(dir.path(), &[], &["robot", "sim", "--listen", &sim_listen])
            .stdout(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let _ssh = Killed(
        Command::new("ssh")
            .args(["-N", "-R", &format!("9090:127.0.0.1:{sim_port}")])
            .args([
                "-p",
                &stack.port("CAREBRIDGE_GATEWAY_PORT").to_string(),
                "-i",
            ])
            .arg(&key)
            .args([
                "-o",
                "IdentitiesOnly=yes",
                "-o",
                "BatchMode=yes",
                "-o",
                "StrictHostKeyChecking=no",
                "-o",
                "ExitOnForwardFailure=yes",
                "-o",
                "ServerAliveInterval=1",
                "-o",
                "ConnectTimeout=10",
                "-F",
                "/dev/null",
            ])
            .arg("-o")
            .arg(format!(
                "UserKnownHostsFile={}",
                dir.path().join("known_hosts").display()
            ))
            .arg("rosebot@127.0.0.1")
            .stdin(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let url = format!(
        "ws://127.0.0.1:{}/v1/teleop/rosebot",
        stack.port("CAREBRIDGE_RELAY_PORT")
    );
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let deadline = tokio::time::Instant::now() + Duration::from_secs(60);
        // the relay finds the tunnel once the gateway has recorded it: until then, offline
        let mut ws = loop {
            let mut request = url.as_str().into_client_request().unwrap();
            request
                .headers_mut()
                .insert("authorization", format!("Bearer {bearer}").parse().unwrap());
            let (mut ws, _) = tokio_tungstenite::connect_async(request).await.unwrap();
            let online = tokio::time::timeout(Duration::from_secs(5), async {
                while let Some(Ok(Message::Text(t))) = ws.next().await {
                    let v: serde_json::Value = serde_json::from_str(t.as_str()).unwrap();
                    if v["type"] == "state" && v["robot_online"] == true {
                        return true;
                    }
                }
                false
            })
            .await
            .unwrap_or(false);
            if online {
                break ws;
            }
            assert!(
                tokio::time::Instant::now() < deadline,
                "the robot never came online through the gateway container"
            );
            tokio::time::sleep(Duration::from_millis(500)).await;
        };
        let send = |v: serde_json::Value| Message::text(v.to_string());
        ws.send(send(serde_json::json!({"type": "lease", "action": "take"})))
            .await
            .unwrap();
        let mut seq = 0;
        let mut furthest: f64 = 0.0;
        let until = tokio::time::Instant::now() + Duration::from_secs(20);
        while tokio::time::Instant::now() < until && furthest < 0.1 {
            seq += 1;
            ws.send(send(
                serde_json::json!({"type": "cmd", "seq": seq, "t": 0.0,
                "linear_x": 0.3, "angular_z": 0.0}),
            ))
            .await
            .unwrap();
            let read = tokio::time::timeout(Duration::from_millis(100), ws.next()).await;
            if let Ok(Some(Ok(Message::Text(t)))) = read {
                let v: serde_json::Value = serde_json::from_str(t.as_str()).unwrap();
                if v["type"] == "odom" {
                    furthest = furthest.max(v["x"].as_f64().unwrap_or(0.0));
                }
            }
        }
        furthest
    })
}

/// What podman 4.3 (Debian 12) needs to play the rendered manifests, each a limit of its
/// `kube play`, not of the manifests: the Job runs as a Pod first (it does not play Jobs);
/// Services, the Ingress, PDBs, HPAs and NetworkPolicies are left out (it ignores or refuses
/// them); `containerPort`s are dropped (it publishes them on the host, so two replicas collide)
/// and the probes name the port by number; `fieldRef: status.podIP` becomes the pod's name on
/// the network (it does not know the field); the image is the one built above. A Postgres pod
/// stands in for the external database.
fn for_podman_43(
    docs: &[serde_json::Value],
    image: &str,
) -> (Vec<serde_json::Value>, serde_json::Value) {
    let mut keep = Vec::new();
    let mut migrate = None;
    for d in docs {
        let mut d = d.clone();
        let kind = d["kind"].as_str().unwrap_or_default().to_string();
        let name = d["metadata"]["name"]
            .as_str()
            .unwrap_or_default()
            .to_string();
        let spec = match kind.as_str() {
            "Deployment" | "Job" => &mut d["spec"]["template"]["spec"],
            "ConfigMap" => {
                keep.push(d);
                continue;
            }
            _ => continue,
        };
        for c in spec["containers"].as_array_mut().unwrap() {
            c["image"] = image.into();
            if let Some(o) = c.as_object_mut() {
                o.remove("ports");
            }
            for probe in ["readinessProbe", "livenessProbe"] {
                if c[probe].is_object() {
                    c[probe]["httpGet"]["port"] = 8080.into();
                }
            }
            for e in c["env"].as_array_mut().into_iter().flatten() {
                if e["valueFrom"]["fieldRef"]["fieldPath"] == "status.podIP" {
                    *e = serde_json::json!({"name": e["name"], "value": format!("{name}-pod-0")});
                }
            }
        }
        if kind == "Job" {
            let t = &d["spec"]["template"];
            migrate = Some(serde_json::json!({
                "apiVersion": "v1", "kind": "Pod",
                "metadata": {"name": name, "labels": t["metadata"]["labels"]},
                "spec": t["spec"],
            }));
        } else {
            keep.push(d);
        }
    }
    (keep, migrate.expect("the overlay has the migrate Job"))
}

fn write_docs(path: &std::path::Path, docs: &[serde_json::Value]) {
    let text: Vec<String> = docs.iter().map(|d| d.to_string()).collect();
    std::fs::write(path, text.join("\n---\n")).unwrap();
}

/// Podman's pods, secrets, volumes and network of one kube play, removed when the test ends.
struct Played {
    files: Vec<std::path::PathBuf>,
    secrets: Vec<&'static str>,
    network: String,
}

impl Drop for Played {
    fn drop(&mut self) {
        let volumes = anonymous_volumes(&format!("network={}", self.network));
        for f in &self.files {
            let _ = podman().args(["kube", "down"]).arg(f).output();
        }
        for s in &self.secrets {
            let _ = podman().args(["secret", "rm", s]).output();
        }
        // podman 4.3 keeps emptyDir and secret volumes as named volumes
        let _ = podman()
            .args([
                "volume",
                "rm",
                "-f",
                "tmp",
                "host-key",
                "carebridge-gateway-host-key",
            ])
            .output();
        let _ = podman()
            .args(["network", "rm", "-f", &self.network])
            .output();
        remove_volumes(&volumes);
    }
}

/// The small overlay's manifests, rendered by kustomize, played with `podman kube play` on the
/// image built above: the migrate Job's pod runs to completion against a Postgres pod, then
/// every role's pods (two recognizers, two portals, the relay, the gateway with its host key
/// from a Secret) come up and answer `/readyz` 200.
#[test]
fn the_kubernetes_manifests_run_under_podman_kube_play() {
    provide(Tool::Kustomize);
    provide(Tool::OpensshClient); // ssh-keygen makes the gateway's host key
    provide(Tool::KubernetesValidate); // its PyYAML reads the rendering
    let image = image();
    let base = debian_base();
    let postgres = "localhost/postgres:15-test";
    podman_ok(&[
        "build",
        "-t",
        postgres,
        "--build-arg",
        &format!("BASE_IMAGE={base}"),
        repo().join("deploy/postgres").to_str().unwrap(),
    ]);
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(kustomize())
        .arg("build")
        .arg(repo().join("deploy/k8s/overlays/small"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    let rendered = dir.path().join("small.yaml");
    std::fs::write(&rendered, &out.stdout).unwrap();
    let (roles, migrate) = for_podman_43(&documents(&rendered), image);
    let config_maps: Vec<_> = roles
        .iter()
        .filter(|d| d["kind"] == "ConfigMap")
        .cloned()
        .collect();
    let db = serde_json::json!({
        "apiVersion": "apps/v1", "kind": "Deployment", "metadata": {"name": "carebridge-db"},
        "spec": {"replicas": 1, "selector": {"matchLabels": {"app": "carebridge-db"}},
            "template": {"metadata": {"labels": {"app": "carebridge-db"}}, "spec": {"containers": [{
                "name": "postgres", "image": postgres,
                "env": [{"name": "POSTGRES_USER", "value": "carebridge"},
                        {"name": "POSTGRES_PASSWORD", "value": "kube play"},
                        {"name": "POSTGRES_DB", "value": "carebridge"}]}]}}}
    });
    let files = ["db", "migrate", "roles"].map(|f| dir.path().join(format!("{f}.yaml")));
    write_docs(&files[0], &[db]);
    write_docs(&files[1], &[config_maps, vec![migrate]].concat());
    write_docs(&files[2], &roles);
    let played = Played {
        files: files.iter().rev().cloned().collect(),
        secrets: vec!["carebridge-database", "carebridge-gateway-host-key"],
        network: format!("carebridge-kube-{}", std::process::id()),
    };
    podman_ok(&["network", "create", &played.network]);
    // the Secrets the manifests reference, in the forms podman 4.3 reads: for `secretKeyRef`
    // a flat JSON map of base64 values, for a secret volume the file's text as it is
    let b64 = |s: &str| {
        use base64::Engine;
        base64::engine::general_purpose::STANDARD.encode(s)
    };
    let url = "postgres://carebridge:kube%20play@carebridge-db-pod-0:5432/carebridge";
    let key_dir = tempfile::tempdir().unwrap();
    let key = key_dir.path().join("host_key");
    assert!(Command::new("ssh-keygen")
        .args(["-q", "-t", "ed25519", "-N", ""])
        .arg("-f")
        .arg(&key)
        .status()
        .unwrap()
        .success());
    let secrets = [
        ("carebridge-database", serde_json::json!({"url": b64(url)})),
        (
            "carebridge-gateway-host-key",
            serde_json::json!({"apiVersion": "v1", "kind": "Secret",
                "metadata": {"name": "carebridge-gateway-host-key"},
                "data": {"host_key": std::fs::read_to_string(&key).unwrap()}}),
        ),
    ];
    for (name, value) in secrets {
        let file = dir.path().join(format!("{name}.json"));
        std::fs::write(&file, value.to_string()).unwrap();
        let _ = podman().args(["secret", "rm", name]).output();
        podman_ok(&["secret", "create", name, file.to_str().unwrap()]);
    }
    let play = |f: &std::path::Path| {
        podman_ok(&[
            "kube",
            "play",
            "--network",
            &played.network,
            f.to_str().unwrap(),
        ]);
    };
    play(&files[0]);
    play(&files[1]);
    // the migrate Job's pod: done, with the schema applied
    let deadline = Instant::now() + Duration::from_secs(90);
    loop {
        let state = podman_ok(&[
            "inspect",
            "--format",
            "{{.State.Status}} {{.State.ExitCode}}",
            "carebridge-migrate-migrate",
        ]);
        if state.trim() == "exited 0" {
            break;
        }
        assert!(!state.starts_with("exited"), "migrate: {state}");
        assert!(Instant::now() < deadline, "migrate never finished: {state}");
        std::thread::sleep(Duration::from_millis(500));
    }
    let log = text(
        &podman()
            .args(["logs", "carebridge-migrate-migrate"])
            .output()
            .unwrap()
            .stdout,
    );
    assert!(log.contains("schema at version"), "{log}");
    play(&files[2]);
    let pods = [
        "carebridge-recognizer-pod-0-recognizer",
        "carebridge-recognizer-pod-1-recognizer",
        "carebridge-portal-pod-0-portal",
        "carebridge-portal-pod-1-portal",
        "carebridge-relay-pod-0-relay",
        "carebridge-gateway-pod-0-gateway",
    ];
    for pod in pods {
        let deadline = Instant::now() + Duration::from_secs(90);
        loop {
            let ready = podman()
                .args(["exec", pod, "curl", "-fsS", "http://127.0.0.1:8080/readyz"])
                .output()
                .unwrap();
            if ready.status.success() {
                assert!(
                    text(&ready.stdout).contains("\"ready\":true"),
                    "{pod}: {}",
                    text(&ready.stdout)
                );
                break;
            }
            let logs = || text(&podman().args(["logs", pod]).output().unwrap().stderr);
            assert!(
                Instant::now() < deadline,
                "{pod} never became ready: {}",
                logs()
            );
            std::thread::sleep(Duration::from_millis(500));
        }
    }
    drop(played);
}
