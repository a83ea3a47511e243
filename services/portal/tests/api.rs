//! The REST API on a real socket: results over a range with pagination, the daily summary (with
//! the time someone else was there), the alert lifecycle, the admin API, the OpenAPI document,
//! and bad input of every kind.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::*;
use reqwest::{Method, StatusCode};
use serde_json::{json, Value};

const DAY1: i64 = DAY0 + 86_400_000;

#[tokio::test]
async fn episodes_page_through_a_range_and_the_summary_adds_up() {
    let h = start(false).await;
    let t = h.login("carol").await;
    // Three activity episodes inside the day plus the one that crosses midnight into it.
    let mut labels = Vec::new();
    let mut cursor: Option<String> = None;
    let mut pages = 0;
    loop {
        let c = cursor
            .as_ref()
            .map(|c| format!("&cursor={c}"))
            .unwrap_or_default();
        let (status, page) = h
            .get(
                &format!(
                    "/v1/persons/{}/activities?from={DAY0}&to={DAY1}&limit=2{c}",
                    h.ada
                ),
                &t,
            )
            .await;
        assert_eq!(status, StatusCode::OK, "{page}");
        pages += 1;
        for e in page["items"].as_array().unwrap() {
            assert_eq!(e["person_id"], h.ada);
            assert_eq!(e["model"], "activity-test", "every result names its model");
            labels.push((
                e["label"].as_str().unwrap().to_string(),
                e["who"].as_str().unwrap().to_string(),
            ));
        }
        match page["next_cursor"].as_str() {
            Some(c) => cursor = Some(c.to_string()),
            None => break,
        }
    }
    let labels: Vec<(&str, &str)> = labels
        .iter()
        .map(|(l, w)| (l.as_str(), w.as_str()))
        .collect();
    assert_eq!(
        labels,
        [
            ("cooking", "resident"),
            ("drinking", "resident"),
            ("cooking", "resident"),
            ("sleeping", "resident"),
            ("cooking", "visitor"),
            ("drinking", "unknown"),
            ("drinking", "unknown")
        ],
        "every episode says whose it is"
    );
    assert!(pages >= 2);
    // A range that ends before the day's episodes start finds only the one from before.
    let (_, early) = h
        .get(
            &format!(
                "/v1/persons/{}/activities?from={}&to={}",
                h.ada,
                DAY0 - 3_600_000,
                DAY0 - 60_000
            ),
            &t,
        )
        .await;
    assert_eq!(early["items"].as_array().unwrap().len(), 1);

    let (status, s) = h
        .get(&format!("/v1/persons/{}/summary?day=2026-12-01", h.ada), &t)
        .await;
    assert_eq!(status, StatusCode::OK, "{s}");
    let minutes = |v: &Value, label: &str| {
        v.as_array()
            .unwrap()
            .iter()
            .find(|m| m["label"] == label)
            .map(|m| m["minutes"].as_f64().unwrap())
    };
    assert_eq!(minutes(&s["activity_minutes"], "cooking"), Some(40.0));
    assert_eq!(minutes(&s["activity_minutes"], "drinking"), Some(5.0));
    assert_eq!(
        minutes(&s["activity_minutes"], "sleeping"),
        None,
        "it ended at midnight"
    );
    assert_eq!(minutes(&s["posture_minutes"], "standing"), Some(30.0));
    assert_eq!(minutes(&s["posture_minutes"], "sitting"), Some(90.0));
    assert_eq!(minutes(&s["posture_minutes"], "lying"), Some(10.0));
    // the visitor's cooking and sitting are not the resident's; the 20 minutes both were
    // drinking with nobody named are told apart, counted once
    assert_eq!(s["visitor_minutes"], 10.0);
    assert_eq!(s["unidentified_minutes"], 20.0);
    assert_eq!(s["falls"], 1);
    // the visit: minutes per interaction label, and the time someone was there counted once
    // where two pairs' episodes overlap (5 + 30 + 10 = 45 minutes of episodes, 40 of company)
    assert_eq!(minutes(&s["interaction_minutes"], "hugging"), Some(5.0));
    assert_eq!(
        minutes(&s["interaction_minutes"], "no interaction"),
        Some(30.0)
    );
    assert_eq!(minutes(&s["interaction_minutes"], "unknown"), Some(10.0));
    assert_eq!(s["minutes_with_someone"], 40.0);
    // In UTC+1 the local day starts an hour earlier: the sleeping half hour counts.
    let (_, s) = h
        .get(
            &format!(
                "/v1/persons/{}/summary?day=2026-12-01&utc_offset_minutes=60",
                h.ada
            ),
            &t,
        )
        .await;
    assert_eq!(minutes(&s["activity_minutes"], "sleeping"), Some(30.0));

    let (_, falls) = h
        .get(
            &format!("/v1/persons/{}/falls?from={DAY0}&to={DAY1}", h.ada),
            &t,
        )
        .await;
    assert_eq!(falls["items"][0]["id"], h.ada_alert.to_string());
    let (_, postures) = h
        .get(
            &format!("/v1/persons/{}/postures?from={DAY0}&to={DAY1}", h.ada),
            &t,
        )
        .await;
    let p: Vec<(&str, &str)> = postures["items"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| (e["posture"].as_str().unwrap(), e["who"].as_str().unwrap()))
        .collect();
    assert_eq!(
        p,
        [
            ("standing", "resident"),
            ("sitting", "resident"),
            ("lying", "resident"),
            ("sitting", "visitor")
        ]
    );
}

#[tokio::test]
async fn alerts_are_listed_by_state_acknowledged_resolved_and_audited() {
    let h = start(false).await;
    let t = h.login("carol").await;
    let extra = raise(h.store.as_ref(), h.ada, h.ada_robot, DAY0 + 200 * MIN).await;
    let (_, open) = h.get("/v1/alerts?state=open", &t).await;
    assert_eq!(open["items"].as_array().unwrap().len(), 2);
    assert_eq!(open["items"][0]["id"], extra.to_string(), "newest first");
    // Paginate one at a time.
    let (_, first) = h.get("/v1/alerts?limit=1", &t).await;
    let cursor = first["next_cursor"].as_str().unwrap().to_string();
    let (_, second) = h
        .get(&format!("/v1/alerts?limit=1&cursor={cursor}"), &t)
        .await;
    assert_eq!(second["items"][0]["id"], h.ada_alert.to_string());

    let (status, a) = h
        .call(
            Method::POST,
            &format!("/v1/alerts/{extra}/acknowledge"),
            Some(&t),
            None,
        )
        .await;
    assert_eq!(status, StatusCode::OK, "{a}");
    assert_eq!(a["state"], "acknowledged");
    assert_eq!(a["acknowledged_by"], "carol");
    // Idempotent.
    let (status, _) = h
        .call(
            Method::POST,
            &format!("/v1/alerts/{extra}/acknowledge"),
            Some(&t),
            None,
        )
        .await;
    assert_eq!(status, StatusCode::OK);
    let (_, acked) = h.get("/v1/alerts?state=acknowledged", &t).await;
    assert_eq!(acked["items"].as_array().unwrap().len(), 1);

    // A resolution needs a note.
    let (status, e) = h
        .call(
            Method::POST,
            &format!("/v1/alerts/{extra}/resolve"),
            Some(&t),
            Some(json!({"note": "  "})),
        )
        .await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    assert_eq!(e["field"], "note");
    let (status, r) = h
        .call(
            Method::POST,
            &format!("/v1/alerts/{extra}/resolve"),
            Some(&t),
            Some(json!({"note": "she slipped, is fine"})),
        )
        .await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(r["state"], "resolved");
    assert_eq!(r["note"], "she slipped, is fine");
    let (status, e) = h
        .call(
            Method::POST,
            &format!("/v1/alerts/{extra}/resolve"),
            Some(&t),
            Some(json!({"note": "again"})),
        )
        .await;
    assert_eq!(status, StatusCode::CONFLICT, "{e}");
    assert_eq!(e["code"], "conflict");
    let (status, _) = h
        .call(
            Method::POST,
            &format!("/v1/alerts/{extra}/acknowledge"),
            Some(&t),
            None,
        )
        .await;
    assert_eq!(status, StatusCode::CONFLICT);

    let stored = h.store.alert(extra).await.unwrap().unwrap();
    assert_eq!(stored.resolved_by.as_deref(), Some("carol"));
    let actions = h.audit_actions().await;
    let target = format!("alert:{extra}");
    assert!(actions.contains(&("alert_acknowledged".to_string(), target.clone())));
    assert!(actions.contains(&("alert_resolved".to_string(), target)));
}

#[tokio::test]
async fn the_admin_api_manages_people_robots_keys_and_models() {
    let h = start(false).await;
    let root = h.login("root").await;
    let (status, p) = h
        .call(
            Method::POST,
            "/v1/admin/persons",
            Some(&root),
            Some(json!({"name": "Cy"})),
        )
        .await;
    assert_eq!(status, StatusCode::CREATED, "{p}");
    let cy = p["id"].as_i64().unwrap();
    let (status, c) = h.call(Method::POST, "/v1/admin/caregivers", Some(&root), Some(json!({"username": "erin", "display_name": "Erin", "password": PASSWORD, "role": "caregiver"}))).await;
    assert_eq!(status, StatusCode::CREATED, "{c}");
    let erin = c["id"].as_i64().unwrap();
    let (status, e) = h.call(Method::POST, "/v1/admin/caregivers", Some(&root), Some(json!({"username": "erin", "display_name": "Erin", "password": PASSWORD, "role": "caregiver"}))).await;
    assert_eq!(
        (status, e["code"].as_str()),
        (StatusCode::CONFLICT, Some("conflict"))
    );
    let (status, e) = h.call(Method::POST, "/v1/admin/caregivers", Some(&root), Some(json!({"username": "fay", "display_name": "Fay", "password": "short", "role": "caregiver"}))).await;
    assert_eq!(
        (status, e["field"].as_str()),
        (StatusCode::UNPROCESSABLE_ENTITY, Some("password"))
    );

    let (status, _) = h
        .call(
            Method::PUT,
            &format!("/v1/admin/caregivers/{erin}/persons/{cy}"),
            Some(&root),
            None,
        )
        .await;
    assert_eq!(status, StatusCode::NO_CONTENT);
    let (_, assigned) = h
        .get(&format!("/v1/admin/caregivers/{erin}/persons"), &root)
        .await;
    assert_eq!(assigned[0]["id"], cy);
    let erin_token = h.login("erin").await;
    let (_, persons) = h.get("/v1/persons", &erin_token).await;
    assert_eq!(persons[0]["name"], "Cy");

    // A robot's token is shown once and works on the robot stream's check; rotation kills it.
    let (status, r) = h
        .call(
            Method::POST,
            "/v1/admin/robots",
            Some(&root),
            Some(json!({"name": "cy-bot", "person_id": cy, "allowed_ports": [9090]})),
        )
        .await;
    assert_eq!(status, StatusCode::CREATED, "{r}");
    let robot = r["robot"]["id"].as_i64().unwrap();
    let token = r["token"].as_str().unwrap().to_string();
    let check = |token: String| {
        let store = h.store.clone();
        async move {
            let (id, secret) = carebridge_service_kit::tokens::parse_robot_token(&token).unwrap();
            let rec = store.robot(id).await.unwrap().unwrap();
            carebridge_service_kit::tokens::secret_matches(secret, &rec.token_hash)
                && !rec.robot.revoked
        }
    };
    assert!(check(token.clone()).await);
    let (_, listed) = h.get("/v1/admin/robots", &root).await;
    assert!(
        !listed.to_string().contains(&token),
        "the token is never shown again"
    );
    let (_, rotated) = h
        .call(
            Method::POST,
            &format!("/v1/admin/robots/{robot}/token"),
            Some(&root),
            None,
        )
        .await;
    let new_token = rotated["token"].as_str().unwrap().to_string();
    assert!(!check(token).await, "the old token stops working");
    assert!(check(new_token.clone()).await);
    let (_, revoked) = h
        .call(
            Method::POST,
            &format!("/v1/admin/robots/{robot}/revoke"),
            Some(&root),
            None,
        )
        .await;
    assert_eq!(revoked["revoked"], true);
    assert!(!check(new_token).await);

    let (status, robot_now) = h
        .call(
            Method::PUT,
            &format!("/v1/admin/robots/{robot}/ports"),
            Some(&root),
            Some(json!({"ports": [9090, 8080]})),
        )
        .await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(robot_now["allowed_ports"], json!([8080, 9090]));
    let (status, e) = h
        .call(
            Method::PUT,
            &format!("/v1/admin/robots/{robot}/ports"),
            Some(&root),
            Some(json!({"ports": [70000]})),
        )
        .await;
    assert_eq!(
        (status, e["field"].as_str()),
        (StatusCode::UNPROCESSABLE_ENTITY, Some("ports[0]")),
        "{e}"
    );
    let (status, e) = h
        .call(
            Method::PUT,
            &format!("/v1/admin/robots/{robot}/ports"),
            Some(&root),
            Some(json!({"ports": [0]})),
        )
        .await;
    assert_eq!(
        (status, e["field"].as_str()),
        (StatusCode::UNPROCESSABLE_ENTITY, Some("ports"))
    );
    // Speed limits: stored, shown, and bounded.
    assert_eq!(
        robot_now["speed_limits"],
        json!({"linear_mps": 0.5, "angular_rps": 1.0})
    );
    let (status, slowed) = h
        .call(
            Method::PUT,
            &format!("/v1/admin/robots/{robot}/speed-limits"),
            Some(&root),
            Some(json!({"linear_mps": 0.2, "angular_rps": 0.4})),
        )
        .await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(
        slowed["speed_limits"],
        json!({"linear_mps": 0.2, "angular_rps": 0.4})
    );
    for bad in [
        json!({"linear_mps": -0.1, "angular_rps": 0.4}),
        json!({"linear_mps": 0.2, "angular_rps": 11.0}),
    ] {
        let (status, e) = h
            .call(
                Method::PUT,
                &format!("/v1/admin/robots/{robot}/speed-limits"),
                Some(&root),
                Some(bad.clone()),
            )
            .await;
        assert_eq!(
            (status, e["field"].as_str()),
            (StatusCode::UNPROCESSABLE_ENTITY, Some("speed_limits")),
            "{bad}: {e}"
        );
    }
    let (_, moved) = h
        .call(
            Method::PUT,
            &format!("/v1/admin/robots/{robot}/person"),
            Some(&root),
            Some(json!({"person_id": null})),
        )
        .await;
    assert_eq!(moved["person_id"], Value::Null);

    // SSH keys: OpenSSH lines only; the fingerprint is what ssh-keygen prints.
    let key = "ssh-ed25519 AAAAC3NzaC1lZDI1NTE5AAAAIOMqqnkVzrm0SdG6UOoqKLsabgH5C9okWi0dh2l9GKJl robot@home";
    let (status, k) = h
        .call(
            Method::POST,
            &format!("/v1/admin/robots/{robot}/keys"),
            Some(&root),
            Some(json!({"public_key": key})),
        )
        .await;
    assert_eq!(status, StatusCode::CREATED, "{k}");
    assert!(k["fingerprint"].as_str().unwrap().starts_with("SHA256:"));
    let (status, e) = h
        .call(
            Method::POST,
            &format!("/v1/admin/robots/{robot}/keys"),
            Some(&root),
            Some(json!({"public_key": key})),
        )
        .await;
    assert_eq!(
        status,
        StatusCode::CONFLICT,
        "a key belongs to one robot: {e}"
    );
    let (status, e) = h
        .call(
            Method::POST,
            &format!("/v1/admin/robots/{robot}/keys"),
            Some(&root),
            Some(json!({"public_key": "ssh-ed25519 not-base64"})),
        )
        .await;
    assert_eq!(
        (status, e["field"].as_str()),
        (StatusCode::UNPROCESSABLE_ENTITY, Some("public_key"))
    );
    let key_id = k["id"].as_i64().unwrap();
    let (status, _) = h
        .call(
            Method::DELETE,
            &format!("/v1/admin/robots/{}/keys/{key_id}", h.ada_robot),
            Some(&root),
            None,
        )
        .await;
    assert_eq!(status, StatusCode::NOT_FOUND, "the key is not that robot's");
    let (status, _) = h
        .call(
            Method::DELETE,
            &format!("/v1/admin/robots/{robot}/keys/{key_id}"),
            Some(&root),
            None,
        )
        .await;
    assert_eq!(status, StatusCode::NO_CONTENT);

    // Models: upload (octet-stream), list, activate.
    let model = json!({"kind": "posture", "version": "posture-2"}).to_string();
    let resp = h
        .client
        .post(format!("{}/v1/admin/models?activate=true", h.base))
        .bearer_auth(&root)
        .header("content-type", "application/octet-stream")
        .body(model)
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), StatusCode::CREATED);
    let resp = h
        .client
        .post(format!("{}/v1/admin/models", h.base))
        .bearer_auth(&root)
        .header("content-type", "application/octet-stream")
        .body("not a model")
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), StatusCode::UNPROCESSABLE_ENTITY);
    assert_eq!(
        h.store
            .active_model("posture")
            .await
            .unwrap()
            .unwrap()
            .info
            .version,
        "posture-2"
    );
    let (status, e) = h
        .call(
            Method::POST,
            "/v1/admin/models/posture/nope/activate",
            Some(&root),
            None,
        )
        .await;
    assert_eq!(status, StatusCode::NOT_FOUND, "{e}");

    let (_, audit) = h.get("/v1/admin/audit?limit=100", &root).await;
    let actions: Vec<&str> = audit
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["action"].as_str().unwrap())
        .collect();
    for a in [
        "person_created",
        "caregiver_created",
        "assigned",
        "robot_created",
        "robot_token_rotated",
        "robot_revoked",
        "robot_ports_set",
        "robot_key_added",
        "robot_key_deleted",
        "model_uploaded",
        "model_activated",
    ] {
        assert!(actions.contains(&a), "{a} not audited: {actions:?}");
    }
}

#[tokio::test]
async fn bad_input_gets_a_clear_4xx_and_changes_nothing() {
    let h = start(false).await;
    let t = h.login("carol").await;
    let root = h.login("root").await;
    let ada = h.ada;
    let cases: Vec<(String, u16, &str, Option<&str>)> = vec![
        (
            format!("/v1/persons/{ada}/activities?from=yesterday"),
            422,
            "validation",
            Some("from"),
        ),
        (
            format!("/v1/persons/{ada}/activities?from=10&to=5"),
            422,
            "validation",
            Some("from"),
        ),
        (
            format!("/v1/persons/{ada}/activities?from=-5"),
            422,
            "validation",
            Some("from"),
        ),
        (
            format!(
                "/v1/persons/{ada}/activities?from=0&to={}",
                40 * 86_400_000_i64
            ),
            422,
            "validation",
            Some("to"),
        ),
        (
            format!("/v1/persons/{ada}/activities?limit=0"),
            422,
            "validation",
            Some("limit"),
        ),
        (
            format!("/v1/persons/{ada}/activities?limit=100000"),
            422,
            "validation",
            Some("limit"),
        ),
        (
            format!("/v1/persons/{ada}/activities?cursor=x'%20OR%201=1--"),
            422,
            "validation",
            Some("cursor"),
        ),
        (
            format!("/v1/persons/{ada}/activities?bogus=1"),
            422,
            "validation",
            Some("bogus"),
        ),
        (
            format!("/v1/persons/{ada}/summary?day=2026-02-30"),
            422,
            "validation",
            Some("day"),
        ),
        (
            format!("/v1/persons/{ada}/summary"),
            422,
            "validation",
            Some("day"),
        ),
        (
            format!("/v1/persons/{ada}/summary?day=2026-12-01&utc_offset_minutes=9999"),
            422,
            "validation",
            Some("utc_offset_minutes"),
        ),
        (
            "/v1/persons/1%20OR%201=1".to_string(),
            422,
            "validation",
            Some("path"),
        ),
        ("/v1/alerts/not-a-uuid".to_string(), 404, "not_found", None),
        (
            "/v1/alerts?state=exploded".to_string(),
            422,
            "validation",
            Some("state"),
        ),
        ("/v1/nothing-here".to_string(), 404, "not_found", None),
    ];
    for (path, status, code, field) in cases {
        let (s, body) = h.get(&path, &t).await;
        assert_eq!(s.as_u16(), status, "{path}: {body}");
        assert_eq!(body["code"], code, "{path}: {body}");
        assert_eq!(body["field"].as_str(), field, "{path}: {body}");
        assert!(!body["message"].as_str().unwrap().is_empty());
    }
    let post = |path: &str, body: &'static str, ct: &'static str| {
        h.client
            .post(format!("{}{path}", h.base))
            .bearer_auth(&root)
            .header("content-type", ct)
            .body(body)
            .send()
    };
    let r = post("/v1/admin/persons", "{\"name\": ", "application/json")
        .await
        .unwrap();
    assert_eq!(r.status(), StatusCode::BAD_REQUEST);
    assert_eq!(
        r.json::<Value>().await.unwrap()["code"],
        "malformed_message"
    );
    let r = post("/v1/admin/persons", "{\"name\": 5}", "application/json")
        .await
        .unwrap();
    assert_eq!(r.status(), StatusCode::UNPROCESSABLE_ENTITY);
    assert_eq!(r.json::<Value>().await.unwrap()["field"], "name");
    let r = post("/v1/admin/persons", "{}", "application/json")
        .await
        .unwrap();
    assert_eq!(r.json::<Value>().await.unwrap()["field"], "name");
    let r = post(
        "/v1/admin/persons",
        "name=x",
        "application/x-www-form-urlencoded",
    )
    .await
    .unwrap();
    assert_eq!(r.status(), StatusCode::UNSUPPORTED_MEDIA_TYPE);
    let r = post(
        "/v1/admin/persons",
        "{\"name\": \"\\u0000\"}",
        "application/json",
    )
    .await
    .unwrap();
    assert_eq!(r.status(), StatusCode::UNPROCESSABLE_ENTITY);
    // Oversized: 413 with the error body.
    let big = format!("{{\"name\": \"{}\"}}", "x".repeat(100 * 1024));
    let r = h
        .client
        .post(format!("{}/v1/admin/persons", h.base))
        .bearer_auth(&root)
        .json(&serde_json::from_str::<Value>(&big).unwrap())
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), StatusCode::PAYLOAD_TOO_LARGE);
    assert_eq!(
        r.json::<Value>().await.unwrap()["code"],
        "payload_too_large"
    );
    // SQL-looking strings are data: stored and returned verbatim, nothing else happens.
    let evil = "Robert'); DROP TABLE persons;--";
    let (status, p) = h
        .call(
            Method::POST,
            "/v1/admin/persons",
            Some(&root),
            Some(json!({"name": evil})),
        )
        .await;
    assert_eq!(status, StatusCode::CREATED);
    assert_eq!(p["name"], evil);
    let (status, e) = h
        .call(
            Method::POST,
            "/v1/login",
            None,
            Some(json!({"username": "' OR '1'='1", "password": "' OR '1'='1"})),
        )
        .await;
    assert_eq!(status, StatusCode::UNAUTHORIZED, "{e}");
    // Nothing was lost: every person is still there.
    let (_, all) = h.get("/v1/admin/persons", &root).await;
    assert_eq!(all.as_array().unwrap().len(), 3);
}

#[tokio::test]
async fn the_openapi_document_and_swagger_ui_are_served() {
    let h = start(false).await;
    let (status, doc) = h.call(Method::GET, "/v1/openapi.json", None, None).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(doc["openapi"].as_str().unwrap().chars().next(), Some('3'));
    for path in [
        "/v1/login",
        "/v1/persons/{person_id}/summary",
        "/v1/alerts/stream",
        "/v1/admin/robots",
    ] {
        assert!(doc["paths"].get(path).is_some(), "{path} missing");
    }
    assert!(doc["components"]["schemas"].get("ErrorBody").is_some());
    // It is the document the code generates.
    assert_eq!(
        doc,
        serde_json::to_value(carebridge_portal::openapi_document()).unwrap()
    );
    let ui = h
        .client
        .get(format!("{}/docs/", h.base))
        .send()
        .await
        .unwrap();
    assert_eq!(ui.status(), StatusCode::OK);
    let html = ui.text().await.unwrap();
    assert!(html.contains("swagger"), "{html}");
    let js = h
        .client
        .get(format!("{}/docs/swagger-ui-bundle.js", h.base))
        .send()
        .await
        .unwrap();
    assert_eq!(
        js.status(),
        StatusCode::OK,
        "the UI's script is vendored, served by us"
    );
    let dash = h.client.get(format!("{}/", h.base)).send().await.unwrap();
    assert!(dash.headers()["content-security-policy"]
        .to_str()
        .unwrap()
        .contains("default-src 'self'"));
    assert!(dash.text().await.unwrap().contains("carebridge"));
}

#[tokio::test]
async fn a_robot_is_online_only_while_its_stream_is_live_or_a_tunnel_is_open() {
    let h = start(false).await;
    let t = h.login("carol").await;
    let online = || async {
        h.get("/v1/robots", &t).await.1[0]["online"]
            .as_bool()
            .unwrap()
    };
    assert!(!online().await, "the seeded session has ended");
    let session = uuid::Uuid::now_v7();
    let now = carebridge_service_kit::now_ms();
    h.store
        .open_stream_session(session, h.ada_robot, "kinect_v1_20", now)
        .await
        .unwrap();
    h.store
        .touch_robot(h.ada_robot, now - 10 * 60_000)
        .await
        .unwrap();
    assert!(
        !online().await,
        "a session nobody touched for 10 minutes is a dead recognizer's"
    );
    h.store.touch_robot(h.ada_robot, now).await.unwrap();
    assert!(online().await);
    h.store
        .end_stream_session(session, Some(now))
        .await
        .unwrap();
    assert!(!online().await);
    let tunnel = h
        .store
        .open_tunnel(h.ada_robot, 9090, "127.0.0.1:40000", "gw-1", now)
        .await
        .unwrap();
    assert!(online().await, "a tunnel is a live connection too");
    h.store.close_tunnel(tunnel.id).await.unwrap();
    assert!(!online().await);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_model_file_over_its_limit_is_refused_whole() {
    let config = carebridge_portal::PortalConfig {
        max_model_bytes: 4096,
        ..Default::default()
    };
    let h = common::start_with(false, config).await;
    let root = h.login("root").await;
    let upload = |body: String| {
        h.client
            .post(format!("{}/v1/admin/models", h.base))
            .bearer_auth(&root)
            .header("content-type", "application/octet-stream")
            .body(body)
            .send()
    };
    let pad = "x".repeat(5000);
    let big = json!({"kind": "posture", "version": "posture-big", "pad": pad}).to_string();
    let r = upload(big).await.unwrap();
    assert_eq!(r.status(), StatusCode::PAYLOAD_TOO_LARGE);
    assert_eq!(
        r.json::<Value>().await.unwrap()["code"],
        "payload_too_large"
    );
    assert!(h
        .store
        .model("posture", "posture-big")
        .await
        .unwrap()
        .is_none());
    // Under the limit, the same kind of file goes in.
    let small = json!({"kind": "posture", "version": "posture-small"}).to_string();
    assert_eq!(upload(small).await.unwrap().status(), StatusCode::CREATED);
}
