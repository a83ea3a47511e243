//! The robot crate's client against a real recognizer: a server that goes away mid-stream (a
//! restart, or another replica taking over) is reconnected to with backoff, and the session resumes.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use carebridge_proto::stream::{Body, ServerMessage};
use carebridge_recognizer::RecognizerConfig;
use carebridge_robot::{Backoff, Sequence, StreamOptions};
use common::*;
use std::time::Duration;
use tokio_util::sync::CancellationToken;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_robot_reconnects_after_a_restart_and_resumes_its_session() {
    let mut h = start(false, RecognizerConfig::default()).await;
    let s = carebridge_har::Skeleton::new(
        carebridge_har::SkeletonModel::Nite15,
        (0..15).map(|i| [0.0, 0.8 - 0.12 * i as f64, 2.5]).collect(),
    )
    .unwrap();
    let body = Body {
        id: 1,
        joints: s.joints().iter().map(|p| [p[0], p[1], p[2], 1.0]).collect(),
    };
    let seq = Sequence {
        imu: vec![],
        skeleton: carebridge_proto::SkeletonModelName::Nite15,
        fps: 30.0,
        frames: (0..180)
            .map(|i| (i as f64 / 30.0, vec![body.clone()]))
            .collect(),
        room: Some("kitchen".into()),
        resident: None,
        floor_y: None,
    };
    let opts = StreamOptions {
        url: format!("ws://{}/v1/stream", h.addr),
        token: h.token.clone(),
        speed: 1.0,
        posture_every_frame: true,
        max_retries: 20,
        backoff: Backoff::new(Duration::from_millis(100), Duration::from_millis(500), 3),
        linger_s: 0.5,
        fall_answer: None,
    };
    let (tx, mut rx) = tokio::sync::mpsc::channel(10_000);
    let robot = tokio::spawn(async move {
        carebridge_robot::stream(&seq, &opts, tx, CancellationToken::new()).await
    });
    // Let it stream for a second, then restart the server on the same address and store.
    tokio::time::sleep(Duration::from_millis(1200)).await;
    let shutdown = restart(&mut h, RecognizerConfig::default()).await;
    let session = tokio::time::timeout(Duration::from_secs(30), robot)
        .await
        .unwrap()
        .unwrap()
        .unwrap();
    let mut welcomes = Vec::new();
    let mut last_seq = 0;
    let mut rooms = Vec::new();
    while let Ok(m) = rx.try_recv() {
        match m {
            ServerMessage::Welcome(w) => welcomes.push(w),
            ServerMessage::Posture(p) => last_seq = last_seq.max(p.seq),
            ServerMessage::Activity(a) => rooms.push(a.room),
            _ => {}
        }
    }
    // the room is said again after every welcome: the restarted server knows it too
    assert!(
        !rooms.is_empty() && rooms.iter().all(|r| r.as_deref() == Some("kitchen")),
        "{rooms:?}"
    );
    assert!(welcomes.len() >= 2, "reconnected: {welcomes:?}");
    assert!(
        !welcomes[0].resumed && welcomes.last().unwrap().resumed,
        "{welcomes:?}"
    );
    assert!(
        welcomes.iter().all(|w| w.session == session),
        "one session throughout"
    );
    assert_eq!(last_seq, 180, "the stream went on to its last frame");
    let stored = h.store.stream_session(session).await.unwrap().unwrap();
    assert!(stored.clock_offset_ms.is_some());
    shutdown.cancel();
}

/// The robot client answers the check after a fall warning as told (`robot replay --answer`):
/// `help` makes the alert an emergency at once.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_robot_client_answers_the_fall_check() {
    let config = RecognizerConfig {
        limits: carebridge_proto::stream::StreamLimits {
            max_frames_per_second: 100_000,
            ..Default::default()
        },
        ..Default::default()
    };
    let h = start(false, config).await;
    let seq = Sequence {
        imu: vec![],
        skeleton: carebridge_proto::SkeletonModelName::KinectV1_20,
        fps: 30.0,
        frames: fall()
            .iter()
            .map(|(t, s)| {
                let joints = s.joints().iter().map(|p| [p[0], p[1], p[2], 1.0]).collect();
                (*t, vec![Body { id: 1, joints }])
            })
            .collect(),
        room: None,
        resident: None,
        floor_y: None,
    };
    let opts = StreamOptions {
        url: format!("ws://{}/v1/stream", h.addr),
        token: h.token.clone(),
        // fast, but slow enough that the answer reaches the service before the detector's own
        // emergency 10 s (of robot time) after the fall
        speed: 4.0,
        posture_every_frame: false,
        max_retries: 0,
        backoff: Backoff::new(Duration::from_millis(100), Duration::from_millis(500), 3),
        linger_s: 1.0,
        fall_answer: Some(carebridge_proto::stream::FallAnswer::Help),
    };
    let (tx, mut rx) = tokio::sync::mpsc::channel(10_000);
    carebridge_robot::stream(&seq, &opts, tx, CancellationToken::new())
        .await
        .unwrap();
    let mut falls = vec![];
    while let Ok(m) = rx.try_recv() {
        if let ServerMessage::Fall(f) = m {
            falls.push(f);
        }
    }
    assert!(
        falls.len() == 2 && falls[0].ask && !falls[1].ask,
        "{falls:?}"
    );
    let alert = h.store.alert(falls[0].alert).await.unwrap().unwrap();
    assert_eq!(alert.level, carebridge_proto::AlertLevel::Emergency);
    let audit = h.store.audit_log(20).await.unwrap();
    assert!(
        audit
            .iter()
            .any(|e| e.action == "fall_check" && e.detail.contains("answer help")),
        "{audit:?}"
    );
}
