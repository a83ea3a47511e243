//! Whose episodes they are, over a real socket: a person alone in view is the resident; when a
//! second person comes into view and the robot names nobody, both people's episodes are
//! `unknown`; once the robot names body 1 the resident (`resident`), body 1's are the
//! resident's and body 2's a visitor's. Two real CAD-60 people, streamed together.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use carebridge_datasets::readers::cad60;
use carebridge_proto::Who;
use common::*;
use std::time::Duration;

const S: Duration = Duration::from_secs(20);
const FPS: f64 = 30.0;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn episodes_say_whose_they_are_alone_with_a_visitor_and_once_the_robot_names_the_resident() {
    let d = cad60::read(&data().join("CAD-60")).unwrap();
    let resident = d
        .recordings
        .iter()
        .find(|r| r.label == "cooking (stirring)" && r.frames() >= 600)
        .unwrap();
    let visitor = d
        .recordings
        .iter()
        .find(|r| r.subject != resident.subject && r.frames() >= 600)
        .unwrap();
    let h = start(false, fast()).await;
    let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
    send(&mut ws, hello("nite15", FPS)).await;
    let welcome = until(&mut ws, "welcome", S).await;
    let session: uuid::Uuid = welcome.last().unwrap()["session"]
        .as_str()
        .unwrap()
        .parse()
        .unwrap();
    // 0-6 s the resident alone; 6-14 s both, nobody named; 14-20 s body 1 named the resident
    for i in 0..600usize {
        let t = i as f64 / FPS;
        if i == 420 {
            send(
                &mut ws,
                serde_json::json!({"type": "resident", "body": 1}).to_string(),
            )
            .await;
        }
        let one = &resident.bodies[0][i];
        let bodies = if i < 180 {
            vec![(1, one)]
        } else {
            vec![(1, one), (2, &visitor.bodies[0][i])]
        };
        send(&mut ws, frame(i as u64 + 1, t, &bodies)).await;
    }
    send(&mut ws, serde_json::json!({"type": "end"}).to_string()).await;
    while let Some(m) = next(&mut ws, S).await {
        if m.get("close").is_some() {
            break;
        }
    }
    stored(&h).await;
    let q = h.everything();
    // robot time 0 on our clock: the offset the session fixed at its first frame
    let session_start = h
        .store
        .stream_session(session)
        .await
        .unwrap()
        .unwrap()
        .clock_offset_ms
        .unwrap();
    let postures = h.store.posture_episodes(&q).await.unwrap();
    let activities = h.store.activity_episodes(&q).await.unwrap();
    // an episode's span in robot seconds
    let secs = |a: i64, b: i64| {
        (
            (a - session_start) as f64 / 1000.0,
            (b - session_start) as f64 / 1000.0,
        )
    };
    let spans = |who: Who| -> Vec<(f64, f64)> {
        postures
            .iter()
            .filter(|e| e.who == who)
            .map(|e| secs(e.start_at, e.end_at))
            .collect()
    };
    let (mine, unknown, theirs) = (
        spans(Who::Resident),
        spans(Who::Unknown),
        spans(Who::Visitor),
    );
    // alone: the resident's, until the second person comes into view at 6 s
    assert!(
        mine.iter().any(|&(a, b)| a < 3.0 && b <= 6.05),
        "the resident alone: {postures:?}"
    );
    // both in view, nobody named: either's posture is anyone's, 6 to 14 s
    assert!(!unknown.is_empty(), "{postures:?}");
    for &(a, b) in &unknown {
        assert!(a >= 5.95 && b <= 14.05, "unknown {a}-{b}: {postures:?}");
    }
    // named: body 1's are the resident's again and body 2's a visitor's, from 14 s
    assert!(mine.iter().any(|&(a, _)| a >= 13.95), "{postures:?}");
    assert!(!theirs.is_empty(), "{postures:?}");
    for &(a, _) in &theirs {
        assert!(a >= 13.95, "visitor from {a}: {postures:?}");
    }
    // activities follow the same rule: a window answered while both were in view unnamed is
    // unknown, one answered after the naming is the visitor's for body 2
    let whos: Vec<Who> = activities.iter().map(|e| e.who).collect();
    for who in [Who::Resident, Who::Unknown, Who::Visitor] {
        assert!(whos.contains(&who), "{who:?} among {activities:?}");
    }
    for e in &activities {
        let (_, end) = secs(e.start_at, e.end_at);
        match e.who {
            Who::Visitor => assert!(end > 14.0, "{e:?}"),
            Who::Unknown => assert!(end > 6.0, "{e:?}"),
            Who::Resident => {}
        }
    }
}
