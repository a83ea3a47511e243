//! The wearable and the room on the live stream (thesis ch. 7), over a real socket: real
//! UTD-MHAD recordings streamed in real time with their wrist sensor get fused answers, the
//! answers keep coming from the wearable alone while the skeleton stream is interrupted, the
//! stored episodes say which streams they came from, and a robot that sends only skeletons gets
//! the skeleton models' answers as before. Every limit of the new messages is refused by name.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use carebridge_datasets::{Dataset, DatasetSpec, Recording};
use carebridge_proto::stream::StreamLimits;
use carebridge_recognizer::RecognizerConfig;
use common::*;
use serde_json::{json, Value};
use std::sync::OnceLock;
use std::time::Duration;

const S: Duration = Duration::from_secs(20);
const G: f64 = 9.806_65;

fn utd() -> &'static Dataset {
    static UTD: OnceLock<Dataset> = OnceLock::new();
    UTD.get_or_init(|| DatasetSpec::parse("utd", &data()).unwrap().read().unwrap())
}

/// Windows of 3 s every half second: the length of a UTD-MHAD recording.
fn config() -> RecognizerConfig {
    RecognizerConfig {
        window_s: 3.0,
        hop_s: 0.5,
        ..Default::default()
    }
}

/// One message to send at robot time `t`.
struct Timed {
    t: f64,
    text: String,
}

/// Subject 2's four trials of `label` back to back on one clock: each trial's frames (when
/// `skeleton` says so for that trial) and its wrist sensor's samples in batches of 0.1 s (in
/// m/s² and rad/s, as on the wire), in time order.
fn session(label: &str, skeleton: impl Fn(usize) -> bool) -> (Vec<Timed>, f64) {
    let d = utd();
    let mut trials: Vec<&Recording> = d
        .recordings
        .iter()
        .filter(|r| r.subject == "s2" && r.label == label)
        .collect();
    trials.sort_by_key(|r| r.id.clone());
    assert_eq!(
        trials.len(),
        4,
        "UTD-MHAD has four trials per subject and action"
    );
    let mut out = Vec::new();
    let (mut offset, mut seq, mut batch) = (0.0, 0u64, 0u64);
    for (k, r) in trials.iter().enumerate() {
        let fps = r.fps(d.fps);
        if skeleton(k) {
            for (i, s) in r.bodies[0].iter().enumerate() {
                seq += 1;
                let t = offset + i as f64 / fps;
                out.push(Timed {
                    t,
                    text: frame(seq, t, &[(1, s)]),
                });
            }
        }
        let w = &r.wearables[0];
        assert_eq!(w.worn, "right_wrist");
        for chunk in w.samples.chunks(5) {
            batch += 1;
            let samples: Vec<Value> = chunk
                .iter()
                .map(|s| {
                    json!({
                        "t": offset + s.t,
                        "accel": s.acc.map(|a| a * G),
                        "gyro": s.gyro.map(f64::to_radians),
                    })
                })
                .collect();
            let t = offset + chunk.last().map_or(0.0, |s| s.t);
            out.push(Timed {
                t,
                text: json!({ "type": "imu", "seq": batch, "sensor": "wrist-1",
                    "worn": "right_wrist", "body": 1, "samples": samples })
                .to_string(),
            });
        }
        let end = (r.frames() as f64 / fps).max(w.samples.last().map_or(0.0, |s| s.t));
        offset += end + 0.05;
    }
    out.sort_by(|a, b| a.t.total_cmp(&b.t));
    (out, offset)
}

/// Sends the messages at their robot times (in real time, as a robot does), collecting every
/// answer that arrives meanwhile and for `linger` after.
async fn stream_in_real_time(ws: &mut Ws, messages: &[Timed], linger: Duration) -> Vec<Value> {
    let start = tokio::time::Instant::now();
    let mut answers = Vec::new();
    for m in messages {
        let due = start + Duration::from_secs_f64(m.t.max(0.0));
        // read what has come while waiting for the message's time
        while let Ok(Some(a)) = tokio::time::timeout_at(due, next(ws, S)).await {
            answers.push(a);
        }
        send(ws, m.text.clone()).await;
    }
    let deadline = tokio::time::Instant::now() + linger;
    while let Some(a) = next(
        ws,
        deadline.saturating_duration_since(tokio::time::Instant::now()),
    )
    .await
    {
        answers.push(a);
    }
    answers
}

fn activities(answers: &[Value]) -> Vec<&Value> {
    answers.iter().filter(|a| a["type"] == "activity").collect()
}

async fn a_worn_sensor_is_fused_and_answers_alone_when_the_camera_loses_the_person(postgres: bool) {
    let h = start_with(postgres, config(), true).await;
    let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
    send(&mut ws, hello("kinect_v1_20", 19.0)).await;
    let welcome = until(&mut ws, "welcome", S).await.pop().unwrap();
    let multimodal = welcome["models"]["multimodal"]
        .as_str()
        .unwrap()
        .to_string();
    assert!(multimodal.starts_with("multimodal-"), "{welcome}");
    assert_eq!(welcome["limits"]["max_imu_batch"], 100, "{welcome}");
    send(
        &mut ws,
        json!({"type": "location", "t": 0.0, "room": "living room"}).to_string(),
    )
    .await;
    // trials 1 and 2 with the camera, 3 and 4 with the wearable alone
    let (messages, _) = session("right hand wave", |k| k < 2);
    let camera_until = messages
        .iter()
        .filter(|m| m.text.contains("\"frame\""))
        .map(|m| m.t)
        .fold(0.0, f64::max);
    let answers = stream_in_real_time(&mut ws, &messages, Duration::from_secs(2)).await;
    let errors: Vec<&Value> = answers.iter().filter(|a| a["type"] == "error").collect();
    assert!(errors.is_empty(), "{errors:?}");
    let acts = activities(&answers);
    let fused: Vec<&&Value> = acts
        .iter()
        .filter(|a| a["modalities"] == "skeleton+inertial")
        .collect();
    let alone: Vec<&&Value> = acts
        .iter()
        .filter(|a| a["modalities"] == "inertial")
        .collect();
    let summary: Vec<String> = acts
        .iter()
        .map(|a| {
            format!(
                "{:.1}-{:.1} {} {} {:.2}",
                a["start_t"].as_f64().unwrap(),
                a["end_t"].as_f64().unwrap(),
                a["modalities"],
                a["label"],
                a["confidence"].as_f64().unwrap()
            )
        })
        .collect();
    println!("{}", summary.join("\n"));
    assert!(
        fused.len() >= 2,
        "fused answers while the camera sees the person: {summary:?}"
    );
    assert!(
        alone.len() >= 3,
        "answers keep coming from the wearable alone: {summary:?}"
    );
    for a in &acts {
        assert_eq!(a["model"], multimodal.as_str(), "{a}");
        assert_eq!(a["room"], "living room", "{a}");
        assert!(a["samples"].as_u64().unwrap() > 50, "{a}");
    }
    for a in &alone {
        assert!(
            a["end_t"].as_f64().unwrap() > camera_until + 0.4,
            "the wearable answers alone only once the camera has lost the body: {a}"
        );
        assert_eq!(a["frames"], 0, "{a}");
    }
    for a in &fused {
        assert!(a["frames"].as_u64().unwrap() > 16, "{a}");
    }
    // The shipped model's two classifiers were trained on live windows as well as on whole
    // recordings (`train --train-on with-live-windows`, subject 2 among them), so windows that
    // cut one wave and start the next are mostly answered right too: 19 of 21 when measured,
    // against 6 or 7 with the model trained on whole recordings alone (EVALUATION.md, "Live
    // windows"). Fused answers and the wearable's alone are each mostly right.
    let right = |set: &[&&Value]| {
        set.iter()
            .filter(|a| a["label"] == "right hand wave")
            .count()
    };
    assert!(
        right(&fused) * 10 >= fused.len() * 7,
        "most fused answers are right: {summary:?}"
    );
    assert!(
        right(&alone) * 10 >= alone.len() * 7,
        "most of the wearable's answers alone are right: {summary:?}"
    );
    // Which window comes first depends on the session's window phase (from its random id):
    // starting at 0.1 s it is answered "draw circle (counter clockwise)" at 0.65, starting at
    // 0.6 s "right hand wave" (found flaking in CI), so no single window is asserted. What holds
    // whatever the phase: the wrong answers are less sure than the right ones.
    let mean_confidence = |right: bool| {
        let c: Vec<f64> = acts
            .iter()
            .filter(|a| (a["label"] == "right hand wave") == right)
            .map(|a| a["confidence"].as_f64().unwrap())
            .collect();
        (!c.is_empty()).then(|| c.iter().sum::<f64>() / c.len() as f64)
    };
    if let (Some(wrong), Some(right)) = (mean_confidence(false), mean_confidence(true)) {
        assert!(
            wrong < right,
            "wrong answers are less sure than right ones: {summary:?}"
        );
    }
    // confidence is a probability that varies, not a constant
    let confidences: Vec<f64> = acts
        .iter()
        .map(|a| a["confidence"].as_f64().unwrap())
        .collect();
    assert!(
        confidences.iter().all(|c| (0.0..=1.0).contains(c)),
        "{confidences:?}"
    );
    ws.close(None).await.unwrap();
    stored(&h).await;
    let q = h.everything();
    let episodes = h.store.activity_episodes(&q).await.unwrap();
    assert!(!episodes.is_empty());
    assert!(
        episodes.iter().all(|e| e.model == multimodal),
        "{episodes:?}"
    );
    assert!(
        episodes.iter().any(|e| e.modalities == "skeleton+inertial"),
        "an episode the camera and the wearable both saw: {episodes:?}"
    );
}

async fn a_robot_without_a_wearable_gets_the_skeleton_models(postgres: bool) {
    let h = start_with(
        postgres,
        RecognizerConfig {
            limits: StreamLimits {
                max_frames_per_second: 100_000,
                ..Default::default()
            },
            ..config()
        },
        true,
    )
    .await;
    let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
    send(&mut ws, hello("kinect_v1_20", 19.0)).await;
    until(&mut ws, "welcome", S).await;
    let (messages, _) = session("right hand wave", |_| true);
    for m in messages.iter().filter(|m| m.text.contains("\"frame\"")) {
        send(&mut ws, m.text.clone()).await;
    }
    let acts = until(&mut ws, "activity", S).await;
    let a = acts.last().unwrap();
    assert!(a["model"].as_str().unwrap().starts_with("activity-"), "{a}");
    assert_eq!(
        (&a["modalities"], &a["samples"]),
        (&json!("skeleton"), &json!(0)),
        "{a}"
    );
    assert!(a.get("room").is_none(), "no location was sent: {a}");
}

macro_rules! on_both_stores {
    ($($name:ident),*) => {
        mod on_sqlite { $( #[tokio::test(flavor = "multi_thread", worker_threads = 2)] async fn $name() { super::$name(false).await } )* }
        mod on_postgres { $( #[tokio::test(flavor = "multi_thread", worker_threads = 2)] async fn $name() { super::$name(true).await } )* }
    };
}

on_both_stores!(
    a_worn_sensor_is_fused_and_answers_alone_when_the_camera_loses_the_person,
    a_robot_without_a_wearable_gets_the_skeleton_models
);

fn imu(seq: u64, sensor: &str, t0: f64, n: usize) -> String {
    imu_every(seq, sensor, t0, n, 0.02)
}

fn imu_every(seq: u64, sensor: &str, t0: f64, n: usize, dt: f64) -> String {
    let samples: Vec<Value> = (0..n)
        .map(|i| json!({"t": t0 + i as f64 * dt, "accel": [0.0, 0.0, G], "gyro": [0.0, 0.0, 0.0]}))
        .collect();
    json!({"type": "imu", "seq": seq, "sensor": sensor, "worn": "right_wrist", "samples": samples})
        .to_string()
}

async fn error_code(ws: &mut Ws) -> Value {
    let e = until(ws, "error", S).await.pop().unwrap();
    e["code"].clone()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_limit_of_the_wearable_and_the_room_is_refused_by_name() {
    let limits = StreamLimits {
        max_imu_samples_per_second: 100,
        ..Default::default()
    };
    let h = start(
        false,
        RecognizerConfig {
            limits: limits.clone(),
            ..config()
        },
    )
    .await;
    let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
    send(&mut ws, imu(1, "w", 0.0, 2)).await;
    assert_eq!(error_code(&mut ws).await, "before_hello");
    send(&mut ws, hello("kinect_v1_20", 30.0)).await;
    until(&mut ws, "welcome", S).await;
    let body = &utd().recordings[0].bodies[0][0];
    send(&mut ws, frame(1, 0.0, &[(1, body)])).await;
    // a batch over max_imu_batch
    send(&mut ws, imu(2, "w0", 0.0, limits.max_imu_batch + 1)).await;
    assert_eq!(error_code(&mut ws).await, "batch_too_large");
    // a wearable on its own clock, 5 s off the camera's
    send(&mut ws, imu(3, "w0", 5.0, 2)).await;
    let e = until(&mut ws, "error", S).await.pop().unwrap();
    assert_eq!(
        (&e["code"], &e["seq"]),
        (&json!("clock_skew"), &json!(3)),
        "{e}"
    );
    // samples in deg/s where rad/s is expected are not a body's
    let mut deg = serde_json::from_str::<Value>(&imu(4, "w0", 0.0, 2)).unwrap();
    deg["samples"][0]["gyro"] = json!([0.0, 400.0, 0.0]);
    send(&mut ws, deg.to_string()).await;
    assert_eq!(error_code(&mut ws).await, "invalid_field");
    // where a wearable is worn is one of the documented places
    let mut elbow = serde_json::from_str::<Value>(&imu(5, "w0", 0.0, 2)).unwrap();
    elbow["worn"] = json!("elbow");
    send(&mut ws, elbow.to_string()).await;
    assert_eq!(error_code(&mut ws).await, "invalid_field");
    // max_wearables sensors, then one more
    for i in 0..limits.max_wearables {
        send(&mut ws, imu(10 + i as u64, &format!("w{i}"), 0.0, 2)).await;
    }
    send(&mut ws, imu(20, "one-more", 0.0, 2)).await;
    assert_eq!(error_code(&mut ws).await, "too_many_wearables");
    // samples older than the sensor's last
    send(&mut ws, imu(21, "w0", 0.0, 2)).await;
    assert_eq!(error_code(&mut ws).await, "time_backwards");
    // the rate: 100 samples a second with a second's burst; 8 were taken above
    for k in 0..4 {
        send(
            &mut ws,
            imu_every(30 + k, "w1", 0.1 + k as f64 * 0.1, 40, 0.002),
        )
        .await;
    }
    // what was shed is announced within a second, with the next message
    tokio::time::sleep(Duration::from_millis(1100)).await;
    send(
        &mut ws,
        json!({"type": "location", "t": 1.0, "room": ""}).to_string(),
    )
    .await;
    let seen = until(&mut ws, "dropped", S).await;
    assert_eq!(seen[0]["code"], "invalid_field", "an empty room: {seen:?}");
    let dropped = seen.last().unwrap();
    assert_eq!(
        (&dropped["what"], &dropped["reason"], &dropped["seqs"]),
        (
            &json!("imu_samples"),
            &json!("rate_limit"),
            &json!([32, 33])
        ),
        "{dropped}"
    );
    assert_eq!(
        dropped["count"], 80,
        "two batches of 40 shed whole: {dropped}"
    );
    send(
        &mut ws,
        json!({"type": "location", "t": 1.0, "room": "x".repeat(65)}).to_string(),
    )
    .await;
    assert_eq!(error_code(&mut ws).await, "invalid_field");
    // and the session is still up after all of it
    send(&mut ws, json!({"type": "ping", "nonce": 7}).to_string()).await;
    let pong = until(&mut ws, "pong", S).await.pop().unwrap();
    assert_eq!(pong["nonce"], 7);
    let metrics = h.metrics.render();
    assert!(
        metric(&metrics, &["carebridge_recognizer_imu_samples_in"]) >= 8.0,
        "{metrics}"
    );
}
