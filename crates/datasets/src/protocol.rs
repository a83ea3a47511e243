//! Evaluation protocols: which recordings train and which test, fold by fold.

use crate::dataset::Recording;
use crate::error::{DatasetError, Result};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use std::borrow::Borrow;

/// How recordings are split into folds.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Protocol {
    /// Leave one subject out (CAD-60 "new person").
    Loso,
    /// K folds over the recordings, stratified by class, shuffled with the seed.
    KFold(usize),
    /// The column says `train` or `test` for each recording.
    Split(String),
    /// One fold per distinct value of the column (SBU's standard 5 folds: `fold`).
    ColumnFolds(String),
    /// Odd-numbered subjects train, even ones test (MSRDailyActivity3D cross-subject).
    CrossSubject,
    /// CAD-60 "have seen": every recording is cut in half; first halves train and second halves
    /// test, then the other way round.
    HaveSeen,
}

impl Protocol {
    /// Parse `loso`, `new-person`, `kfold:K`, `split:COLUMN`, `folds:COLUMN`, `cross-subject`,
    /// `have-seen`.
    pub fn parse(s: &str) -> Result<Self> {
        let bad = || {
            DatasetError::Unknown(format!(
                "unknown protocol '{s}' (expected loso, new-person, have-seen, cross-subject, kfold:K, split:COLUMN or folds:COLUMN)"
            ))
        };
        Ok(match s.split_once(':') {
            Some(("kfold", k)) => {
                let k: usize = k.parse().map_err(|_| bad())?;
                if k < 2 {
                    return Err(DatasetError::Protocol("kfold needs K ≥ 2".into()));
                }
                Self::KFold(k)
            }
            Some(("split", c)) if !c.is_empty() => Self::Split(c.to_string()),
            Some(("folds", c)) if !c.is_empty() => Self::ColumnFolds(c.to_string()),
            None if s == "loso" || s == "new-person" => Self::Loso,
            None if s == "cross-subject" => Self::CrossSubject,
            None if s == "have-seen" => Self::HaveSeen,
            _ => return Err(bad()),
        })
    }

    /// A stable name.
    pub fn name(&self) -> String {
        match self {
            Self::Loso => "loso".into(),
            Self::KFold(k) => format!("kfold:{k}"),
            Self::Split(c) => format!("split:{c}"),
            Self::ColumnFolds(c) => format!("folds:{c}"),
            Self::CrossSubject => "cross-subject".into(),
            Self::HaveSeen => "have-seen".into(),
        }
    }
}

/// One fold: indices into the recordings it was made from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Fold {
    /// Name (the held-out subject, the fold number, ...).
    pub name: String,
    /// Training recordings.
    pub train: Vec<usize>,
    /// Test recordings.
    pub test: Vec<usize>,
}

/// Recordings cut in half (frames), for "have seen": the `half` column says `1` or `2`.
pub fn halves<R: Borrow<Recording>>(recordings: &[R]) -> Vec<Recording> {
    let mut out = Vec::with_capacity(recordings.len() * 2);
    for r in recordings {
        let r = r.borrow();
        let n = r.frames();
        let mid = n / 2;
        for (half, range) in [("1", 0..mid), ("2", mid..n)] {
            let mut h = r.clone();
            h.id = format!("{}#{half}", r.id);
            h.bodies = r.bodies.iter().map(|b| b[range.clone()].to_vec()).collect();
            h.extra.insert("half".into(), half.into());
            out.push(h);
        }
    }
    out
}

/// Build the folds of `protocol` over `recordings` (for `HaveSeen`, over `halves(...)`).
/// `recordings` may be owned or borrowed (a group's members are borrowed from the dataset).
pub fn folds<R: Borrow<Recording>>(
    owned_or_borrowed: &[R],
    protocol: &Protocol,
    seed: u64,
) -> Result<Vec<Fold>> {
    let recordings: Vec<&Recording> = owned_or_borrowed.iter().map(Borrow::borrow).collect();
    let all: Vec<usize> = (0..recordings.len()).collect();
    let by = |pred: &dyn Fn(&Recording) -> bool| -> (Vec<usize>, Vec<usize>) {
        all.iter().partition(|&&i| pred(recordings[i]))
    };
    let folds = match protocol {
        Protocol::Loso => distinct(recordings.iter().map(|r| r.subject.clone()))
            .into_iter()
            .map(|s| {
                let (test, train) = by(&|r: &Recording| r.subject == s);
                Fold {
                    name: s,
                    train,
                    test,
                }
            })
            .collect(),
        Protocol::ColumnFolds(col) | Protocol::Split(col)
            if recordings.iter().any(|r| !r.extra.contains_key(col)) =>
        {
            return Err(DatasetError::Protocol(format!(
                "column '{col}' is missing for some recordings"
            )))
        }
        Protocol::ColumnFolds(col) => distinct(recordings.iter().map(|r| r.extra[col].clone()))
            .into_iter()
            .map(|v| {
                let (test, train) = by(&|r: &Recording| r.extra[col] == v);
                Fold {
                    name: format!("{col}={v}"),
                    train,
                    test,
                }
            })
            .collect(),
        Protocol::Split(col) => {
            let (train, rest) = by(&|r: &Recording| r.extra[col] == "train");
            let test = rest
                .into_iter()
                .filter(|&i| recordings[i].extra[col] == "test")
                .collect();
            vec![Fold {
                name: col.to_string(),
                train,
                test,
            }]
        }
        Protocol::CrossSubject => {
            let odd = |r: &Recording| {
                let digits: String = r.subject.chars().filter(char::is_ascii_digit).collect();
                digits.parse::<u32>().map(|n| n % 2 == 1).unwrap_or(false)
            };
            let (train, test) = by(&odd);
            vec![Fold {
                name: "odd→even".into(),
                train,
                test,
            }]
        }
        Protocol::HaveSeen => {
            let (first, second) =
                by(&|r: &Recording| r.extra.get("half").is_some_and(|h| h == "1"));
            vec![
                Fold {
                    name: "first halves→second".into(),
                    train: first.clone(),
                    test: second.clone(),
                },
                Fold {
                    name: "second halves→first".into(),
                    train: second,
                    test: first,
                },
            ]
        }
        Protocol::KFold(k) => {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
            let mut assignment = vec![0; recordings.len()];
            let mut next = 0;
            for class in distinct(recordings.iter().map(|r| r.label.clone())) {
                let mut idx: Vec<usize> = all
                    .iter()
                    .copied()
                    .filter(|&i| recordings[i].label == class)
                    .collect();
                idx.shuffle(&mut rng);
                for i in idx {
                    assignment[i] = next % k;
                    next += 1;
                }
            }
            (0..*k)
                .map(|f| {
                    let (test, train) = all.iter().partition(|&&i| assignment[i] == f);
                    Fold {
                        name: format!("fold {}", f + 1),
                        train,
                        test,
                    }
                })
                .collect()
        }
    };
    let folds: Vec<Fold> = folds;
    if folds
        .iter()
        .any(|f| f.train.is_empty() || f.test.is_empty())
    {
        return Err(DatasetError::Protocol(format!(
            "{} leaves a fold without training or test recordings",
            protocol.name()
        )));
    }
    Ok(folds)
}

fn distinct(items: impl Iterator<Item = String>) -> Vec<String> {
    let mut v: Vec<String> = items.collect();
    v.sort();
    v.dedup();
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    fn rec(subject: &str, label: &str) -> Recording {
        Recording {
            id: format!("{subject}-{label}"),
            label: label.into(),
            subject: subject.into(),
            extra: BTreeMap::new(),
            bodies: vec![vec![]],
            wearables: Vec::new(),
        }
    }

    #[test]
    fn loso_holds_out_each_subject_once() {
        let r: Vec<Recording> = ["s1", "s2", "s3"]
            .iter()
            .flat_map(|s| [rec(s, "a"), rec(s, "b")])
            .collect();
        let f = folds(&r, &Protocol::Loso, 0).unwrap();
        assert_eq!(f.len(), 3);
        for fold in &f {
            let held: Vec<&str> = fold.test.iter().map(|&i| r[i].subject.as_str()).collect();
            assert!(held.iter().all(|s| *s == fold.name));
            assert!(fold.train.iter().all(|&i| r[i].subject != fold.name));
            assert_eq!(fold.train.len() + fold.test.len(), 6);
        }
    }

    #[test]
    fn kfold_covers_every_recording_once_and_is_seeded() {
        let r: Vec<Recording> = (0..10)
            .map(|i| rec(&format!("s{i}"), if i % 2 == 0 { "a" } else { "b" }))
            .collect();
        let f = folds(&r, &Protocol::KFold(5), 3).unwrap();
        let mut seen: Vec<usize> = f.iter().flat_map(|x| x.test.clone()).collect();
        seen.sort();
        assert_eq!(seen, (0..10).collect::<Vec<_>>());
        assert_eq!(f, folds(&r, &Protocol::KFold(5), 3).unwrap());
    }

    #[test]
    fn cross_subject_splits_odd_and_even() {
        let r = vec![
            rec("s01", "a"),
            rec("s02", "a"),
            rec("s03", "b"),
            rec("s04", "b"),
        ];
        let f = folds(&r, &Protocol::CrossSubject, 0).unwrap();
        assert_eq!(f[0].train, vec![0, 2]);
        assert_eq!(f[0].test, vec![1, 3]);
    }

    #[test]
    fn protocols_parse_and_bad_ones_say_why() {
        assert_eq!(Protocol::parse("new-person").unwrap(), Protocol::Loso);
        assert_eq!(Protocol::parse("kfold:5").unwrap(), Protocol::KFold(5));
        assert_eq!(
            Protocol::parse("split:group").unwrap(),
            Protocol::Split("group".into())
        );
        assert!(Protocol::parse("kfold:1").is_err());
        let e = Protocol::parse("holdout").unwrap_err().to_string();
        assert!(e.contains("holdout") && e.contains("loso"), "{e}");
        let r = vec![rec("s1", "a")];
        assert!(folds(&r, &Protocol::Split("split".into()), 0).is_err());
    }
}
