//! The posture net's own fall checks (`eval --task posture`, per net variant): falls from
//! walking synthesised from subjects the net never trained on must raise a warning, then an
//! emergency; real lie-down-on-sofa, sit-down and stand-up sequences must not. And the one
//! detected fall the demo and the end-to-end tests replay.

use super::{detect_one, PostureNet};
use crate::dataset::Dataset;
use carebridge_har::fall::{FallEvent, FallSettings};
use carebridge_har::synth::{synthesize_fall, FallSynthParams};
use carebridge_har::Skeleton;
use serde::{Deserialize, Serialize};

/// Activities whose real recordings must not raise a warning.
pub const NOT_FALLS: [&str; 3] = ["lie down on sofa", "sit down", "stand up"];

/// One real recording run through the detector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RealRun {
    /// Recording id.
    pub id: String,
    /// Its activity.
    pub activity: String,
    /// Whether it raised a warning (a false alarm).
    pub warned: bool,
}

/// The outcome of the fall checks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FallReport {
    /// Synthesised falls.
    pub synthetic: usize,
    /// Of those, how many raised a warning.
    pub warned: usize,
    /// Of those, how many escalated to an emergency.
    pub emergencies: usize,
    /// Mean seconds from the start of the fall to the warning.
    pub mean_latency_s: f64,
    /// Longest seconds from the start of the fall to the warning.
    pub max_latency_s: f64,
    /// Real recordings that are not falls.
    pub real: Vec<RealRun>,
    /// How many of them raised a warning.
    pub false_warnings: usize,
}

/// Run a timed pose sequence (every joint tracked) through the posture net and a fall detector.
pub fn detect(
    net: PostureNet<'_>,
    settings: FallSettings,
    frames: &[(f64, Skeleton)],
) -> Vec<FallEvent> {
    detect_one(
        net,
        settings,
        frames.iter().map(|(t, s)| (*t, Some(s.clone()), true)),
    )
    .into_iter()
    .map(|(_, e)| e)
    .collect()
}

/// Synthesise `n` falls from the recordings of `subjects` and run every real recording of
/// [`NOT_FALLS`] through the detector.
pub fn evaluate(
    msr: &Dataset,
    net: PostureNet<'_>,
    settings: FallSettings,
    subjects: &[&str],
    n: usize,
    seed: u64,
) -> FallReport {
    let of = |label: &str| {
        msr.recordings
            .iter()
            .filter(move |r| r.label == label && subjects.contains(&r.subject.as_str()))
            .collect::<Vec<_>>()
    };
    let walks = of("walk");
    let lies = of("lie down on sofa");
    let mut latencies = Vec::new();
    let (mut warned, mut emergencies, mut made) = (0, 0, 0);
    for i in 0..n {
        let (Some(w), Some(l)) = (
            walks.get(i % walks.len().max(1)),
            lies.get(i % lies.len().max(1)),
        ) else {
            break;
        };
        let standing = &w.bodies[0][..w.frames().min(90)];
        let lying_from = l.frames() * 85 / 100;
        let lying = &l.bodies[0][lying_from..];
        let Ok(fall) = synthesize_fall(
            standing,
            lying,
            &FallSynthParams::default(),
            seed + i as u64,
        ) else {
            continue;
        };
        made += 1;
        let events = detect(net, settings, &fall.frames);
        if let Some(FallEvent::Warning { t, .. }) = events
            .iter()
            .find(|e| matches!(e, FallEvent::Warning { .. }))
        {
            warned += 1;
            latencies.push(t - fall.fall_start_s);
        }
        if events
            .iter()
            .any(|e| matches!(e, FallEvent::Emergency { .. }))
        {
            emergencies += 1;
        }
    }
    let mut real = Vec::new();
    for r in msr
        .recordings
        .iter()
        .filter(|r| NOT_FALLS.contains(&r.label.as_str()))
    {
        let frames: Vec<(f64, Skeleton)> = r.bodies[0]
            .iter()
            .enumerate()
            .map(|(i, s)| (i as f64 / msr.fps, s.clone()))
            .collect();
        let events = detect(net, settings, &frames);
        real.push(RealRun {
            id: r.id.clone(),
            activity: r.label.clone(),
            warned: events
                .iter()
                .any(|e| matches!(e, FallEvent::Warning { .. })),
        });
    }
    FallReport {
        synthetic: made,
        warned,
        emergencies,
        mean_latency_s: latencies.iter().sum::<f64>() / latencies.len().max(1) as f64,
        max_latency_s: latencies.iter().cloned().fold(0.0, f64::max),
        false_warnings: real.iter().filter(|r| r.warned).count(),
        real,
    }
}

/// A fall synthesised from real MSRDailyActivity3D frames (a `walk` recording's standing, a
/// `lie down on sofa` recording's end) that `clf` itself detects as a warning and then an
/// emergency under the default settings: the fall the demo and the end-to-end tests replay. Tries the recording pairs in
/// order, each with its index as the seed; `None` if no pair gives a detected fall.
pub fn detected_fall(
    msr: &Dataset,
    clf: &carebridge_har::posture::PostureClassifier,
) -> Option<Vec<(f64, Skeleton)>> {
    let net = PostureNet {
        clf,
        model: msr.skeleton_model,
    };
    let walks = msr.recordings.iter().filter(|r| r.label == "walk");
    let lies = msr
        .recordings
        .iter()
        .filter(|r| r.label == "lie down on sofa");
    for (seed, (w, l)) in walks.zip(lies).enumerate() {
        let standing = &w.bodies[0][..w.frames().min(90)];
        let lying = &l.bodies[0][l.frames() * 85 / 100..];
        let params = FallSynthParams {
            lying_s: 12.0,
            ..Default::default()
        };
        let Ok(f) = synthesize_fall(standing, lying, &params, seed as u64) else {
            continue;
        };
        let events = detect(net, FallSettings::default(), &f.frames);
        let warned = events
            .iter()
            .any(|e| matches!(e, FallEvent::Warning { .. }));
        let escalated = events
            .iter()
            .any(|e| matches!(e, FallEvent::Emergency { .. }));
        if warned && escalated {
            return Some(f.frames);
        }
    }
    None
}
