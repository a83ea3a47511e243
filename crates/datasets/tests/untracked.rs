//! Joints without a position in the generic format, as exporters write them: 0, 0, 0 (what the
//! Kinect SDKs give for a joint they could not place), `NaN`, or empty. Each is untracked and
//! repaired, a joint never tracked stands at its nearest joint, and no frame is lost; an
//! infinite coordinate is still refused with its file and line.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly on purpose

use carebridge_datasets::readers::{generic, msr};
use carebridge_datasets::Dataset;
use carebridge_har::{Joint, SkeletonModel};
use std::path::Path;

fn one_msr_recording() -> Dataset {
    let root =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/MSRDailyActivity3D");
    let mut d = msr::read(&root).unwrap();
    d.recordings.retain(|r| r.id.starts_with("a12_s07_e01"));
    assert_eq!(d.recordings.len(), 1);
    d
}

/// Rewrites joint `joint`'s x, y, z, c in the data rows `rows` (0-based, after the header).
fn rewrite(csv: &Path, joint: usize, rows: impl Fn(usize) -> bool, value: &str) {
    let text = std::fs::read_to_string(csv).unwrap();
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if i == 0 || !rows(i - 1) {
            out.push(line.to_string());
            continue;
        }
        let mut f: Vec<String> = line.split(',').map(str::to_string).collect();
        let at = 3 + 4 * joint;
        f.splice(at..at + 4, value.split(',').map(str::to_string));
        out.push(f.join(","));
    }
    std::fs::write(csv, out.join("\n") + "\n").unwrap();
}

#[test]
fn zeros_nans_and_never_tracked_joints_are_repaired_and_no_frame_is_lost() {
    let d = one_msr_recording();
    let model = SkeletonModel::KinectV1_20;
    let (head, neck) = (
        model.index_of(Joint::Head).unwrap(),
        model.index_of(Joint::Neck).unwrap(),
    );
    let (foot, ankle) = (
        model.index_of(Joint::LeftFoot).unwrap(),
        model.index_of(Joint::LeftAnkle).unwrap(),
    );
    let hand = model.index_of(Joint::RightHand).unwrap();
    let dir = tempfile::tempdir().unwrap();
    generic::write(&d, dir.path()).unwrap();
    let csv = dir.path().join("seq0000.csv");
    rewrite(&csv, head, |i| i == 40 || i == 41, "0,0,0,0");
    rewrite(&csv, hand, |i| i == 60, "NaN,NaN,NaN,0");
    rewrite(&csv, foot, |_| true, ",,,");
    let back = generic::read(dir.path()).unwrap();
    let (was, got) = (&d.recordings[0].bodies[0], &back.recordings[0].bodies[0]);
    assert_eq!(got.len(), was.len(), "no frame is dropped");
    let close = |a: [f64; 3], b: [f64; 3]| (0..3).all(|k| (a[k] - b[k]).abs() < 1e-4);
    // a blink takes the previous frame's position
    assert!(close(got[40].joints()[head], was[39].joints()[head]));
    assert!(close(got[41].joints()[head], was[39].joints()[head]));
    assert!(close(got[60].joints()[hand], was[59].joints()[hand]));
    assert!(close(got[42].joints()[head], was[42].joints()[head]));
    // a foot never tracked stands at its ankle
    for (g, w) in got.iter().zip(was) {
        assert!(close(g.joints()[foot], w.joints()[ankle]));
        assert!(close(g.joints()[neck], w.joints()[neck]));
    }
    // an infinite coordinate is an error, named
    rewrite(&csv, hand, |i| i == 7, "inf,1,2,1");
    let err = generic::read(dir.path()).unwrap_err().to_string();
    assert!(
        err.contains("seq0000.csv, line 9") && err.contains("joint 11"),
        "{err}"
    );
}
