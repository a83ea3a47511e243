//! The posture net's training and test people across four set-ups (see the module above):
//! who trains, who validates and who tests in MSRDailyActivity3D, CAD-60, UTD-MHAD and SBU.

use super::{cad60_samples, msr_split, sbu_samples, utd_samples, PostureSplit};
use crate::dataset::Dataset;
use carebridge_har::posture::PostureSample;

/// CAD-60's people: who trains, who validates (the rest test).
pub const CAD60_TRAIN: [&str; 1] = ["data1"];
pub const CAD60_VALIDATION: [&str; 1] = ["data2"];
/// UTD-MHAD's subjects: who trains, who validates (the rest, 2, 4, 6 and 8, test).
pub const UTD_TRAIN: [&str; 3] = ["s1", "s3", "s5"];
pub const UTD_VALIDATION: [&str; 1] = ["s7"];
/// SBU Kinect Interaction's standard folds (`fold` column): which trains, which validates (the
/// other three test).
pub const SBU_TRAIN_FOLD: &str = "1";
pub const SBU_VALIDATION_FOLD: &str = "2";
/// UTD-MHAD and SBU frames per recording (and part, and person) for training and validation:
/// one gives about as many samples as MSRDailyActivity3D's training subjects (UTD-MHAD 299
/// against 300), so no set-up outweighs the others. Their test sides keep three.
pub const TRAIN_PER_SEQUENCE: usize = 1;

/// The dataset with only the recordings `keep` accepts.
fn recordings_where(d: &Dataset, keep: impl Fn(&crate::dataset::Recording) -> bool) -> Dataset {
    let mut out = d.clone();
    out.recordings.retain(|r| keep(r));
    out
}

/// The recordings of some SBU folds (`keep`), or of every other fold (`!keep`).
pub fn sbu_folds(d: &Dataset, folds: &[&str], keep: bool) -> Dataset {
    recordings_where(d, |r| {
        r.extra
            .get("fold")
            .is_some_and(|f| folds.contains(&f.as_str()))
            == keep
    })
}

/// The recordings of a dataset's chosen people (`keep`), or of everyone else (`!keep`).
pub fn people(d: &Dataset, names: &[&str], keep: bool) -> Dataset {
    recordings_where(d, |r| names.contains(&r.subject.as_str()) == keep)
}

/// One set-up's training and validation samples.
#[derive(Debug, Clone)]
pub struct SetUp {
    pub name: &'static str,
    pub train: Vec<PostureSample>,
    pub validation: Vec<PostureSample>,
}

/// The posture net's samples from the four set-ups it learns from.
#[derive(Debug, Clone)]
pub struct PooledSplit {
    /// Training and validation samples of all four, MSRDailyActivity3D's test subjects.
    pub split: PostureSplit,
    /// The same training and validation samples by set-up.
    pub set_ups: Vec<SetUp>,
    /// CAD-60's test people.
    pub cad60_test: Dataset,
    pub cad60_test_samples: Vec<PostureSample>,
    /// UTD-MHAD's test subjects.
    pub utd_test_samples: Vec<PostureSample>,
    /// SBU's test folds.
    pub sbu_test_samples: Vec<PostureSample>,
}

/// The four set-ups' datasets.
#[derive(Debug, Clone, Copy)]
pub struct SetUpData<'a> {
    pub msr: &'a Dataset,
    pub cad60: &'a Dataset,
    pub utd: &'a Dataset,
    pub sbu: &'a Dataset,
}

/// MSRDailyActivity3D's split ([`msr_split`]) with CAD-60's, UTD-MHAD's and SBU's training
/// and validation people added (the module's rules).
pub fn pooled_split(data: SetUpData<'_>, per_sequence: usize) -> PooledSplit {
    let SetUpData {
        msr,
        cad60: cad,
        utd,
        sbu,
    } = data;
    let msr_part = msr_split(msr, per_sequence);
    let set_ups = vec![
        SetUp {
            name: "MSRDailyActivity3D",
            train: msr_part.train,
            validation: msr_part.validation,
        },
        SetUp {
            name: "CAD-60",
            train: cad60_samples(&people(cad, &CAD60_TRAIN, true), per_sequence),
            validation: cad60_samples(&people(cad, &CAD60_VALIDATION, true), per_sequence),
        },
        SetUp {
            name: "UTD-MHAD",
            train: utd_samples(&people(utd, &UTD_TRAIN, true), TRAIN_PER_SEQUENCE),
            validation: utd_samples(&people(utd, &UTD_VALIDATION, true), TRAIN_PER_SEQUENCE),
        },
        SetUp {
            name: "SBU Kinect Interaction",
            train: sbu_samples(&sbu_folds(sbu, &[SBU_TRAIN_FOLD], true), TRAIN_PER_SEQUENCE),
            validation: sbu_samples(
                &sbu_folds(sbu, &[SBU_VALIDATION_FOLD], true),
                TRAIN_PER_SEQUENCE,
            ),
        },
    ];
    let split = PostureSplit {
        train: set_ups
            .iter()
            .flat_map(|u| u.train.iter().cloned())
            .collect(),
        validation: set_ups
            .iter()
            .flat_map(|u| u.validation.iter().cloned())
            .collect(),
        test: msr_part.test,
    };
    let not_test: Vec<&str> = CAD60_TRAIN
        .iter()
        .chain(&CAD60_VALIDATION)
        .copied()
        .collect();
    let cad60_test = people(cad, &not_test, false);
    let not_test: Vec<&str> = UTD_TRAIN.iter().chain(&UTD_VALIDATION).copied().collect();
    PooledSplit {
        split,
        set_ups,
        cad60_test_samples: cad60_samples(&cad60_test, per_sequence),
        cad60_test,
        utd_test_samples: utd_samples(&people(utd, &not_test, false), 3),
        sbu_test_samples: sbu_samples(
            &sbu_folds(sbu, &[SBU_TRAIN_FOLD, SBU_VALIDATION_FOLD], false),
            3,
        ),
    }
}
