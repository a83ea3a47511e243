//! The fall evaluation written out: report.md (both rules per kind and source, the lower
//! rates, the unlevelled camera, the real recordings), the per-kind chart (falls.svg) and
//! report.json, in one folder.

use super::bench::{KindResult, WARN_WITHIN_S};
use super::real::RealNegatives;
use super::report::{FallEvaluation, RuleResult, SourceResult};
use crate::error::Result;
use carebridge_har::fall::FallRule;
use std::fmt::Write as _;
use std::path::Path;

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
         gravity-aligned one (what a robot that does not level its camera sends). The service \
         learns the camera's up from people standing straight (`har::level`: 150 frames of \
         them) and levels a frame found more than 8° off; a fall 3 s into a fresh session comes \
         before that, so each tilt is played twice: to a camera that starts knowing nothing, \
         and to one that has watched the same people stand and walk first (the source's clips, \
         the dataset's recordings), as a robot's has long before most falls.\n\n\
         | camera pitched further down | warned in time / total | weakest kind | false warnings \
         (hours) |\n|---|---|---|---|"
    );
    variant_row(md, "0° (as recorded), fresh", &own.sources, &own.real);
    for r in &e.unlevelled {
        let head = format!(
            "{:.0}°{}",
            r.tilt_deg,
            match (r.up_learnt_first, r.recorded_tilt_deg) {
                (_, Some(d)) => format!(", levelled since its record said {d:.0}°"),
                (true, None) => ", after watching people".into(),
                (false, None) => ", fresh".into(),
            }
        );
        variant_row(md, &head, &r.sources, &r.real);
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
