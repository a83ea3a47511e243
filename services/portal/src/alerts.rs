//! Fall alerts of my persons: list by state, one alert, acknowledge, resolve with a note.
//! Every acknowledgement and resolution is audited.

use crate::audit;
use crate::auth::Caller;
use crate::error::{ApiResult, PortalError};
use crate::extract::{ApiJson, ApiPath, ApiQuery};
use crate::results::{alert_cursor, page_limit, parse_alert_cursor};
use crate::Portal;
use axum::extract::State;
use axum::Json;
use carebridge_proto::rest::{Alert, Page, ResolveRequest};
use carebridge_proto::AlertState;
use carebridge_service_kit::now_ms;
use carebridge_store::AlertFilter;
use serde::Deserialize;
use utoipa::IntoParams;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;
use uuid::Uuid;

pub fn routes() -> OpenApiRouter<Portal> {
    OpenApiRouter::new()
        .routes(routes!(list))
        .routes(routes!(one))
        .routes(routes!(acknowledge))
        .routes(routes!(resolve))
}

/// The longest resolution note (characters).
pub const MAX_NOTE_CHARS: usize = 2000;

/// Which alerts to list.
#[derive(Debug, Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct AlertListParams {
    /// Only alerts in this state.
    pub state: Option<AlertState>,
    /// Only this person's alerts (one of mine).
    pub person_id: Option<i64>,
    /// The `next_cursor` of the previous page.
    pub cursor: Option<String>,
    /// Items per page, 1 to 1000; default 100.
    #[param(minimum = 1, maximum = 1000)]
    pub limit: Option<i64>,
}

/// My persons' alerts, newest first.
#[utoipa::path(get, path = "/v1/alerts", tag = "alerts", params(AlertListParams),
    responses((status = 200, description = "One page of alerts", body = Page<Alert>)))]
pub async fn list(
    State(portal): State<Portal>,
    caller: Caller,
    ApiQuery(params): ApiQuery<AlertListParams>,
) -> ApiResult<Json<Page<Alert>>> {
    let limit = page_limit(&portal, params.limit)?;
    let after = parse_alert_cursor(params.cursor.as_deref())?;
    let person_ids = match params.person_id {
        Some(id) => vec![caller.person(&portal, id).await?.id],
        None => caller.person_ids(&portal).await?,
    };
    let items = portal
        .store()
        .alerts(&AlertFilter {
            person_ids: Some(person_ids),
            state: params.state,
            after,
            limit,
            ..Default::default()
        })
        .await?;
    let next_cursor = if items.len() as i64 >= limit {
        items.last().map(alert_cursor)
    } else {
        None
    };
    Ok(Json(Page { items, next_cursor }))
}

/// One of my persons' alerts; 404 for anyone else's.
async fn my_alert(portal: &Portal, caller: &Caller, id: Uuid) -> ApiResult<Alert> {
    let not_found = || PortalError::NotFound(format!("no alert {id}"));
    let alert = portal.store().alert(id).await?.ok_or_else(not_found)?;
    if caller.person_ids(portal).await?.contains(&alert.person_id) {
        Ok(alert)
    } else {
        Err(not_found())
    }
}

fn alert_id(raw: &str) -> ApiResult<Uuid> {
    raw.parse()
        .map_err(|_| PortalError::NotFound(format!("no alert {raw:?} (alert ids are UUIDs)")))
}

/// One alert.
#[utoipa::path(get, path = "/v1/alerts/{alert_id}", tag = "alerts",
    params(("alert_id" = String, Path, description = "The alert's id (a UUID)")),
    responses((status = 200, description = "The alert", body = Alert)))]
pub async fn one(
    State(portal): State<Portal>,
    caller: Caller,
    ApiPath(raw): ApiPath<String>,
) -> ApiResult<Json<Alert>> {
    Ok(Json(my_alert(&portal, &caller, alert_id(&raw)?).await?))
}

/// Acknowledge an alert: someone is on it. Idempotent; 409 once it is resolved.
#[utoipa::path(post, path = "/v1/alerts/{alert_id}/acknowledge", tag = "alerts",
    params(("alert_id" = String, Path, description = "The alert's id (a UUID)")),
    responses((status = 200, description = "The acknowledged alert", body = Alert)))]
pub async fn acknowledge(
    State(portal): State<Portal>,
    caller: Caller,
    ApiPath(raw): ApiPath<String>,
) -> ApiResult<Json<Alert>> {
    let id = alert_id(&raw)?;
    my_alert(&portal, &caller, id).await?;
    let alert = portal
        .store()
        .acknowledge_alert(id, &caller.caregiver.username, now_ms())
        .await?;
    audit::record(
        &portal,
        caller.audit_entry("alert_acknowledged", format!("alert:{id}"), ""),
    )
    .await;
    Ok(Json(alert))
}

/// Resolve an alert with a note (what happened). 409 if it is already resolved.
#[utoipa::path(post, path = "/v1/alerts/{alert_id}/resolve", tag = "alerts",
    params(("alert_id" = String, Path, description = "The alert's id (a UUID)")),
    request_body = ResolveRequest,
    responses((status = 200, description = "The resolved alert", body = Alert)))]
pub async fn resolve(
    State(portal): State<Portal>,
    caller: Caller,
    ApiPath(raw): ApiPath<String>,
    ApiJson(req): ApiJson<ResolveRequest>,
) -> ApiResult<Json<Alert>> {
    let id = alert_id(&raw)?;
    let note = req.note.trim();
    if note.is_empty() || note.chars().count() > MAX_NOTE_CHARS {
        return Err(PortalError::validation(
            "note",
            format!("a note of 1 to {MAX_NOTE_CHARS} characters says what happened"),
        ));
    }
    my_alert(&portal, &caller, id).await?;
    let alert = portal
        .store()
        .resolve_alert(id, &caller.caregiver.username, note, now_ms())
        .await?;
    audit::record(
        &portal,
        caller.audit_entry("alert_resolved", format!("alert:{id}"), note),
    )
    .await;
    Ok(Json(alert))
}
