//! Fusion chosen per case: neither fusion is best in every state of the streams (feature-level
//! is the more accurate with both whole, decision-level the more graceful when one is lost), so
//! each fold chooses, for each state a test recording can be seen to be in, the one that
//! classified more of its training subjects' recordings right in that state, each subject held
//! out in turn. The state is observable at test time: whether the wearable is there, and the
//! share of the recording's skeleton frames that are.

use super::answers::answer_recording;
use super::fused_rows::outage_run;
use super::inputs::{MultimodalSettings, Prepared};
use super::kinds::choose_kinds;
use super::outage;
use super::training::{learn_fusion, FoldModels};
use crate::error::Result;
use serde::{Deserialize, Serialize};

/// Which fusion answers a case.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FusionLevel {
    /// Feature-level fusion (with its complete-data expert where the fold chose it).
    Feature,
    /// Decision-level fusion.
    Decision,
}

/// One state of the streams and the fusion chosen for it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RouteChoice {
    /// The state: `both`, `skeleton lost 30 %` (the nearest of the settings' outage shares to the
    /// share a recording lost) or `no wearable`.
    pub case: String,
    /// The share of skeleton frames lost it stands for (0 for `both` and `no wearable`).
    pub skeleton_lost: f64,
    /// Whether the wearable is there.
    pub inertial: bool,
    /// Held-out training recordings in this state.
    pub held_out: usize,
    /// Of them, classified right by `[feature-level, decision-level]` fusion.
    pub right: [usize; 2],
    /// The one chosen: the one with more right, ties to decision-level fusion (which gives each
    /// stream its own say, and a missing one none).
    pub answered_by: FusionLevel,
}

/// One fold's choices, one per state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StreamRoutes {
    /// `both`, then one per outage share of the settings, then `no wearable`.
    pub cases: Vec<RouteChoice>,
}

impl StreamRoutes {
    /// The case of a recording whose wearable is there or not and whose skeleton kept `coverage`
    /// of its frames: no wearable, both whole, or the outage share nearest to what was lost (a
    /// recording with part of its skeleton lost and no outage case is `both`).
    pub fn case_of(&self, inertial: bool, coverage: f64) -> Option<&RouteChoice> {
        if !inertial {
            return self.cases.iter().find(|c| !c.inertial);
        }
        let lost = 1.0 - coverage;
        let mut with_wearable = self.cases.iter().filter(|c| c.inertial);
        if lost <= 0.0 {
            return with_wearable.find(|c| c.skeleton_lost == 0.0);
        }
        with_wearable
            .filter(|c| c.skeleton_lost > 0.0)
            .min_by(|a, b| {
                (a.skeleton_lost - lost)
                    .abs()
                    .total_cmp(&(b.skeleton_lost - lost).abs())
            })
            .or_else(|| {
                self.cases
                    .iter()
                    .find(|c| c.inertial && c.skeleton_lost == 0.0)
            })
    }

    /// The answer of fusion chosen for the case: `feature` or `decision`, as the case says
    /// (feature-level when no case matches).
    pub fn pick(
        &self,
        inertial: bool,
        coverage: f64,
        feature: Option<usize>,
        decision: Option<usize>,
    ) -> Option<usize> {
        match self.case_of(inertial, coverage).map(|c| c.answered_by) {
            Some(FusionLevel::Decision) => decision,
            _ => feature,
        }
    }
}

/// The states a fold's recordings are tested in: `(name, share lost, wearable there)`.
fn cases(s: &MultimodalSettings) -> Vec<(String, f64, bool)> {
    let mut out = vec![("both".to_string(), 0.0, true)];
    for &share in &s.outages {
        out.push((format!("skeleton lost {:.0} %", share * 100.0), share, true));
    }
    out.push(("no wearable".to_string(), 0.0, false));
    out
}

/// The fold's choice per state, on its training subjects: each is held out in turn, and every
/// model is trained on the others as a fold trains it (its classifiers, fusion weight and
/// complete-data expert chosen on those others alone), and the held-out subject's recordings are answered whole, with the
/// skeleton lost for each outage share (seeded apart from the test's outages) and with no
/// wearable. None with fewer than three subjects (the others of a held-out one hold one out in
/// turn to learn the fusion weight): then feature-level fusion answers every case.
pub(super) fn choose_routes(
    train: &[&Prepared<'_>],
    classes: &[String],
    s: &MultimodalSettings,
) -> Result<Option<StreamRoutes>> {
    let mut subjects: Vec<&str> = train.iter().map(|p| p.recording.subject.as_str()).collect();
    subjects.sort();
    subjects.dedup();
    // each held-out subject's others must themselves hold one out to learn the fusion weight
    if subjects.len() < 3 {
        return Ok(None);
    }
    let states = cases(s);
    let run = outage_run(s);
    let per_subject: Vec<Result<Vec<[usize; 3]>>> = crate::evaluate::par_map(
        &subjects,
        |&held| {
            let (out, rest): (Vec<&Prepared<'_>>, Vec<&Prepared<'_>>) =
                train.iter().partition(|p| p.recording.subject == held);
            let out: Vec<&Prepared<'_>> =
                out.into_iter().filter(|p| p.inertial.is_some()).collect();
            let kinds = choose_kinds(&rest, classes.len(), s)?;
            let fit = learn_fusion(&rest, classes, s, kinds.inertial)?;
            let models = FoldModels::train(&rest, classes, s, kinds, fit)?;
            let lengths: Vec<usize> = out.iter().map(|p| p.recording.frames()).collect();
            let mut counts = vec![[0usize; 3]; states.len()];
            for (k, (_, share, inertial)) in states.iter().enumerate() {
                let masks = if *share > 0.0 {
                    outage::outage_masks(&lengths, *share, run, s.seed ^ (0x5EED_0000 + k as u64))
                } else {
                    lengths.iter().map(|&n| vec![false; n]).collect()
                };
                for (p, mask) in out.iter().zip(&masks) {
                    let a = answer_recording(&models, p, mask, *inertial)?;
                    let right = |pred: Option<usize>| usize::from(pred == Some(p.label));
                    counts[k][0] += 1;
                    counts[k][1] += right(a.feature());
                    counts[k][2] += right(a.decision());
                }
            }
            Ok(counts)
        },
        |_, _| {},
    );
    let mut total = vec![[0usize; 3]; states.len()];
    for counts in per_subject {
        for (into, from) in total.iter_mut().zip(counts?) {
            for (a, b) in into.iter_mut().zip(from) {
                *a += b;
            }
        }
    }
    Ok(Some(StreamRoutes {
        cases: states
            .into_iter()
            .zip(total)
            .map(
                |((case, skeleton_lost, inertial), [n, feature, decision])| RouteChoice {
                    case,
                    skeleton_lost,
                    inertial,
                    held_out: n,
                    right: [feature, decision],
                    answered_by: if feature > decision {
                        FusionLevel::Feature
                    } else {
                        FusionLevel::Decision
                    },
                },
            )
            .collect(),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn choice(case: &str, lost: f64, inertial: bool, by: FusionLevel) -> RouteChoice {
        RouteChoice {
            case: case.into(),
            skeleton_lost: lost,
            inertial,
            held_out: 10,
            right: [5, 5],
            answered_by: by,
        }
    }

    #[test]
    fn a_recording_goes_to_the_case_its_streams_are_in() {
        use FusionLevel::{Decision, Feature};
        let routes = StreamRoutes {
            cases: vec![
                choice("both", 0.0, true, Feature),
                choice("skeleton lost 30 %", 0.3, true, Feature),
                choice("skeleton lost 60 %", 0.6, true, Decision),
                choice("no wearable", 0.0, false, Decision),
            ],
        };
        let case = |inertial, coverage| routes.case_of(inertial, coverage).unwrap().case.as_str();
        assert_eq!(case(true, 1.0), "both");
        assert_eq!(case(true, 0.9), "skeleton lost 30 %");
        assert_eq!(case(true, 0.56), "skeleton lost 30 %");
        assert_eq!(case(true, 0.5), "skeleton lost 60 %");
        assert_eq!(case(true, 0.0), "skeleton lost 60 %");
        assert_eq!(case(false, 1.0), "no wearable");
        assert_eq!(case(false, 0.2), "no wearable");
        assert_eq!(routes.pick(true, 1.0, Some(1), Some(2)), Some(1));
        assert_eq!(routes.pick(true, 0.3, Some(1), Some(2)), Some(2));
        assert_eq!(routes.pick(false, 1.0, None, Some(2)), Some(2));
        // with no outage case, a partly lost skeleton is answered as `both` is
        let bare = StreamRoutes {
            cases: vec![
                choice("both", 0.0, true, Decision),
                choice("no wearable", 0.0, false, Feature),
            ],
        };
        assert_eq!(bare.case_of(true, 0.7).unwrap().case, "both");
        assert_eq!(bare.pick(false, 1.0, Some(3), Some(4)), Some(3));
    }
}
