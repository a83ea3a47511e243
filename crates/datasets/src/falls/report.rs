//! The whole fall evaluation (`carebridge eval --task falls`): thresholds chosen on training
//! subjects, then both rules on falls of every kind from people, rooms and sensors the choice
//! never saw, and on every real recording in which nobody falls; written as report.md,
//! report.json and a chart.

use super::bench::{grid, run_kinds, select, Candidate, FallClips, KindResult, WARN_WITHIN_S};
use super::real::{negatives, RealNegatives};
use super::{Playback, PostureNet};
use crate::dataset::Dataset;
use crate::error::Result;
use carebridge_har::fall::{FallRule, FallSettings, GeometricParams};
use carebridge_har::synth::FallKind;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::Path;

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
    /// Per source.
    pub sources: Vec<SourceResult>,
    /// The real recordings with no fall, per dataset.
    pub real: Vec<RealNegatives>,
}

/// The tilts, in degrees, of a camera whose frame is not levelled that the test falls and real
/// recordings are also played from.
pub const UNLEVELLED_TILTS_DEG: [f64; 2] = [10.0, 20.0];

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
    let unlevelled = UNLEVELLED_TILTS_DEG
        .into_iter()
        .map(|tilt_deg| {
            progress(&format!("geometric: a camera {tilt_deg}° off level"));
            let (sources, real) =
                play(settings_of(FallRule::Geometric), Playback::tilted(tilt_deg));
            TiltResult {
                tilt_deg,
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

/// Falls warned in time, falls, and the weakest kind (`name warned/total`) of `kinds`.
fn tally(kinds: &[KindResult]) -> (usize, usize, String) {
    let (w, n) = kinds
        .iter()
        .fold((0, 0), |(w, n), k| (w + k.warned_in_time, n + k.falls));
    let weakest = kinds
        .iter()
        .min_by(|a, b| pct(a.warned_in_time, a.falls).total_cmp(&pct(b.warned_in_time, b.falls)))
        .map(|k| format!("{} {}/{}", k.kind.name(), k.warned_in_time, k.falls))
        .unwrap_or_default();
    (w, n, weakest)
}

/// One row of a variant table: falls warned in time of all (with the weakest kind) and false
/// warnings in the hours of real recordings.
fn variant_row(md: &mut String, head: &str, sources: &[SourceResult], real: &[RealNegatives]) {
    let false_warnings: usize = real.iter().map(|n| n.false_warnings).sum();
    let hours: f64 = real.iter().map(|n| n.hours).sum();
    let (w, n, weakest) = tally(&kinds_summed(sources));
    let _ = writeln!(
        md,
        "| {head} | {w}/{n} ({:.1} %) | {weakest} | {false_warnings} ({hours:.2} h) |",
        pct(w, n)
    );
}

/// The table of the test falls at lower frame rates beside the clips' own rate.
fn lower_rates_table(md: &mut String, e: &FallEvaluation) {
    let Some(own) = e.rule(FallRule::Geometric) else {
        return;
    };
    if e.lower_rates.is_empty() {
        return;
    }
    let _ = writeln!(
        md,
        "\n## At lower frame rates (geometric rule, the chosen thresholds, the same falls)\n\n\
         Each fall, and each real recording in which nobody falls, played at one frame in N, \
         the frames keeping their times.\n\n\
         | frames kept | rate | warned in time / total | weakest kind | false warnings (hours) |\n\
         |---|---|---|---|---|"
    );
    let own_fps = e
        .lower_rates
        .first()
        .map_or(0.0, |r| r.fps * r.keep_every as f64);
    variant_row(
        md,
        &format!("1 in 1 | {own_fps:.0} fps"),
        &own.sources,
        &own.real,
    );
    for r in &e.lower_rates {
        let head = format!("1 in {} | {:.0} fps", r.keep_every, r.fps);
        variant_row(md, &head, &r.sources, &r.real);
    }
}

/// The table of the test falls and real recordings from a camera whose frame is not levelled.
fn unlevelled_table(md: &mut String, e: &FallEvaluation) {
    let Some(own) = e.rule(FallRule::Geometric) else {
        return;
    };
    if e.unlevelled.is_empty() {
        return;
    }
    let _ = writeln!(
        md,
        "\n## From a camera that is not levelled (geometric rule, the chosen thresholds, the same \
         falls)\n\n\
         Each fall, and each real recording in which nobody falls, seen by a camera pitched \
         further down than the recording's, sent in the camera's own frame instead of a \
         gravity-aligned one (what a robot that does not level its camera sends).\n\n\
         | camera pitched further down | warned in time / total | weakest kind | false warnings \
         (hours) |\n|---|---|---|---|"
    );
    variant_row(md, "0° (as recorded)", &own.sources, &own.real);
    for r in &e.unlevelled {
        variant_row(md, &format!("{:.0}°", r.tilt_deg), &r.sources, &r.real);
    }
}

/// Per kind, summed over the sources.
pub fn by_kind(r: &RuleResult) -> Vec<KindResult> {
    kinds_summed(&r.sources)
}

/// Per kind, summed over `sources`.
fn kinds_summed(sources: &[SourceResult]) -> Vec<KindResult> {
    let mut out: Vec<KindResult> = Vec::new();
    for s in sources {
        for k in &s.kinds {
            match out.iter_mut().find(|o| o.kind == k.kind) {
                Some(o) => {
                    let (n0, n1) = (o.warned as f64, k.warned as f64);
                    if n0 + n1 > 0.0 {
                        o.mean_latency_s =
                            (o.mean_latency_s * n0 + k.mean_latency_s * n1) / (n0 + n1);
                    }
                    if k.warned > 0 {
                        o.max_latency_s = if o.warned > 0 {
                            o.max_latency_s.max(k.max_latency_s)
                        } else {
                            k.max_latency_s
                        };
                    }
                    o.falls += k.falls;
                    o.warned += k.warned;
                    o.warned_in_time += k.warned_in_time;
                    o.emergencies += k.emergencies;
                }
                None => out.push(k.clone()),
            }
        }
    }
    out
}

fn pct(a: usize, b: usize) -> f64 {
    if b == 0 {
        0.0
    } else {
        100.0 * a as f64 / b as f64
    }
}

/// The report as markdown.
pub fn markdown(e: &FallEvaluation) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# Fall detection\n\nCommand: `{}`\n", e.command);
    let _ = writeln!(
        md,
        "Geometric thresholds chosen on MSRDailyActivity3D s01-s05 ({} candidates; their falls and \
         their real recordings): down when the trunk's mean height is below {:.2} m and the head \
         below {:.2} m; up when the head is above {:.2} m; sudden above {:.1} m/s. Set, not \
         chosen: seated on the floor when the pelvis is below {:.2} m; down {:.0} s with no fall \
         seen warns.\n",
        e.candidates.len(),
        e.selected.down_core_m,
        e.selected.down_head_m,
        e.selected.up_head_m,
        e.selected.fast_descent_mps,
        e.selected.floor_seat_m,
        e.selected.still_down_s,
    );
    let _ = writeln!(
        md,
        "## Synthesised falls, per kind (all sources: MSR s06-s10, CAD-60, UTD-MHAD; {} per kind and source)\n",
        e.per_kind
    );
    let _ = writeln!(md, "| kind | geometric: warned ≤ {WARN_WITHIN_S:.0} s / total | latency from impact mean / max (s) | emergency | thesis: warned ≤ {WARN_WITHIN_S:.0} s / total | latency mean / max (s) | emergency |\n|---|---|---|---|---|---|---|");
    let geo = e.rule(FallRule::Geometric).map(by_kind).unwrap_or_default();
    let the = e.rule(FallRule::Thesis).map(by_kind).unwrap_or_default();
    for g in &geo {
        let t = the.iter().find(|t| t.kind == g.kind);
        let cell = |k: &KindResult| {
            format!(
                "{}/{} ({:.0} %) | {:.2} / {:.2} | {}/{}",
                k.warned_in_time,
                k.falls,
                pct(k.warned_in_time, k.falls),
                k.mean_latency_s,
                k.max_latency_s,
                k.emergencies,
                k.falls
            )
        };
        let _ = writeln!(
            md,
            "| {}{} | {} | {} |",
            g.kind.name(),
            if g.kind.seen_falling() { "" } else { " *" },
            cell(g),
            t.map(cell).unwrap_or_else(|| "- | - | -".into())
        );
    }
    let _ = writeln!(
        md,
        "\n\\* not seen as a fall (a slow slide to sitting on the floor; a fall out of view, the \
         body found lying): warned for being down {:.0} s (`still_down_s`), so in time means within \
         {WARN_WITHIN_S:.0} s of that; the latency is from reaching the floor (from being found).",
        e.selected.still_down_s
    );
    let _ = writeln!(md, "\n## Per source of frames\n");
    let _ = writeln!(
        md,
        "| rule | source | warned ≤ {WARN_WITHIN_S:.0} s / total | worst kind |\n|---|---|---|---|"
    );
    for r in &e.rules {
        for s in &r.sources {
            let (w, n, worst) = tally(&s.kinds);
            let _ = writeln!(
                md,
                "| {} | {} | {w}/{n} ({:.1} %) | {worst} |",
                r.rule.name(),
                s.source,
                pct(w, n)
            );
        }
    }
    lower_rates_table(&mut md, e);
    unlevelled_table(&mut md, e);
    let _ = writeln!(md, "\n## Real recordings in which nobody falls\n");
    let _ = writeln!(md, "| rule | dataset | recordings (bodies) | hours | false warnings | per hour | which | longest down (s) |\n|---|---|---|---|---|---|---|---|");
    for r in &e.rules {
        let (mut hours, mut fw) = (0.0, 0);
        for n in &r.real {
            hours += n.hours;
            fw += n.false_warnings;
            let which: Vec<String> = n
                .warned
                .iter()
                .take(6)
                .map(|(id, label)| format!("{id} ({label})"))
                .collect();
            // the thesis's rule has no down state
            let longest = match (&n.longest_down, r.rule) {
                (_, FallRule::Thesis) => String::new(),
                (Some((id, label)), _) => format!("{:.1} ({id}, {label})", n.longest_down_s),
                (None, _) => "0".into(),
            };
            let _ = writeln!(
                md,
                "| {} | {} | {} ({}) | {:.2} | {} | {:.2} | {} | {longest} |",
                r.rule.name(),
                n.dataset,
                n.recordings,
                n.bodies,
                n.hours,
                n.false_warnings,
                n.per_hour(),
                which.join(", ")
            );
        }
        let _ = writeln!(
            md,
            "| {} | **all** | | {hours:.2} | **{fw}** | {:.2} | | |",
            r.rule.name(),
            if hours > 0.0 { fw as f64 / hours } else { 0.0 }
        );
    }
    md
}

/// A bar chart: per kind, the share warned in time by each rule.
pub fn chart(e: &FallEvaluation) -> String {
    let geo = e.rule(FallRule::Geometric).map(by_kind).unwrap_or_default();
    let the = e.rule(FallRule::Thesis).map(by_kind).unwrap_or_default();
    let (left, top, bar, gap) = (150.0, 50.0, 14.0, 10.0);
    let width = 420.0;
    let h = top + geo.len() as f64 * (2.0 * bar + gap) + 50.0;
    let mut s = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{}" height="{h}" font-family="sans-serif" font-size="12"><rect width="100%" height="100%" fill="white"/><text x="10" y="22" font-size="15">Falls warned within {WARN_WITHIN_S:.0} s of the impact (* of being down {:.0} s)</text>"#,
        left + width + 60.0,
        e.selected.still_down_s
    );
    let _ = write!(
        s,
        r##"<rect x="{left}" y="30" width="10" height="10" fill="#2a7"/><text x="{}" y="39">geometric (default)</text><rect x="{}" y="30" width="10" height="10" fill="#bbb"/><text x="{}" y="39">thesis</text>"##,
        left + 14.0,
        left + 150.0,
        left + 164.0
    );
    for (i, g) in geo.iter().enumerate() {
        let y = top + i as f64 * (2.0 * bar + gap);
        let _ = write!(
            s,
            r#"<text x="{}" y="{}" text-anchor="end">{}</text>"#,
            left - 6.0,
            y + bar + 4.0,
            g.kind.name().to_owned() + if g.kind.seen_falling() { "" } else { " *" }
        );
        let t = the.iter().find(|t| t.kind == g.kind);
        for (j, (k, colour)) in [(Some(g), "#2a7"), (t, "#bbb")].into_iter().enumerate() {
            let share = k.map_or(0.0, |k| pct(k.warned_in_time, k.falls));
            let yy = y + j as f64 * bar;
            let _ = write!(
                s,
                r#"<rect x="{left}" y="{yy}" width="{:.1}" height="{}" fill="{colour}"/><text x="{:.1}" y="{}">{share:.0} %</text>"#,
                width * share / 100.0,
                bar - 2.0,
                left + width * share / 100.0 + 4.0,
                yy + bar - 4.0
            );
        }
    }
    s.push_str("</svg>");
    s
}

/// Write report.md, report.json and falls.svg into `dir`.
pub fn write(dir: &Path, e: &FallEvaluation) -> Result<()> {
    super::write_report(
        dir,
        e,
        [("report.md", markdown(e)), ("falls.svg", chart(e))],
    )
}
