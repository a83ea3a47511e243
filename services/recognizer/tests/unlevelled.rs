//! A robot whose frames are not levelled, over a real socket: its camera pitched 20° down and
//! sent in its own frame, or sent with y down. Once the camera has seen someone stand straight
//! for a while, the service finds its up, says so (`levelled`), and answers the next person's
//! fall as from a level camera. A level camera, and a robot that says where its floor is, are
//! left as they are.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use carebridge_datasets::falls::{learn_up, Playback};
use carebridge_har::level::UpDecision;
use carebridge_har::Skeleton;
use common::*;
use serde_json::{json, Value};
use std::time::Duration;

const S: Duration = Duration::from_secs(30);

/// The pitch of the camera that nobody levelled.
const TILT_DEG: f64 = 20.0;

/// A real MSRDailyActivity3D recording in which someone stands straight long enough for a full
/// block of evidence to decide the camera's up (the first such one, in the dataset's order).
fn someone_standing() -> Vec<Skeleton> {
    let d = carebridge_datasets::readers::msr::read(&data().join("MSRDailyActivity3D")).unwrap();
    d.recordings
        .iter()
        .find(|r| {
            let up = learn_up(r.bodies[0].iter());
            up.decision() != UpDecision::Learning && !up.is_provisional()
        })
        .map(|r| r.bodies[0].clone())
        .unwrap()
}

/// A camera: how it reports a pose.
type Camera = fn(&Skeleton) -> Skeleton;

/// The timed frames of a session: body 1 standing (a real recording), then, a second after it
/// has gone, body 2's synthesised fall; every pose seen through `camera`.
fn session(camera: Camera) -> Vec<(f64, u32, Skeleton)> {
    timeline(&[(1, camera)], camera)
}

/// The same recording of someone standing, once per (body, camera), a second apart, then a
/// second later body 2's fall seen by `fall_camera`.
fn timeline(standing: &[(u32, Camera)], fall_camera: Camera) -> Vec<(f64, u32, Skeleton)> {
    let poses = someone_standing();
    let mut out = Vec::new();
    let mut start = 0.0;
    for &(id, camera) in standing {
        out.extend(
            poses
                .iter()
                .enumerate()
                .map(|(i, s)| (start + i as f64 / 30.0, id, camera(s))),
        );
        start += poses.len() as f64 / 30.0 + 1.0;
    }
    out.extend(fall().iter().map(|(t, s)| (start + t, 2, fall_camera(s))));
    out
}

fn same(s: &Skeleton) -> Skeleton {
    s.clone()
}

/// As the fall benchmark's tilted camera reports a pose.
fn pitched(s: &Skeleton) -> Skeleton {
    Playback::tilted(TILT_DEG).view_owned(s.clone())
}

fn y_down(s: &Skeleton) -> Skeleton {
    s.map_points(|[x, y, z]| [-x, -y, z])
}

/// Streams the session after `hello` to a recognizer of its own, says `end`, returns every
/// answer until the close.
async fn answers(hello: String, frames: &[(f64, u32, Skeleton)]) -> Vec<Value> {
    answers_on(&start(false, fast()).await, hello, frames).await
}

/// [`answers`] from `h`'s robot to `h`.
async fn answers_on(h: &Harness, hello: String, frames: &[(f64, u32, Skeleton)]) -> Vec<Value> {
    let mut ws = connect(h, Some(&h.token), true).await.unwrap();
    send(&mut ws, hello).await;
    until(&mut ws, "welcome", S).await;
    for (i, (t, id, s)) in frames.iter().enumerate() {
        send(&mut ws, frame(1 + i as u64, *t, &[(*id, s)])).await;
    }
    send(&mut ws, json!({"type": "end"}).to_string()).await;
    let heard = until(&mut ws, "close", S).await;
    assert!(heard.iter().all(|m| m["type"] != "error"), "{heard:?}");
    heard
}

fn of_type<'a>(heard: &'a [Value], kind: &str) -> Vec<&'a Value> {
    heard.iter().filter(|m| m["type"] == kind).collect()
}

/// Body 2's warnings: (time, cause).
fn warnings(heard: &[Value]) -> Vec<(f64, String)> {
    of_type(heard, "fall")
        .into_iter()
        .filter(|m| m["level"] == "warning" && m["body"] == 2)
        .map(|m| (m["t"].as_f64().unwrap(), m["cause"].to_string()))
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_camera_pitched_20_degrees_is_levelled_and_the_next_fall_is_warned_as_on_a_level_one() {
    let level = answers(hello("kinect_v1_20", 30.0), &session(same)).await;
    assert!(
        of_type(&level, "levelled").is_empty(),
        "a level camera is left as it is: {:?}",
        of_type(&level, "levelled")
    );
    let want = warnings(&level);
    assert_eq!(want.len(), 1, "{level:?}");

    let frames = session(pitched);
    let tilted = answers(hello("kinect_v1_20", 30.0), &frames).await;
    let told = of_type(&tilted, "levelled");
    assert_eq!(told.len(), 1, "told once: {told:?}");
    assert_eq!(told[0]["turned"], true);
    let tilt = told[0]["tilt_deg"].as_f64().unwrap();
    // MSRDailyActivity3D's own camera is a few degrees off level itself
    assert!((12.0..28.0).contains(&tilt), "{tilt}");
    // decided while body 1 stood, before the fall
    assert!(told[0]["t"].as_f64().unwrap() < frames.iter().find(|f| f.1 == 2).unwrap().0);
    assert_eq!(
        warnings(&tilted),
        want,
        "the same warning at the same moment"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_fall_two_seconds_into_a_fresh_session_of_a_pitched_camera_is_warned_as_on_a_level_one() {
    // someone stands for two seconds before the camera, then another person falls: a session
    // too young for a full block of evidence (150 frames), old enough for the first look (30)
    let two_seconds = |camera: Camera| -> Vec<(f64, u32, Skeleton)> {
        let standing = someone_standing();
        let mut out: Vec<(f64, u32, Skeleton)> = standing
            .iter()
            .take(60)
            .enumerate()
            .map(|(i, s)| (i as f64 / 30.0, 1, camera(s)))
            .collect();
        out.extend(fall().iter().map(|(t, s)| (2.0 + t, 2, camera(s))));
        out
    };
    let level = answers(hello("kinect_v1_20", 30.0), &two_seconds(same)).await;
    let want = warnings(&level);
    assert_eq!(want.len(), 1, "{level:?}");
    let frames = two_seconds(pitched);
    let heard = answers(hello("kinect_v1_20", 30.0), &frames).await;
    let told = of_type(&heard, "levelled");
    assert!(!told.is_empty(), "never levelled");
    assert_eq!(told[0]["turned"], true);
    assert!(
        told[0]["t"].as_f64().unwrap() < 2.0,
        "decided while the first person stood: {}",
        told[0]
    );
    let got = warnings(&heard);
    assert_eq!(got.len(), 1, "{heard:?}");
    assert_eq!(got[0].1, want[0].1, "the same cause");
    assert!(
        (got[0].0 - want[0].0).abs() < 0.1,
        "{got:?} against {want:?}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn frames_sent_with_y_down_are_turned_up_and_the_person_stands() {
    let frames = session(y_down);
    let heard = answers(hello("kinect_v1_20", 30.0), &frames).await;
    let told = of_type(&heard, "levelled");
    assert_eq!(told.len(), 1, "{told:?}");
    assert!(told[0]["tilt_deg"].as_f64().unwrap() > 170.0, "{}", told[0]);
    assert!(told[0]["up"][1].as_f64().unwrap() < -0.95, "{}", told[0]);
    // the person falling is seen standing first, and the fall is warned as from a level camera
    let postures: Vec<&Value> = of_type(&heard, "posture")
        .into_iter()
        .filter(|m| m["body"] == 2)
        .collect();
    assert_eq!(postures[0]["posture"], "standing", "{postures:?}");
    let level = answers(hello("kinect_v1_20", 30.0), &session(same)).await;
    assert_eq!(warnings(&heard), warnings(&level));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_robot_that_says_where_its_floor_is_is_trusted_to_be_level() {
    // a robot that knows its floor knows its transforms: even a frame 20° off is not turned
    let frames = session(pitched);
    let floor_y = frames[0]
        .2
        .joints()
        .iter()
        .map(|p| p[1])
        .fold(f64::MAX, f64::min);
    let hello = json!({"type": "hello", "skeleton": "kinect_v1_20", "fps": 30.0,
        "floor_y": floor_y});
    let heard = answers(hello.to_string(), &frames).await;
    assert!(of_type(&heard, "levelled").is_empty(), "{heard:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_robot_that_raises_its_camera_level_again_is_no_longer_turned() {
    // pitched 20° while the first person stands, then level while three more do: two blocks of
    // level evidence in a row and the frames pass as sent again, so the fall is warned as from
    // a camera that was level throughout
    let standing: [(u32, Camera); 4] = [(1, pitched), (3, same), (4, same), (5, same)];
    let heard = answers(hello("kinect_v1_20", 30.0), &timeline(&standing, same)).await;
    let told = of_type(&heard, "levelled");
    // turned after the first look, turned again by the first block if that found otherwise
    // (here it holds the level camera's first frames too), and passed as sent at the end
    let (first, last) = (told[0], told[told.len() - 1]);
    assert!((2..=3).contains(&told.len()), "{told:?}");
    assert_eq!(
        (&first["turned"], &last["turned"]),
        (&json!(true), &json!(false))
    );
    assert!(last["tilt_deg"].as_f64().unwrap() < 8.0, "{last}");
    let level_throughout: [(u32, Camera); 4] = [(1, same), (3, same), (4, same), (5, same)];
    let level = answers(
        hello("kinect_v1_20", 30.0),
        &timeline(&level_throughout, same),
    )
    .await;
    let want = warnings(&level);
    assert_eq!(want.len(), 1, "{level:?}");
    assert_eq!(warnings(&heard), want);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_session_resumed_after_a_restart_keeps_its_camera_levelled_and_a_new_one_starts_fresh() {
    // a fall from a level camera, and from a camera pitched 20° that nobody has stood before
    let fall_at = |camera: Camera, t0: f64| -> Vec<(f64, u32, Skeleton)> {
        fall().iter().map(|(t, s)| (t0 + t, 2, camera(s))).collect()
    };
    let want = warnings(&answers(hello("kinect_v1_20", 30.0), &fall_at(same, 0.0)).await);
    assert_eq!(want.len(), 1, "a level camera warns of the fall");
    let fresh = warnings(&answers(hello("kinect_v1_20", 30.0), &fall_at(pitched, 0.0)).await);
    assert_ne!(
        fresh, want,
        "judged in its own frame, a camera nobody levelled answers otherwise"
    );

    // the robot's session: someone stands before the pitched camera, which is found 20° off
    let mut h = start(false, fast()).await;
    let standing: Vec<(f64, u32, Skeleton)> = someone_standing()
        .iter()
        .enumerate()
        .map(|(i, s)| (i as f64 / 30.0, 1, pitched(s)))
        .collect();
    let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
    send(&mut ws, hello("kinect_v1_20", 30.0)).await;
    let welcome = until(&mut ws, "welcome", S).await;
    let session = welcome.last().unwrap()["session"]
        .as_str()
        .unwrap()
        .to_string();
    for (i, (t, id, s)) in standing.iter().enumerate() {
        send(&mut ws, frame(1 + i as u64, *t, &[(*id, s)])).await;
    }
    until(&mut ws, "levelled", S).await;
    // the robot's record keeps what was found
    let deadline = tokio::time::Instant::now() + S;
    let camera = loop {
        let robot = h.store.robot(h.robot_id).await.unwrap().unwrap().robot;
        if let Some(c) = robot.camera {
            break c;
        }
        assert!(tokio::time::Instant::now() < deadline, "never kept");
        tokio::time::sleep(Duration::from_millis(20)).await;
    };
    assert!(
        camera.turned && (12.0..28.0).contains(&camera.tilt_deg),
        "{camera:?}"
    );

    // the recognizer restarts (on the same address and store) while the robot is away
    drop(ws);
    let shutdown = restart(&mut h, fast()).await;

    // the robot resumes its session on the new process and the person at once falls: levelled
    // from the first frame (told so with it), warned as from a level camera
    let resumed_at = standing.last().unwrap().0 + 1.0;
    let after = fall_at(pitched, resumed_at);
    let request = |hello: String| {
        let h = &h;
        async move {
            let mut ws = connect(h, Some(&h.token), true).await.unwrap();
            send(&mut ws, hello).await;
            let welcome = until(&mut ws, "welcome", S).await;
            (ws, welcome)
        }
    };
    let (mut ws, welcome) = request(
        json!({"type": "hello", "skeleton": "kinect_v1_20", "fps": 30.0, "resume": session})
            .to_string(),
    )
    .await;
    assert_eq!(welcome.last().unwrap()["resumed"], true, "{welcome:?}");
    let first_seq = standing.len() as u64 + 1;
    for (i, (t, id, s)) in after.iter().enumerate() {
        send(&mut ws, frame(first_seq + i as u64, *t, &[(*id, s)])).await;
    }
    send(&mut ws, json!({"type": "end"}).to_string()).await;
    let heard = until(&mut ws, "close", S).await;
    let told = of_type(&heard, "levelled");
    assert_eq!(told.len(), 1, "{told:?}");
    assert_eq!(
        (&told[0]["seq"], &told[0]["turned"]),
        (&json!(first_seq), &json!(true))
    );
    // the turn is the camera's found up (MSR's own camera is a few degrees off itself), so the
    // frames are level to a few degrees, not to the bit: the same cause, within a frame or two
    let got = warnings(&heard);
    assert_eq!(got.len(), 1, "{heard:?}");
    assert_eq!(got[0].1, want[0].1, "the same cause");
    assert!(
        (got[0].0 - (want[0].0 + resumed_at)).abs() <= 0.1,
        "at the same moment: {got:?} against {want:?} + {resumed_at}"
    );

    // a new session of the same robot starts fresh (the robot may have been set up anew): no
    // levelling on its first frame, though the record is there
    let (mut ws, _) = request(hello("kinect_v1_20", 30.0)).await;
    let frames = fall_at(pitched, 0.0);
    for (i, (t, id, s)) in frames.iter().enumerate() {
        send(&mut ws, frame(1 + i as u64, *t, &[(*id, s)])).await;
    }
    send(&mut ws, json!({"type": "end"}).to_string()).await;
    let heard = until(&mut ws, "close", S).await;
    assert!(of_type(&heard, "levelled").is_empty(), "{heard:?}");
    assert_eq!(warnings(&heard), fresh);
    shutdown.cancel();
}
