//! Logging in and out, and who is calling: the [`Caller`] and [`Admin`] extractors.
//!
//! A login session token is `cbs_<secret>`, shown once, stored as its SHA-256 with an expiry.
//! It is accepted as `Authorization: Bearer <token>` or in the `carebridge_session` cookie
//! (HttpOnly, SameSite=Strict) that login sets for the dashboard.

use crate::audit;
use crate::error::{ApiResult, PortalError};
use crate::extract::ApiJson;
use crate::metrics::LoginLabels;
use crate::{Portal, SESSION_COOKIE};
use axum::extract::{ConnectInfo, FromRequestParts, State};
use axum::http::request::Parts;
use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use carebridge_proto::rest::{Caregiver, LoginRequest, LoginResponse, Person, Role};
use carebridge_service_kit::{now_ms, tokens};
use carebridge_store::{AuditActor, AuditEntry};
use std::net::SocketAddr;
use std::time::Instant;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

pub fn routes() -> OpenApiRouter<Portal> {
    OpenApiRouter::new()
        .routes(routes!(login))
        .routes(routes!(logout))
        .routes(routes!(me))
}

/// An authenticated caregiver or admin.
#[derive(Debug, Clone)]
pub struct Caller {
    pub caregiver: Caregiver,
    pub token_hash: String,
    pub source: Option<String>,
}

impl Caller {
    /// `caregiver:NAME`, as the audit log names people.
    pub fn actor(&self) -> AuditActor {
        AuditActor::Caregiver(self.caregiver.username.clone())
    }

    /// An audit entry of something this caller did, now, from its address.
    pub fn audit_entry(
        &self,
        action: &str,
        target: impl Into<String>,
        detail: impl Into<String>,
    ) -> AuditEntry {
        AuditEntry::new(now_ms(), self.actor(), action, target, detail)
            .from_source(self.source.clone())
    }

    /// The ids of the persons this caller looks after.
    pub async fn person_ids(&self, portal: &Portal) -> ApiResult<Vec<i64>> {
        let persons = portal.store().persons_of(self.caregiver.id).await?;
        Ok(persons.into_iter().map(|p| p.id).collect())
    }

    /// One of the caller's persons; 404 for any other (the same answer as for no such person,
    /// so that ids reveal nothing).
    pub async fn person(&self, portal: &Portal, person_id: i64) -> ApiResult<Person> {
        portal
            .store()
            .persons_of(self.caregiver.id)
            .await?
            .into_iter()
            .find(|p| p.id == person_id)
            .ok_or_else(|| PortalError::NotFound(format!("no person {person_id}")))
    }
}

/// The peer's address, when the server was started with connect info.
pub fn source_of(parts: &Parts) -> Option<String> {
    parts
        .extensions
        .get::<ConnectInfo<SocketAddr>>()
        .map(|c| c.0.ip().to_string())
}

/// The peer's address as an extractor (never fails).
#[derive(Debug, Clone)]
pub struct Source(pub Option<String>);

impl<S: Send + Sync> FromRequestParts<S> for Source {
    type Rejection = std::convert::Infallible;

    async fn from_request_parts(parts: &mut Parts, _: &S) -> Result<Self, Self::Rejection> {
        Ok(Source(source_of(parts)))
    }
}

impl FromRequestParts<Portal> for Caller {
    type Rejection = PortalError;

    async fn from_request_parts(parts: &mut Parts, portal: &Portal) -> ApiResult<Self> {
        let (caregiver, token_hash) =
            carebridge_service_kit::session_caregiver(portal.store(), &parts.headers).await?;
        Ok(Caller {
            caregiver,
            token_hash,
            source: source_of(parts),
        })
    }
}

/// A caller with the admin role; a caregiver gets 403 (and the refusal is audited).
#[derive(Debug, Clone)]
pub struct Admin(pub Caller);

impl FromRequestParts<Portal> for Admin {
    type Rejection = PortalError;

    async fn from_request_parts(parts: &mut Parts, portal: &Portal) -> ApiResult<Self> {
        let caller = Caller::from_request_parts(parts, portal).await?;
        if caller.caregiver.role == Role::Admin {
            return Ok(Admin(caller));
        }
        audit::record(
            portal,
            caller.audit_entry("admin_refused", parts.uri.path(), "not an admin"),
        )
        .await;
        Err(PortalError::Forbidden(
            "this needs the admin role".to_string(),
        ))
    }
}

/// A hash to verify unknown usernames against, so that they take as long as known ones.
fn decoy_hash() -> &'static str {
    static DECOY: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    DECOY.get_or_init(|| tokens::hash_password("decoy password").unwrap_or_default())
}

/// Log in with a username and password.
#[utoipa::path(post, path = "/v1/login", tag = "auth", request_body = LoginRequest,
    responses((status = 200, description = "Logged in; also sets the session cookie", body = LoginResponse)),
    security(()))]
pub async fn login(
    State(portal): State<Portal>,
    Source(source): Source,
    ApiJson(req): ApiJson<LoginRequest>,
) -> ApiResult<Response> {
    let keys = [
        format!("ip:{}", source.as_deref().unwrap_or("unknown")),
        format!("user:{}", req.username),
    ];
    let now = Instant::now();
    let locked = portal
        .inner
        .throttle
        .lock()
        .ok()
        .and_then(|t| keys.iter().filter_map(|k| t.locked(k, now)).max());
    if let Some(wait) = locked {
        portal
            .inner
            .metrics
            .logins
            .get_or_create(&LoginLabels {
                outcome: "throttled",
            })
            .inc();
        let entry = AuditEntry::new(
            now_ms(),
            AuditActor::Anonymous,
            "login_throttled",
            format!("caregiver:{}", req.username),
            "too many failed logins",
        );
        audit::record(&portal, entry.from_source(source)).await;
        return Err(PortalError::TooManyRequests {
            message: format!(
                "too many failed logins; try again in {} s",
                wait.as_secs().max(1)
            ),
            retry_after_s: wait.as_secs().max(1),
        });
    }
    if req.username.len() > 200 || req.password.len() > 1024 {
        return Err(PortalError::validation(
            "username",
            "the username (at most 200 bytes) or password (at most 1024 bytes) is too long",
        ));
    }
    let record = portal.store().caregiver_by_username(&req.username).await?;
    let hash = record
        .as_ref()
        .map(|r| r.password_hash.clone())
        .unwrap_or_else(|| decoy_hash().to_string());
    let password = req.password.clone();
    // argon2 is CPU work by design: keep it off the async workers.
    let matches = tokio::task::spawn_blocking(move || tokens::verify_password(&password, &hash))
        .await
        .map_err(|e| PortalError::Internal(format!("password check failed: {e}")))?;
    let Some(record) = record.filter(|_| matches) else {
        if let Ok(mut t) = portal.inner.throttle.lock() {
            for k in &keys {
                t.fail(k, now);
            }
        }
        portal
            .inner
            .metrics
            .logins
            .get_or_create(&LoginLabels { outcome: "refused" })
            .inc();
        let entry = AuditEntry::new(
            now_ms(),
            AuditActor::Anonymous,
            "login_refused",
            format!("caregiver:{}", req.username),
            "wrong username or password",
        );
        audit::record(&portal, entry.from_source(source)).await;
        return Err(PortalError::Unauthorized(
            "wrong username or password".into(),
        ));
    };
    if let Ok(mut t) = portal.inner.throttle.lock() {
        for k in &keys {
            t.succeed(k);
        }
    }
    let token = format!("cbs_{}", tokens::random_secret());
    let at = now_ms();
    let ttl_ms =
        i64::try_from(portal.config().session_ttl_s.saturating_mul(1000)).unwrap_or(i64::MAX);
    let expires_at = at.saturating_add(ttl_ms);
    portal
        .store()
        .create_login_session(
            &tokens::hash_secret(&token),
            record.caregiver.id,
            at,
            expires_at,
        )
        .await?;
    portal
        .inner
        .metrics
        .logins
        .get_or_create(&LoginLabels { outcome: "ok" })
        .inc();
    let who = AuditActor::Caregiver(record.caregiver.username.clone());
    let entry = AuditEntry::new(now_ms(), who.clone(), "login", who.to_string(), "");
    audit::record(&portal, entry.from_source(source)).await;
    let cookie = format!(
        "{SESSION_COOKIE}={token}; Path=/; HttpOnly; SameSite=Strict; Max-Age={}{}",
        portal.config().session_ttl_s,
        if portal.config().secure_cookie {
            "; Secure"
        } else {
            ""
        }
    );
    let body = LoginResponse {
        token,
        expires_at,
        caregiver: record.caregiver,
    };
    let mut response = Json(body).into_response();
    if let Ok(v) = HeaderValue::from_str(&cookie) {
        response.headers_mut().insert(header::SET_COOKIE, v);
    }
    Ok(response)
}

/// End this session: the token stops working at once.
#[utoipa::path(post, path = "/v1/logout", tag = "auth",
    responses((status = 204, description = "Logged out")))]
pub async fn logout(State(portal): State<Portal>, caller: Caller) -> ApiResult<Response> {
    portal
        .store()
        .revoke_login_session(&caller.token_hash, now_ms())
        .await?;
    let entry = caller.audit_entry("logout", caller.actor().to_string(), "");
    audit::record(&portal, entry).await;
    let mut response = StatusCode::NO_CONTENT.into_response();
    let clear = format!("{SESSION_COOKIE}=; Path=/; HttpOnly; SameSite=Strict; Max-Age=0");
    if let Ok(v) = HeaderValue::from_str(&clear) {
        response.headers_mut().insert(header::SET_COOKIE, v);
    }
    Ok(response)
}

/// Who I am.
#[utoipa::path(get, path = "/v1/me", tag = "auth",
    responses((status = 200, description = "The logged-in account", body = Caregiver)))]
pub async fn me(caller: Caller) -> Json<Caregiver> {
    Json(caller.caregiver)
}
