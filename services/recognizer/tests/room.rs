//! The room a robot reports weighs its activity answers live: a real CAD-60 recording streamed
//! over a real socket with the room said as a map spells it, in a room training never saw, and
//! with no room; each answer checked against the shipped model run on the same window, and the
//! stored episodes saying where they happened.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use carebridge_datasets::readers::cad60;
use carebridge_har::modelfile::{ModelFile, Payload};
use carebridge_har::timebase::{resample_at, MODEL_FPS};
use carebridge_har::Skeleton;
use common::*;
use serde_json::{json, Value};
use std::time::Duration;

const S: Duration = Duration::from_secs(20);

/// Streams the first 10 s of `frames` at 30 fps after `room` (when given); the activity
/// answers, once three have come.
async fn answers_in(h: &Harness, frames: &[Skeleton], room: Option<&str>) -> Vec<Value> {
    let mut ws = connect(h, Some(&h.token), true).await.unwrap();
    send(&mut ws, hello("nite15", 30.0)).await;
    until(&mut ws, "welcome", S).await;
    if let Some(room) = room {
        send(
            &mut ws,
            json!({"type": "location", "t": 0.0, "room": room}).to_string(),
        )
        .await;
    }
    for (i, s) in frames.iter().take(300).enumerate() {
        send(&mut ws, frame(i as u64 + 1, i as f64 / 30.0, &[(1, s)])).await;
    }
    let mut out = Vec::new();
    while out.len() < 3 {
        let m = next(&mut ws, S).await.expect("answers keep coming");
        if m["type"] == "activity" {
            out.push(m);
        }
    }
    ws.close(None).await.unwrap();
    stored(h).await;
    out
}

/// The frames of CAD-60's first "brushing teeth" recording.
fn brushing_teeth(d: &carebridge_datasets::Dataset) -> &[Skeleton] {
    let r = d
        .recordings
        .iter()
        .find(|r| r.label == "brushing teeth")
        .unwrap();
    &r.bodies[0]
}

/// The stored activity episodes after `after_id`: (id, room, weighed by it) of each.
async fn episodes_after(h: &Harness, after_id: i64) -> Vec<(i64, Option<String>, bool)> {
    let q = carebridge_store::RangeQuery {
        after_id,
        ..h.everything()
    };
    let episodes = h.store.activity_episodes(&q).await.unwrap();
    assert!(!episodes.is_empty(), "the session stored its episodes");
    episodes
        .into_iter()
        .map(|e| (e.id, e.room, e.weighed_by_room))
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_room_weighs_the_answer_and_a_room_never_trained_on_does_not() {
    let d = cad60::read(&data().join("CAD-60")).unwrap();
    // the shipped activity model, as the harness installs it
    let file =
        ModelFile::from_bytes(&std::fs::read(repo().join("models/activity.json.xz")).unwrap())
            .unwrap();
    let Payload::Activity(model) = file.payload else {
        panic!("models/activity.json.xz holds an activity model");
    };
    let prior = model
        .room
        .as_ref()
        .expect("the shipped model has a room prior");
    assert!(prior.strength > 0.0, "{prior:?}");
    let frames = brushing_teeth(&d);
    // the window an answer names, as the recognizer resamples it
    let window = |a: &Value| -> Vec<Skeleton> {
        let first = (a["start_t"].as_f64().unwrap() * 30.0).round() as usize;
        let last = (a["end_t"].as_f64().unwrap() * 30.0).round() as usize;
        let times: Vec<f64> = (first..=last).map(|i| i as f64 / 30.0).collect();
        resample_at(&times, &frames[first..=last], MODEL_FPS)
    };
    let h = start(false, fast()).await;

    // a map's spelling of CAD-60's "bathroom": weighed, and the answer is the model's in it
    let mut differs = 0;
    for a in answers_in(&h, frames, Some("Bath_Room")).await {
        assert_eq!(a["room"], "Bath_Room", "{a}");
        assert_eq!(a["weighed_by_room"], true, "{a}");
        let seq = window(&a);
        let in_room = model
            .classify_in(std::slice::from_ref(&seq), Some("Bath_Room"))
            .unwrap();
        let (label, confidence) = in_room.answer();
        assert_eq!(a["label"], label.as_str(), "{a}");
        assert!(
            (a["confidence"].as_f64().unwrap() - confidence).abs() < 1e-9,
            "{a}: {confidence}"
        );
        let alone = model.classify(&[seq]).unwrap();
        assert!(!alone.unknown, "{a}");
        if (alone.confidence - confidence).abs() > 1e-6 || alone.label != in_room.label {
            differs += 1;
        }
    }
    assert!(differs > 0, "the bathroom changed no answer");
    let stored_in_bathroom = episodes_after(&h, 0).await;
    assert!(
        stored_in_bathroom
            .iter()
            .all(|(_, room, weighed)| room.as_deref() == Some("Bath_Room") && *weighed),
        "{stored_in_bathroom:?}"
    );
    let mut last_id = stored_in_bathroom.iter().map(|e| e.0).max().unwrap();

    // a room training never saw, and no room: the answers are the model's alone
    for room in [Some("garage"), None] {
        for a in answers_in(&h, frames, room).await {
            assert_eq!(a.get("room").and_then(Value::as_str), room, "{a}");
            assert!(a.get("weighed_by_room").is_none(), "{a}");
            let (label, confidence) = model.classify(&[window(&a)]).unwrap().answer();
            assert_eq!(a["label"], label.as_str(), "{a}");
            assert!(
                (a["confidence"].as_f64().unwrap() - confidence).abs() < 1e-9,
                "{a}: {confidence}"
            );
        }
        // stored with the room the robot said, never weighed by a room the model does not know
        let stored_here = episodes_after(&h, last_id).await;
        assert!(
            stored_here
                .iter()
                .all(|(_, r, weighed)| r.as_deref() == room && !*weighed),
            "{room:?}: {stored_here:?}"
        );
        last_id = stored_here.iter().map(|e| e.0).max().unwrap();
    }
}

/// A person who carries an activity into another room: the episode stored up to the move says
/// the first room, the one after it the second, one after the other. Both rooms are unknown to
/// the model, so the answers (and their labels) are the same in either: only the room differs.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_activity_carried_into_another_room_is_stored_in_each() {
    let d = cad60::read(&data().join("CAD-60")).unwrap();
    let frames = brushing_teeth(&d);
    let h = start(false, fast()).await;
    let mut ws = connect(&h, Some(&h.token), true).await.unwrap();
    send(&mut ws, hello("nite15", 30.0)).await;
    until(&mut ws, "welcome", S).await;
    // the second room is said in the stream at 10 s: windows due before it were started in
    // the first (the session handles its messages in order)
    for (room, from) in [("hallway", 0), ("garage", 300)] {
        let t = from as f64 / 30.0;
        let location = json!({"type": "location", "t": t, "room": room});
        send(&mut ws, location.to_string()).await;
        for (i, s) in frames.iter().enumerate().skip(from).take(300) {
            send(&mut ws, frame(i as u64 + 1, i as f64 / 30.0, &[(1, s)])).await;
        }
    }
    // every answer: the robot ends the stream and hears every window's answer before the close
    // (stopping at the last one expected raced a window answered and stored after it)
    send(&mut ws, json!({"type": "end"}).to_string()).await;
    let mut answers: Vec<Value> = Vec::new();
    while let Some(m) = next(&mut ws, S).await {
        if m.get("close").is_some() {
            break;
        }
        if m["type"] == "activity" {
            answers.push(m);
        }
    }
    stored(&h).await;
    let labels: Vec<&str> = answers
        .iter()
        .map(|a| a["label"].as_str().unwrap())
        .collect();
    let in_room =
        |room: &str| -> Vec<&Value> { answers.iter().filter(|a| a["room"] == room).collect() };
    let (first, second) = (in_room("hallway"), in_room("garage"));
    assert!(!first.is_empty() && !second.is_empty(), "{answers:?}");
    // the move falls inside one activity: the same label on either side of it
    assert_eq!(
        first.last().unwrap()["label"],
        second[0]["label"],
        "{labels:?}"
    );
    let mut episodes = h.store.activity_episodes(&h.everything()).await.unwrap();
    episodes.sort_by_key(|e| e.start_at);
    // wall time of stream time 0: the first episode starts where the first answer's window does
    let zero = episodes[0].start_at - (answers[0]["start_t"].as_f64().unwrap() * 1000.0) as i64;
    let end_ms = |a: &Value| zero + (a["end_t"].as_f64().unwrap() * 1000.0) as i64;
    let reach = |room: &str| {
        episodes
            .iter()
            .filter(|e| e.room.as_deref() == Some(room))
            .map(|e| e.end_at)
            .max()
    };
    let summary: Vec<_> = episodes
        .iter()
        .map(|e| (&e.label, e.room.clone(), e.start_at - zero, e.end_at - zero))
        .collect();
    // each room's episodes reach the end of its last answer (within the rounding to ms)
    for (room, answered) in [("hallway", &first), ("garage", &second)] {
        let want = end_ms(answered.last().unwrap());
        let got = reach(room).unwrap_or(i64::MIN);
        assert!(
            (got - want).abs() <= 1,
            "{room}: {got} vs {want}: {summary:?}"
        );
    }
    // and they follow one another: no episode in the second room before the first room's end
    let first_end = reach("hallway").unwrap();
    assert!(
        episodes
            .iter()
            .filter(|e| e.room.as_deref() == Some("garage"))
            .all(|e| e.start_at >= first_end),
        "{summary:?}"
    );
    assert!(
        episodes.iter().all(|e| e.room.is_some()),
        "every episode says its room: {summary:?}"
    );
}
