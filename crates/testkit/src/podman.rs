//! Test-only: podman as this machine needs it, and a Debian base image made from Debian's
//! packages where no container registry is reachable (issue 14's measured facts).
//!
//! Every command runs with `CONTAINERS_CONF` naming `tests/podman/containers.conf`: the runc
//! runtime (crun refuses this machine's hybrid cgroups) and no default ulimits (the defaults
//! exceed what the machine allows). Nothing in /etc is changed.

use crate::{provide, repo, Tool};
use std::process::{Command, Output, Stdio};
use std::sync::Mutex;

/// The base image the project's Dockerfile is built on in tests (`RUNTIME_IMAGE`).
pub const DEBIAN_BASE: &str = "localhost/debian:bookworm-slim";

/// A podman command with the project's containers.conf.
pub fn podman() -> Command {
    provide(Tool::Podman);
    let mut cmd = Command::new("podman");
    cmd.env(
        "CONTAINERS_CONF",
        repo().join("tests/podman/containers.conf"),
    )
    .stdin(Stdio::null());
    cmd
}

/// Runs podman with `args`; panics with its output when it fails.
pub fn podman_ok(args: &[&str]) -> String {
    let out = podman()
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("podman: {e}"));
    check(args, &out);
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn check(args: &[&str], out: &Output) {
    assert!(
        out.status.success(),
        "podman {}: {}\n{}",
        args.join(" "),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Makes [`DEBIAN_BASE`] when it is missing: Debian bookworm from Debian's packages
/// (`mmdebstrap --variant=apt`, without documentation, manuals and locales, as the official
/// slim image), imported into podman. About 20 s.
pub fn debian_base() -> &'static str {
    static MAKING: Mutex<()> = Mutex::new(());
    let _one = MAKING.lock().unwrap_or_else(|e| e.into_inner());
    let exists = podman()
        .args(["image", "exists", DEBIAN_BASE])
        .status()
        .is_ok_and(|s| s.success());
    if exists {
        return DEBIAN_BASE;
    }
    let dir = std::env::temp_dir().join(format!("carebridge-base-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    let tar = dir.join("bookworm.tar");
    let out = Command::new("mmdebstrap")
        .args([
            "--variant=apt",
            "--include=ca-certificates",
            "--dpkgopt=path-exclude=/usr/share/man/*",
            "--dpkgopt=path-exclude=/usr/share/locale/*",
            "--dpkgopt=path-exclude=/usr/share/doc/*",
            "--dpkgopt=path-include=/usr/share/doc/*/copyright",
            "--customize-hook=rm -rf \"$1\"/var/lib/apt/lists/* \"$1\"/var/cache/apt/*",
            "bookworm",
        ])
        .arg(&tar)
        .stdin(Stdio::null())
        .output()
        .unwrap_or_else(|e| panic!("mmdebstrap: {e}"));
    assert!(
        out.status.success(),
        "mmdebstrap: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let tar_s = tar.display().to_string();
    podman_ok(&["import", &tar_s, DEBIAN_BASE]);
    let _ = std::fs::remove_dir_all(&dir);
    DEBIAN_BASE
}
