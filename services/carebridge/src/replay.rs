//! Recordings as a robot streams them: a dataset's recording or a synthesised fall as a
//! `Sequence` of frames, the stream options, and one line per answer of the recognizer. Used by
//! `robot replay`, `robot sim --recognizer` and the demo.

use anyhow::{bail, Result};
use carebridge_datasets::{Dataset, DatasetSpec, Recording};
use carebridge_har::fall::FallEvent;
use carebridge_har::synth::{synthesize_fall, FallSynthParams};
use carebridge_har::{Skeleton, SkeletonModel};
use carebridge_proto::stream::{Body, Imu, ImuSample, ServerMessage, WornAt};
use carebridge_proto::SkeletonModelName;
use carebridge_robot::{Backoff, Sequence, StreamOptions};
use std::path::Path;
use std::time::Duration;

/// The wire name of a skeleton model.
pub fn wire_model(m: SkeletonModel) -> SkeletonModelName {
    match m {
        SkeletonModel::Nite15 => SkeletonModelName::Nite15,
        SkeletonModel::KinectV1_20 => SkeletonModelName::KinectV1_20,
        SkeletonModel::KinectV2_25 => SkeletonModelName::KinectV2_25,
        SkeletonModel::K4abt32 => SkeletonModelName::K4abt32,
    }
}

fn body(id: u32, s: &Skeleton) -> Body {
    Body {
        id,
        joints: s.joints().iter().map(|p| [p[0], p[1], p[2], 1.0]).collect(),
    }
}

/// Standard gravity, m/s² per g (the wire's accelerations are m/s², the datasets' g).
const STANDARD_GRAVITY: f64 = 9.806_65;
/// Inertial samples per batch a replay sends (0.2 s of a 50 Hz sensor).
pub const IMU_BATCH: usize = 10;

/// A dataset recording as a stream, at the recording's own frame rate: body `i` of the
/// recording is tracker body `i + 1`, and its wearables (worn by body 1) are sent in batches of
/// [`IMU_BATCH`] samples. With `camera_lost` (seconds from, to), the frames in that span carry
/// no body, as when the camera loses the person; the wearable goes on. The room is the
/// recording's ([`recording_room`]).
pub fn recording_sequence(d: &Dataset, r: &Recording, camera_lost: Option<(f64, f64)>) -> Sequence {
    let fps = r.fps(d.fps);
    let lost = |t: f64| camera_lost.is_some_and(|(a, b)| t >= a && t < b);
    let frames = (0..r.frames())
        .map(|i| {
            let t = i as f64 / fps;
            let bodies = if lost(t) {
                Vec::new()
            } else {
                r.bodies
                    .iter()
                    .enumerate()
                    .map(|(b, f)| body(b as u32 + 1, &f[i]))
                    .collect()
            };
            (t, bodies)
        })
        .collect();
    let mut imu = Vec::new();
    for (k, w) in r.wearables.iter().enumerate() {
        let Ok(worn) = serde_json::from_value::<WornAt>(serde_json::Value::String(w.worn.clone()))
        else {
            tracing::warn!(
                worn = w.worn,
                "a wearable worn where the stream has no name for: not sent"
            );
            continue;
        };
        for chunk in w.samples.chunks(IMU_BATCH) {
            imu.push(Imu {
                seq: imu.len() as u64 + 1,
                sensor: format!("wearable-{}", k + 1),
                worn,
                body: Some(1),
                samples: chunk
                    .iter()
                    .map(|s| ImuSample {
                        t: s.t,
                        accel: s.acc.map(|a| a * STANDARD_GRAVITY),
                        gyro: s.gyro.map(f64::to_radians),
                    })
                    .collect(),
            });
        }
    }
    imu.sort_by(|a, b| {
        let last = |x: &Imu| x.samples.last().map_or(0.0, |s| s.t);
        last(a).total_cmp(&last(b))
    });
    Sequence {
        imu,
        skeleton: wire_model(d.skeleton_model),
        fps,
        frames,
        room: recording_room(r),
        resident: None,
        floor_y: None,
    }
}

/// The room a recording was made in, as a robot's map would say it: its `location` column, or
/// the first of CAD-60's `environment`s (`None` for a recording of no room).
pub fn recording_room(r: &Recording) -> Option<String> {
    ["location", "environment"]
        .iter()
        .filter_map(|c| r.extra.get(*c))
        .flat_map(|v| v.split(';'))
        .map(str::trim)
        .find(|v| !v.is_empty())
        .map(str::to_string)
}

/// A synthesised fall from real MSRDailyActivity3D standing and lying frames (seed chooses
/// which), with twelve seconds on the floor.
pub fn fall_sequence(data: &Path, seed: u64) -> Result<Sequence> {
    let d = DatasetSpec::parse("msr", data)?.read()?;
    let walks: Vec<&Recording> = d.recordings.iter().filter(|r| r.label == "walk").collect();
    let lies: Vec<&Recording> = d
        .recordings
        .iter()
        .filter(|r| r.label == "lie down on sofa")
        .collect();
    let (Some(w), Some(l)) = (
        walks.get(seed as usize % walks.len().max(1)),
        lies.get(seed as usize % lies.len().max(1)),
    ) else {
        bail!("MSRDailyActivity3D has no walk or lie-down recordings");
    };
    let standing = &w.bodies[0][..w.frames().min(90)];
    let lying = &l.bodies[0][l.frames() * 85 / 100..];
    let params = FallSynthParams {
        lying_s: 12.0,
        ..Default::default()
    };
    let fall =
        synthesize_fall(standing, lying, &params, seed).map_err(|e| anyhow::anyhow!("{e}"))?;
    let frames = fall
        .frames
        .iter()
        .map(|(t, s)| (*t, vec![body(1, s)]))
        .collect();
    Ok(Sequence {
        imu: vec![],
        skeleton: wire_model(d.skeleton_model),
        fps: params.fps,
        frames,
        room: None,
        resident: None,
        floor_y: None,
    })
}

/// Whether the library's own detector sees a fall in a synthesised sequence (used to pick
/// demonstration falls that the posture net recognises).
pub fn detector_sees_fall(
    net: &carebridge_har::posture::PostureClassifier,
    seq: &Sequence,
    model: SkeletonModel,
) -> bool {
    let frames: Vec<(f64, Skeleton)> = seq
        .frames
        .iter()
        .filter_map(|(t, b)| {
            let pts = b
                .first()?
                .joints
                .iter()
                .map(|j| [j[0], j[1], j[2]])
                .collect();
            Some((*t, Skeleton::new(model, pts).ok()?))
        })
        .collect();
    let net = carebridge_datasets::falls::PostureNet { clf: net, model };
    carebridge_datasets::falls::detect(net, Default::default(), &frames)
        .iter()
        .any(|e| matches!(e, FallEvent::Emergency { .. }))
}

/// One answer as a line for people.
pub fn describe(msg: &ServerMessage) -> String {
    match msg {
        ServerMessage::Welcome(w) => format!(
            "welcome: session {} (posture {}, activity {}, interaction {}{})",
            w.session,
            w.models.posture,
            w.models.activity,
            w.models.interaction,
            w.models
                .multimodal
                .as_deref()
                .map(|m| format!(", skeleton and wearable {m}"))
                .unwrap_or_default()
        ),
        ServerMessage::Posture(p) => format!(
            "t={:6.2}s body {} posture {:?} ({:.2})",
            p.t, p.body, p.posture, p.confidence
        ),
        ServerMessage::Fall(f) => format!(
            "t={:6.2}s body {} FALL {:?} alert {}{}{}",
            f.t,
            f.body,
            f.level,
            f.alert,
            f.cause
                .map(|c| format!(" ({})", c.as_str().replace('_', " ")))
                .unwrap_or_default(),
            if f.ask {
                " (the robot asks: are you OK?)"
            } else {
                ""
            }
        ),
        ServerMessage::Activity(a) => format!(
            "t={:6.2}-{:.2}s body {} activity {:?} ({:.2}) from {}{}",
            a.start_t,
            a.end_t,
            a.body,
            a.label,
            a.confidence,
            a.modalities,
            a.room
                .as_deref()
                .map(|r| format!(
                    " in the {r}{}",
                    if a.weighed_by_room {
                        " (weighed by it)"
                    } else {
                        ""
                    }
                ))
                .unwrap_or_default()
        ),
        ServerMessage::Interaction(i) => format!(
            "t={:6.2}-{:.2}s bodies {:?} interaction {:?} ({:.2})",
            i.start_t, i.end_t, i.bodies, i.label, i.confidence
        ),
        ServerMessage::Error(e) => format!(
            "error {}: {} (seq {:?})",
            e.error.code.as_str(),
            e.error.message,
            e.seq
        ),
        ServerMessage::Dropped(d) => format!("dropped {} {} ({:?})", d.count, d.what, d.reason),
        ServerMessage::Pong(p) => format!("pong {}", p.nonce),
        ServerMessage::Levelled(l) => format!(
            "t={:6.2}s {}: the frames' up is {:.1}° off y ({:.2}, {:.2}, {:.2})",
            l.t,
            if l.turned {
                "levelled"
            } else {
                "level again, passed as sent"
            },
            l.tilt_deg,
            l.up[0],
            l.up[1],
            l.up[2]
        ),
    }
}

pub fn default_options(url: &str, token: &str, speed: f64) -> StreamOptions {
    StreamOptions {
        url: url.to_string(),
        token: token.to_string(),
        speed,
        posture_every_frame: false,
        max_retries: 10,
        backoff: Backoff::new(Duration::from_millis(200), Duration::from_secs(10), 1),
        linger_s: 1.5,
        fall_answer: None,
    }
}
