//! Days and daily summaries: parsing `YYYY-MM-DD` in a caller's UTC offset, minutes per label
//! over a day from episodes clipped to it, and the minutes any episode covers. Pure functions.

use carebridge_proto::rest::LabelMinutes;
use std::collections::BTreeMap;

/// One day in milliseconds.
pub const DAY_MS: i64 = 86_400_000;

/// The furthest a UTC offset goes (UTC−14:00 .. UTC+14:00), in minutes.
pub const MAX_UTC_OFFSET_MINUTES: i32 = 14 * 60;

/// The first millisecond of `day` (`YYYY-MM-DD`) in a zone `utc_offset_minutes` east of UTC.
pub fn day_start_ms(day: &str, utc_offset_minutes: i32) -> Result<i64, String> {
    let format = time::macros::format_description!("[year]-[month]-[day]");
    let date = time::Date::parse(day, &format)
        .map_err(|e| format!("{day:?} is not a date YYYY-MM-DD: {e}"))?;
    if !(1970..=9999).contains(&date.year()) {
        return Err(format!("{day:?}: the year must be 1970 to 9999"));
    }
    if utc_offset_minutes.abs() > MAX_UTC_OFFSET_MINUTES {
        return Err(format!(
            "utc_offset_minutes {utc_offset_minutes} is outside ±{MAX_UTC_OFFSET_MINUTES}"
        ));
    }
    let midnight_utc = date.midnight().assume_utc().unix_timestamp() * 1000;
    Ok(midnight_utc - i64::from(utc_offset_minutes) * 60_000)
}

/// Minutes per label over `[from, to)`, each episode clipped to the range, sorted by label.
pub fn minutes_per_label<'a>(
    episodes: impl IntoIterator<Item = (&'a str, i64, i64)>,
    from: i64,
    to: i64,
) -> Vec<LabelMinutes> {
    let mut totals: BTreeMap<&str, i64> = BTreeMap::new();
    for (label, start, end) in episodes {
        let overlap = end.min(to) - start.max(from);
        if overlap > 0 {
            *totals.entry(label).or_default() += overlap;
        }
    }
    totals
        .into_iter()
        .map(|(label, ms)| LabelMinutes {
            label: label.to_string(),
            minutes: ms as f64 / 60_000.0,
        })
        .collect()
}

/// Minutes of `[from, to)` that at least one of `spans` (`(start, end)` in ms) covers: spans
/// that overlap count once.
pub fn minutes_covered(spans: impl IntoIterator<Item = (i64, i64)>, from: i64, to: i64) -> f64 {
    let mut clipped: Vec<(i64, i64)> = spans
        .into_iter()
        .map(|(start, end)| (start.max(from), end.min(to)))
        .filter(|(start, end)| end > start)
        .collect();
    clipped.sort_unstable();
    let mut covered = 0;
    let mut reach = i64::MIN;
    for (start, end) in clipped {
        let start = start.max(reach);
        if end > start {
            covered += end - start;
        }
        reach = reach.max(end);
    }
    covered as f64 / 60_000.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_day_starts_at_local_midnight() {
        assert_eq!(day_start_ms("1970-01-02", 0), Ok(DAY_MS));
        // UTC+1: local midnight is 23:00 UTC the day before.
        assert_eq!(day_start_ms("1970-01-02", 60), Ok(DAY_MS - 3_600_000));
        assert_eq!(day_start_ms("2026-12-13", 0), Ok(1_797_120_000_000));
        for bad in [
            "2026-13-01",
            "2026-02-30",
            "yesterday",
            "2026-1-1",
            "",
            "1969-12-31",
        ] {
            assert!(day_start_ms(bad, 0).is_err(), "{bad}");
        }
        assert!(day_start_ms("2026-12-13", 15 * 60).is_err());
    }

    #[test]
    fn minutes_are_clipped_to_the_day_and_summed_per_label() {
        let m = minutes_per_label(
            [
                ("walking", -60_000, 60_000), // half inside
                ("walking", 120_000, 240_000),
                ("sitting", 0, 30_000),
                ("sitting", DAY_MS, DAY_MS + 1), // outside
            ],
            0,
            DAY_MS,
        );
        assert_eq!(
            m,
            vec![
                LabelMinutes {
                    label: "sitting".into(),
                    minutes: 0.5
                },
                LabelMinutes {
                    label: "walking".into(),
                    minutes: 3.0
                },
            ]
        );
    }

    #[test]
    fn minutes_covered_count_overlapping_spans_once() {
        // two pairs at once (0–2 min and 1–3 min), one later (5–6 min), one partly before the
        // day, one empty, one after it
        let covered = minutes_covered(
            [
                (60_000, 180_000),
                (0, 120_000),
                (300_000, 360_000),
                (-60_000, 30_000),
                (400_000, 400_000),
                (DAY_MS, DAY_MS + 60_000),
            ],
            0,
            DAY_MS,
        );
        assert_eq!(covered, 4.0);
        // one span inside another
        assert_eq!(
            minutes_covered([(0, 600_000), (60_000, 120_000)], 0, DAY_MS),
            10.0
        );
        assert_eq!(minutes_covered([], 0, DAY_MS), 0.0);
    }
}
