//! The admin API for robots (`/v1/admin/robots/...`, admin role only): robots with their tokens
//! (shown once), token rotation and revocation, SSH keys, allowed forward ports, speed limits and
//! the person a robot lives with. Every change is audited.

use super::actions::{self, key_view, online_robot_ids, robot_view};
use crate::audit;
use crate::auth::Admin;
use crate::error::{ApiResult, PortalError};
use crate::extract::{ApiJson, ApiPath};
use crate::Portal;
use axum::extract::State;
use axum::http::StatusCode;
use axum::Json;
use carebridge_proto::rest::{
    AllowedPortsRequest, NewRobotKeyRequest, NewRobotRequest, Robot, RobotKeyInfo,
    RobotPersonRequest, RobotToken, SpeedLimits,
};
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

pub fn routes() -> OpenApiRouter<Portal> {
    OpenApiRouter::new()
        .routes(routes!(robots, create_robot))
        .routes(routes!(rotate_token))
        .routes(routes!(revoke))
        .routes(routes!(set_ports))
        .routes(routes!(set_speed_limits))
        .routes(routes!(set_person))
        .routes(routes!(keys, add_key))
        .routes(routes!(delete_key))
}

/// Every robot, with its online status.
#[utoipa::path(get, path = "/v1/admin/robots", tag = "admin",
    responses((status = 200, description = "Every robot", body = Vec<Robot>)))]
pub async fn robots(State(portal): State<Portal>, _: Admin) -> ApiResult<Json<Vec<Robot>>> {
    let online = online_robot_ids(portal.store(), portal.config().online_window_s).await?;
    let robots = portal.store().robots().await?;
    Ok(Json(
        robots.into_iter().map(|r| robot_view(r, &online)).collect(),
    ))
}

/// Add a robot; its token is in the answer, this once.
#[utoipa::path(post, path = "/v1/admin/robots", tag = "admin", request_body = NewRobotRequest,
    responses((status = 201, description = "Created, with its token", body = RobotToken)))]
pub async fn create_robot(
    State(portal): State<Portal>,
    admin: Admin,
    ApiJson(req): ApiJson<NewRobotRequest>,
) -> ApiResult<(StatusCode, Json<RobotToken>)> {
    let created = actions::create_robot(portal.store(), &req).await?;
    audit::record(
        &portal,
        admin
            .0
            .audit_entry("robot_created", format!("robot:{}", created.robot.name), ""),
    )
    .await;
    Ok((StatusCode::CREATED, Json(created)))
}

async fn robot_or_404(portal: &Portal, robot_id: i64) -> ApiResult<carebridge_store::RobotRecord> {
    portal
        .store()
        .robot(robot_id)
        .await?
        .ok_or_else(|| PortalError::NotFound(format!("no robot {robot_id}")))
}

async fn robot_now(portal: &Portal, robot_id: i64) -> ApiResult<Json<Robot>> {
    let record = robot_or_404(portal, robot_id).await?;
    let online = online_robot_ids(portal.store(), portal.config().online_window_s).await?;
    Ok(Json(robot_view(record, &online)))
}

/// A new token for a robot (shown this once); the old one stops working, a revocation ends.
#[utoipa::path(post, path = "/v1/admin/robots/{robot_id}/token", tag = "admin",
    params(("robot_id" = i64, Path, description = "The robot")),
    responses((status = 200, description = "The new token", body = RobotToken)))]
pub async fn rotate_token(
    State(portal): State<Portal>,
    admin: Admin,
    ApiPath(robot_id): ApiPath<i64>,
) -> ApiResult<Json<RobotToken>> {
    // A missing robot is NotFound from the store's update (404).
    let mut t = actions::rotate_token(portal.store(), robot_id).await?;
    let online = online_robot_ids(portal.store(), portal.config().online_window_s).await?;
    t.robot.online = !t.robot.revoked && online.contains(&t.robot.id);
    audit::record(
        &portal,
        admin
            .0
            .audit_entry("robot_token_rotated", format!("robot:{}", t.robot.name), ""),
    )
    .await;
    Ok(Json(t))
}

/// Revoke a robot: its token stops working and its live stream is closed.
#[utoipa::path(post, path = "/v1/admin/robots/{robot_id}/revoke", tag = "admin",
    params(("robot_id" = i64, Path, description = "The robot")),
    responses((status = 200, description = "The revoked robot", body = Robot)))]
pub async fn revoke(
    State(portal): State<Portal>,
    admin: Admin,
    ApiPath(robot_id): ApiPath<i64>,
) -> ApiResult<Json<Robot>> {
    portal.store().revoke_robot(robot_id).await?;
    audit::record(
        &portal,
        admin
            .0
            .audit_entry("robot_revoked", format!("robot:{robot_id}"), ""),
    )
    .await;
    robot_now(&portal, robot_id).await
}

/// Set the ports a robot may forward through the gateway.
#[utoipa::path(put, path = "/v1/admin/robots/{robot_id}/ports", tag = "admin",
    params(("robot_id" = i64, Path, description = "The robot")), request_body = AllowedPortsRequest,
    responses((status = 200, description = "The robot", body = Robot)))]
pub async fn set_ports(
    State(portal): State<Portal>,
    admin: Admin,
    ApiPath(robot_id): ApiPath<i64>,
    ApiJson(req): ApiJson<AllowedPortsRequest>,
) -> ApiResult<Json<Robot>> {
    actions::check_ports(&req.ports)?;
    portal
        .store()
        .set_allowed_ports(robot_id, &req.ports)
        .await?;
    let detail = format!("{:?}", req.ports);
    audit::record(
        &portal,
        admin
            .0
            .audit_entry("robot_ports_set", format!("robot:{robot_id}"), &detail),
    )
    .await;
    robot_now(&portal, robot_id).await
}

/// Set the speeds the teleoperation relay clamps a robot's commands to.
#[utoipa::path(put, path = "/v1/admin/robots/{robot_id}/speed-limits", tag = "admin",
    params(("robot_id" = i64, Path, description = "The robot")), request_body = SpeedLimits,
    responses((status = 200, description = "The robot", body = Robot)))]
pub async fn set_speed_limits(
    State(portal): State<Portal>,
    admin: Admin,
    ApiPath(robot_id): ApiPath<i64>,
    ApiJson(req): ApiJson<SpeedLimits>,
) -> ApiResult<Json<Robot>> {
    if let Some(problem) = req.problem() {
        return Err(PortalError::validation("speed_limits", problem));
    }
    portal.store().set_speed_limits(robot_id, &req).await?;
    let detail = format!("{} m/s, {} rad/s", req.linear_mps, req.angular_rps);
    audit::record(
        &portal,
        admin.0.audit_entry(
            "robot_speed_limits_set",
            format!("robot:{robot_id}"),
            &detail,
        ),
    )
    .await;
    robot_now(&portal, robot_id).await
}

/// Set the person a robot lives with.
#[utoipa::path(put, path = "/v1/admin/robots/{robot_id}/person", tag = "admin",
    params(("robot_id" = i64, Path, description = "The robot")), request_body = RobotPersonRequest,
    responses((status = 200, description = "The robot", body = Robot)))]
pub async fn set_person(
    State(portal): State<Portal>,
    admin: Admin,
    ApiPath(robot_id): ApiPath<i64>,
    ApiJson(req): ApiJson<RobotPersonRequest>,
) -> ApiResult<Json<Robot>> {
    robot_or_404(&portal, robot_id).await?;
    if let Some(p) = req.person_id {
        if portal.store().person(p).await?.is_none() {
            return Err(PortalError::validation(
                "person_id",
                format!("no person {p}"),
            ));
        }
    }
    portal
        .store()
        .set_robot_person(robot_id, req.person_id)
        .await?;
    let detail = format!("person:{:?}", req.person_id);
    audit::record(
        &portal,
        admin
            .0
            .audit_entry("robot_person_set", format!("robot:{robot_id}"), &detail),
    )
    .await;
    robot_now(&portal, robot_id).await
}

/// A robot's SSH public keys.
#[utoipa::path(get, path = "/v1/admin/robots/{robot_id}/keys", tag = "admin",
    params(("robot_id" = i64, Path, description = "The robot")),
    responses((status = 200, description = "Its keys", body = Vec<RobotKeyInfo>)))]
pub async fn keys(
    State(portal): State<Portal>,
    _: Admin,
    ApiPath(robot_id): ApiPath<i64>,
) -> ApiResult<Json<Vec<RobotKeyInfo>>> {
    robot_or_404(&portal, robot_id).await?;
    let keys = portal.store().robot_keys(robot_id).await?;
    Ok(Json(keys.into_iter().map(key_view).collect()))
}

/// Register an SSH public key for a robot (the gateway's login).
#[utoipa::path(post, path = "/v1/admin/robots/{robot_id}/keys", tag = "admin",
    params(("robot_id" = i64, Path, description = "The robot")), request_body = NewRobotKeyRequest,
    responses((status = 201, description = "Registered", body = RobotKeyInfo)))]
pub async fn add_key(
    State(portal): State<Portal>,
    admin: Admin,
    ApiPath(robot_id): ApiPath<i64>,
    ApiJson(req): ApiJson<NewRobotKeyRequest>,
) -> ApiResult<(StatusCode, Json<RobotKeyInfo>)> {
    let key = actions::add_robot_key(portal.store(), robot_id, &req.public_key).await?;
    let target = format!("robot:{robot_id}");
    audit::record(
        &portal,
        admin
            .0
            .audit_entry("robot_key_added", target, &key.fingerprint),
    )
    .await;
    Ok((StatusCode::CREATED, Json(key)))
}

/// Remove one of a robot's SSH keys.
#[utoipa::path(delete, path = "/v1/admin/robots/{robot_id}/keys/{key_id}", tag = "admin",
    params(("robot_id" = i64, Path, description = "The robot"), ("key_id" = i64, Path, description = "The key")),
    responses((status = 204, description = "Removed")))]
pub async fn delete_key(
    State(portal): State<Portal>,
    admin: Admin,
    ApiPath((robot_id, key_id)): ApiPath<(i64, i64)>,
) -> ApiResult<StatusCode> {
    let keys = portal.store().robot_keys(robot_id).await?;
    let Some(key) = keys.into_iter().find(|k| k.id == key_id) else {
        return Err(PortalError::NotFound(format!(
            "robot {robot_id} has no key {key_id}"
        )));
    };
    portal.store().delete_robot_key(key_id).await?;
    let target = format!("robot:{robot_id}");
    audit::record(
        &portal,
        admin
            .0
            .audit_entry("robot_key_deleted", target, &key.fingerprint),
    )
    .await;
    Ok(StatusCode::NO_CONTENT)
}
