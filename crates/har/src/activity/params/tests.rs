//! The settings' tests: the selection grid's candidates and what validation refuses.

use super::*;

#[test]
fn the_grid_tries_the_sequence_head_only_without_an_open_set() {
    let heads = |g: &[ActivityParams], head: HeadChoice| {
        g.iter()
            .filter(|p| p.head == head)
            .map(|p| p.classifier)
            .collect::<Vec<_>>()
    };
    let sequence = |g: &[ActivityParams]| heads(g, HeadChoice::Sequence);
    let grid = ActivityParams::improved().selection_grid();
    assert_eq!(grid.len(), 109, "the grid of EVALUATION.md, session 39");
    assert_eq!(grid[0], ActivityParams::improved());
    assert_eq!(
        sequence(&grid),
        SEQUENCE_HEAD_C.map(|c| ClassifierKind::Svm { c }).to_vec()
    );
    assert_eq!(
        heads(&grid, HeadChoice::Fourier),
        SEQUENCE_HEAD_C.map(|c| ClassifierKind::Svm { c }).to_vec()
    );
    // the parts without and then with the tilted and cut copies; no other head has them
    let svms = SEQUENCE_HEAD_C.map(|c| ClassifierKind::Svm { c }).to_vec();
    assert_eq!(
        heads(&grid, HeadChoice::Parts),
        [svms.clone(), svms].concat()
    );
    let copies: Vec<_> = grid.iter().filter(|p| p.tilt_cut_copies).collect();
    assert_eq!(copies.len(), SEQUENCE_HEAD_C.len());
    assert!(copies.iter().all(|p| p.head == HeadChoice::Parts));
    assert!(copies.iter().all(|p| p.validate().is_ok()));
    assert!(ActivityParams {
        tilt_cut_copies: true,
        ..ActivityParams::improved()
    }
    .validate()
    .is_err());
    // the key-pose candidates are key-pose ones even when the settings given are not
    let from_sequence = ActivityParams {
        head: HeadChoice::Sequence,
        ..ActivityParams::improved()
    }
    .selection_grid();
    assert_eq!(from_sequence.len(), grid.len());
    assert_eq!(sequence(&from_sequence).len(), SEQUENCE_HEAD_C.len() + 1);
    assert!(!grid
        .iter()
        .any(|p| matches!(p.head, HeadChoice::Both { .. })));
    let both = ActivityParams {
        head: HeadChoice::Both {
            weight: 0.5,
            fourier: true,
        },
        ..ActivityParams::improved()
    };
    assert!(both.validate().is_ok());
    let too_much = ActivityParams {
        head: HeadChoice::Both {
            weight: 1.0,
            fourier: false,
        },
        ..ActivityParams::improved()
    };
    assert!(too_much.validate().is_err());
    let parts_by_knn = ActivityParams {
        head: HeadChoice::Parts,
        classifier: ClassifierKind::Knn { k: 1 },
        ..ActivityParams::improved()
    };
    assert!(parts_by_knn.validate().is_err());
    assert!(ActivityParams {
        classifier: ClassifierKind::Svm { c: 0.1 },
        ..parts_by_knn
    }
    .validate()
    .is_ok());
    let open = ActivityParams {
        open_set: OpenSetChoice::Samples,
        ..ActivityParams::improved()
    };
    assert!(sequence(&open.selection_grid()).is_empty());
    assert!(heads(&open.selection_grid(), HeadChoice::Fourier).is_empty());
    assert!(heads(&open.selection_grid(), HeadChoice::Parts).is_empty());
    assert!(!open.selection_grid().iter().any(|p| p.tilt_cut_copies));
    assert!(ActivityParams {
        head: HeadChoice::Fourier,
        ..open
    }
    .validate()
    .is_err());
    assert!(open
        .selection_grid()
        .iter()
        .all(|p| p.head == HeadChoice::KeyPoses));
    let bad = ActivityParams {
        head: HeadChoice::Sequence,
        ..open
    };
    assert!(bad.validate().is_err());
    assert!(open.validate().is_ok());
    assert_eq!(
        ActivityParams {
            head: HeadChoice::Sequence,
            ..ActivityParams::thesis()
        }
        .label(),
        "sequence svm(c=1)"
    );
}
