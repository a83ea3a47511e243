//! The activity model's tests: each head trained on crude synthetic bodies.

use super::*;
use crate::skeleton::SkeletonModel;

/// A crude body whose right hand circles at `speed` with radius `reach` (and a left-hand
/// `lift` for a pose no class has).
fn person(speed: f64, reach: f64, lift: f64, variant: usize) -> Vec<Skeleton> {
    let m = SkeletonModel::Nite15;
    (0..90)
        .map(|f| {
            let a = f as f64 * speed + 0.1 * variant as f64;
            let joints = m
                .joints()
                .iter()
                .enumerate()
                .map(|(i, j)| match j {
                    crate::Joint::RightHand => [0.3 + reach * a.cos(), 1.2 + reach * a.sin(), 3.0],
                    crate::Joint::LeftHand => [-0.3, 1.0 + lift, 3.0 - lift],
                    _ => [0.01 * i as f64, 1.0 + 0.05 * i as f64, 3.0],
                })
                .collect();
            Skeleton::new(m, joints).unwrap()
        })
        .collect()
}

/// Eight people, alternately slow (`base` speed) and fast (`base` + 0.3): classes 0 and 1.
fn slow_and_fast(base: f64) -> Vec<(Vec<Skeleton>, usize)> {
    (0..8)
        .map(|i| {
            let class = i % 2;
            (person(base + 0.3 * class as f64, 0.3, 0.0, i), class)
        })
        .collect()
}

fn sample_refs(data: &[(Vec<Skeleton>, usize)]) -> Vec<SampleRef<'_>> {
    data.iter()
        .map(|(b, l)| SampleRef {
            bodies: std::slice::from_ref(b),
            label: *l,
        })
        .collect()
}

#[test]
fn the_sequence_head_tells_speeds_apart_and_has_no_open_set() {
    let data = slow_and_fast(0.05);
    let samples = sample_refs(&data);
    let classes = vec!["slow".to_string(), "fast".to_string()];
    let params = ActivityParams {
        head: HeadChoice::Sequence,
        classifier: crate::classify::ClassifierKind::Svm { c: 1.0 },
        ..ActivityParams::improved()
    };
    let m = ActivityModel::train(&samples, &classes, &params).unwrap();
    assert!(m.heads.is_empty() && m.sequence.is_some());
    for (speed, want) in [(0.05, "slow"), (0.35, "fast")] {
        let p = m.classify(&[person(speed, 0.3, 0.0, 9)]).unwrap();
        assert_eq!(p.label, want, "{p:?}");
        assert!((p.scores.iter().sum::<f64>() - 1.0).abs() < 1e-9);
    }
    // a live window of a few frames is answered too
    let short = person(0.35, 0.3, 0.0, 9);
    assert!(m.classify(&[short[..5].to_vec()]).is_ok());
    assert!(m.evidence(&[short]).is_err());
    // a saved model keeps its head
    let back: ActivityModel = serde_json::from_str(&serde_json::to_string(&m).unwrap()).unwrap();
    assert!(back.sequence.is_some() && back.params.head == HeadChoice::Sequence);
    // both heads: the sum of the key poses' and the sequence head's vote shares
    let key_poses = ActivityModel::train(&samples, &classes, &ActivityParams::improved()).unwrap();
    let both_params = ActivityParams {
        head: HeadChoice::Both {
            weight: 0.25,
            fourier: false,
        },
        ..ActivityParams::improved()
    };
    let both = ActivityModel::train(&samples, &classes, &both_params).unwrap();
    assert_eq!(both.heads.len(), key_poses.heads.len());
    let sample = [person(0.35, 0.3, 0.0, 9)];
    let (a, b, c) = (
        key_poses.classify(&sample).unwrap(),
        m.classify(&sample).unwrap(),
        both.classify(&sample).unwrap(),
    );
    for i in 0..2 {
        let want = 0.75 * a.scores[i] + 0.25 * b.scores[i];
        assert!((c.scores[i] - want).abs() < 1e-9, "{a:?} {b:?} {c:?}");
    }
    assert_eq!(c.k, a.k);
}

#[test]
fn the_fourier_head_reads_the_spread_and_the_pyramid_and_tells_speeds_apart() {
    let data = slow_and_fast(0.05);
    let samples = sample_refs(&data);
    let classes = vec!["slow".to_string(), "fast".to_string()];
    let params = ActivityParams {
        head: HeadChoice::Fourier,
        classifier: crate::classify::ClassifierKind::Svm { c: 1.0 },
        ..ActivityParams::improved()
    };
    let m = ActivityModel::train(&samples, &classes, &params).unwrap();
    assert!(m.heads.is_empty() && m.sequence.is_some());
    let body = person(0.35, 0.3, 0.0, 9);
    let plain = test_views(&params, 1)[0];
    let v = sequence_vector(std::slice::from_ref(&body), &params, plain).unwrap();
    let joints = params.joints;
    assert_eq!(
        v.len(),
        super::super::sequence::spread_descriptor_dim(joints)
            + super::super::sequence::fourier_descriptor_dim(joints)
    );
    for (speed, want) in [(0.05, "slow"), (0.35, "fast")] {
        let p = m.classify(&[person(speed, 0.3, 0.0, 9)]).unwrap();
        assert_eq!(p.label, want, "{p:?}");
    }
    assert!(m.classify(&[body[..5].to_vec()]).is_ok());
    assert!(m.evidence(&[body]).is_err());
    let back: ActivityModel = serde_json::from_str(&serde_json::to_string(&m).unwrap()).unwrap();
    assert_eq!(back.params.head, HeadChoice::Fourier);
    // inside an evaluation's memo (descriptors and the wide Gram matrix answered again for
    // another C) the models are the same to the bit
    let json = |m: &ActivityModel| serde_json::to_string(m).unwrap();
    let other_c = ActivityParams {
        classifier: crate::classify::ClassifierKind::Svm { c: 10.0 },
        ..params
    };
    let direct_other = ActivityModel::train(&samples, &classes, &other_c).unwrap();
    let memo = crate::cluster::KeyPoseMemo::new();
    let (again, again_other) = memo.scope(|| {
        let a = ActivityModel::train(&samples, &classes, &params).unwrap();
        let b = ActivityModel::train(&samples, &classes, &other_c).unwrap();
        (a, b)
    });
    assert_eq!(json(&again), json(&m));
    assert_eq!(json(&again_other), json(&direct_other));
}

#[test]
fn with_an_open_set_confidence_varies_and_a_new_pose_is_unknown() {
    let data = slow_and_fast(0.2);
    let samples = sample_refs(&data);
    let classes = vec!["slow".to_string(), "fast".to_string()];
    let params = ActivityParams {
        window: 3,
        open_set: OpenSetChoice::Samples,
        ..ActivityParams::improved()
    };
    let mut m = ActivityModel::train(&samples, &classes, &params).unwrap();
    let known = [person(0.2, 0.3, 0.0, 9)];
    let novel = [person(0.2, 0.3, 0.8, 9)];
    let (_, e_known) = m.evidence(&known).unwrap();
    let (_, e_novel) = m.evidence(&novel).unwrap();
    assert!(
        e_novel.novelty() > e_known.novelty(),
        "{e_known:?} {e_novel:?}"
    );
    // without an open set: a vote share, nothing unknown
    assert!(!m.classify(&novel).unwrap().unknown);
    m.open_set = Some(OpenSet {
        temperature: 0.5,
        novelty_limit: (e_known.novelty() + e_novel.novelty()) / 2.0,
        fitted_on: 1,
    });
    let k = m.classify(&known).unwrap();
    assert_eq!((k.label.as_str(), k.unknown), ("slow", false), "{k:?}");
    assert!(k.confidence > 0.5 && k.confidence < 1.0, "{k:?}");
    let n = m.classify(&novel).unwrap();
    assert!(n.unknown, "{n:?}");
    assert_eq!(n.answer().0, UNKNOWN);
    assert!(n.confidence > 0.0 && n.confidence < 1.0, "{n:?}");
}

#[test]
fn the_parts_head_adds_the_whole_bodys_decision_values_and_each_parts() {
    let data = slow_and_fast(0.05);
    let samples = sample_refs(&data);
    let classes = vec!["slow".to_string(), "fast".to_string()];
    let params = ActivityParams {
        head: HeadChoice::Parts,
        classifier: crate::classify::ClassifierKind::Svm { c: 1.0 },
        ..ActivityParams::improved()
    };
    let m = ActivityModel::train(&samples, &classes, &params).unwrap();
    // the whole body's model first, then one per part; no other head
    assert!(m.heads.is_empty() && m.sequence.is_none());
    assert_eq!(m.parts.len(), 1 + super::super::sequence::BODY_PARTS.len());
    let fourier = ActivityParams {
        head: HeadChoice::Fourier,
        ..params
    };
    let whole = ActivityModel::train(&samples, &classes, &fourier).unwrap();
    assert!(whole.parts.is_empty());
    for (speed, want) in [(0.05, "slow"), (0.35, "fast")] {
        let body = [person(speed, 0.3, 0.0, 9)];
        let p = m.classify(&body).unwrap();
        assert_eq!(p.label, want, "{p:?}");
        // the answer: every model's decision values over every test view, averaged, softmaxed
        let mut total = vec![0.0; classes.len()];
        let mut terms = 0.0;
        for view in test_views(&params, 1) {
            for (head, model) in m.parts.iter().enumerate() {
                let row = part_head_vector(&body, &params, view, head).unwrap();
                for (t, d) in total.iter_mut().zip(model.decisions(&row).unwrap()) {
                    *t += d;
                }
                terms += 1.0;
            }
        }
        let mean: Vec<f64> = total.iter().map(|t| t / terms).collect();
        let want_scores = crate::fusion::softmax(&mean, 1.0);
        for (a, b) in p.scores.iter().zip(&want_scores) {
            assert!((a - b).abs() < 1e-12, "{p:?} {want_scores:?}");
        }
        // the whole body's model reads the Fourier head's vector, and its decision ranks as the
        // Fourier head's vote does on a case this clear
        let row = part_head_vector(&body, &params, test_views(&params, 1)[0], 0).unwrap();
        let d = m.parts[0].decisions(&row).unwrap();
        assert_eq!(classes[argmax(&d)], want);
        assert_eq!(whole.classify(&body).unwrap().label, want);
    }
    // it adds decision values, which only a linear SVM gives
    let knn = ActivityParams {
        classifier: ClassifierKind::Knn { k: 1 },
        ..params
    };
    assert!(ActivityModel::train(&samples, &classes, &knn).is_err());
    assert!(m.evidence(&[person(0.35, 0.3, 0.0, 9)]).is_err());
    // a saved model keeps its parts; inside an evaluation's memo it is the same to the bit
    let json = |m: &ActivityModel| serde_json::to_string(m).unwrap();
    let back: ActivityModel = serde_json::from_str(&json(&m)).unwrap();
    assert_eq!(back.parts.len(), m.parts.len());
    assert_eq!(json(&back), json(&m));
    let memo = crate::cluster::KeyPoseMemo::new();
    let (first, again) = memo.scope(|| {
        let a = ActivityModel::train(&samples, &classes, &fourier).unwrap();
        let b = ActivityModel::train(&samples, &classes, &params).unwrap();
        (a, b)
    });
    assert_eq!(json(&first), json(&whole));
    assert_eq!(json(&again), json(&m));
    // a model saved before the parts head existed still loads, with no parts
    let mut old: serde_json::Value = serde_json::from_str(&json(&whole)).unwrap();
    old.as_object_mut().unwrap().remove("parts");
    let old: ActivityModel = serde_json::from_value(old).unwrap();
    assert!(old.parts.is_empty());
    assert_eq!(
        ActivityParams {
            head: HeadChoice::Parts,
            ..ActivityParams::thesis()
        }
        .label(),
        "parts svm(c=1)"
    );
}

#[test]
fn the_tilted_and_cut_copies_train_the_sequence_heads_on_more_views_and_never_key_poses() {
    let data = slow_and_fast(0.05);
    let samples = sample_refs(&data);
    let classes = vec!["slow".to_string(), "fast".to_string()];
    let parts = ActivityParams {
        head: HeadChoice::Parts,
        classifier: ClassifierKind::Svm { c: 0.1 },
        ..ActivityParams::improved()
    };
    let copies = ActivityParams {
        tilt_cut_copies: true,
        ..parts
    };
    let json = |m: &ActivityModel| serde_json::to_string(m).unwrap();
    let plain = ActivityModel::train(&samples, &classes, &parts).unwrap();
    let memo = crate::cluster::KeyPoseMemo::new();
    let (with_copies, again) = memo.scope(|| {
        let a = ActivityModel::train(&samples, &classes, &copies).unwrap();
        let b = ActivityModel::train(&samples, &classes, &parts).unwrap();
        (a, b)
    });
    // the copies change the training set; inside a memo, the copy-less model is as without
    // one (the copies' vectors are keyed apart from the plain views')
    assert_ne!(json(&with_copies), json(&plain));
    assert_eq!(json(&again), json(&plain));
    assert_eq!(
        json(&ActivityModel::train(&samples, &classes, &copies).unwrap()),
        json(&with_copies)
    );
    for (speed, want) in [(0.05, "slow"), (0.35, "fast")] {
        let p = with_copies.classify(&[person(speed, 0.3, 0.0, 9)]).unwrap();
        assert_eq!(p.label, want, "{p:?}");
    }
    // a tilted view's vector is not the level one's, inside a memo too
    let body = [person(0.35, 0.3, 0.0, 9)];
    let views = super::super::views::sequence_training_views(&copies, 1);
    let vectors: Vec<_> = memo.scope(|| {
        views
            .iter()
            .map(|&v| sequence_vector(&body, &copies, v).unwrap())
            .collect()
    });
    for (i, a) in vectors.iter().enumerate() {
        for b in &vectors[i + 1..] {
            assert_ne!(a, b);
        }
    }
    // the key poses do not read the copies: the setting is refused there
    let key_poses = ActivityParams {
        tilt_cut_copies: true,
        ..ActivityParams::improved()
    };
    let err = ActivityModel::train(&samples, &classes, &key_poses).unwrap_err();
    assert!(err.to_string().contains("tilted and cut"), "{err}");
    assert_eq!(copies.label(), "parts svm(c=0.1) tilted+cut copies");
}
