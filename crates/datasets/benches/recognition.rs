//! Criterion benchmark on real data: classifying one 100-frame window of 15 joints with a model
//! trained on all of CAD-60 (our defaults; fixed K = 4 with K-means, and dynamic K with X-means),
//! for the 1-NN and the SVM instance classifiers; and the 1-NN with an open set (every instance's
//! distance to each class, a calibrated confidence, the novelty limit), as the shipped model; and
//! one fused decision of skeleton and wearable (UTD-MHAD's model: inertial features, both
//! classifiers, calibration and pooling), with each stream alone.
#![allow(clippy::expect_used)] // a benchmark with broken fixtures should stop at once

use carebridge_datasets::modelfile::{ModelFile, ModelFileIo, Payload};
use carebridge_datasets::readers::cad60;
use carebridge_har::activity::{
    ActivityModel, ActivityParams, ClusterChoice, OpenSet, OpenSetChoice, SampleRef,
};
use carebridge_har::classify::ClassifierKind;
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use std::path::Path;

fn window(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/CAD-60");
    let cad = cad60::read(&root).expect("CAD-60 is readable");
    let classes = cad.classes();
    let samples: Vec<SampleRef<'_>> = cad
        .recordings
        .iter()
        .map(|r| SampleRef {
            bodies: &r.bodies,
            label: classes
                .iter()
                .position(|c| *c == r.label)
                .expect("known class"),
        })
        .collect();
    // a window from the middle of one recording
    let r = &cad.recordings[5];
    let w: Vec<Vec<carebridge_har::Skeleton>> = vec![r.bodies[0][300..400].to_vec()];
    let mut g = c.benchmark_group("classify a 100-frame window (model trained on all CAD-60)");
    g.sample_size(20);
    for (cname, classifier) in [
        ("1-NN", ClassifierKind::Knn { k: 1 }),
        ("SVM", ClassifierKind::Svm { c: 1.0 }),
    ] {
        for (kname, clusters) in [
            ("K-means K=4", ClusterChoice::Fixed { k: 4 }),
            (
                "X-means K=2..4",
                ClusterChoice::Dynamic { min_k: 2, max_k: 4 },
            ),
            (
                "K-means K=4,5,6 voting (the defaults)",
                ClusterChoice::Ensemble { min_k: 4, max_k: 6 },
            ),
        ] {
            let params = ActivityParams {
                classifier,
                clusters,
                ..ActivityParams::improved()
            };
            let model = ActivityModel::train(&samples, &classes, &params).expect("trains");
            g.bench_function(format!("{cname}, {kname}"), |b| {
                b.iter(|| black_box(model.classify(black_box(&w)).expect("classifies")))
            });
        }
    }
    // the open set's extra work: its fitted values do not change the cost
    let mut open = ActivityModel::train(
        &samples,
        &classes,
        &ActivityParams {
            open_set: OpenSetChoice::Segments { frames: 120 },
            clusters: ClusterChoice::Fixed { k: 4 },
            ..ActivityParams::improved()
        },
    )
    .expect("trains");
    open.open_set = Some(OpenSet {
        temperature: 0.26,
        novelty_limit: 5.3,
        fitted_on: 1,
    });
    g.bench_function("1-NN, K-means K=4, open set", |b| {
        b.iter(|| black_box(open.classify(black_box(&w)).expect("classifies")))
    });
    g.finish();
    shipped(c, r);
}

/// The shipped activity model as the recognizer runs it: one live window (4 s, 120 frames at 30
/// fps) with its open set, and the same model with the open set taken off.
fn shipped(c: &mut Criterion, r: &carebridge_datasets::dataset::Recording) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/activity.json.xz");
    let file = ModelFile::load(&path).expect("the shipped activity model loads");
    let Payload::Activity(open) = file.payload else {
        panic!("models/activity.json.xz holds an activity model");
    };
    let w: Vec<Vec<carebridge_har::Skeleton>> = vec![r.bodies[0][300..420].to_vec()];
    let mut closed = open.clone();
    closed.open_set = None;
    let mut g = c.benchmark_group("the shipped activity model, one 120-frame live window");
    g.sample_size(30);
    g.bench_function(format!("{} (open set)", file.version), |b| {
        b.iter(|| black_box(open.classify(black_box(&w)).expect("classifies")))
    });
    g.bench_function("the same, open set off", |b| {
        b.iter(|| black_box(closed.classify(black_box(&w)).expect("classifies")))
    });
    g.finish();
}

/// One fused decision on a UTD-MHAD recording (its whole length: 2 to 4 s of skeleton at 30
/// fps and of 50 Hz inertial samples), with a model trained on subjects 1, 3, 5 and 7.
fn fused(c: &mut Criterion) {
    use carebridge_datasets::multimodal::{train_model, MultimodalSettings};
    use carebridge_har::fusion::SkeletonPart;
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/UTD-MHAD");
    let mut utd = carebridge_datasets::readers::utd::read(&root)
        .expect("UTD-MHAD is readable")
        .at_rate(carebridge_har::timebase::MODEL_FPS);
    let test = utd
        .recordings
        .iter()
        .find(|r| r.subject == "s2")
        .cloned()
        .expect("subject 2 has recordings");
    utd.recordings
        .retain(|r| ["s1", "s3", "s5", "s7"].contains(&r.subject.as_str()));
    let model = train_model(&utd, &MultimodalSettings::default()).expect("trains");
    let frames = &test.bodies[0];
    let samples = &test.wearables[0].samples;
    let skeleton = SkeletonPart {
        frames,
        coverage: 1.0,
    };
    let mut g = c.benchmark_group(format!(
        "one fused decision, UTD-MHAD ({} frames, {} inertial samples)",
        frames.len(),
        samples.len()
    ));
    g.sample_size(30);
    g.bench_function("skeleton and wearable", |b| {
        b.iter(|| {
            black_box(
                model
                    .decide(Some(skeleton), Some(samples))
                    .expect("decides"),
            )
        })
    });
    g.bench_function("wearable alone (features, classifier, fusion)", |b| {
        b.iter(|| black_box(model.decide(None, Some(samples)).expect("decides")))
    });
    g.bench_function("skeleton alone", |b| {
        b.iter(|| black_box(model.decide(Some(skeleton), None).expect("decides")))
    });
    // one vocabulary (K = 4) instead of the defaults' three, as the shipped models do
    let one_k = MultimodalSettings {
        skeleton: carebridge_har::activity::ActivityParams {
            clusters: carebridge_har::activity::ClusterChoice::Fixed { k: 4 },
            ..carebridge_har::activity::ActivityParams::improved()
        },
        ..MultimodalSettings::default()
    };
    let model_k4 = train_model(&utd, &one_k).expect("trains");
    g.bench_function("skeleton and wearable, skeleton with K = 4 only", |b| {
        b.iter(|| {
            black_box(
                model_k4
                    .decide(Some(skeleton), Some(samples))
                    .expect("decides"),
            )
        })
    });
    // the shipped model (K = 4, the key-pose classifier an SVM): what the recognizer runs
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/multimodal.json.xz");
    let file = ModelFile::load(&path).expect("the shipped multimodal model loads");
    let Payload::Multimodal(shipped) = file.payload else {
        panic!("models/multimodal.json.xz holds a multimodal model");
    };
    g.bench_function(
        "skeleton and wearable, the shipped model (K = 4, SVM)",
        |b| {
            b.iter(|| {
                black_box(
                    shipped
                        .decide(Some(skeleton), Some(samples))
                        .expect("decides"),
                )
            })
        },
    );
    g.finish();
}

criterion_group!(benches, window, fused);
criterion_main!(benches);
