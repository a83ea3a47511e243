//! Who may open `/v1/teleop/{robot}`: a caregiver with a live login session (bearer header or
//! the dashboard's cookie), from a page of this site, assigned to the robot's person.

use crate::error::RelayError;
use axum::http::{header, HeaderMap};
use carebridge_proto::rest::Caregiver;
use carebridge_store::{RobotRecord, Store};

/// The caregiver of the request's session token, and the token's hash (to recheck it later).
pub async fn caregiver(
    store: &dyn Store,
    headers: &HeaderMap,
) -> Result<(Caregiver, String), RelayError> {
    carebridge_service_kit::session_caregiver(store, headers)
        .await
        .map_err(|e| match e {
            carebridge_service_kit::ServiceKitError::Store(e) => RelayError::Store(e),
            e => RelayError::Unauthorized(e.to_string()),
        })
}

/// Refuses a browser page from another site: the session cookie would go with its request, so
/// without this check any site could drive the robot (cross-site WebSocket hijacking). A client
/// that sends no `Origin` (not a browser) is let through; it must present the token itself.
pub fn same_origin(headers: &HeaderMap) -> Result<(), RelayError> {
    let Some(origin) = headers.get(header::ORIGIN) else {
        return Ok(());
    };
    let origin = origin.to_str().unwrap_or_default();
    let authority = origin
        .strip_prefix("http://")
        .or_else(|| origin.strip_prefix("https://"))
        .unwrap_or_default();
    let host = headers
        .get(header::HOST)
        .and_then(|h| h.to_str().ok())
        .unwrap_or_default();
    if !authority.is_empty() && authority.eq_ignore_ascii_case(host) {
        Ok(())
    } else {
        Err(RelayError::Forbidden(format!(
            "a page from {origin:?} may not drive robots on {host:?}"
        )))
    }
}

/// The robot of this name, if it lives with one of the caregiver's persons; 404 otherwise (the
/// same answer as for no such robot, so that names reveal nothing).
pub async fn visible_robot(
    store: &dyn Store,
    caregiver: &Caregiver,
    name: &str,
) -> Result<RobotRecord, RelayError> {
    let not_found = || RelayError::NotFound(format!("no robot {name:?}"));
    let robot = store.robot_by_name(name).await?.ok_or_else(not_found)?;
    let Some(person) = robot.robot.person_id else {
        return Err(not_found());
    };
    let mine = store
        .persons_of(caregiver.id)
        .await?
        .iter()
        .any(|p| p.id == person);
    if mine && !robot.robot.revoked {
        Ok(robot)
    } else {
        Err(not_found())
    }
}
