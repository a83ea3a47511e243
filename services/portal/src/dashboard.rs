//! The dashboard at `/` and the teleoperation page at `/teleop.html?robot=NAME`: HTML, scripts
//! and one stylesheet, compiled into the binary (no front-end build step). They use the same
//! REST API, live stream and teleoperation WebSocket as everyone else.

use axum::http::header;
use axum::response::IntoResponse;
use axum::routing::get;
use axum::Router;

const INDEX_HTML: &str = include_str!("../assets/index.html");
const APP_JS: &str = include_str!("../assets/app.js");
const APP_CSS: &str = include_str!("../assets/app.css");
const TELEOP_HTML: &str = include_str!("../assets/teleop.html");
const TELEOP_JS: &str = include_str!("../assets/teleop.js");

/// Scripts and styles only from this origin; no framing.
const CSP: &str = "default-src 'self'; img-src 'self' data: blob:; connect-src 'self'; \
                   frame-ancestors 'none'; base-uri 'none'; form-action 'self'";

fn asset(content_type: &'static str, body: &'static str) -> impl IntoResponse {
    (
        [
            (header::CONTENT_TYPE, content_type),
            (header::CONTENT_SECURITY_POLICY, CSP),
            (header::X_CONTENT_TYPE_OPTIONS, "nosniff"),
            (header::CACHE_CONTROL, "no-cache"),
        ],
        body,
    )
}

pub fn routes() -> Router {
    Router::new()
        .route(
            "/",
            get(|| async { asset("text/html; charset=utf-8", INDEX_HTML) }),
        )
        .route(
            "/app.js",
            get(|| async { asset("text/javascript; charset=utf-8", APP_JS) }),
        )
        .route(
            "/app.css",
            get(|| async { asset("text/css; charset=utf-8", APP_CSS) }),
        )
        .route(
            "/teleop.html",
            get(|| async { asset("text/html; charset=utf-8", TELEOP_HTML) }),
        )
        .route(
            "/teleop.js",
            get(|| async { asset("text/javascript; charset=utf-8", TELEOP_JS) }),
        )
}
