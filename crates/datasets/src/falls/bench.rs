//! The fall benchmark: falls of every [`FallKind`] synthesised from real frames, per source of
//! frames (a dataset's subjects), through a detector; and the choice of the geometric rule's
//! thresholds on training subjects only.
//!
//! Sources: MSRDailyActivity3D (standing: the end of `stand up`; walking: `walk`; sitting:
//! `sit still`; lying: the end of `lie down on sofa`), CAD-60 (standing: the standing
//! activities; walking: the same, it has no walking; sitting: `talking on couch`, `working on
//! computer`) and UTD-MHAD (standing: the first second of the arm actions; walking: `walking
//! in place`; sitting: the end of `stand to sit`). CAD-60 and UTD-MHAD have nobody lying: their
//! falls land in MSRDailyActivity3D test subjects' lying frames, converted to their skeleton.

use super::{detect_one_seen_by, Playback, PostureNet};
use crate::dataset::{Dataset, Recording};
use carebridge_har::fall::{FallEvent, FallSettings, GeometricParams};
use carebridge_har::synth::{synthesize_kind, FallKind, FallSources, FallSynthParams, Start};
use carebridge_har::{Skeleton, SkeletonModel};
use serde::{Deserialize, Serialize};

/// A warning later than this after the impact counts as missed (the target); for a fall
/// not seen as one ([`FallKind::seen_falling`]), later than this after `still_down_s` on the
/// floor.
pub const WARN_WITHIN_S: f64 = 2.0;

/// The latest a fall of `kind` may be warned after its impact, under `settings`.
pub fn deadline_s(kind: FallKind, settings: &FallSettings) -> f64 {
    if kind.seen_falling() {
        WARN_WITHIN_S
    } else {
        settings.geometric.still_down_s + WARN_WITHIN_S
    }
}

/// Real clips to build falls from, in one skeleton model.
#[derive(Debug, Clone, Default)]
pub struct FallClips {
    /// A name for the table.
    pub name: String,
    /// Frame rate of the clips.
    pub fps: f64,
    /// Standing still.
    pub standing: Vec<Vec<Skeleton>>,
    /// Walking.
    pub walking: Vec<Vec<Skeleton>>,
    /// Sitting.
    pub sitting: Vec<Vec<Skeleton>>,
    /// Lying.
    pub lying: Vec<Vec<Skeleton>>,
}

fn slice(r: &Recording, from: f64, to: f64) -> Vec<Skeleton> {
    let n = r.frames();
    let (a, b) = (
        ((from * n as f64) as usize).min(n),
        ((to * n as f64).ceil() as usize).min(n),
    );
    r.bodies[0][a..b].to_vec()
}

fn of<'a>(
    ds: &'a Dataset,
    subjects: &'a [&str],
    labels: &'a [&str],
) -> impl Iterator<Item = &'a Recording> {
    ds.recordings.iter().filter(move |r| {
        (subjects.is_empty() || subjects.contains(&r.subject.as_str()))
            && labels.contains(&r.label.as_str())
    })
}

impl FallClips {
    /// MSRDailyActivity3D's clips of `subjects`.
    pub fn msr(msr: &Dataset, subjects: &[&str], name: &str) -> Self {
        let clips = |labels: &[&str], from: f64, to: f64| {
            of(msr, subjects, labels)
                .map(|r| slice(r, from, to))
                .filter(|c| c.len() >= 2)
                .collect::<Vec<_>>()
        };
        Self {
            name: name.into(),
            fps: msr.fps,
            standing: clips(&["stand up"], 0.8, 1.0),
            walking: clips(&["walk"], 0.0, 0.5),
            sitting: clips(&["sit still"], 0.2, 0.8),
            lying: clips(&["lie down on sofa"], 0.85, 1.0),
        }
    }

    /// CAD-60's clips (every subject: no model trains on CAD-60), landing in `lying`.
    pub fn cad60(cad: &Dataset, lying: &[Vec<Skeleton>]) -> Self {
        let standing: Vec<Vec<Skeleton>> = of(
            cad,
            &[],
            &[
                "brushing teeth",
                "rinsing mouth with water",
                "cooking (chopping)",
                "cooking (stirring)",
                "writing on whiteboard",
                "wearing contact lenses",
            ],
        )
        .map(|r| slice(r, 0.3, 0.4))
        .filter(|c| c.len() >= 2)
        .collect();
        Self {
            name: "CAD-60".into(),
            fps: cad.fps,
            walking: standing.clone(),
            standing,
            sitting: of(cad, &[], &["talking on couch", "working on computer"])
                .map(|r| slice(r, 0.3, 0.4))
                .filter(|c| c.len() >= 2)
                .collect(),
            lying: convert(lying, cad.skeleton_model),
        }
    }

    /// UTD-MHAD's clips (every subject: no model trains on it), landing in `lying`.
    pub fn utd(utd: &Dataset, lying: &[Vec<Skeleton>]) -> Self {
        let arm_actions: Vec<&Recording> = utd
            .recordings
            .iter()
            .filter(|r| {
                r.extra
                    .get("action_id")
                    .and_then(|a| a.parse::<u32>().ok())
                    .is_some_and(|a| (1..=21).contains(&a))
            })
            .collect();
        let first_second = |r: &Recording| {
            let n = (r.fps(utd.fps).round() as usize).min(r.frames());
            r.bodies[0][..n].to_vec()
        };
        Self {
            name: "UTD-MHAD".into(),
            fps: utd.fps,
            standing: arm_actions
                .iter()
                .step_by(4)
                .map(|r| first_second(r))
                .filter(|c| c.len() >= 2)
                .collect(),
            walking: of(utd, &[], &["walking in place"])
                .map(|r| r.bodies[0].clone())
                .collect(),
            sitting: of(utd, &[], &["stand to sit"])
                .map(|r| slice(r, 0.8, 1.0))
                .filter(|c| c.len() >= 2)
                .collect(),
            lying: convert(lying, utd.skeleton_model),
        }
    }
}

fn convert(clips: &[Vec<Skeleton>], model: SkeletonModel) -> Vec<Vec<Skeleton>> {
    clips
        .iter()
        .map(|c| c.iter().map(|s| s.convert(model)).collect())
        .collect()
}

/// One kind's falls through one rule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KindResult {
    /// The kind.
    pub kind: FallKind,
    /// Falls synthesised.
    pub falls: usize,
    /// Warned within [`deadline_s`] of the impact.
    pub warned_in_time: usize,
    /// Warned at all.
    pub warned: usize,
    /// Mean and longest seconds from the impact to the warning (of those warned; negative: the
    /// warning came before the body reached the floor).
    pub mean_latency_s: f64,
    /// Longest.
    pub max_latency_s: f64,
    /// Escalated to an emergency.
    pub emergencies: usize,
}

/// Synthesise `per_kind` falls of each of `kinds` from `clips` and run them through `settings`,
/// each fall played as `playback` says (at the clips' own rate or one frame in N, the frames
/// keeping their times; from the clips' camera or a tilted one). A kind's falls take the same
/// seeds whichever other kinds run. A camera that has watched people first learns its up from
/// the source's standing, walking and sitting clips.
pub fn run_kinds(
    clips: &FallClips,
    kinds: &[FallKind],
    net: PostureNet<'_>,
    settings: FallSettings,
    per_kind: usize,
    seed: u64,
    playback: Playback,
) -> Vec<KindResult> {
    let up = playback.starting_up(
        clips
            .standing
            .iter()
            .chain(&clips.walking)
            .chain(&clips.sitting)
            .flatten(),
    );
    kinds
        .iter()
        .map(|&kind| {
            let k = FallKind::ALL.iter().position(|&a| a == kind).unwrap_or(0);
            let before = match kind.starts_from() {
                Start::Standing => &clips.standing,
                Start::Walking => &clips.walking,
                Start::Sitting => &clips.sitting,
            };
            let mut latencies = Vec::new();
            let (mut falls, mut in_time, mut emergencies) = (0, 0, 0);
            for i in 0..per_kind {
                let (Some(b), Some(l)) = (
                    before.get(i % before.len().max(1)),
                    clips.lying.get((i * 7 + k) % clips.lying.len().max(1)),
                ) else {
                    break;
                };
                let sitting = clips
                    .sitting
                    .get(i % clips.sitting.len().max(1))
                    .map(Vec::as_slice)
                    .unwrap_or(&[]);
                let params = FallSynthParams {
                    fps: clips.fps,
                    ..FallSynthParams::default()
                };
                let Ok(fall) = synthesize_kind(
                    kind,
                    FallSources {
                        before: b,
                        sitting,
                        lying: l,
                    },
                    &params,
                    seed + (k * 1000 + i) as u64,
                ) else {
                    continue;
                };
                falls += 1;
                let events = detect_one_seen_by(
                    net,
                    settings,
                    up.clone(),
                    fall.frames.into_iter().step_by(playback.step()).map(|f| {
                        let seen = f.skeleton.map(|s| playback.view_owned(s));
                        (f.t, seen, f.legs_tracked)
                    }),
                );
                if let Some((at, _)) = events
                    .iter()
                    .find(|(_, e)| matches!(e, FallEvent::Warning { .. }))
                {
                    let latency = at - fall.impact_s;
                    latencies.push(latency);
                    if latency <= deadline_s(kind, &settings) {
                        in_time += 1;
                    }
                }
                if events
                    .iter()
                    .any(|(_, e)| matches!(e, FallEvent::Emergency { .. }))
                {
                    emergencies += 1;
                }
            }
            KindResult {
                kind,
                falls,
                warned_in_time: in_time,
                warned: latencies.len(),
                mean_latency_s: latencies.iter().sum::<f64>() / latencies.len().max(1) as f64,
                max_latency_s: if latencies.is_empty() {
                    0.0
                } else {
                    latencies.iter().copied().fold(f64::NEG_INFINITY, f64::max)
                },
                emergencies,
            }
        })
        .collect()
}

/// One candidate of the threshold selection, scored on training subjects.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    /// The thresholds.
    pub params: GeometricParams,
    /// Training falls warned in time, of all.
    pub warned_in_time: usize,
    /// Training falls.
    pub falls: usize,
    /// False warnings on the training subjects' real recordings.
    pub false_warnings: usize,
}

/// The grid the selection searches: the thresholds that decide "down", "up" and "sudden".
pub fn grid() -> Vec<GeometricParams> {
    let base = GeometricParams::default();
    let mut out = Vec::new();
    for down_core_m in [0.25, 0.3, 0.35, 0.4] {
        for down_head_m in [0.5, 0.6, 0.7] {
            for up_head_m in [0.7, 0.8, 0.9, 1.0] {
                for fast_descent_mps in [0.8, 1.0, 1.3] {
                    for slow_margin_m in [0.05, 0.1] {
                        out.push(GeometricParams {
                            down_core_m,
                            down_head_m,
                            up_head_m,
                            fast_descent_mps,
                            slow_margin_m,
                            ..base
                        });
                    }
                }
            }
        }
    }
    out
}

/// Distance of a candidate from the defaults (the prior), in grid steps: ties go to the closest.
fn distance(p: &GeometricParams) -> f64 {
    let d = GeometricParams::default();
    ((p.down_core_m - d.down_core_m) / 0.05).abs()
        + ((p.down_head_m - d.down_head_m) / 0.1).abs()
        + ((p.up_head_m - d.up_head_m) / 0.1).abs()
        + ((p.fast_descent_mps - d.fast_descent_mps) / 0.25).abs()
        + ((p.slow_margin_m - d.slow_margin_m) / 0.05).abs()
}

/// Choose the geometric thresholds on training subjects only: the most training falls warned in
/// time with no false warning on the training subjects' real recordings (any false warning
/// costs more than every fall caught), ties to the candidate closest to the defaults.
/// `score(params)` gives (warned in time, falls, false warnings) on the training data.
pub fn select(
    candidates: Vec<GeometricParams>,
    mut score: impl FnMut(&GeometricParams) -> (usize, usize, usize),
) -> (GeometricParams, Vec<Candidate>) {
    let scored: Vec<Candidate> = candidates
        .into_iter()
        .map(|params| {
            let (warned_in_time, falls, false_warnings) = score(&params);
            Candidate {
                params,
                warned_in_time,
                falls,
                false_warnings,
            }
        })
        .collect();
    let key = |c: &Candidate| {
        (
            c.false_warnings == 0,
            c.warned_in_time as i64 - c.false_warnings as i64 * 1000,
        )
    };
    let best = scored
        .iter()
        .max_by(|a, b| {
            key(a)
                .cmp(&key(b))
                .then(distance(&b.params).total_cmp(&distance(&a.params)))
        })
        .map(|c| c.params)
        .unwrap_or_default();
    (best, scored)
}
