//! `carebridge bench stream` run small, as a reader of BENCHMARKS.md would re-run it: the summary
//! line's fields, every frame answered, the wearables' batches and the windows counted and the
//! timeline drawn.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::collections::HashMap;

#[test]
fn bench_stream_prints_its_summary_line_and_draws_the_timeline() {
    let dir = tempfile::tempdir().unwrap();
    let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
    let svg = dir.path().join("timeline.svg");
    let out = common::run(
        dir.path(),
        &[],
        &[
            "bench",
            "stream",
            "--robots",
            "4",
            "--fps",
            "30",
            "--seconds",
            "5",
            "--imu-hz",
            "50",
            "--data",
            data.to_str().unwrap(),
            "--timeline",
            svg.to_str().unwrap(),
        ],
    );
    let stdout = common::text(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        common::text(&out.stderr)
    );
    let line = stdout
        .lines()
        .find(|l| l.starts_with("bench stream: "))
        .unwrap_or_else(|| panic!("no summary line in {stdout}"));
    let fields: HashMap<&str, &str> = line["bench stream: ".len()..]
        .split(' ')
        .filter_map(|f| f.split_once('='))
        .collect();
    let number = |k: &str| -> f64 {
        fields[k]
            .trim_end_matches("ms")
            .parse()
            .unwrap_or_else(|_| panic!("{k} in {line}"))
    };
    assert_eq!(fields["robots"], "4", "{line}");
    // 4 robots at 30 fps for 5 s: 600 frames, each answered (nothing shed at this load).
    assert_eq!((number("shed"), number("lost")), (0.0, 0.0), "{line}");
    assert!(number("frames/s") > 100.0, "{line}");
    let (p50, p99, max) = (number("p50"), number("p99"), number("max"));
    assert!(0.0 < p50 && p50 <= p99 && p99 <= max, "{line}");
    // The first activity window falls due after 4 s of frames: at least one per robot.
    assert!(number("windows") >= 4.0, "{line}");
    assert_eq!(number("windows_shed"), 0.0, "{line}");
    // Each robot's wearable sends a batch of 5 samples every 0.1 s while its frames go (the last
    // frame at 149 / 30 s): 49 batches at most, whatever its timer's catching up.
    let batches = number("imu_batches");
    assert!((4.0 * 40.0..=4.0 * 49.0).contains(&batches), "{line}");
    let drawn = std::fs::read_to_string(&svg).unwrap();
    assert!(drawn.starts_with("<svg") && drawn.contains("p99") && drawn.contains("target p99"));
    assert_eq!(drawn.matches("<polyline").count(), 4, "{drawn}");
}
