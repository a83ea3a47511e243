//! The OpenAPI document (`/v1/openapi.json`), generated from the handlers' annotations and
//! the proto types, and the vendored Swagger UI at `/docs`.

use crate::{admin, admin_robots, alerts, auth, live, results, robots};
use carebridge_proto::ErrorBody;
use utoipa::openapi::response::ResponseBuilder;
use utoipa::openapi::security::{ApiKey, ApiKeyValue, HttpAuthScheme, HttpBuilder, SecurityScheme};
use utoipa::openapi::{ContentBuilder, RefOr};
use utoipa::{Modify, OpenApi};
use utoipa_swagger_ui::SwaggerUi;

#[derive(OpenApi)]
#[openapi(
    info(title = "carebridge portal", description = "Caregivers' REST API: persons, results, fall alerts (also live over SSE), robots, and the admin API. Times are milliseconds since the Unix epoch (UTC). Errors are the proto error body."),
    paths(
        auth::login, auth::logout, auth::me,
        results::persons, results::person, results::activities, results::postures,
        results::interactions, results::falls, results::summary,
        alerts::list, alerts::one, alerts::acknowledge, alerts::resolve, live::stream,
        robots::robots,
        admin::persons, admin::create_person, admin::caregivers, admin::create_caregiver,
        admin::assigned, admin::assign, admin::unassign,
        admin_robots::robots, admin_robots::create_robot, admin_robots::rotate_token,
        admin_robots::revoke, admin_robots::set_ports, admin_robots::set_speed_limits,
        admin_robots::set_person, admin_robots::keys, admin_robots::add_key,
        admin_robots::delete_key, admin::models, admin::upload_model,
        admin::activate_model, admin::audit_log,
    ),
    components(schemas(ErrorBody)),
    modifiers(&Security, &CommonErrors),
    security(("bearer" = []), ("cookie" = [])),
)]
pub struct ApiDoc;

/// The two ways to send a session token.
struct Security;

impl Modify for Security {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        let components = openapi.components.get_or_insert_with(Default::default);
        components.add_security_scheme(
            "bearer",
            SecurityScheme::Http(HttpBuilder::new().scheme(HttpAuthScheme::Bearer).build()),
        );
        components.add_security_scheme(
            "cookie",
            SecurityScheme::ApiKey(ApiKey::Cookie(ApiKeyValue::new(crate::SESSION_COOKIE))),
        );
    }
}

/// The error answers any operation can give, each with the proto error body.
const COMMON_ERRORS: &[(&str, &str)] = &[
    ("400", "Malformed request (e.g. a body that is not JSON)"),
    ("401", "Not logged in, or the session ended"),
    ("403", "Needs the admin role"),
    ("404", "No such resource, or not one of yours"),
    ("405", "Method not allowed"),
    (
        "409",
        "Conflicts with the current state (duplicate, already resolved)",
    ),
    ("413", "Body larger than the limit"),
    ("415", "Wrong content type"),
    ("422", "Validation failed; `field` names the field"),
    ("429", "Throttled; see Retry-After"),
    ("500", "A bug on our side"),
    ("503", "The store is unavailable; retry"),
];

struct CommonErrors;

impl Modify for CommonErrors {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        let schema = RefOr::Ref(utoipa::openapi::Ref::from_schema_name("ErrorBody"));
        for item in openapi.paths.paths.values_mut() {
            for op in [
                &mut item.get,
                &mut item.post,
                &mut item.put,
                &mut item.delete,
            ]
            .into_iter()
            .flatten()
            {
                for (status, description) in COMMON_ERRORS {
                    op.responses
                        .responses
                        .entry((*status).to_string())
                        .or_insert_with(|| {
                            RefOr::T(
                                ResponseBuilder::new()
                                    .description(*description)
                                    .content(
                                        "application/json",
                                        ContentBuilder::new().schema(Some(schema.clone())).build(),
                                    )
                                    .build(),
                            )
                        });
                }
            }
        }
    }
}

/// The OpenAPI document and Swagger UI.
pub fn routes() -> axum::Router {
    SwaggerUi::new("/docs")
        .url("/v1/openapi.json", ApiDoc::openapi())
        .into()
}

/// The document as JSON (for tests and `carebridge` tooling).
pub fn document() -> utoipa::openapi::OpenApi {
    ApiDoc::openapi()
}
