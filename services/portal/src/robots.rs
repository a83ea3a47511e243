//! The robots of my persons, with a truthful online status: a robot is online while its
//! stream is live (the recognizer touches it every `revocation_check_s`) or a tunnel is open.

use crate::admin::actions::{online_robot_ids, robot_view};
use crate::auth::Caller;
use crate::error::ApiResult;
use crate::Portal;
use axum::extract::State;
use axum::Json;
use carebridge_proto::rest::Robot;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

pub fn routes() -> OpenApiRouter<Portal> {
    OpenApiRouter::new().routes(routes!(robots))
}

/// The robots that live with my persons.
#[utoipa::path(get, path = "/v1/robots", tag = "robots",
    responses((status = 200, description = "My persons' robots", body = Vec<Robot>)))]
pub async fn robots(State(portal): State<Portal>, caller: Caller) -> ApiResult<Json<Vec<Robot>>> {
    let mine = caller.person_ids(&portal).await?;
    let online = online_robot_ids(portal.store(), portal.config().online_window_s).await?;
    let robots = portal
        .store()
        .robots()
        .await?
        .into_iter()
        .filter(|r| r.robot.person_id.is_some_and(|p| mine.contains(&p)))
        .map(|r| robot_view(r, &online))
        .collect();
    Ok(Json(robots))
}
