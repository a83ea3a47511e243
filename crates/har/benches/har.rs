//! Criterion benchmarks of the recognition core: posture inference per frame, the camera's up
//! estimate per frame, and classifying one 100-frame window of 15 joints including X-means.
#![allow(clippy::expect_used)] // a benchmark with broken fixtures should stop at once

use carebridge_har::activity::{ActivityModel, ActivityParams, ClusterChoice, SampleRef};
use carebridge_har::fall::{FallMonitor, FallSettings};
use carebridge_har::floor::FloorEstimate;
use carebridge_har::level::{UpDecision, UpEstimate};
use carebridge_har::normalize::{PostureNormalisation, POSTURE_INPUTS};
use carebridge_har::posture::filter::{FilterParams, PostureFilter};
use carebridge_har::posture::net::RpropParams;
use carebridge_har::posture::{Posture, PostureClassifier, PostureSample};
use carebridge_har::{Skeleton, SkeletonModel};
use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};

/// A moving 15-joint body: frame `i` of activity `a`.
fn body(a: usize, i: usize) -> Skeleton {
    let t = i as f64 / 30.0;
    let joints = (0..15)
        .map(|j| {
            let f = j as f64;
            [
                0.2 * (f * 0.7).sin() + 0.1 * (t * (1.0 + a as f64)).sin() * (j % 3) as f64,
                1.0 + 0.05 * f + 0.05 * (t * 2.0 + a as f64).cos(),
                2.5 + 0.03 * f.cos(),
            ]
        })
        .collect();
    Skeleton::new(SkeletonModel::Nite15, joints).expect("finite joints")
}

fn posture(c: &mut Criterion) {
    let samples: Vec<PostureSample> = (0..60)
        .map(|i| PostureSample {
            skeleton: body(i % 3, i).convert(SkeletonModel::KinectV1_20),
            posture: Posture::ALL[i % 3],
        })
        .collect();
    let params = RpropParams {
        max_epochs: 50,
        ..RpropParams::default()
    };
    let frames: Vec<Skeleton> = (0..1000)
        .map(|i| body(0, i).convert(SkeletonModel::KinectV1_20))
        .collect();
    let mut g = c.benchmark_group("posture");
    g.throughput(Throughput::Elements(frames.len() as u64));
    // the thesis's 60-42-3 net and the shipped 12-42-3 one on the body angles
    let mut shipped = None;
    for norm in [
        PostureNormalisation::Thesis,
        PostureNormalisation::BodyAngles,
    ] {
        let (clf, _) = PostureClassifier::train(norm, &samples, &samples, &params).expect("trains");
        let inputs: Vec<[f32; POSTURE_INPUTS]> = frames.iter().map(|s| norm.inputs(s)).collect();
        g.bench_function(format!("net only ({}), 1000 frames", norm.name()), |b| {
            b.iter(|| {
                for x in &inputs {
                    black_box(clf.classify_inputs(black_box(x)));
                }
            })
        });
        g.bench_function(
            format!("normalise + net ({}), 1000 frames", norm.name()),
            |b| {
                b.iter(|| {
                    for s in &frames {
                        black_box(clf.classify(black_box(s)));
                    }
                })
            },
        );
        shipped = Some(clf);
    }
    let clf = shipped.expect("the loop trained the shipped net");
    // what the recognizer does per body and frame: the calibrated reading (softmax and the
    // plausibility check), the floor, the posture filter and the geometric fall detector
    let nite: Vec<Skeleton> = (0..1000).map(|i| body(0, i)).collect();
    g.bench_function(
        "reading + floor + filter + geometric fall, 1000 frames",
        |b| {
            b.iter(|| {
                let mut floor = FloorEstimate::default();
                let mut filter = PostureFilter::new(FilterParams::default());
                let mut fall = FallMonitor::new(&FallSettings::default());
                for (i, (s, k)) in nite.iter().zip(&frames).enumerate() {
                    let t = i as f64 / 30.0;
                    let r = clf.read(black_box(k));
                    floor.observe(s, r.posture, true);
                    black_box(filter.update(t, r.posture.map(|_| r.probabilities)));
                    black_box(fall.update(t, Some(s), r.posture, &floor));
                }
            })
        },
    );
    g.finish();
}

/// A person standing straight at depth `z`, seen by a camera pitched `tilt_deg` down and not
/// levelled.
fn standing_pitched(z: f64, tilt_deg: f64) -> Skeleton {
    let (sin, cos) = tilt_deg.to_radians().sin_cos();
    let joints = SkeletonModel::Nite15
        .joints()
        .iter()
        .map(|j| {
            use carebridge_har::Joint as J;
            let (x, h) = match j {
                J::Head => (0.0, 1.65),
                J::Neck | J::LeftShoulder | J::RightShoulder => (0.0, 1.45),
                J::Torso => (0.0, 1.2),
                J::LeftElbow | J::RightElbow => (0.0, 1.15),
                J::LeftHand | J::RightHand => (0.0, 0.85),
                J::LeftHip | J::LeftKnee | J::LeftFoot => (0.1, 0.0),
                _ => (-0.1, 0.0),
            };
            let y = match j {
                J::LeftHip | J::RightHip => -0.9 + 0.95,
                J::LeftKnee | J::RightKnee => -0.9 + 0.5,
                J::LeftFoot | J::RightFoot => -0.9 + 0.05,
                _ => -0.9 + h,
            };
            [x, y * cos + z * sin, -y * sin + z * cos]
        })
        .collect();
    Skeleton::new(SkeletonModel::Nite15, joints).expect("finite joints")
}

fn level(c: &mut Criterion) {
    let mut g = c.benchmark_group("level");
    g.throughput(Throughput::Elements(1000));
    // what every frame's body costs the recognizer: learning (the straightness gates, and a
    // sum when they pass), then once levelled the turn (a new pose)
    let frames: Vec<Skeleton> = (0..1000)
        .map(|i| standing_pitched(2.0 + (i % 10) as f64 * 0.1, 20.0))
        .collect();
    g.bench_function("up estimate learning, 1000 frames", |b| {
        b.iter(|| {
            let mut up = UpEstimate::new(carebridge_har::level::LevelParams {
                evidence_frames: u32::MAX,
                ..Default::default()
            });
            for s in &frames {
                black_box(up.observe(black_box(s), true));
            }
        })
    });
    let mut up = UpEstimate::default();
    for s in &frames {
        up.observe(s, true);
    }
    assert!(matches!(up.decision(), UpDecision::Levelled(_)), "levelled");
    g.bench_function("levelled poses, 1000 frames", |b| {
        b.iter(|| {
            for s in &frames {
                black_box(up.level(black_box(s)));
            }
        })
    });
    g.finish();
}

fn activity(c: &mut Criterion) {
    let seqs: Vec<Vec<Vec<Skeleton>>> = (0..8)
        .map(|k| vec![(0..300).map(|i| body(k % 4, i + 7 * k)).collect()])
        .collect();
    let samples: Vec<SampleRef<'_>> = seqs
        .iter()
        .enumerate()
        .map(|(k, b)| SampleRef {
            bodies: b,
            label: k % 4,
        })
        .collect();
    let classes: Vec<String> = (0..4).map(|i| format!("a{i}")).collect();
    let window: Vec<Vec<Skeleton>> = vec![(0..100).map(|i| body(1, i + 50)).collect()];
    let mut g = c.benchmark_group("activity window (100 frames, 15 joints)");
    for (name, clusters) in [
        ("fixed K=4", ClusterChoice::Fixed { k: 4 }),
        (
            "dynamic K (X-means)",
            ClusterChoice::Dynamic { min_k: 2, max_k: 4 },
        ),
    ] {
        let params = ActivityParams {
            clusters,
            ..ActivityParams::improved()
        };
        let model = ActivityModel::train(&samples, &classes, &params).expect("trains");
        g.bench_function(name, |b| {
            b.iter(|| black_box(model.classify(black_box(&window)).expect("classifies")))
        });
    }
    g.finish();
}

fn clustering(c: &mut Criterion) {
    use carebridge_har::cluster::{kmeans, xmeans, XMeansParams};
    let frames: Vec<Skeleton> = (0..100).map(|i| body(2, i)).collect();
    let mut rows = Vec::new();
    for s in &frames {
        carebridge_har::normalize::posture_feature(
            s,
            carebridge_har::normalize::JointSubset::J15,
            &mut rows,
        );
    }
    let data = ndarray::Array2::from_shape_vec((100, 42), rows).expect("100 × 42");
    let mut g = c.benchmark_group("clustering 100 frames × 42");
    g.bench_function("k-means K=4", |b| {
        b.iter(|| black_box(kmeans(black_box(&data), 4, 10).expect("clusters")))
    });
    g.bench_function("x-means K=2..4", |b| {
        b.iter(|| black_box(xmeans(black_box(&data), &XMeansParams::default()).expect("clusters")))
    });
    g.finish();
}

criterion_group!(benches, posture, level, activity, clustering);
criterion_main!(benches);
