//! The OpenAPI document (`/v1/openapi.json`): its frame here, its paths from the served routes
//! (`router`), the handlers' annotations and the proto types; and the vendored Swagger UI at
//! `/docs`.

use carebridge_proto::ErrorBody;
use utoipa::openapi::response::ResponseBuilder;
use utoipa::openapi::security::{ApiKey, ApiKeyValue, HttpAuthScheme, HttpBuilder, SecurityScheme};
use utoipa::openapi::{ContentBuilder, RefOr};
use utoipa::{Modify, OpenApi};
use utoipa_swagger_ui::SwaggerUi;

/// The document's frame: title, security schemes and the error body; the paths come from the
/// routes (`router`).
#[derive(OpenApi)]
#[openapi(
    info(title = "carebridge portal", description = "Caregivers' REST API: persons, results, fall alerts (also live over SSE), robots, and the admin API. Times are milliseconds since the Unix epoch (UTC). Errors are the proto error body."),
    components(schemas(ErrorBody)),
    modifiers(&Security),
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

/// The document's frame, before the routes add their paths.
pub fn base() -> utoipa::openapi::OpenApi {
    ApiDoc::openapi()
}

/// The document with the routes' paths, finished: every operation gets the common error
/// answers.
pub fn finish(mut document: utoipa::openapi::OpenApi) -> utoipa::openapi::OpenApi {
    CommonErrors.modify(&mut document);
    document
}

/// The OpenAPI document and Swagger UI.
pub fn routes(document: utoipa::openapi::OpenApi) -> axum::Router {
    SwaggerUi::new("/docs")
        .url("/v1/openapi.json", document)
        .into()
}
