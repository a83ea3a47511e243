//! A fall while the store is down: the alert is retried until the store is back, the robot
//! hears of it only once it is stored, and it is stored once. On a real Postgres server whose
//! database stops taking connections for a while.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use carebridge_proto::stream::StreamLimits;
use carebridge_recognizer::RecognizerConfig;
use common::*;
use std::time::Duration;

async fn admin(url: &str, sql: &str) {
    let (server, _) = url.rsplit_once('/').unwrap();
    let pool = sqlx::PgPool::connect(&format!("{server}/postgres"))
        .await
        .unwrap();
    sqlx::query(sql).execute(&pool).await.unwrap();
    pool.close().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_alert_raised_while_the_store_is_down_is_retried_and_told_only_once_stored() {
    let config = RecognizerConfig {
        limits: StreamLimits {
            max_frames_per_second: 100_000,
            ..Default::default()
        },
        ..Default::default()
    };
    let h = start(true, config).await;
    let url = h.url.clone();
    let db = url.rsplit('/').next().unwrap().to_string();
    let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
    send(&mut ws, hello("kinect_v1_20", 30.0)).await;
    until(&mut ws, "welcome", Duration::from_secs(10)).await;
    // A fall from real frames that the library detects offline; the first second is standing.
    let frames = fall();
    let cut = 30;
    for (i, (t, s)) in frames[..cut].iter().enumerate() {
        send(&mut ws, frame(i as u64 + 1, *t, &[(1, s)])).await;
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    // The store goes away: no new connections, and the open ones are cut.
    admin(
        &url,
        &format!("ALTER DATABASE {db} WITH ALLOW_CONNECTIONS false"),
    )
    .await;
    admin(
        &url,
        &format!("SELECT pg_terminate_backend(pid) FROM pg_stat_activity WHERE datname = '{db}'"),
    )
    .await;
    // The person falls.
    for (i, (t, s)) in frames.iter().enumerate().skip(cut) {
        send(&mut ws, frame(i as u64 + 1, *t, &[(1, s)])).await;
    }
    // While the store is down the robot must not hear of the alert.
    // (The frames carry 16 s of robot time and all arrive now: the detector raises the warning
    // and the emergency during the outage; postures need no store and keep coming.)
    let deadline = tokio::time::Instant::now() + Duration::from_secs(3);
    let mut saw_lying = false;
    while let Some(m) = next(
        &mut ws,
        deadline.saturating_duration_since(tokio::time::Instant::now()),
    )
    .await
    {
        assert_ne!(m["type"], "fall", "told before the alert was stored: {m}");
        saw_lying |= m["type"] == "posture" && m["posture"] == "lying";
    }
    assert!(saw_lying, "the fall happened during the outage");
    let errors_before = h.metrics.render();
    assert!(
        errors_before.lines().any(
            |l| l.starts_with("carebridge_recognizer_store_errors_total") && !l.ends_with(" 0")
        ),
        "the failed writes are counted: {errors_before}"
    );
    // The store comes back: the retried alert is written, then announced.
    admin(
        &url,
        &format!("ALTER DATABASE {db} WITH ALLOW_CONNECTIONS true"),
    )
    .await;
    let seen = until(&mut ws, "fall", Duration::from_secs(20)).await;
    let fall = seen.last().unwrap();
    assert_eq!(fall["level"], "warning");
    let id: uuid::Uuid = fall["alert"].as_str().unwrap().parse().unwrap();
    let stored = h
        .store
        .alert(id)
        .await
        .unwrap()
        .expect("stored before the robot was told");
    // The emergency was raised during the outage too: its escalation may already be stored by
    // the time we look (it was a race in this test, seen once in CI).
    assert!(
        matches!(
            stored.level,
            carebridge_proto::AlertLevel::Warning | carebridge_proto::AlertLevel::Emergency
        ),
        "{:?}",
        stored.level
    );
    let all = all_alerts(&h).await;
    assert_eq!(all.len(), 1, "retried, not duplicated");
}
