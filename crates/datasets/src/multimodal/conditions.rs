//! One fold's test recordings under every condition (both streams, the skeleton lost for
//! stretches, no wearable), answered by every method.

use super::answers::answer_recording;
use super::fused_rows::outage_run;
use super::inputs::{Condition, ConditionResult, MultimodalSettings, Prepared, METHODS};
use super::outage;
use super::routes::StreamRoutes;
use super::training::FoldModels;
use crate::error::Result;
use crate::metrics::Confusion;

/// Every condition on one fold's test recordings.
pub(super) fn run_conditions(
    m: &FoldModels,
    test: &[&Prepared<'_>],
    classes: &[String],
    s: &MultimodalSettings,
    routes: Option<&StreamRoutes>,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<Vec<ConditionResult>> {
    let lengths: Vec<usize> = test.iter().map(|p| p.recording.frames()).collect();
    let run = outage_run(s);
    let mut plans: Vec<(String, Vec<Vec<bool>>, bool)> = vec![(
        "both".into(),
        lengths.iter().map(|&n| vec![false; n]).collect(),
        true,
    )];
    for (i, &share) in s.outages.iter().enumerate() {
        let masks = outage::outage_masks(&lengths, share, run, s.seed.wrapping_add(i as u64));
        plans.push((format!("skeleton lost {:.0} %", share * 100.0), masks, true));
    }
    plans.push((
        "no wearable".into(),
        lengths.iter().map(|&n| vec![false; n]).collect(),
        false,
    ));
    let mut out = Vec::new();
    for (name, masks, with_inertial) in plans {
        progress(&format!("  testing: {name}"));
        let rows: Vec<Result<[Option<usize>; 6]>> = crate::evaluate::par_map(
            &(0..test.len()).collect::<Vec<_>>(),
            |&i| {
                let a = answer_recording(m, test[i], &masks[i], with_inertial)?;
                let chosen = match routes {
                    Some(r) => r.pick(a.inertial, a.coverage, a.feature(), a.decision()),
                    None => a.feature(),
                };
                let [skeleton, descriptor, inertial, decision, feature] = a.by_method;
                Ok([skeleton, descriptor, inertial, decision, feature, chosen])
            },
            |_, _| {},
        );
        let mut confusions: Vec<Confusion> = (0..METHODS.len())
            .map(|_| Confusion::new(with_none(classes)))
            .collect();
        let mut answered = vec![0; METHODS.len()];
        for (p, row) in test.iter().zip(rows) {
            for (k, pred) in row?.iter().enumerate() {
                if pred.is_some() {
                    answered[k] += 1;
                }
                confusions[k].add(p.label, pred.unwrap_or(classes.len()));
            }
        }
        let lost: usize = masks.iter().flatten().filter(|l| **l).count();
        out.push(ConditionResult {
            condition: Condition {
                name,
                skeleton_lost: lost as f64 / lengths.iter().sum::<usize>().max(1) as f64,
                inertial: with_inertial,
            },
            methods: Vec::new(),
            answered,
            confusions,
        });
    }
    Ok(out)
}

/// The classes and a last column for "no answer".
fn with_none(classes: &[String]) -> Vec<String> {
    let mut c = classes.to_vec();
    c.push("(no answer)".into());
    c
}
