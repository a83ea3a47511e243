//! The whole fall evaluation (`carebridge eval --task falls`): thresholds chosen on training
//! subjects, then both rules on falls of every kind from people, rooms and sensors the choice
//! never saw, and on every real recording in which nobody falls (written out by
//! [`super::written`]).

use super::bench::{grid, run_kinds, select, Candidate, FallClips, KindResult};
use super::real::{negatives, RealNegatives};
use super::{Playback, PostureNet};
use crate::dataset::Dataset;
use carebridge_har::fall::{FallRule, FallSettings, GeometricParams};
use carebridge_har::synth::FallKind;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// MSRDailyActivity3D subjects the thresholds are chosen on (the posture net's training
/// subjects too).
pub const TRAIN_SUBJECTS: [&str; 5] = ["s01", "s02", "s03", "s04", "s05"];
/// The MSRDailyActivity3D subjects falls are tested on.
pub const TEST_SUBJECTS: [&str; 5] = ["s06", "s07", "s08", "s09", "s10"];

/// The datasets the evaluation reads.
#[derive(Debug, Clone, Copy)]
pub struct FallData<'a> {
    /// MSRDailyActivity3D.
    pub msr: &'a Dataset,
    /// CAD-60.
    pub cad60: &'a Dataset,
    /// SBU Kinect Interaction.
    pub sbu: &'a Dataset,
    /// UTD-MHAD.
    pub utd: &'a Dataset,
}

/// One rule's results on one source of falls.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SourceResult {
    /// Where the frames came from.
    pub source: String,
    /// Per kind.
    pub kinds: Vec<KindResult>,
}

/// One rule's results.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RuleResult {
    /// The rule.
    pub rule: FallRule,
    /// Synthesised falls, per source.
    pub sources: Vec<SourceResult>,
    /// Real recordings with no fall, per dataset.
    pub real: Vec<RealNegatives>,
}

/// The evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FallEvaluation {
    /// The command that produced it.
    pub command: String,
    /// Seed of the synthesis.
    pub seed: u64,
    /// Falls per kind and source.
    pub per_kind: usize,
    /// The geometric thresholds chosen on the training subjects.
    pub selected: GeometricParams,
    /// Every candidate of the choice, with its training score.
    pub candidates: Vec<Candidate>,
    /// Both rules.
    pub rules: Vec<RuleResult>,
    /// The geometric rule with the chosen thresholds on the same test falls played at a lower
    /// frame rate (one frame in 2 and in 3), as from a tracker that slowed down.
    #[serde(default)]
    pub lower_rates: Vec<RateResult>,
    /// The geometric rule with the chosen thresholds on the same test falls and real recordings
    /// seen by a camera pitched further down whose frame nobody levelled.
    #[serde(default)]
    pub unlevelled: Vec<TiltResult>,
}

/// The test falls of every source and the real recordings seen from a camera pitched
/// `tilt_deg` further down than the recordings', its frame not levelled, through the geometric
/// rule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TiltResult {
    /// Degrees the camera is pitched further down.
    pub tilt_deg: f64,
    /// The camera had watched the same people stand and walk first: its up estimate had decided
    /// (and levelled the frame) before the falls and recordings were played.
    #[serde(default)]
    pub up_learnt_first: bool,
    /// The camera's record said it was pitched this much further (levelled since, a stale
    /// record: [`LEVELLED_SINCE_DEG`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recorded_tilt_deg: Option<f64>,
    /// Per source.
    pub sources: Vec<SourceResult>,
    /// The real recordings with no fall, per dataset.
    pub real: Vec<RealNegatives>,
}

/// The tilts, in degrees, of a camera whose frame is not levelled that the test falls and real
/// recordings are also played from, each to a fresh camera (`false`) and to one that has
/// watched the same people first (`true`); at 0° only the latter (the fresh one is the rule's
/// own row): what levelling the datasets' own cameras does.
pub const UNLEVELLED_RUNS: [(f64, bool); 5] = [
    (0.0, true),
    (10.0, false),
    (10.0, true),
    (20.0, false),
    (20.0, true),
];

/// A camera found this much off level once and levelled since: its robot's next session starts
/// from the stale record, played as one more unlevelled run (at 0°).
pub const LEVELLED_SINCE_DEG: f64 = 20.0;

/// The test falls of every source at one frame in `keep_every`, through the geometric rule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RateResult {
    /// One frame kept in this many.
    pub keep_every: usize,
    /// The frame rate the falls were played at (MSR's and CAD-60's 30 fps over `keep_every`).
    pub fps: f64,
    /// Per source.
    pub sources: Vec<SourceResult>,
    /// The real recordings with no fall at the same rate, per dataset.
    #[serde(default)]
    pub real: Vec<RealNegatives>,
}

/// The frame rates, as one frame kept in N, that the test falls are also played at.
pub const LOWER_RATES: [usize; 2] = [2, 3];

/// Run it: choose the thresholds on MSRDailyActivity3D's training subjects (their falls and
/// their real recordings), then test both rules. `progress` hears of each step.
pub fn evaluate(
    data: FallData<'_>,
    net: PostureNet<'_>,
    per_kind: usize,
    seed: u64,
    command: &str,
    progress: &(dyn Fn(&str) + Sync),
) -> FallEvaluation {
    let train = FallClips::msr(data.msr, &TRAIN_SUBJECTS, "MSR s01-s05");
    let train_per_kind = per_kind.div_ceil(2).max(1);
    // the falls seen as falls: the grid's thresholds are about seeing them
    let seen: Vec<FallKind> = FallKind::ALL
        .into_iter()
        .filter(|k| k.seen_falling())
        .collect();
    progress(&format!(
        "choosing thresholds on training subjects: {} candidates",
        grid().len()
    ));
    let scored: Vec<(GeometricParams, (usize, usize, usize))> = grid()
        .into_par_iter()
        .map(|params| {
            let settings = FallSettings {
                rule: FallRule::Geometric,
                geometric: params,
                ..FallSettings::default()
            };
            let kinds = run_kinds(
                &train,
                &seen,
                net,
                settings,
                train_per_kind,
                seed ^ 0x7a11,
                Playback::AS_RECORDED,
            );
            let falls = kinds.iter().map(|k| k.falls).sum();
            let in_time = kinds.iter().map(|k| k.warned_in_time).sum();
            let neg = negatives(
                data.msr,
                net,
                settings,
                |r| TRAIN_SUBJECTS.contains(&r.subject.as_str()),
                Playback::AS_RECORDED,
            );
            (params, (in_time, falls, neg.false_warnings))
        })
        .collect();
    let (selected, candidates) = select(scored.iter().map(|(p, _)| *p).collect(), |p| {
        scored
            .iter()
            .find(|(q, _)| q == p)
            .map(|(_, s)| *s)
            .unwrap_or_default()
    });
    let msr_lying = FallClips::msr(data.msr, &TEST_SUBJECTS, "").lying;
    let sources = [
        FallClips::msr(data.msr, &TEST_SUBJECTS, "MSR s06-s10"),
        FallClips::cad60(data.cad60, &msr_lying),
        FallClips::utd(data.utd, &msr_lying),
    ];
    let settings_of = |rule| FallSettings {
        rule,
        geometric: selected,
        ..FallSettings::default()
    };
    // the test falls of every source and the real recordings, played as `playback` says
    let play = |settings: FallSettings, playback: Playback| {
        let falls: Vec<SourceResult> = sources
            .par_iter()
            .map(|clips| SourceResult {
                source: clips.name.clone(),
                kinds: run_kinds(
                    clips,
                    &FallKind::ALL,
                    net,
                    settings,
                    per_kind,
                    seed,
                    playback,
                ),
            })
            .collect();
        let real: Vec<RealNegatives> = [data.msr, data.cad60, data.sbu, data.utd]
            .par_iter()
            .map(|ds| negatives(ds, net, settings, |_| true, playback))
            .collect();
        (falls, real)
    };
    let rules = [FallRule::Geometric, FallRule::Thesis]
        .into_iter()
        .map(|rule| {
            progress(&format!(
                "{}: synthesised falls and real recordings",
                rule.name()
            ));
            let (sources, real) = play(settings_of(rule), Playback::AS_RECORDED);
            RuleResult {
                rule,
                sources,
                real,
            }
        })
        .collect();
    let lower_rates = LOWER_RATES
        .into_iter()
        .map(|keep_every| {
            progress(&format!("geometric: one frame in {keep_every}"));
            let (sources_played, real) = play(
                settings_of(FallRule::Geometric),
                Playback::keeping(keep_every),
            );
            RateResult {
                keep_every,
                fps: sources.first().map_or(0.0, |c| c.fps) / keep_every as f64,
                sources: sources_played,
                real,
            }
        })
        .collect();
    let unlevelled = UNLEVELLED_RUNS
        .into_iter()
        .map(|(tilt_deg, up_learnt_first)| (tilt_deg, up_learnt_first, None))
        .chain([(0.0, false, Some(LEVELLED_SINCE_DEG))])
        .map(|(tilt_deg, up_learnt_first, recorded_tilt_deg)| {
            progress(&format!(
                "geometric: a camera {tilt_deg}° off level{}",
                match (up_learnt_first, recorded_tilt_deg) {
                    (_, Some(d)) => format!(", recorded {d}° off before it was levelled"),
                    (true, None) => ", that has watched the people before".into(),
                    (false, None) => String::new(),
                }
            ));
            let playback = Playback {
                up_learnt_first,
                recorded_tilt_deg,
                ..Playback::tilted(tilt_deg)
            };
            let (sources, real) = play(settings_of(FallRule::Geometric), playback);
            TiltResult {
                tilt_deg,
                up_learnt_first,
                recorded_tilt_deg,
                sources,
                real,
            }
        })
        .collect();
    FallEvaluation {
        command: command.into(),
        seed,
        per_kind,
        selected,
        candidates,
        rules,
        lower_rates,
        unlevelled,
    }
}

impl FallEvaluation {
    /// The results of one rule.
    pub fn rule(&self, rule: FallRule) -> Option<&RuleResult> {
        self.rules.iter().find(|r| r.rule == rule)
    }
}
