//! The dashboard in a real headless Chromium (Debian's `chromium`, driven by `playwright-core`
//! from npm: `npm ci --prefix tests/browser`): log in, watch the alert of a replayed fall
//! appear live, acknowledge it, read the day's timeline (its activity bars' room and
//! confidence, unsure ones faint; a visit on the Together lane, company without an interaction
//! grey, and the minutes with someone), and check the store.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use carebridge_e2e::{browser_script, Stack, PASSWORD};
use carebridge_proto::Who;
use carebridge_store::{ActivityEpisodeWrite, InteractionEpisodeWrite};
use std::time::Duration;
use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_caregiver_sees_a_fall_arrive_live_and_acknowledges_it() {
    let stack = Stack::start(false).await;
    // a second robot of Ada's, whose camera the recognizer found 20° off level (the first's,
    // which streams the fall below, sends level frames)
    let kitchen = stack
        .store
        .create_robot(
            &carebridge_store::NewRobot {
                name: "kitchen-bot".into(),
                person_id: Some(stack.person),
                token_hash: "not a token".into(),
                allowed_ports: vec![],
            },
            0,
        )
        .await
        .unwrap();
    stack
        .store
        .set_robot_camera(
            kitchen.robot.id,
            &carebridge_proto::rest::RobotCamera {
                tilt_deg: 20.4,
                up: [0.0, 0.9373, 0.3486],
                turned: true,
                found_at: carebridge_service_kit::now_ms(),
            },
        )
        .await
        .unwrap();
    let mut node = browser_script(
        "dashboard.mjs",
        &[stack.base.as_ref(), "carol".as_ref(), PASSWORD.as_ref()],
    );
    let mut lines = BufReader::new(node.stdout.take().unwrap()).lines();
    let mut stdin = node.stdin.take().unwrap();
    let mut seen = Vec::new();
    let mut replayed = false;
    let outcome = tokio::time::timeout(Duration::from_secs(180), async {
        while let Some(line) = lines.next_line().await.unwrap() {
            seen.push(line.clone());
            if line == "READY" {
                stack
                    .replay_fall(4.0, Some(carebridge_proto::stream::FallAnswer::Help))
                    .await;
                // whether the fall's short replay gets an activity window before the person
                // falls depends on its session's phase: an episode stored as the recognizer
                // stores one in a room (services/recognizer/tests/room.rs) is on the day for sure
                store_an_activity_in(&stack, "drinking water", 0.9, ROOM, Who::Resident).await;
                store_an_activity_in(&stack, "reading", 0.3, ROOM, Who::Resident).await;
                // a visitor's (named so by the robot), and one with two people in view
                store_an_activity_in(&stack, "sweeping", 0.9, ROOM, Who::Visitor).await;
                store_an_activity_in(&stack, "cooking", 0.9, ROOM, Who::Unknown).await;
                store_a_visit(&stack).await;
                replayed = true;
                stdin.write_all(b"REPLAYED\n").await.unwrap();
            }
        }
    })
    .await;
    let status = node.wait().await.unwrap();
    assert!(
        outcome.is_ok(),
        "the browser test timed out; it said {seen:?}"
    );
    assert!(status.success(), "the browser test failed: {seen:?}");
    assert!(replayed, "the page never got ready: {seen:?}");

    let alert_line = seen
        .iter()
        .find(|l| l.starts_with("ALERT "))
        .expect("an ALERT line");
    let id: uuid::Uuid = alert_line.split(' ').nth(1).unwrap().parse().unwrap();
    // the row says why: the replayed fall was seen happen
    assert!(alert_line.contains("seen falling"), "{alert_line}");
    assert!(seen.iter().any(|l| l == &format!("ACKED {id}")), "{seen:?}");
    assert!(
        seen.iter()
            .any(|l| l == "ANSWER the person asked the robot for help"),
        "the person's answer on the alert row: {seen:?}"
    );
    let bars: usize = seen
        .iter()
        .find_map(|l| l.strip_prefix("TIMELINE "))
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        bars >= 2,
        "the day's timeline shows the replayed postures: {seen:?}"
    );
    // posture episodes have real durations: the summary shows minutes of standing and lying
    let minutes: Vec<(String, f64)> = seen
        .iter()
        .find_map(|l| l.strip_prefix("POSTURE_MINUTES "))
        .expect("a POSTURE_MINUTES line")
        .split(';')
        .filter_map(|row| {
            let (label, m) = row.split_once('=')?;
            Some((label.to_string(), m.parse().ok()?))
        })
        .collect();
    let total: f64 = minutes.iter().map(|(_, m)| m).sum();
    assert!(
        total >= 0.2 && minutes.iter().any(|(l, m)| l == "lying" && *m > 0.0),
        "the summary's posture minutes: {minutes:?} ({seen:?})"
    );
    // the activity bars say the room the robot reported, and the answer's confidence
    let bars: Vec<&str> = seen.iter().filter_map(|l| l.strip_prefix("BAR ")).collect();
    let room = format!(" in {ROOM}");
    assert!(
        bars.iter().any(|b| b.starts_with("drinking water ")
            && b.contains(&room)
            && b.ends_with(", 90 % sure")),
        "an activity bar names the room and how sure the answer is: {bars:?}"
    );
    // an unsure answer is drawn faint, a sure one is not
    let faint: Vec<&str> = seen
        .iter()
        .filter_map(|l| l.strip_prefix("FAINT "))
        .collect();
    assert!(
        faint
            .iter()
            .any(|b| b.starts_with("reading ") && b.ends_with(", 30 % sure"))
            && !faint.iter().any(|b| b.starts_with("drinking water ")),
        "faint bars: {faint:?} of {bars:?}"
    );
    // the visit on the Together lane: a sure hug, company without an interaction in grey, and
    // an unrecognised interaction drawn faint with no percentage; 30 s of company in all
    let together: Vec<&str> = seen
        .iter()
        .filter_map(|l| l.strip_prefix("TOGETHER "))
        .collect();
    assert_eq!(together.len(), 3, "{together:?}");
    let bar = |label: &str| together.iter().find(|b| b.contains(label)).copied();
    assert!(
        bar(" hugging ").is_some_and(|b| b.starts_with("solid ") && b.ends_with(", 95 % sure")),
        "{together:?}"
    );
    assert!(
        bar("someone there, no interaction ")
            .is_some_and(|b| b.starts_with("solid #c8c8c8 ") && b.ends_with(", 80 % sure")),
        "{together:?}"
    );
    assert!(
        bar("someone there, not recognised ")
            .is_some_and(|b| b.starts_with("faint ") && !b.contains("sure")),
        "{together:?}"
    );
    assert!(
        seen.iter().any(|l| l == "WITH_SOMEONE 0.5"),
        "the minutes with someone: {seen:?}"
    );
    // a visitor's activity is not on the person's day; one that may be either is, marked
    assert!(!bars.iter().any(|b| b.starts_with("sweeping ")), "{bars:?}");
    let unidentified: Vec<&str> = seen
        .iter()
        .filter_map(|l| l.strip_prefix("UNIDENTIFIED "))
        .collect();
    assert_eq!(unidentified.len(), 1, "{unidentified:?}");
    assert!(
        unidentified[0].starts_with("cooking ")
            && unidentified[0].ends_with(", someone else in view: perhaps not Ada"),
        "{unidentified:?}"
    );
    assert!(
        seen.iter().any(|l| l
            == "NOT_COUNTED Not counted above: 0.1 minutes with several people in view, 0.1 minutes of a visitor."),
        "the summary says what it left out: {seen:?}"
    );
    assert!(seen.iter().any(|l| l == "ROBOT ada-bot"), "{seen:?}");
    assert!(
        seen.iter()
            .any(|l| l == "CAMERA · camera 20° off level, levelled by the service"),
        "the robot's row says its camera is levelled: {seen:?}"
    );
    assert_eq!(
        seen.iter().filter(|l| l.starts_with("CAMERA ")).count(),
        1,
        "only the levelled robot's row says so: {seen:?}"
    );
    assert!(!seen.iter().any(|l| l.starts_with("PAGEERROR")), "{seen:?}");

    // The store agrees: the alert that appeared is the fall's, acknowledged by Carol.
    let alert = stack.store.alert(id).await.unwrap().expect("stored");
    assert_eq!(alert.person_id, stack.person);
    assert_eq!(alert.acknowledged_by.as_deref(), Some("carol"));
    assert_ne!(alert.state, carebridge_proto::AlertState::Open);
    stack.shutdown.cancel();
}

/// The room of the activity episode the test stores.
const ROOM: &str = "living room";

/// Stores one `label` episode of a minute ago with `confidence` in `room`, `who`'s, in a session
/// of its own.
async fn store_an_activity_in(stack: &Stack, label: &str, confidence: f64, room: &str, who: Who) {
    let session = uuid::Uuid::new_v4();
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_millis() as i64;
    stack
        .store
        .open_stream_session(session, stack.robot_id, "nite15", now - 60_000)
        .await
        .unwrap();
    let episode = ActivityEpisodeWrite {
        session_id: session,
        person_id: stack.person,
        body: 1,
        label: label.into(),
        confidence,
        start_at: now - 60_000,
        end_at: now - 56_000,
        model: "activity@test".into(),
        modalities: "skeleton".into(),
        room: Some(room.into()),
        weighed_by_room: true,
        who,
    };
    stack
        .store
        .write_activity_episodes(&[episode])
        .await
        .unwrap();
}

/// Stores a visit of a minute ago, as the recognizer stores a pair's interaction episodes:
/// hugging 10 s, then 20 s side by side without an interaction, and overlapping it 15 s of a
/// second pair's interaction that was not recognised (someone there for 30 s).
async fn store_a_visit(stack: &Stack) {
    let session = uuid::Uuid::new_v4();
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_millis() as i64;
    let start = now - 60_000;
    stack
        .store
        .open_stream_session(session, stack.robot_id, "nite15", start)
        .await
        .unwrap();
    let rows: Vec<InteractionEpisodeWrite> = [
        ("hugging", 0.95, [1, 2], 0, 10),
        ("no interaction", 0.8, [1, 2], 10, 30),
        ("unknown", 0.0, [1, 3], 15, 30),
    ]
    .into_iter()
    .map(
        |(label, confidence, bodies, a, b)| InteractionEpisodeWrite {
            session_id: session,
            person_id: stack.person,
            bodies,
            label: label.into(),
            confidence,
            start_at: start + a * 1000,
            end_at: start + b * 1000,
            model: "interaction@test".into(),
        },
    )
    .collect();
    stack.store.write_interaction_episodes(&rows).await.unwrap();
}
