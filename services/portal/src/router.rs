//! The portal's routes. The API is one `OpenApiRouter` built from every module's handlers, so
//! the OpenAPI document is made from the very routes that are served: a route cannot be served
//! and missing from the document. Beside it: the document and Swagger UI, the dashboard, and a
//! JSON 404 for anything else.

use crate::error::PortalError;
use crate::state::Portal;
use crate::{admin, alerts, auth, dashboard, live, openapi, results, robots};
use axum::extract::DefaultBodyLimit;
use axum::Router;
use utoipa_axum::router::OpenApiRouter;

/// Every API route, with its part of the OpenAPI document.
fn api(max_model_bytes: usize) -> OpenApiRouter<Portal> {
    OpenApiRouter::with_openapi(openapi::base())
        .merge(auth::routes())
        .merge(results::routes())
        .merge(alerts::routes())
        .merge(live::routes())
        .merge(robots::routes())
        .merge(admin::routes(max_model_bytes))
}

/// The OpenAPI document of the served API (for tests and tooling).
pub fn document() -> utoipa::openapi::OpenApi {
    let max_model_bytes = crate::PortalConfig::default().max_model_bytes;
    openapi::finish(api(max_model_bytes).split_for_parts().1)
}

impl Portal {
    /// Every portal route: the API, the OpenAPI document, Swagger UI and the dashboard.
    pub fn router(&self) -> Router {
        let config = &self.inner.config;
        let (api, document) = api(config.max_model_bytes).split_for_parts();
        let api = api
            .layer(DefaultBodyLimit::max(config.max_body_bytes))
            .with_state(self.clone());
        Router::new()
            .merge(api)
            .merge(openapi::routes(openapi::finish(document)))
            .merge(dashboard::routes())
            .fallback(|| async {
                PortalError::NotFound("no such endpoint (see /v1/openapi.json)".into())
            })
    }
}
