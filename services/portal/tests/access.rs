//! Accounts and access, on both backends: login, logout, expiry, throttling, audit, and that a
//! caregiver sees only their own persons (404 for anyone else's, on every endpoint).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use carebridge_portal::PortalConfig;
use common::*;
use reqwest::{Method, StatusCode};
use serde_json::json;

macro_rules! on_both {
    ($($name:ident),* $(,)?) => {
        mod on_sqlite { $( #[tokio::test(flavor = "multi_thread", worker_threads = 2)] async fn $name() { super::$name(false).await; } )* }
        mod on_postgres { $( #[tokio::test(flavor = "multi_thread", worker_threads = 2)] async fn $name() { super::$name(true).await; } )* }
    };
}

on_both!(
    another_caregivers_person_answers_404_on_every_endpoint,
    admin_endpoints_refuse_caregivers,
    login_logout_and_expiry,
    repeated_failed_logins_are_throttled,
);

/// Every caregiver endpoint that names a person or an alert, with Bea's ids in it. The list is
/// checked against the OpenAPI document, so that a new endpoint cannot skip this test.
fn person_endpoints(
    h: &Harness,
    person: i64,
    alert: uuid::Uuid,
) -> Vec<(Method, String, Option<serde_json::Value>)> {
    let _ = h;
    vec![
        (Method::GET, format!("/v1/persons/{person}"), None),
        (
            Method::GET,
            format!(
                "/v1/persons/{person}/activities?from={DAY0}&to={}",
                DAY0 + 86_400_000
            ),
            None,
        ),
        (
            Method::GET,
            format!(
                "/v1/persons/{person}/postures?from={DAY0}&to={}",
                DAY0 + 86_400_000
            ),
            None,
        ),
        (
            Method::GET,
            format!(
                "/v1/persons/{person}/interactions?from={DAY0}&to={}",
                DAY0 + 86_400_000
            ),
            None,
        ),
        (
            Method::GET,
            format!(
                "/v1/persons/{person}/falls?from={DAY0}&to={}",
                DAY0 + 86_400_000
            ),
            None,
        ),
        (
            Method::GET,
            format!("/v1/persons/{person}/summary?day=2026-12-01"),
            None,
        ),
        (Method::GET, format!("/v1/alerts?person_id={person}"), None),
        (Method::GET, format!("/v1/alerts/{alert}"), None),
        (
            Method::POST,
            format!("/v1/alerts/{alert}/acknowledge"),
            None,
        ),
        (
            Method::POST,
            format!("/v1/alerts/{alert}/resolve"),
            Some(json!({"note": "not mine"})),
        ),
    ]
}

async fn another_caregivers_person_answers_404_on_every_endpoint(pg: bool) {
    let h = start(pg).await;
    let carol = h.login("carol").await;

    // Every templated non-admin path of the API is in the list.
    let (_, doc) = h.call(Method::GET, "/v1/openapi.json", None, None).await;
    let listed: Vec<String> = person_endpoints(&h, 1, uuid::Uuid::nil())
        .iter()
        .map(|(_, p, _)| p.split('?').next().unwrap().to_string())
        .collect();
    for path in doc["paths"].as_object().unwrap().keys() {
        if path.starts_with("/v1/admin")
            || !(path.contains("{person_id}") || path.contains("{alert_id}"))
        {
            continue;
        }
        let concrete = path
            .replace("{person_id}", "1")
            .replace("{alert_id}", &uuid::Uuid::nil().to_string());
        assert!(
            listed.contains(&concrete),
            "{path} is not covered by the isolation test"
        );
    }

    for (method, path, body) in person_endpoints(&h, h.bea, h.bea_alert) {
        let (status, err) = h.call(method.clone(), &path, Some(&carol), body).await;
        assert_eq!(status, StatusCode::NOT_FOUND, "{method} {path}: {err}");
        assert_eq!(err["code"], "not_found", "{path}");
    }
    // A person that does not exist answers exactly as someone else's does.
    let (_, missing) = h.get("/v1/persons/999999", &carol).await;
    let (_, other) = h.get(&format!("/v1/persons/{}", h.bea), &carol).await;
    assert_eq!(
        missing["message"].as_str().unwrap().replace("999999", "X"),
        other["message"]
            .as_str()
            .unwrap()
            .replace(&h.bea.to_string(), "X")
    );

    // Lists show only Carol's.
    let (_, persons) = h.get("/v1/persons", &carol).await;
    assert_eq!(persons.as_array().unwrap().len(), 1);
    assert_eq!(persons[0]["id"], h.ada);
    let (_, alerts) = h.get("/v1/alerts", &carol).await;
    let ids: Vec<&str> = alerts["items"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["id"].as_str().unwrap())
        .collect();
    assert_eq!(ids, vec![h.ada_alert.to_string()]);
    let (_, robots) = h.get("/v1/robots", &carol).await;
    assert_eq!(robots.as_array().unwrap().len(), 1);
    assert_eq!(robots[0]["name"], "ada-bot");

    // The same endpoints for Ada answer 200 (so the 404s above are about access, not routing).
    for (method, path, body) in person_endpoints(&h, h.ada, h.ada_alert) {
        let (status, body) = h.call(method.clone(), &path, Some(&carol), body).await;
        assert_eq!(status, StatusCode::OK, "{method} {path}: {body}");
    }
    // Bea's alert is untouched.
    let bea_alert = h.store.alert(h.bea_alert).await.unwrap().unwrap();
    assert_eq!(bea_alert.state, carebridge_proto::AlertState::Open);
}

async fn admin_endpoints_refuse_caregivers(pg: bool) {
    let h = start(pg).await;
    let carol = h.login("carol").await;
    let (_, doc) = h.call(Method::GET, "/v1/openapi.json", None, None).await;
    let mut checked = 0;
    for (path, item) in doc["paths"].as_object().unwrap() {
        if !path.starts_with("/v1/admin") {
            continue;
        }
        let concrete = path
            .replace("{caregiver_id}", "1")
            .replace("{person_id}", "1")
            .replace("{robot_id}", "1")
            .replace("{key_id}", "1")
            .replace("{kind}", "posture")
            .replace("{version}", "v1");
        for method in item.as_object().unwrap().keys() {
            let m = Method::from_bytes(method.to_uppercase().as_bytes()).unwrap();
            let (status, body) = h.call(m, &concrete, Some(&carol), None).await;
            assert_eq!(status, StatusCode::FORBIDDEN, "{method} {concrete}: {body}");
            assert_eq!(body["code"], "forbidden");
            checked += 1;
        }
    }
    assert!(checked >= 20, "only {checked} admin operations");
    assert!(h
        .audit_actions()
        .await
        .iter()
        .any(|(a, _)| a == "admin_refused"));
    // Nobody logged in: 401 everywhere, including the admin API.
    let (status, body) = h.call(Method::GET, "/v1/admin/persons", None, None).await;
    assert_eq!(status, StatusCode::UNAUTHORIZED);
    assert_eq!(body["code"], "unauthorized");
}

async fn login_logout_and_expiry(pg: bool) {
    let h = start(pg).await;
    // A wrong password and an unknown user get the same answer, and both are audited.
    let (s1, b1) = h
        .call(
            Method::POST,
            "/v1/login",
            None,
            Some(json!({"username": "carol", "password": "wrong password"})),
        )
        .await;
    let (s2, b2) = h
        .call(
            Method::POST,
            "/v1/login",
            None,
            Some(json!({"username": "nobody", "password": "wrong password"})),
        )
        .await;
    assert_eq!(
        (s1, s2),
        (StatusCode::UNAUTHORIZED, StatusCode::UNAUTHORIZED)
    );
    assert_eq!(b1, b2);
    let refused = h
        .audit_actions()
        .await
        .into_iter()
        .filter(|(a, _)| a == "login_refused")
        .count();
    assert_eq!(refused, 2);

    let token = h.login("carol").await;
    assert!(token.starts_with("cbs_"));
    let (status, me) = h.get("/v1/me", &token).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(me["username"], "carol");
    assert_eq!(me["role"], "caregiver");
    assert!(h
        .audit_actions()
        .await
        .iter()
        .any(|(a, t)| a == "login" && t == "caregiver:carol"));
    // The token is stored hashed, never as itself.
    assert!(h
        .store
        .login_session(&token, carebridge_service_kit::now_ms())
        .await
        .unwrap()
        .is_none());

    // The cookie works as well as the header.
    let resp = h
        .client
        .get(format!("{}/v1/me", h.base))
        .header("cookie", format!("carebridge_session={token}"))
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), StatusCode::OK);

    let (status, _) = h.call(Method::POST, "/v1/logout", Some(&token), None).await;
    assert_eq!(status, StatusCode::NO_CONTENT);
    let (status, body) = h.get("/v1/me", &token).await;
    assert_eq!(status, StatusCode::UNAUTHORIZED, "logout revokes: {body}");

    // Sessions expire: with a TTL of zero a fresh token is already dead.
    let short = start_with(
        pg,
        PortalConfig {
            session_ttl_s: 0,
            ..Default::default()
        },
    )
    .await;
    let token = short.login("carol").await;
    let (status, _) = short.get("/v1/me", &token).await;
    assert_eq!(status, StatusCode::UNAUTHORIZED);
}

async fn repeated_failed_logins_are_throttled(pg: bool) {
    let h = start_with(
        pg,
        PortalConfig {
            login_max_failures: 3,
            ..Default::default()
        },
    )
    .await;
    for _ in 0..3 {
        let (status, _) = h
            .call(
                Method::POST,
                "/v1/login",
                None,
                Some(json!({"username": "carol", "password": "guess guess"})),
            )
            .await;
        assert_eq!(status, StatusCode::UNAUTHORIZED);
    }
    // Now even the right password is refused, with a Retry-After.
    let resp = h
        .client
        .post(format!("{}/v1/login", h.base))
        .json(&json!({"username": "carol", "password": PASSWORD}))
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), StatusCode::TOO_MANY_REQUESTS);
    let retry: u64 = resp.headers()["retry-after"]
        .to_str()
        .unwrap()
        .parse()
        .unwrap();
    assert!(retry > 0 && retry <= 900, "{retry}");
    let body: serde_json::Value = resp.json().await.unwrap();
    assert_eq!(body["code"], "too_many_requests");
    assert!(h
        .audit_actions()
        .await
        .iter()
        .any(|(a, _)| a == "login_throttled"));
}
