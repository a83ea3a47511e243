//! Generic recordings as trackers and exporters write them. Joints without a position: 0, 0, 0
//! (what the Kinect SDKs give for a joint they could not place), `NaN`, or empty; each is
//! untracked and repaired, a joint never tracked stands at its nearest joint, and no frame is
//! lost; an infinite coordinate is still refused with its file and line. And the `t` column as
//! the recording's clock: a tracker that slowed to half its rate (every other frame, each with
//! its true `t`) reads back at the declared rate, its frames where they were; a `t` in
//! milliseconds or going backwards is refused, naming it; an empty `t` takes the frames as they
//! come; a wearable's samples are on the skeleton's clock.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly on purpose

use carebridge_datasets::readers::{generic, msr};
use carebridge_datasets::Dataset;
use carebridge_har::{Joint, SkeletonModel};
use std::path::Path;

/// MSRDailyActivity3D's recording `id`, alone.
fn one_msr_recording(id: &str) -> Dataset {
    let root =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/MSRDailyActivity3D");
    let mut d = msr::read(&root).unwrap();
    d.recordings.retain(|r| r.id.starts_with(id));
    assert_eq!(d.recordings.len(), 1);
    d
}

/// Rewrites joint `joint`'s x, y, z, c in the data rows `rows` (0-based, after the header).
fn rewrite_joint(csv: &Path, joint: usize, rows: impl Fn(usize) -> bool, value: &str) {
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
    let d = one_msr_recording("a12_s07_e01");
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
    rewrite_joint(&csv, head, |i| i == 40 || i == 41, "0,0,0,0");
    rewrite_joint(&csv, hand, |i| i == 60, "NaN,NaN,NaN,0");
    rewrite_joint(&csv, foot, |_| true, ",,,");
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
    rewrite_joint(&csv, hand, |i| i == 7, "inf,1,2,1");
    let err = generic::read(dir.path()).unwrap_err().to_string();
    assert!(
        err.contains("seq0000.csv, line 9") && err.contains("joint 11"),
        "{err}"
    );
}

/// Keeps the data rows `keep` says, with `t` rewritten by `t`.
fn rewrite_t(csv: &Path, keep: impl Fn(usize) -> bool, t: impl Fn(usize, &str) -> String) {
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
    let d = one_msr_recording("a16_s03_e01");
    let was = &d.recordings[0].bodies[0];
    let dir = tempfile::tempdir().unwrap();
    generic::write(&d, dir.path()).unwrap();
    let csv = dir.path().join("seq0000.csv");
    rewrite_t(&csv, |i| i % 2 == 0, |_, t| t.to_string());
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
    rewrite_t(&csv, |_| true, |_, _| String::new());
    let got = &generic::read(dir.path()).unwrap().recordings[0].bodies[0];
    assert_eq!(got.len(), was.len().div_ceil(2));
}

#[test]
fn a_t_in_milliseconds_or_going_backwards_is_refused_naming_it() {
    let d = one_msr_recording("a16_s03_e01");
    let dir = tempfile::tempdir().unwrap();
    // the recording written afresh with its `t` rewritten by `t`: the reader's error
    let refusal = |t: &dyn Fn(usize, &str) -> String| {
        generic::write(&d, dir.path()).unwrap();
        rewrite_t(&dir.path().join("seq0000.csv"), |_| true, t);
        generic::read(dir.path()).unwrap_err().to_string()
    };
    let err = refusal(&|i, _| format!("{:.1}", i as f64 * 1000.0 / 30.0));
    assert!(
        err.contains("seq0000.csv") && err.contains("t must be in seconds"),
        "{err}"
    );
    let err = refusal(&|i, t| if i == 10 { "0.2".into() } else { t.to_string() });
    assert!(
        err.contains("line 12: frame 10: t 0.2 is not after the previous frame's 0.3"),
        "{err}"
    );
    let err = refusal(&|i, t| if i == 3 { "soon".into() } else { t.to_string() });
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
                1.5 - 0.1 * j as f64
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

#[test]
fn a_recording_with_y_down_is_refused_and_no_real_recording_reads_upside_down() {
    // as the Azure Kinect SDK or a ROS optical frame would export it: x and y negated
    let mut d = one_msr_recording("a16_s05_e01");
    for body in &mut d.recordings[0].bodies {
        for s in body.iter_mut() {
            *s = s.map_points(|[x, y, z]| [-x, -y, z]);
        }
    }
    let dir = tempfile::tempdir().unwrap();
    generic::write(&d, dir.path()).unwrap();
    let err = generic::read(dir.path()).unwrap_err().to_string();
    assert!(
        err.contains("seq0000.csv") && err.contains("y must point up"),
        "{err}"
    );
    // every recording of the four datasets, people lying on sofas and the floor included, reads
    // the right way up: fewer than 1 frame in 100 of any dataset is upside down, none refused
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
    let datasets = [
        carebridge_datasets::readers::cad60::read(&data.join("CAD-60")).unwrap(),
        msr::read(&data.join("MSRDailyActivity3D")).unwrap(),
        carebridge_datasets::readers::sbu::read(&data.join("SBU-Kinect-Interaction")).unwrap(),
        carebridge_datasets::readers::utd::read(&data.join("UTD-MHAD")).unwrap(),
    ];
    for ds in &datasets {
        let (mut frames, mut upside_down) = (0, 0);
        for r in &ds.recordings {
            let path = Path::new(&r.id);
            generic::up_axis::check_up_axis(path, &r.bodies).unwrap();
            for s in r.bodies.iter().flatten() {
                frames += 1;
                upside_down += usize::from(carebridge_har::posture::calibrate::upside_down(s));
            }
        }
        // (0 of 80,312, 61,344, 13,644 and 58,299 when this was written)
        assert!(
            upside_down * 100 < frames,
            "{}: {upside_down} of {frames}",
            ds.name
        );
    }
}
