//! The admin API (`/v1/admin/...`, admin role only): persons, caregivers, assignments, models,
//! and the audit log; robots are in `admin::robots`. Every change is audited.

use super::actions;
use crate::audit;
use crate::auth::Admin;
use crate::error::{ApiResult, PortalError};
use crate::extract::{body_bytes, ApiJson, ApiPath, ApiQuery};
use crate::Portal;
use axum::extract::{DefaultBodyLimit, Request, State};
use axum::http::{header, StatusCode};
use axum::Json;
use carebridge_proto::rest::{
    AuditRecord, Caregiver, ModelInfo, NewCaregiverRequest, NewPersonRequest, Person,
};
use serde::Deserialize;
use utoipa::IntoParams;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

/// Persons, caregivers, assignments, models and the audit log.
pub fn routes(max_model_bytes: usize) -> OpenApiRouter<Portal> {
    let models = OpenApiRouter::new()
        .routes(routes!(models, upload_model))
        .layer(DefaultBodyLimit::max(max_model_bytes));
    OpenApiRouter::new()
        .routes(routes!(persons, create_person))
        .routes(routes!(caregivers, create_caregiver))
        .routes(routes!(assigned))
        .routes(routes!(assign, unassign))
        .merge(models)
        .routes(routes!(activate_model))
        .routes(routes!(audit_log))
}

/// Every person.
#[utoipa::path(get, path = "/v1/admin/persons", tag = "admin",
    responses((status = 200, description = "Every person", body = Vec<Person>)))]
pub async fn persons(State(portal): State<Portal>, _: Admin) -> ApiResult<Json<Vec<Person>>> {
    Ok(Json(portal.store().persons().await?))
}

/// Add a person.
#[utoipa::path(post, path = "/v1/admin/persons", tag = "admin", request_body = NewPersonRequest,
    responses((status = 201, description = "Created", body = Person)))]
pub async fn create_person(
    State(portal): State<Portal>,
    admin: Admin,
    ApiJson(req): ApiJson<NewPersonRequest>,
) -> ApiResult<(StatusCode, Json<Person>)> {
    let person = actions::create_person(portal.store(), &req.name).await?;
    audit::record(
        &portal,
        admin
            .0
            .audit_entry("person_created", format!("person:{}", person.id), ""),
    )
    .await;
    Ok((StatusCode::CREATED, Json(person)))
}

/// Every caregiver and admin account.
#[utoipa::path(get, path = "/v1/admin/caregivers", tag = "admin",
    responses((status = 200, description = "Every account", body = Vec<Caregiver>)))]
pub async fn caregivers(State(portal): State<Portal>, _: Admin) -> ApiResult<Json<Vec<Caregiver>>> {
    Ok(Json(portal.store().caregivers().await?))
}

/// Add a caregiver or admin account.
#[utoipa::path(post, path = "/v1/admin/caregivers", tag = "admin", request_body = NewCaregiverRequest,
    responses((status = 201, description = "Created", body = Caregiver)))]
pub async fn create_caregiver(
    State(portal): State<Portal>,
    admin: Admin,
    ApiJson(req): ApiJson<NewCaregiverRequest>,
) -> ApiResult<(StatusCode, Json<Caregiver>)> {
    let c = actions::create_caregiver(portal.store(), &req).await?;
    audit::record(
        &portal,
        admin
            .0
            .audit_entry("caregiver_created", format!("caregiver:{}", c.username), ""),
    )
    .await;
    Ok((StatusCode::CREATED, Json(c)))
}

/// The persons a caregiver looks after.
#[utoipa::path(get, path = "/v1/admin/caregivers/{caregiver_id}/persons", tag = "admin",
    params(("caregiver_id" = i64, Path, description = "The caregiver")),
    responses((status = 200, description = "Their persons", body = Vec<Person>)))]
pub async fn assigned(
    State(portal): State<Portal>,
    _: Admin,
    ApiPath(caregiver_id): ApiPath<i64>,
) -> ApiResult<Json<Vec<Person>>> {
    if !portal
        .store()
        .caregivers()
        .await?
        .iter()
        .any(|c| c.id == caregiver_id)
    {
        return Err(PortalError::NotFound(format!(
            "no caregiver {caregiver_id}"
        )));
    }
    Ok(Json(portal.store().persons_of(caregiver_id).await?))
}

/// Assign a person to a caregiver (idempotent).
#[utoipa::path(put, path = "/v1/admin/caregivers/{caregiver_id}/persons/{person_id}", tag = "admin",
    params(("caregiver_id" = i64, Path, description = "The caregiver"), ("person_id" = i64, Path, description = "The person")),
    responses((status = 204, description = "Assigned")))]
pub async fn assign(
    State(portal): State<Portal>,
    admin: Admin,
    ApiPath((caregiver_id, person_id)): ApiPath<(i64, i64)>,
) -> ApiResult<StatusCode> {
    portal.store().assign(caregiver_id, person_id).await?;
    let target = format!("caregiver:{caregiver_id}");
    audit::record(
        &portal,
        admin
            .0
            .audit_entry("assigned", target, format!("person:{person_id}")),
    )
    .await;
    Ok(StatusCode::NO_CONTENT)
}

/// Take a person from a caregiver (idempotent).
#[utoipa::path(delete, path = "/v1/admin/caregivers/{caregiver_id}/persons/{person_id}", tag = "admin",
    params(("caregiver_id" = i64, Path, description = "The caregiver"), ("person_id" = i64, Path, description = "The person")),
    responses((status = 204, description = "Unassigned")))]
pub async fn unassign(
    State(portal): State<Portal>,
    admin: Admin,
    ApiPath((caregiver_id, person_id)): ApiPath<(i64, i64)>,
) -> ApiResult<StatusCode> {
    portal.store().unassign(caregiver_id, person_id).await?;
    let target = format!("caregiver:{caregiver_id}");
    audit::record(
        &portal,
        admin
            .0
            .audit_entry("unassigned", target, format!("person:{person_id}")),
    )
    .await;
    Ok(StatusCode::NO_CONTENT)
}

/// The model registry.
#[utoipa::path(get, path = "/v1/admin/models", tag = "admin",
    responses((status = 200, description = "Every model", body = Vec<ModelInfo>)))]
pub async fn models(State(portal): State<Portal>, _: Admin) -> ApiResult<Json<Vec<ModelInfo>>> {
    Ok(Json(portal.store().models().await?))
}

/// Whether to activate an uploaded model at once.
#[derive(Debug, Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct UploadParams {
    /// Make it the active model of its kind (recognizers switch within `model_poll_s`).
    pub activate: Option<bool>,
}

/// Upload a model file (as `carebridge train` writes it: JSON, or JSON xz-compressed).
#[utoipa::path(post, path = "/v1/admin/models", tag = "admin", params(UploadParams),
    request_body(content = Vec<u8>, content_type = "application/octet-stream", description = "The model file"),
    responses((status = 201, description = "Stored", body = ModelInfo)))]
pub async fn upload_model(
    State(portal): State<Portal>,
    admin: Admin,
    ApiQuery(params): ApiQuery<UploadParams>,
    req: Request,
) -> ApiResult<(StatusCode, Json<ModelInfo>)> {
    let octets = req
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.starts_with("application/octet-stream"));
    if !octets {
        return Err(PortalError::UnsupportedMediaType(
            "send the model file as application/octet-stream".into(),
        ));
    }
    let bytes = body_bytes(req, &()).await?;
    let Some(inspect) = portal.inner.inspect_model.clone() else {
        return Err(PortalError::Forbidden(
            "this portal cannot check model files; use `carebridge admin model push`".into(),
        ));
    };
    let new = tokio::task::spawn_blocking(move || inspect(bytes.to_vec()))
        .await
        .map_err(|e| PortalError::Internal(format!("model check failed: {e}")))?
        .map_err(|e| {
            PortalError::validation("body", format!("not a carebridge model file: {e}"))
        })?;
    let mut info = portal
        .store()
        .push_model(&new, carebridge_service_kit::now_ms())
        .await?;
    let target = format!("model:{}/{}", info.kind, info.version);
    audit::record(
        &portal,
        admin.0.audit_entry("model_uploaded", target.clone(), ""),
    )
    .await;
    if params.activate == Some(true) {
        info = portal
            .store()
            .activate_model(&info.kind, &info.version)
            .await?;
        audit::record(&portal, admin.0.audit_entry("model_activated", target, "")).await;
    }
    Ok((StatusCode::CREATED, Json(info)))
}

/// Make a model version the active one of its kind.
#[utoipa::path(post, path = "/v1/admin/models/{kind}/{version}/activate", tag = "admin",
    params(("kind" = String, Path, description = "posture, activity or interaction"), ("version" = String, Path, description = "The version")),
    responses((status = 200, description = "The active model", body = ModelInfo)))]
pub async fn activate_model(
    State(portal): State<Portal>,
    admin: Admin,
    ApiPath((kind, version)): ApiPath<(String, String)>,
) -> ApiResult<Json<ModelInfo>> {
    let info = portal.store().activate_model(&kind, &version).await?;
    audit::record(
        &portal,
        admin
            .0
            .audit_entry("model_activated", format!("model:{kind}/{version}"), ""),
    )
    .await;
    Ok(Json(info))
}

/// How much of the audit log to show.
#[derive(Debug, Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct AuditParams {
    /// The newest this many entries, 1 to 1000; default 100.
    #[param(minimum = 1, maximum = 1000)]
    pub limit: Option<i64>,
}

/// The audit log, newest first.
#[utoipa::path(get, path = "/v1/admin/audit", tag = "admin", params(AuditParams),
    responses((status = 200, description = "The latest entries", body = Vec<AuditRecord>)))]
pub async fn audit_log(
    State(portal): State<Portal>,
    _: Admin,
    ApiQuery(params): ApiQuery<AuditParams>,
) -> ApiResult<Json<Vec<AuditRecord>>> {
    let limit = crate::results::page_limit(&portal, params.limit)?;
    let entries = portal.store().audit_log(limit).await?;
    Ok(Json(
        entries
            .into_iter()
            .map(|e| AuditRecord {
                at: e.at,
                actor: e.actor.to_string(),
                action: e.action,
                target: e.target,
                detail: e.detail,
                source: e.source,
            })
            .collect(),
    ))
}
