//! The generic format's `t` column is the recording's clock. A tracker that slowed to half its
//! rate (every other frame, each with its true `t`) reads back at the declared rate, its frames
//! where they were; a `t` in milliseconds or going backwards is refused, naming it; an empty `t`
//! takes the frames as they come; a wearable's samples are on the skeleton's clock.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly on purpose

use carebridge_datasets::readers::{generic, msr};
use carebridge_datasets::Dataset;
use std::path::Path;

fn one_msr_recording() -> Dataset {
    let root =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/MSRDailyActivity3D");
    let mut d = msr::read(&root).unwrap();
    d.recordings.retain(|r| r.id.starts_with("a16_s03_e01"));
    assert_eq!(d.recordings.len(), 1);
    d
}

/// Keeps the data rows `keep` says, with `t` rewritten by `t`.
fn rewrite(csv: &Path, keep: impl Fn(usize) -> bool, t: impl Fn(usize, &str) -> String) {
    let text = std::fs::read_to_string(csv).unwrap();
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if i == 0 {
            out.push(line.to_string());
        } else if keep(i - 1) {
            let mut f: Vec<String> = line.split(',').map(str::to_string).collect();
            f[1] = t(i - 1, &f[1]);
            out.push(f.join(","));
        }
    }
    std::fs::write(csv, out.join("\n") + "\n").unwrap();
}

#[test]
fn a_tracker_at_half_its_rate_reads_back_at_the_declared_rate() {
    let d = one_msr_recording();
    let was = &d.recordings[0].bodies[0];
    let dir = tempfile::tempdir().unwrap();
    generic::write(&d, dir.path()).unwrap();
    let csv = dir.path().join("seq0000.csv");
    rewrite(&csv, |i| i % 2 == 0, |_, t| t.to_string());
    let got = &generic::read(dir.path()).unwrap().recordings[0].bodies[0];
    // the last kept frame is the last even one: the recording lasts as long as it did
    assert_eq!(got.len(), (was.len() - 1) / 2 * 2 + 1);
    let mut worst_between = 0.0_f64;
    for (i, g) in got.iter().enumerate() {
        for (p, q) in g.joints().iter().zip(was[i].joints()) {
            let d = (0..3).map(|k| (p[k] - q[k]).abs()).fold(0.0, f64::max);
            if i % 2 == 0 {
                assert!(d < 1e-4, "frame {i} kept as it was");
            } else {
                worst_between = worst_between.max(d);
            }
        }
    }
    // a frame between two kept ones is their mean: within a few centimetres of the true one
    assert!(worst_between < 0.06, "{worst_between}");

    // no times: the frames as they come, half as many (what every reader did before)
    rewrite(&csv, |_| true, |_, _| String::new());
    let got = &generic::read(dir.path()).unwrap().recordings[0].bodies[0];
    assert_eq!(got.len(), was.len().div_ceil(2));
}

#[test]
fn a_t_in_milliseconds_or_going_backwards_is_refused_naming_it() {
    let d = one_msr_recording();
    let dir = tempfile::tempdir().unwrap();
    generic::write(&d, dir.path()).unwrap();
    let csv = dir.path().join("seq0000.csv");
    rewrite(
        &csv,
        |_| true,
        |i, _| format!("{:.1}", i as f64 * 1000.0 / 30.0),
    );
    let err = generic::read(dir.path()).unwrap_err().to_string();
    assert!(
        err.contains("seq0000.csv") && err.contains("t must be in seconds"),
        "{err}"
    );

    generic::write(&d, dir.path()).unwrap();
    rewrite(
        &csv,
        |_| true,
        |i, t| if i == 10 { "0.2".into() } else { t.to_string() },
    );
    let err = generic::read(dir.path()).unwrap_err().to_string();
    assert!(
        err.contains("line 12: frame 10: t 0.2 is not after the previous frame's 0.3"),
        "{err}"
    );

    generic::write(&d, dir.path()).unwrap();
    rewrite(
        &csv,
        |_| true,
        |i, t| if i == 3 { "soon".into() } else { t.to_string() },
    );
    let err = generic::read(dir.path()).unwrap_err().to_string();
    assert!(err.contains("line 5") && err.contains("t 'soon'"), "{err}");
}

#[test]
fn a_wearable_is_on_the_skeletons_clock() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("dataset.toml"),
        "name = \"clock\"\nskeleton_model = \"nite15\"\nunits = \"m\"\nfps = 30.0\nbodies = 1\n",
    )
    .unwrap();
    std::fs::write(
        dir.path().join("index.csv"),
        "file,label,subject,imu_file,imu_location\nseq.csv,wave,p1,imu.csv,right_wrist\n",
    )
    .unwrap();
    // the skeleton's clock starts at 100 s (a robot's uptime, say)
    let mut seq = String::from("frame,t,body");
    for j in 0..15 {
        seq.push_str(&format!(",j{j}_x,j{j}_y,j{j}_z,j{j}_c"));
    }
    seq.push('\n');
    for f in 0..60 {
        seq.push_str(&format!("{f},{:.4},1", 100.0 + f as f64 / 30.0));
        for j in 0..15 {
            seq.push_str(&format!(
                ",{:.3},{:.3},2.5,1",
                0.01 * f as f64,
                0.1 * j as f64
            ));
        }
        seq.push('\n');
    }
    std::fs::write(dir.path().join("seq.csv"), seq).unwrap();
    std::fs::write(
        dir.path().join("imu.csv"),
        "t,ax,ay,az,gx,gy,gz\n100.0,0,0,1,0,0,0\n100.5,0,0,1,0,0,0\n101.9,0,0,1,0,0,0\n",
    )
    .unwrap();
    let d = generic::read(dir.path()).unwrap();
    let r = &d.recordings[0];
    assert_eq!(r.bodies[0].len(), 60);
    let ts: Vec<f64> = r.wearables[0].samples.iter().map(|s| s.t).collect();
    for (got, want) in ts.iter().zip([0.0, 0.5, 1.9]) {
        assert!((got - want).abs() < 1e-9, "{ts:?}");
    }
}
