//! The caregiver portal: REST under `/v1` (OpenAPI at `/v1/openapi.json`, Swagger UI at
//! `/docs`), live alerts over Server-Sent Events, the admin API, and the dashboard at `/`.
//!
//! [`Portal::new`] takes a store, a [`PortalConfig`], the process's metrics and a shutdown
//! signal; [`Portal::router`] is the axum router the binary serves (and tests call).
//!
//! `state` is the shared `Portal`; `router` builds the routes and the OpenAPI document from
//! the same `OpenApiRouter`; `auth`, `results`, `alerts`, `live`, `robots` and `admin` are
//! the handlers; `audit` writes their audit entries.

pub mod admin;
mod alerts;
mod audit;
mod auth;
pub mod config;
mod dashboard;
pub mod error;
mod extract;
mod live;
mod metrics;
mod openapi;
mod results;
mod robots;
mod router;
mod state;
pub mod summary;

pub use admin::actions::ModelInspector;
pub use config::PortalConfig;
pub use error::{ApiResult, PortalError};
pub use router::document as openapi_document;
pub use state::Portal;

/// The name of the session cookie the dashboard uses (the API also takes `Authorization:
/// Bearer`).
pub use carebridge_service_kit::tokens::SESSION_COOKIE;
