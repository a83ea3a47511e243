//! Two people who are not interacting, on real recordings: SBU's interactions beside pairs made
//! from MSRDailyActivity3D's and CAD-60's people (each fold's pairs of people no other fold
//! has), an interaction model's open set, and approaching or departing between people who do
//! not move.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly on purpose

use carebridge_datasets::evaluate::{self, train, Method, Selection, Trained};
use carebridge_datasets::protocol::Protocol;
use carebridge_datasets::strangers::{strangers, StrangerSettings, NO_INTERACTION};
use carebridge_datasets::{Dataset, DatasetSpec, Recording};
use carebridge_har::activity::{ActivityParams, ClusterChoice, FusionScheme, OpenSetChoice};
use carebridge_har::timebase::MODEL_FPS;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

fn data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data")
}

fn read(name: &str) -> Dataset {
    DatasetSpec::parse(name, &data())
        .unwrap()
        .read()
        .unwrap()
        .at_rate(MODEL_FPS)
}

fn sbu() -> &'static Dataset {
    static SBU: OnceLock<Dataset> = OnceLock::new();
    SBU.get_or_init(|| read("sbu"))
}

/// The shipped interaction model's settings (README: one vocabulary, K = 4).
fn shipped(open_set: OpenSetChoice) -> Method {
    Method::Interaction {
        params: ActivityParams {
            clusters: ClusterChoice::Fixed { k: 4 },
            open_set,
            ..ActivityParams::improved()
        },
        scheme: FusionScheme::FeatureLevel,
    }
}

#[test]
fn people_each_doing_their_own_thing_are_told_from_sbus_interactions() {
    let sbu = sbu();
    let mut folds: Vec<String> = sbu
        .recordings
        .iter()
        .map(|r| r.extra["fold"].clone())
        .collect();
    folds.sort();
    folds.dedup();
    let sources = [read("msr"), read("cad60")];
    // as many pairs as an SBU class has recordings on average (282 / 8 / 5 folds)
    let pairs = strangers(
        &sources,
        sbu.skeleton_model,
        &folds,
        "fold",
        7,
        &StrangerSettings::default(),
    )
    .unwrap();
    assert_eq!(pairs.len(), 35);
    let recordings: Vec<Recording> = sbu.recordings.iter().cloned().chain(pairs).collect();
    let run = evaluate::run(
        &recordings,
        &Protocol::ColumnFolds("fold".into()),
        &shipped(OpenSetChoice::Off),
        Selection::Fixed,
        None,
        10,
        &|_: &str| {},
    )
    .unwrap();
    let c = &run.confusion;
    let none = c.classes.iter().position(|n| n == NO_INTERACTION).unwrap();
    let strangers_right = c.counts[none][none];
    let interactions_taken_for_none: usize = (0..c.classes.len())
        .filter(|&i| i != none)
        .map(|i| c.counts[i][none])
        .sum();
    let interactions_right: usize = (0..c.classes.len())
        .filter(|&i| i != none)
        .map(|i| c.counts[i][i])
        .sum();
    // measured: 35 of 35, none of SBU's 282 taken for no interaction, 246 right (244 without
    // the pairs and without the motion check)
    assert!(strangers_right >= 32, "{strangers_right} of 35 pairs");
    assert!(
        interactions_taken_for_none <= 2,
        "{interactions_taken_for_none} interactions taken for no interaction"
    );
    assert!(
        interactions_right >= 240,
        "{interactions_right} of 282 interactions"
    );
}

#[test]
fn an_interaction_models_open_set_says_unknown_to_a_pair_unlike_any_it_trained_on() {
    let sbu = sbu();
    let all: Vec<&Recording> = sbu.recordings.iter().collect();
    let classes = sbu.classes();
    let Trained::Interaction(model) = train(
        &shipped(OpenSetChoice::Segments { frames: 45 }),
        &all,
        &classes,
    )
    .unwrap() else {
        panic!("an interaction method trains an interaction model");
    };
    assert!(model.has_open_set());
    // the second person 8 m to the side and 3 m up: nothing like any training pair
    let r = &sbu.recordings[0];
    let far: Vec<_> = r.bodies[1]
        .iter()
        .map(|s| s.map_points(|p| [p[0] + 8.0, p[1] + 3.0, p[2]]))
        .collect();
    let p = model.classify(&[r.bodies[0].clone(), far]).unwrap();
    assert!(p.unknown, "{p:?}");
    // its own recording is not unknown
    assert!(!model.classify(&r.bodies).unwrap().unknown);
    // an open set needs one model over both persons
    let independent = Method::Interaction {
        params: ActivityParams {
            open_set: OpenSetChoice::Segments { frames: 45 },
            ..ActivityParams::improved()
        },
        scheme: FusionScheme::Independent,
    };
    let err = train(&independent, &all, &classes).unwrap_err();
    assert!(err.to_string().contains("feature-level"), "{err}");
}

#[test]
fn a_departing_pair_that_does_not_part_is_not_departing() {
    let sbu = sbu();
    let all: Vec<&Recording> = sbu.recordings.iter().collect();
    let classes = sbu.classes();
    // the shipped model's settings: with an open set, it can say `unknown` when the poses point
    // only to a class the motion rules out
    let method = shipped(OpenSetChoice::Segments { frames: 45 });
    let Trained::Interaction(model) = train(&method, &all, &classes).unwrap() else {
        panic!("an interaction method trains an interaction model");
    };
    let Trained::Interaction(without) = train(
        &method.with_params(ActivityParams {
            pair_motion: false,
            ..method.params()
        }),
        &all,
        &classes,
    )
    .unwrap() else {
        panic!("an interaction method trains an interaction model");
    };
    let departing: Vec<&Recording> = all
        .iter()
        .copied()
        .filter(|r| r.label == "departing")
        .collect();
    let (mut held, mut still_departing, mut without_check) = (0, 0, 0);
    for r in &departing {
        // both persons frozen in their first frame: their poses as they start, no parting
        let frozen: Vec<Vec<_>> = r
            .bodies
            .iter()
            .map(|b| vec![b[0].clone(); b.len()])
            .collect();
        let says = |m: &carebridge_har::activity::InteractionModel, bodies: &[Vec<_>]| {
            m.classify(bodies).unwrap().answer().0
        };
        held += usize::from(says(&model, &r.bodies) == "departing");
        still_departing += usize::from(says(&model, &frozen) == "departing");
        without_check += usize::from(says(&without, &frozen) == "departing");
    }
    // the real recordings (trained on) stay departing; frozen, none is (measured: 30 of 43
    // unknown, the rest another class), though without the check the poses alone still say
    // departing for some
    assert_eq!(held, departing.len());
    assert_eq!(still_departing, 0);
    assert!(without_check > 0, "the poses alone never said departing");
}
