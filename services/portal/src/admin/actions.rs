//! Admin operations, shared by the admin API and the `carebridge admin` CLI: validation of
//! names, passwords, ports and SSH keys; creating accounts and robots; tokens shown once.

use crate::error::{ApiResult, PortalError};
use carebridge_proto::rest::{
    Caregiver, NewCaregiverRequest, NewRobotRequest, Person, Robot, RobotKeyInfo, RobotToken,
};
use carebridge_service_kit::{now_ms, tokens};
use carebridge_store::{NewCaregiver, NewModel, NewRobot, RobotKey, RobotRecord, Store};
use std::sync::Arc;

/// Checks an uploaded model file and describes it for the registry (kind, version, metrics);
/// the binary passes the recognition core's parser, so the portal needs no recognition code.
pub type ModelInspector = Arc<dyn Fn(Vec<u8>) -> Result<NewModel, String> + Send + Sync>;

/// The most ports one robot may forward.
pub const MAX_ALLOWED_PORTS: usize = 16;
/// The shortest password an account may have.
pub const MIN_PASSWORD_CHARS: usize = 10;

fn check_len(field: &str, value: &str, min: usize, max: usize) -> ApiResult<()> {
    let n = value.chars().count();
    if n < min || n > max {
        return Err(PortalError::validation(
            field,
            format!("must be {min} to {max} characters (got {n})"),
        ));
    }
    Ok(())
}

fn check_charset(field: &str, value: &str, extra: &[char]) -> ApiResult<()> {
    if let Some(c) = value
        .chars()
        .find(|c| !c.is_ascii_alphanumeric() && !extra.contains(c))
    {
        return Err(PortalError::validation(
            field,
            format!("{c:?} is not allowed: use letters, digits and {extra:?}"),
        ));
    }
    Ok(())
}

/// A display name: 1 to 200 characters, not blank, no control characters.
pub fn check_display_name(field: &str, value: &str) -> ApiResult<()> {
    check_len(field, value, 1, 200)?;
    if value.trim().is_empty() || value.chars().any(char::is_control) {
        return Err(PortalError::validation(
            field,
            "must not be blank or contain control characters",
        ));
    }
    Ok(())
}

/// Checks a port list: 1 to 65535, no duplicates, at most [`MAX_ALLOWED_PORTS`].
pub fn check_ports(ports: &[u16]) -> ApiResult<()> {
    if ports.len() > MAX_ALLOWED_PORTS {
        return Err(PortalError::validation(
            "ports",
            format!("at most {MAX_ALLOWED_PORTS} ports"),
        ));
    }
    let mut seen = std::collections::HashSet::new();
    for p in ports {
        if *p == 0 || !seen.insert(*p) {
            return Err(PortalError::validation(
                "ports",
                format!("port {p} is 0 or listed twice"),
            ));
        }
    }
    Ok(())
}

/// The robot as the API shows it, with its online status.
pub fn robot_view(record: RobotRecord, online: &[i64]) -> Robot {
    let mut robot = record.robot;
    robot.online = !robot.revoked && online.contains(&robot.id);
    robot
}

/// The ids of the robots online now (see `PortalConfig::online_window_s`).
pub async fn online_robot_ids(store: &dyn Store, online_window_s: u64) -> ApiResult<Vec<i64>> {
    let window = i64::try_from(online_window_s.saturating_mul(1000)).unwrap_or(i64::MAX);
    Ok(store
        .online_robot_ids(now_ms().saturating_sub(window))
        .await?)
}

pub async fn create_person(store: &dyn Store, name: &str) -> ApiResult<Person> {
    check_display_name("name", name)?;
    Ok(store.create_person(name.trim(), now_ms()).await?)
}

pub async fn create_caregiver(
    store: &dyn Store,
    req: &NewCaregiverRequest,
) -> ApiResult<Caregiver> {
    check_len("username", &req.username, 3, 64)?;
    check_charset("username", &req.username, &['.', '_', '-'])?;
    check_display_name("display_name", &req.display_name)?;
    if req.password.chars().count() < MIN_PASSWORD_CHARS || req.password.len() > 1024 {
        return Err(PortalError::validation(
            "password",
            format!("must be {MIN_PASSWORD_CHARS} to 1024 characters"),
        ));
    }
    let password = req.password.clone();
    let password_hash = tokio::task::spawn_blocking(move || tokens::hash_password(&password))
        .await
        .map_err(|e| PortalError::Internal(format!("hashing failed: {e}")))?
        .map_err(PortalError::Internal)?;
    let new = NewCaregiver {
        username: req.username.clone(),
        display_name: req.display_name.trim().to_string(),
        password_hash,
        role: req.role,
    };
    Ok(store.create_caregiver(&new, now_ms()).await?)
}

/// Creates a robot and its first token (shown this once).
pub async fn create_robot(store: &dyn Store, req: &NewRobotRequest) -> ApiResult<RobotToken> {
    check_len("name", &req.name, 1, 64)?;
    check_charset("name", &req.name, &['_', '-'])?;
    check_ports(&req.allowed_ports)?;
    if let Some(p) = req.person_id {
        if store.person(p).await?.is_none() {
            return Err(PortalError::validation(
                "person_id",
                format!("no person {p}"),
            ));
        }
    }
    // The token names the robot's id, which the insert chooses: insert with a throwaway
    // hash that no token matches, then set the real one.
    let placeholder = tokens::hash_secret(&tokens::random_secret());
    let record = store
        .create_robot(
            &NewRobot {
                name: req.name.clone(),
                person_id: req.person_id,
                token_hash: placeholder,
                allowed_ports: req.allowed_ports.clone(),
            },
            now_ms(),
        )
        .await?;
    rotate_token(store, record.robot.id).await
}

/// A new token for a robot; the old one stops working, and a revocation is lifted.
pub async fn rotate_token(store: &dyn Store, robot_id: i64) -> ApiResult<RobotToken> {
    let (token, hash) = tokens::new_robot_token(robot_id);
    store.set_robot_token(robot_id, &hash).await?;
    let record = store
        .robot(robot_id)
        .await?
        .ok_or_else(|| PortalError::NotFound(format!("no robot {robot_id}")))?;
    Ok(RobotToken {
        robot: robot_view(record, &[]),
        token,
    })
}

/// Parses one OpenSSH public key line and returns it normalised with its SHA-256 fingerprint.
pub fn parse_public_key(line: &str) -> ApiResult<(String, String)> {
    let line = line.trim();
    if line.len() > 16 * 1024 || line.contains('\n') {
        return Err(PortalError::validation(
            "public_key",
            "one key line of at most 16 KiB",
        ));
    }
    let key = ssh_key::PublicKey::from_openssh(line).map_err(|e| {
        PortalError::validation(
            "public_key",
            format!("not an OpenSSH public key (`ssh-ed25519 AAAA... comment`): {e}"),
        )
    })?;
    let fingerprint = key.fingerprint(ssh_key::HashAlg::Sha256).to_string();
    Ok((line.to_string(), fingerprint))
}

pub async fn add_robot_key(
    store: &dyn Store,
    robot_id: i64,
    line: &str,
) -> ApiResult<RobotKeyInfo> {
    let (public_key, fingerprint) = parse_public_key(line)?;
    if store.robot(robot_id).await?.is_none() {
        return Err(PortalError::NotFound(format!("no robot {robot_id}")));
    }
    let key = store
        .add_robot_key(robot_id, &public_key, &fingerprint, now_ms())
        .await?;
    Ok(key_view(key))
}

pub fn key_view(k: RobotKey) -> RobotKeyInfo {
    RobotKeyInfo {
        id: k.id,
        robot_id: k.robot_id,
        public_key: k.public_key,
        fingerprint: k.fingerprint,
        created_at: k.created_at,
    }
}
