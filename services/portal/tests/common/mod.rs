//! A portal on a real socket with a real store (a SQLite file or a Postgres server), seeded
//! with two caregivers who each look after one person, and an HTTP client.
#![allow(clippy::unwrap_used, clippy::expect_used, dead_code)]

use carebridge_portal::{Portal, PortalConfig};
use carebridge_proto::rest::{NewCaregiverRequest, Role};
use carebridge_proto::{AlertLevel, Who};
use carebridge_store::{
    ActivityEpisodeWrite, InteractionEpisodeWrite, NewAlert, NewRobot, PostureEpisodeWrite, Store,
};
use reqwest::{Client, Method, StatusCode};
use serde_json::Value;
use std::sync::Arc;
use tokio_util::sync::CancellationToken;
use uuid::Uuid;

pub const PASSWORD: &str = "correct horse battery";

pub struct Harness {
    pub store: Arc<dyn Store>,
    pub base: String,
    pub shutdown: CancellationToken,
    pub client: Client,
    /// Carol looks after Ada; Dave looks after Bea; Root is an admin who looks after no one.
    pub ada: i64,
    pub bea: i64,
    pub ada_robot: i64,
    pub bea_robot: i64,
    pub ada_alert: Uuid,
    pub bea_alert: Uuid,
    pub url: String,
    _dir: Option<tempfile::TempDir>,
}

/// Serves a portal on 127.0.0.1:0 on a store; returns its base URL.
pub async fn serve(
    store: Arc<dyn Store>,
    config: PortalConfig,
    shutdown: CancellationToken,
) -> String {
    let metrics = carebridge_service_kit::Metrics::default();
    let inspect: carebridge_portal::ModelInspector = Arc::new(|bytes: Vec<u8>| {
        // A stand-in inspector for the portal's own tests: JSON with kind and version.
        let v: Value = serde_json::from_slice(&bytes).map_err(|e| e.to_string())?;
        Ok(carebridge_store::NewModel {
            kind: v["kind"].as_str().ok_or("no kind")?.to_string(),
            version: v["version"].as_str().ok_or("no version")?.to_string(),
            artifact: bytes,
            metrics: serde_json::json!({}),
        })
    });
    let portal = Portal::new(store, config, &metrics, shutdown.clone(), Some(inspect));
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let base = format!("http://{}", listener.local_addr().unwrap());
    let router = portal.router();
    tokio::spawn(async move {
        carebridge_service_kit::serve_http(listener, router, shutdown)
            .await
            .unwrap();
    });
    base
}

pub async fn caregiver(store: &dyn Store, username: &str, role: Role) -> i64 {
    carebridge_portal::admin::actions::create_caregiver(
        store,
        &NewCaregiverRequest {
            username: username.into(),
            display_name: username.to_uppercase(),
            password: PASSWORD.into(),
            role,
        },
    )
    .await
    .unwrap()
    .id
}

pub async fn robot(store: &dyn Store, name: &str, person: i64) -> i64 {
    store
        .create_robot(
            &NewRobot {
                name: name.into(),
                person_id: Some(person),
                token_hash: "-".into(),
                allowed_ports: vec![9090],
            },
            0,
        )
        .await
        .unwrap()
        .robot
        .id
}

/// Midnight UTC, 2026-12-01: the seeded day.
pub const DAY0: i64 = 1_796_083_200_000;
pub const MIN: i64 = 60_000;

/// Seeds one person's day: postures, activities and a visit's interactions in known minutes,
/// and one fall alert.
pub async fn seed_day(store: &dyn Store, person: i64, robot: i64) -> Uuid {
    let session = Uuid::now_v7();
    store
        .open_stream_session(session, robot, "kinect_v1_20", DAY0)
        .await
        .unwrap();
    // standing 0:00-0:30, sitting 0:30-2:00, lying 2:00-2:10
    let postures = [
        (carebridge_proto::PostureLabel::Standing, 0, 30),
        (carebridge_proto::PostureLabel::Sitting, 30, 120),
        (carebridge_proto::PostureLabel::Lying, 120, 130),
    ];
    let rows: Vec<_> = postures
        .iter()
        .map(|(p, a, b)| PostureEpisodeWrite {
            session_id: session,
            person_id: person,
            body: 1,
            posture: *p,
            start_at: DAY0 + a * MIN,
            end_at: DAY0 + b * MIN,
            model: "posture-test".into(),
            who: Who::Resident,
        })
        .collect();
    store.write_posture_episodes(&rows).await.unwrap();
    // one activity episode of `body`, `who`'s, from minute `a` to `b` of the day
    let activity = |body, who, label: &str, a: i64, b: i64| ActivityEpisodeWrite {
        session_id: session,
        person_id: person,
        body,
        label: label.into(),
        confidence: 0.9,
        start_at: DAY0 + a * MIN,
        end_at: DAY0 + b * MIN,
        model: "activity-test".into(),
        modalities: "skeleton".into(),
        room: None,
        weighed_by_room: false,
        who,
    };
    // cooking 0:00-0:20, drinking 0:20-0:25, cooking 0:25-0:45, and one crossing midnight
    let acts = [
        ("cooking", 0, 20),
        ("drinking", 20, 25),
        ("cooking", 25, 45),
        ("sleeping", -30, 0),
    ];
    let rows: Vec<_> = acts
        .iter()
        .map(|(l, a, b)| activity(1, Who::Resident, l, *a, *b))
        .collect();
    store.write_activity_episodes(&rows).await.unwrap();
    // a visit: hugging 1:00-1:05, side by side 1:05-1:35, and a second pair's unrecognised
    // interaction 1:30-1:40 overlapping it (someone there 1:00-1:40: 40 minutes)
    let visit = [
        ("hugging", 0.95, 60, 65),
        ("no interaction", 0.8, 65, 95),
        ("unknown", 0.0, 90, 100),
    ];
    let rows: Vec<_> = visit
        .iter()
        .map(|(l, confidence, a, b)| InteractionEpisodeWrite {
            session_id: session,
            person_id: person,
            bodies: [1, 2],
            label: (*l).into(),
            confidence: *confidence,
            start_at: DAY0 + a * MIN,
            end_at: DAY0 + b * MIN,
            model: "interaction-test".into(),
        })
        .collect();
    store.write_interaction_episodes(&rows).await.unwrap();
    // during the visit, the visitor (body 2, named so by the robot) cooks 1:00-1:10 and sits
    // 1:00-1:35; then both are drinking 1:10-1:30 with nobody named (two unknown episodes, 20
    // minutes of time)
    store
        .write_activity_episodes(&[
            activity(2, Who::Visitor, "cooking", 60, 70),
            activity(1, Who::Unknown, "drinking", 70, 90),
            activity(2, Who::Unknown, "drinking", 70, 90),
        ])
        .await
        .unwrap();
    store
        .write_posture_episodes(&[PostureEpisodeWrite {
            session_id: session,
            person_id: person,
            body: 2,
            posture: carebridge_proto::PostureLabel::Sitting,
            start_at: DAY0 + 60 * MIN,
            end_at: DAY0 + 95 * MIN,
            model: "posture-test".into(),
            who: Who::Visitor,
        }])
        .await
        .unwrap();
    store
        .end_stream_session(session, Some(DAY0 + 130 * MIN))
        .await
        .unwrap();
    raise(store, person, robot, DAY0 + 121 * MIN).await
}

pub async fn raise(store: &dyn Store, person: i64, robot: i64, at: i64) -> Uuid {
    let id = Uuid::new_v4();
    store
        .raise_alert(&NewAlert {
            id,
            person_id: person,
            robot_id: robot,
            session_id: None,
            body: 1,
            level: AlertLevel::Warning,
            raised_at: at,
            model: "posture-test".into(),
            cause: Some(carebridge_proto::FallCause::SuddenDescent),
        })
        .await
        .unwrap();
    id
}

pub async fn start_with(postgres: bool, config: PortalConfig) -> Harness {
    let (store, dir, url) = carebridge_store::testing::migrated_store(postgres).await;
    let s = store.as_ref();
    let ada = s.create_person("Ada", 0).await.unwrap().id;
    let bea = s.create_person("Bea", 0).await.unwrap().id;
    let carol = caregiver(s, "carol", Role::Caregiver).await;
    let dave = caregiver(s, "dave", Role::Caregiver).await;
    caregiver(s, "root", Role::Admin).await;
    s.assign(carol, ada).await.unwrap();
    s.assign(dave, bea).await.unwrap();
    let ada_robot = robot(s, "ada-bot", ada).await;
    let bea_robot = robot(s, "bea-bot", bea).await;
    let ada_alert = seed_day(s, ada, ada_robot).await;
    let bea_alert = seed_day(s, bea, bea_robot).await;
    let shutdown = CancellationToken::new();
    let base = serve(store.clone(), config, shutdown.clone()).await;
    Harness {
        store,
        base,
        shutdown,
        client: Client::new(),
        ada,
        bea,
        ada_robot,
        bea_robot,
        ada_alert,
        bea_alert,
        url,
        _dir: dir,
    }
}

pub async fn start(postgres: bool) -> Harness {
    start_with(postgres, PortalConfig::default()).await
}

impl Harness {
    pub async fn store_url(&self) -> String {
        self.url.clone()
    }

    /// Logs in; returns the bearer token.
    pub async fn login(&self, username: &str) -> String {
        let (status, body) = self
            .call(
                Method::POST,
                "/v1/login",
                None,
                Some(serde_json::json!({"username": username, "password": PASSWORD})),
            )
            .await;
        assert_eq!(status, StatusCode::OK, "{body}");
        body["token"].as_str().unwrap().to_string()
    }

    /// One JSON request; returns the status and the body (`null` when empty).
    pub async fn call(
        &self,
        method: Method,
        path: &str,
        token: Option<&str>,
        body: Option<Value>,
    ) -> (StatusCode, Value) {
        let mut req = self.client.request(method, format!("{}{path}", self.base));
        if let Some(t) = token {
            req = req.bearer_auth(t);
        }
        if let Some(b) = body {
            req = req.json(&b);
        }
        let resp = req.send().await.unwrap();
        let status = resp.status();
        let text = resp.text().await.unwrap();
        let value = if text.is_empty() {
            Value::Null
        } else {
            serde_json::from_str(&text).unwrap_or(Value::String(text))
        };
        (status, value)
    }

    pub async fn get(&self, path: &str, token: &str) -> (StatusCode, Value) {
        self.call(Method::GET, path, Some(token), None).await
    }

    /// The audit log's actions, newest first.
    pub async fn audit_actions(&self) -> Vec<(String, String)> {
        self.store
            .audit_log(1000)
            .await
            .unwrap()
            .into_iter()
            .map(|e| (e.action, e.target))
            .collect()
    }
}
