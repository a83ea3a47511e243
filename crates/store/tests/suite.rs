//! One suite, run against both backends through the `Store` trait: a real SQLite file and a real
//! Postgres server (see `carebridge_store::testing`). Nothing is mocked.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly on purpose

use carebridge_proto::rest::Role;
use carebridge_proto::{AlertLevel, AlertState, FallCause, PostureLabel, Who};
use carebridge_store::*;
use std::sync::Arc;
use uuid::Uuid;

/// A migrated store and whatever keeps its database alive.
struct Fixture {
    store: Arc<dyn Store>,
    _dir: Option<tempfile::TempDir>,
}

async fn sqlite() -> Fixture {
    let dir = tempfile::tempdir().unwrap();
    let url = format!("sqlite://{}", dir.path().join("test.db").display());
    let store = open(&url, 4).unwrap();
    store.migrate().await.unwrap();
    Fixture {
        store,
        _dir: Some(dir),
    }
}

async fn postgres() -> Fixture {
    let url = testing::postgres_url().await;
    let store = open(&url, 4).unwrap();
    store.migrate().await.unwrap();
    Fixture { store, _dir: None }
}

/// Runs `async fn $name(store: Arc<dyn Store>)` once per backend.
macro_rules! on_both {
    ($($name:ident),* $(,)?) => {
        mod on_sqlite { $( #[tokio::test] async fn $name() { let f = super::sqlite().await; super::$name(f.store.clone()).await; } )* }
        mod on_postgres { $( #[tokio::test] async fn $name() { let f = super::postgres().await; super::$name(f.store.clone()).await; } )* }
    };
}

on_both!(
    session_clocks_are_set_in_a_batch_and_the_first_value_wins,
    migrations_are_current_and_idempotent,
    persons_caregivers_and_assignments,
    login_sessions_expire_and_revoke,
    robots_tokens_ports_and_keys,
    model_registry_keeps_one_active_per_kind,
    alerts_are_idempotent_and_follow_their_lifecycle,
    a_sessions_unresolved_alerts_are_what_another_replica_takes_over,
    alert_events_are_ordered_and_announced,
    episodes_merge_instead_of_duplicating,
    tunnels_are_recorded_and_removed,
    a_teleop_lease_has_one_holder_until_released_or_expired,
    audit_log_keeps_entries_newest_first,
);

async fn person_and_robot(store: &Arc<dyn Store>) -> (i64, i64) {
    let p = store.create_person("Ada", 1).await.unwrap();
    let r = store
        .create_robot(
            &NewRobot {
                name: format!("robot-{}", p.id),
                person_id: Some(p.id),
                token_hash: "h".into(),
                allowed_ports: vec![9090],
            },
            1,
        )
        .await
        .unwrap();
    (p.id, r.robot.id)
}

async fn a_teleop_lease_has_one_holder_until_released_or_expired(store: Arc<dyn Store>) {
    let (_, robot) = person_and_robot(&store).await;
    let take = |holder: &'static str, caregiver: &'static str, now: i64| {
        let store = store.clone();
        async move {
            store
                .acquire_teleop_lease(robot, holder, caregiver, now, now + 15_000)
                .await
                .unwrap()
        }
    };
    assert_eq!(take("relay-a", "carol", 1_000).await, LeaseGrant::Granted);
    assert_eq!(
        take("relay-b", "dan", 2_000).await,
        LeaseGrant::HeldElsewhere {
            caregiver: "carol".into(),
            expires_at: 16_000
        },
        "a second relay is refused and told who holds it"
    );
    assert_eq!(
        take("relay-a", "erin", 3_000).await,
        LeaseGrant::Granted,
        "the holder renews (for another caregiver of its own)"
    );
    store.release_teleop_lease(robot, "relay-b").await.unwrap();
    assert!(
        matches!(
            take("relay-b", "dan", 4_000).await,
            LeaseGrant::HeldElsewhere { .. }
        ),
        "only the holder can release it"
    );
    assert_eq!(
        take("relay-b", "dan", 18_001).await,
        LeaseGrant::Granted,
        "a lease that ran out (the holder died) is taken over"
    );
    store.release_teleop_lease(robot, "relay-b").await.unwrap();
    assert_eq!(take("relay-a", "carol", 18_002).await, LeaseGrant::Granted);
    assert!(matches!(
        store
            .acquire_teleop_lease(999_999, "relay-a", "carol", 0, 1)
            .await
            .unwrap_err(),
        StoreError::NotFound(_)
    ));
}

async fn migrations_are_current_and_idempotent(store: Arc<dyn Store>) {
    let status = store.schema_status().await.unwrap();
    assert!(status.is_current(), "{status:?}");
    assert!(status.expected >= 1);
    assert_eq!(
        store.migrate().await.unwrap(),
        0,
        "a second migrate applies nothing"
    );
    store.require_current_schema().await.unwrap();
    store.ping().await.unwrap();
}

async fn persons_caregivers_and_assignments(store: Arc<dyn Store>) {
    let ada = store.create_person("Ada", 10).await.unwrap();
    let bob = store.create_person("Bob", 11).await.unwrap();
    assert_eq!(store.person(ada.id).await.unwrap().unwrap().name, "Ada");
    assert!(store.person(9999).await.unwrap().is_none());
    let new = NewCaregiver {
        username: "carla".into(),
        display_name: "Carla".into(),
        password_hash: "$argon2id$x".into(),
        role: Role::Caregiver,
    };
    let carla = store.create_caregiver(&new, 12).await.unwrap();
    let dup = store.create_caregiver(&new, 13).await.unwrap_err();
    assert!(matches!(dup, StoreError::Conflict(_)), "{dup:?}");
    let rec = store.caregiver_by_username("carla").await.unwrap().unwrap();
    assert_eq!(rec.password_hash, "$argon2id$x");
    assert_eq!(rec.caregiver, carla);
    store.assign(carla.id, ada.id).await.unwrap();
    store.assign(carla.id, ada.id).await.unwrap(); // idempotent
    let mine: Vec<_> = store
        .persons_of(carla.id)
        .await
        .unwrap()
        .into_iter()
        .map(|p| p.id)
        .collect();
    assert_eq!(mine, vec![ada.id]);
    assert!(store.caregivers_of(bob.id).await.unwrap().is_empty());
    assert!(matches!(
        store.assign(carla.id, 4242).await.unwrap_err(),
        StoreError::NotFound(_)
    ));
    store.unassign(carla.id, ada.id).await.unwrap();
    assert!(store.persons_of(carla.id).await.unwrap().is_empty());
    assert_eq!(store.persons().await.unwrap().len(), 2);
}

async fn login_sessions_expire_and_revoke(store: Arc<dyn Store>) {
    let new = NewCaregiver {
        username: "dan".into(),
        display_name: "Dan".into(),
        password_hash: "x".into(),
        role: Role::Admin,
    };
    let dan = store.create_caregiver(&new, 0).await.unwrap();
    store
        .create_login_session("tok-hash", dan.id, 100, 200)
        .await
        .unwrap();
    assert_eq!(
        store
            .login_session("tok-hash", 150)
            .await
            .unwrap()
            .unwrap()
            .role,
        Role::Admin
    );
    assert!(
        store
            .login_session("tok-hash", 200)
            .await
            .unwrap()
            .is_none(),
        "expired at 200"
    );
    assert!(store.login_session("other", 150).await.unwrap().is_none());
    store.revoke_login_session("tok-hash", 160).await.unwrap();
    assert!(
        store
            .login_session("tok-hash", 170)
            .await
            .unwrap()
            .is_none(),
        "revoked"
    );
}

async fn robots_tokens_ports_and_keys(store: Arc<dyn Store>) {
    let (person, robot) = person_and_robot(&store).await;
    let rec = store.robot(robot).await.unwrap().unwrap();
    assert_eq!(rec.robot.person_id, Some(person));
    assert_eq!(rec.robot.allowed_ports, vec![9090]);
    assert!(!rec.robot.revoked);
    let dup = NewRobot {
        name: rec.robot.name.clone(),
        person_id: None,
        token_hash: "x".into(),
        allowed_ports: vec![],
    };
    assert!(matches!(
        store.create_robot(&dup, 2).await.unwrap_err(),
        StoreError::Conflict(_)
    ));
    store.revoke_robot(robot).await.unwrap();
    assert!(
        store
            .robot_by_name(&rec.robot.name)
            .await
            .unwrap()
            .unwrap()
            .robot
            .revoked
    );
    store.set_robot_token(robot, "h2").await.unwrap();
    let rotated = store.robot(robot).await.unwrap().unwrap();
    assert_eq!(rotated.token_hash, "h2");
    assert!(!rotated.robot.revoked, "a new token clears the revocation");
    store
        .set_allowed_ports(robot, &[8080, 9090, 8080])
        .await
        .unwrap();
    assert_eq!(
        store
            .robot(robot)
            .await
            .unwrap()
            .unwrap()
            .robot
            .allowed_ports,
        vec![8080, 9090]
    );
    let fresh = store
        .robot(robot)
        .await
        .unwrap()
        .unwrap()
        .robot
        .speed_limits;
    assert_eq!(
        (fresh.linear_mps, fresh.angular_rps),
        (0.5, 1.0),
        "the defaults"
    );
    let slow = carebridge_proto::rest::SpeedLimits {
        linear_mps: 0.25,
        angular_rps: 0.75,
    };
    store.set_speed_limits(robot, &slow).await.unwrap();
    assert_eq!(
        store
            .robot(robot)
            .await
            .unwrap()
            .unwrap()
            .robot
            .speed_limits,
        slow
    );
    assert!(matches!(
        store.set_speed_limits(robot + 1000, &slow).await,
        Err(StoreError::NotFound(_))
    ));
    // the camera the recognizer found: none until it has decided, then the latest
    let read_camera = || async { store.robot(robot).await.unwrap().unwrap().robot.camera };
    assert_eq!(read_camera().await, None);
    let pitched = carebridge_proto::rest::RobotCamera {
        tilt_deg: 20.5,
        up: [0.0, 0.9367, 0.3502],
        turned: true,
        found_at: 1_000,
    };
    store.set_robot_camera(robot, &pitched).await.unwrap();
    assert_eq!(read_camera().await, Some(pitched));
    let raised = carebridge_proto::rest::RobotCamera {
        tilt_deg: 2.5,
        up: [0.0, 0.999, 0.0436],
        turned: false,
        found_at: 2_000,
    };
    store.set_robot_camera(robot, &raised).await.unwrap();
    assert_eq!(read_camera().await, Some(raised));
    assert!(matches!(
        store.set_robot_camera(robot + 1000, &raised).await,
        Err(StoreError::NotFound(_))
    ));
    store.touch_robot(robot, 500).await.unwrap();
    store.touch_robot(robot, 400).await.unwrap(); // never goes back
    assert_eq!(
        store
            .robot(robot)
            .await
            .unwrap()
            .unwrap()
            .robot
            .last_seen_at,
        Some(500)
    );
    assert!(matches!(
        store.revoke_robot(777).await.unwrap_err(),
        StoreError::NotFound(_)
    ));
    let key = store
        .add_robot_key(robot, "ssh-ed25519 AAAA robot", "SHA256:abc", 3)
        .await
        .unwrap();
    assert!(matches!(
        store
            .add_robot_key(robot, "ssh-ed25519 AAAA robot", "SHA256:abc", 4)
            .await
            .unwrap_err(),
        StoreError::Conflict(_)
    ));
    assert!(matches!(
        store
            .add_robot_key(777, "k", "SHA256:zzz", 4)
            .await
            .unwrap_err(),
        StoreError::NotFound(_)
    ));
    assert_eq!(store.robot_keys(robot).await.unwrap(), vec![key.clone()]);
    store.delete_robot_key(key.id).await.unwrap();
    assert!(store.robot_keys(robot).await.unwrap().is_empty());
    store.set_robot_person(robot, None).await.unwrap();
    assert_eq!(
        store.robot(robot).await.unwrap().unwrap().robot.person_id,
        None
    );
}

async fn model_registry_keeps_one_active_per_kind(store: Arc<dyn Store>) {
    let push = |version: &str| NewModel {
        kind: "activity".into(),
        version: version.into(),
        artifact: version.as_bytes().repeat(100),
        metrics: serde_json::json!({ "accuracy": 0.9 }),
    };
    let v1 = store.push_model(&push("v1"), 1).await.unwrap();
    assert!(!v1.active);
    assert_eq!(v1.size_bytes, 200);
    store.push_model(&push("v2"), 2).await.unwrap();
    assert!(matches!(
        store.push_model(&push("v2"), 3).await.unwrap_err(),
        StoreError::Conflict(_)
    ));
    assert!(store.active_model("activity").await.unwrap().is_none());
    store.activate_model("activity", "v1").await.unwrap();
    store.activate_model("activity", "v2").await.unwrap();
    let active = store.active_model("activity").await.unwrap().unwrap();
    assert_eq!(active.info.version, "v2");
    assert_eq!(active.artifact, b"v2".repeat(100));
    let actives: Vec<_> = store
        .models()
        .await
        .unwrap()
        .into_iter()
        .filter(|m| m.active)
        .map(|m| m.version)
        .collect();
    assert_eq!(actives, vec!["v2".to_string()]);
    assert!(matches!(
        store.activate_model("activity", "v9").await.unwrap_err(),
        StoreError::NotFound(_)
    ));
    assert_eq!(
        store
            .active_model("activity")
            .await
            .unwrap()
            .unwrap()
            .info
            .version,
        "v2",
        "a failed activation changes nothing"
    );
    assert_eq!(
        store
            .model("activity", "v1")
            .await
            .unwrap()
            .unwrap()
            .info
            .metrics["accuracy"],
        0.9
    );
}

async fn a_sessions_unresolved_alerts_are_what_another_replica_takes_over(store: Arc<dyn Store>) {
    let (person, robot) = person_and_robot(&store).await;
    let (session, other_session) = (Uuid::new_v4(), Uuid::new_v4());
    for s in [session, other_session] {
        store
            .open_stream_session(s, robot, "nite15", 0)
            .await
            .unwrap();
    }
    let alert = |session: Uuid, body: u32, raised_at: i64| NewAlert {
        id: Uuid::new_v4(),
        person_id: person,
        robot_id: robot,
        session_id: Some(session),
        body,
        level: AlertLevel::Warning,
        raised_at,
        model: "posture@1".into(),
        cause: None,
    };
    let (warned, escalated, resolved, elsewhere) = (
        NewAlert {
            cause: Some(FallCause::StillDown),
            ..alert(session, 1, 3000)
        },
        alert(session, 2, 1000),
        alert(session, 3, 2000),
        alert(other_session, 1, 1500),
    );
    for a in [&warned, &escalated, &resolved, &elsewhere] {
        store.raise_alert(a).await.unwrap();
    }
    store
        .escalate_alert(escalated.id, AlertLevel::Emergency, 1100)
        .await
        .unwrap();
    store
        .acknowledge_alert(escalated.id, "carla", 1200)
        .await
        .unwrap();
    store
        .resolve_alert(resolved.id, "carla", "fine", 2100)
        .await
        .unwrap();
    let open = store.session_open_alerts(session).await.unwrap();
    assert_eq!(
        open,
        vec![
            SessionAlert {
                id: escalated.id,
                body: 2,
                level: AlertLevel::Emergency,
                raised_at: 1000,
                cause: None,
            },
            SessionAlert {
                id: warned.id,
                body: 1,
                level: AlertLevel::Warning,
                raised_at: 3000,
                cause: Some(FallCause::StillDown),
            },
        ],
        "unresolved ones of this session, oldest first (acknowledged included)"
    );
    assert!(store
        .session_open_alerts(Uuid::new_v4())
        .await
        .unwrap()
        .is_empty());
}

async fn alerts_are_idempotent_and_follow_their_lifecycle(store: Arc<dyn Store>) {
    let (person, robot) = person_and_robot(&store).await;
    let id = Uuid::new_v4();
    let new = NewAlert {
        id,
        person_id: person,
        robot_id: robot,
        session_id: None,
        body: 1,
        level: AlertLevel::Warning,
        raised_at: 1000,
        model: "posture@1".into(),
        cause: Some(FallCause::StillDown),
    };
    assert_eq!(store.raise_alert(&new).await.unwrap(), Written::Created);
    // why it was raised is kept with it
    let stored = store.alert(id).await.unwrap().unwrap();
    assert_eq!(stored.cause, Some(FallCause::StillDown));
    assert_eq!(
        store.raise_alert(&new).await.unwrap(),
        Written::AlreadyThere,
        "a retry never duplicates"
    );
    assert_eq!(
        store
            .alerts(&AlertFilter {
                limit: 10,
                ..Default::default()
            })
            .await
            .unwrap()
            .len(),
        1
    );
    assert_eq!(
        store
            .escalate_alert(id, AlertLevel::Emergency, 1100)
            .await
            .unwrap(),
        Written::Created
    );
    assert_eq!(
        store
            .escalate_alert(id, AlertLevel::Emergency, 1200)
            .await
            .unwrap(),
        Written::AlreadyThere
    );
    // the person's answer to the robot's check is noted once, as its own change
    let before = store.last_alert_event_id().await.unwrap();
    assert_eq!(
        store
            .note_alert_answer(id, "the person asked the robot for help", 1250)
            .await
            .unwrap(),
        Written::Created
    );
    assert_eq!(
        store
            .note_alert_answer(id, "the person asked the robot for help", 1260)
            .await
            .unwrap(),
        Written::AlreadyThere
    );
    let events = store.alert_events(before, 10).await.unwrap();
    assert_eq!(events.len(), 1, "{events:?}");
    assert_eq!(events[0].kind, "answered");
    assert_eq!(
        events[0].alert.note.as_deref(),
        Some("the person asked the robot for help")
    );
    let a = store.acknowledge_alert(id, "carla", 1300).await.unwrap();
    assert_eq!(
        (a.state, a.level, a.acknowledged_by.as_deref(), a.updated_at),
        (
            AlertState::Acknowledged,
            AlertLevel::Emergency,
            Some("carla"),
            1100
        )
    );
    let again = store.acknowledge_alert(id, "dan", 1400).await.unwrap();
    assert_eq!(
        again.acknowledged_by.as_deref(),
        Some("carla"),
        "the first acknowledgement stands"
    );
    let r = store
        .resolve_alert(id, "carla", "she was fine", 1500)
        .await
        .unwrap();
    assert_eq!(
        (r.state, r.note.as_deref(), r.resolved_at),
        (AlertState::Resolved, Some("she was fine"), Some(1500))
    );
    assert!(matches!(
        store
            .resolve_alert(id, "carla", "x", 1600)
            .await
            .unwrap_err(),
        StoreError::InvalidState(_)
    ));
    assert!(matches!(
        store
            .acknowledge_alert(id, "carla", 1600)
            .await
            .unwrap_err(),
        StoreError::InvalidState(_)
    ));
    assert!(matches!(
        store
            .acknowledge_alert(Uuid::new_v4(), "carla", 1600)
            .await
            .unwrap_err(),
        StoreError::NotFound(_)
    ));
    // filters
    let other = NewAlert {
        id: Uuid::new_v4(),
        raised_at: 2000,
        cause: None,
        ..new.clone()
    };
    store.raise_alert(&other).await.unwrap();
    assert_eq!(store.alert(other.id).await.unwrap().unwrap().cause, None);
    let open = store
        .alerts(&AlertFilter {
            state: Some(AlertState::Open),
            limit: 10,
            ..Default::default()
        })
        .await
        .unwrap();
    assert_eq!(
        open.iter().map(|a| a.id).collect::<Vec<_>>(),
        vec![other.id]
    );
    let none = store
        .alerts(&AlertFilter {
            person_ids: Some(vec![person + 100]),
            limit: 10,
            ..Default::default()
        })
        .await
        .unwrap();
    assert!(none.is_empty());
    let mine = store
        .alerts(&AlertFilter {
            person_ids: Some(vec![person]),
            since: Some(1500),
            limit: 10,
            ..Default::default()
        })
        .await
        .unwrap();
    assert_eq!(mine.len(), 1);
    assert!(store
        .alerts(&AlertFilter {
            person_ids: Some(vec![]),
            limit: 10,
            ..Default::default()
        })
        .await
        .unwrap()
        .is_empty());
}

async fn alert_events_are_ordered_and_announced(store: Arc<dyn Store>) {
    let (person, robot) = person_and_robot(&store).await;
    let mut rx = store.subscribe_alert_events();
    let id = Uuid::new_v4();
    let new = NewAlert {
        id,
        person_id: person,
        robot_id: robot,
        session_id: None,
        body: 2,
        level: AlertLevel::Warning,
        raised_at: 5,
        model: "m".into(),
        cause: Some(FallCause::SuddenDescent),
    };
    // Postgres: the listener may still be connecting; the first ids can be a 0 wake-up.
    tokio::time::sleep(std::time::Duration::from_millis(300)).await;
    store.raise_alert(&new).await.unwrap();
    store.acknowledge_alert(id, "carla", 6).await.unwrap();
    let events = store.alert_events(0, 100).await.unwrap();
    assert_eq!(
        events.iter().map(|e| e.kind.as_str()).collect::<Vec<_>>(),
        vec!["raised", "acknowledged"]
    );
    assert!(events[0].id < events[1].id);
    assert_eq!(events[1].alert.state, AlertState::Acknowledged);
    assert_eq!(
        store.alert_events(events[0].id, 100).await.unwrap().len(),
        1,
        "after an id, only later events"
    );
    let mut heard = Vec::new();
    while heard.len() < 2 {
        let id = tokio::time::timeout(std::time::Duration::from_secs(5), rx.recv())
            .await
            .expect("announced within 5 s")
            .unwrap();
        if id != 0 {
            heard.push(id);
        }
    }
    assert_eq!(heard, vec![events[0].id, events[1].id]);
}

async fn session_clocks_are_set_in_a_batch_and_the_first_value_wins(store: Arc<dyn Store>) {
    let (_, robot) = person_and_robot(&store).await;
    let (a, b) = (Uuid::new_v4(), Uuid::new_v4());
    for s in [a, b] {
        store
            .open_stream_session(s, robot, "nite15", 0)
            .await
            .unwrap();
    }
    store
        .set_session_clocks(&[(a, 100), (b, -7)])
        .await
        .unwrap();
    // a later value (a resumed session's first frame, say) changes nothing
    store.set_session_clocks(&[(a, 555)]).await.unwrap();
    let clock = |s: Option<StreamSession>| s.and_then(|s| s.clock_offset_ms);
    assert_eq!(clock(store.stream_session(a).await.unwrap()), Some(100));
    assert_eq!(clock(store.stream_session(b).await.unwrap()), Some(-7));
    store.set_session_clocks(&[]).await.unwrap();
}

async fn episodes_merge_instead_of_duplicating(store: Arc<dyn Store>) {
    let (person, robot) = person_and_robot(&store).await;
    let session = Uuid::new_v4();
    store
        .open_stream_session(session, robot, "nite15", 0)
        .await
        .unwrap();
    assert!(matches!(
        store
            .open_stream_session(session, robot, "nite15", 0)
            .await
            .unwrap_err(),
        StoreError::Conflict(_)
    ));
    let mut ep = ActivityEpisodeWrite {
        session_id: session,
        person_id: person,
        body: 1,
        label: "cooking".into(),
        confidence: 0.8,
        start_at: 1000,
        end_at: 5000,
        model: "activity@1".into(),
        modalities: "skeleton".into(),
        room: None,
        weighed_by_room: false,
        who: Who::Unknown,
    };
    store
        .write_activity_episodes(std::slice::from_ref(&ep))
        .await
        .unwrap();
    ep.end_at = 9000; // the episode grew, the robot said the room, and named the resident
    ep.room = Some("kitchen".into());
    ep.weighed_by_room = true;
    ep.who = Who::Resident;
    store
        .write_activity_episodes(&[
            ep.clone(),
            ActivityEpisodeWrite {
                start_at: 9000,
                end_at: 12000,
                label: "drinking".into(),
                modalities: "inertial".into(),
                room: Some("Bath_Room".into()),
                weighed_by_room: false,
                who: Who::Visitor,
                ..ep.clone()
            },
        ])
        .await
        .unwrap();
    // a room longer than the protocol's 64 characters is refused, and the batch with it
    let too_long = ActivityEpisodeWrite {
        start_at: 13000,
        end_at: 14000,
        room: Some("r".repeat(65)),
        ..ep.clone()
    };
    let err = store
        .write_activity_episodes(&[
            ActivityEpisodeWrite {
                start_at: 15000,
                end_at: 16000,
                ..ep.clone()
            },
            too_long,
        ])
        .await
        .unwrap_err();
    assert!(matches!(err, StoreError::Database(_)), "{err:?}");
    store
        .write_activity_episodes(std::slice::from_ref(&ep))
        .await
        .unwrap(); // a resumed session rewrites it
    let q = RangeQuery {
        person_id: person,
        from: 0,
        to: 20_000,
        after_id: 0,
        limit: 10,
    };
    let got = store.activity_episodes(&q).await.unwrap();
    assert_eq!(
        got.iter()
            .map(|e| (
                e.label.as_str(),
                e.end_at,
                e.modalities.as_str(),
                e.room.as_deref(),
                e.weighed_by_room,
                e.who
            ))
            .collect::<Vec<_>>(),
        vec![
            (
                "cooking",
                9000,
                "skeleton",
                Some("kitchen"),
                true,
                Who::Resident
            ),
            (
                "drinking",
                12000,
                "inertial",
                Some("Bath_Room"),
                false,
                Who::Visitor
            )
        ],
        "each episode keeps the streams it came from, its room, whether the room weighed it \
         and whose it is (rewritten as the episode grows)"
    );
    // range and paging
    assert_eq!(
        store
            .activity_episodes(&RangeQuery { from: 9500, ..q })
            .await
            .unwrap()
            .len(),
        1
    );
    assert_eq!(
        store
            .activity_episodes(&RangeQuery {
                after_id: got[0].id,
                ..q
            })
            .await
            .unwrap()
            .len(),
        1
    );
    assert_eq!(
        store
            .activity_episodes(&RangeQuery { limit: 1, ..q })
            .await
            .unwrap()
            .len(),
        1
    );
    let posture = PostureEpisodeWrite {
        session_id: session,
        person_id: person,
        body: 1,
        posture: PostureLabel::Sitting,
        start_at: 0,
        end_at: 100,
        model: "posture@1".into(),
        who: Who::Unknown,
    };
    store
        .write_posture_episodes(&[
            posture.clone(),
            PostureEpisodeWrite {
                end_at: 200,
                ..posture
            },
        ])
        .await
        .unwrap();
    let p = store.posture_episodes(&q).await.unwrap();
    assert_eq!(
        (p.len(), p[0].posture, p[0].end_at, p[0].who),
        (1, PostureLabel::Sitting, 200, Who::Unknown)
    );
    let inter = InteractionEpisodeWrite {
        session_id: session,
        person_id: person,
        bodies: [1, 2],
        label: "hugging".into(),
        confidence: 0.7,
        start_at: 0,
        end_at: 300,
        model: "interaction@1".into(),
    };
    store
        .write_interaction_episodes(&[inter.clone(), inter])
        .await
        .unwrap();
    assert_eq!(store.interaction_episodes(&q).await.unwrap().len(), 1);
    store
        .end_stream_session(session, Some(20_000))
        .await
        .unwrap();
    assert_eq!(
        store
            .stream_session(session)
            .await
            .unwrap()
            .unwrap()
            .ended_at,
        Some(20_000)
    );
    store.end_stream_session(session, None).await.unwrap();
    assert_eq!(
        store
            .stream_session(session)
            .await
            .unwrap()
            .unwrap()
            .ended_at,
        None,
        "resumed"
    );
}

async fn tunnels_are_recorded_and_removed(store: Arc<dyn Store>) {
    let (_, robot) = person_and_robot(&store).await;
    let t = store
        .open_tunnel(robot, 9090, "127.0.0.1:40001", "gw-a", 1)
        .await
        .unwrap();
    let t2 = store
        .open_tunnel(robot, 9090, "127.0.0.1:40002", "gw-a", 2)
        .await
        .unwrap();
    let listed = store.tunnels(robot).await.unwrap();
    assert_eq!(
        listed,
        vec![t2.clone()],
        "a new forward of the same port replaces the stale one"
    );
    assert_eq!(
        (t.endpoint.as_str(), t2.endpoint.as_str()),
        ("127.0.0.1:40001", "127.0.0.1:40002")
    );
    store
        .open_tunnel(robot, 8080, "127.0.0.1:40003", "gw-b", 3)
        .await
        .unwrap();
    store.close_tunnel(t2.id).await.unwrap();
    assert_eq!(store.tunnels(robot).await.unwrap().len(), 1);
    assert_eq!(store.close_tunnels_of_gateway("gw-b").await.unwrap(), 1);
    assert!(store.tunnels(robot).await.unwrap().is_empty());
}

async fn audit_log_keeps_entries_newest_first(store: Arc<dyn Store>) {
    for (i, action) in ["login", "login_refused", "alert_acknowledged"]
        .iter()
        .enumerate()
    {
        let entry = AuditEntry {
            at: i as i64,
            actor: AuditActor::Caregiver("carla".into()),
            action: action.to_string(),
            target: "-".into(),
            detail: "'; DROP TABLE audit_log; --".into(),
            source: Some("127.0.0.1".into()),
        };
        store.audit(&entry).await.unwrap();
    }
    let log = store.audit_log(2).await.unwrap();
    assert_eq!(
        log.iter().map(|e| e.action.as_str()).collect::<Vec<_>>(),
        vec!["alert_acknowledged", "login_refused"]
    );
    assert_eq!(
        log[0].detail, "'; DROP TABLE audit_log; --",
        "stored as data"
    );
    assert_eq!(log[0].actor, AuditActor::Caregiver("carla".into()));
    // every kind of actor reads back as it was written
    for actor in [
        AuditActor::Robot("ada-bot".into()),
        AuditActor::AdminCli,
        AuditActor::Anonymous,
    ] {
        let entry = AuditEntry::new(10, actor.clone(), "probe", "-", "");
        store.audit(&entry).await.unwrap();
        assert_eq!(store.audit_log(1).await.unwrap()[0].actor, actor);
    }
}

#[tokio::test]
async fn a_fresh_database_is_behind_until_migrated() {
    for url in [
        format!(
            "sqlite://{}",
            tempfile::tempdir()
                .unwrap()
                .keep()
                .join("fresh.db")
                .display()
        ),
        testing::postgres_url().await,
    ] {
        let store = open(&url, 2).unwrap();
        let err = store.require_current_schema().await.unwrap_err();
        assert!(
            matches!(err, StoreError::SchemaBehind { applied: 0, .. }),
            "{err:?}"
        );
        assert!(err.to_string().contains("carebridge migrate"), "{err}");
        assert!(store.migrate().await.unwrap() >= 1);
        store.require_current_schema().await.unwrap();
    }
}

#[tokio::test]
async fn an_unreachable_postgres_is_unavailable_not_a_panic() {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let store = open(&format!("postgres://u:secret@127.0.0.1:{port}/x"), 1).unwrap();
    let err = store.ping().await.unwrap_err();
    assert!(err.is_transient(), "{err:?}");
}
