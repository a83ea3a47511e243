//! One fold's test recordings under every condition (both streams, the skeleton lost for
//! stretches, no wearable), answered by every method.

use super::fused_rows::{kept_frames, outage_run};
use super::inputs::{Condition, ConditionResult, MultimodalSettings, Prepared, METHODS};
use super::outage;
use super::training::FoldModels;
use crate::error::Result;
use crate::metrics::Confusion;
use carebridge_har::activity::sequence;
use carebridge_har::classify::argmax;
use carebridge_har::fusion::{join_features, SkeletonPart};

/// Every condition on one fold's test recordings.
pub(super) fn run_conditions(
    m: &FoldModels,
    test: &[&Prepared<'_>],
    classes: &[String],
    s: &MultimodalSettings,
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
        let rows: Vec<Result<[Option<usize>; 5]>> = crate::evaluate::par_map(
            &(0..test.len()).collect::<Vec<_>>(),
            |&i| {
                let p = test[i];
                let frames = kept_frames(&p.recording.bodies[0], &masks[i]);
                let coverage = frames.len() as f64 / lengths[i].max(1) as f64;
                let inertial = p.inertial.as_ref().filter(|_| with_inertial);
                let sd = m.decision.skeleton_decision(SkeletonPart {
                    frames: &frames,
                    coverage,
                })?;
                let descriptor = (frames.len() >= sequence::MIN_FRAMES)
                    .then(|| sequence::descriptor(&frames, m.joints))
                    .transpose()?;
                let id = descriptor
                    .as_ref()
                    .map(|d| m.descriptor.scores(d).map(|s| argmax(&s)))
                    .transpose()?;
                let idec = inertial
                    .map(|f| m.decision.inertial_decision(f))
                    .transpose()?;
                let decision = m
                    .decision
                    .fuse(sd.as_ref(), idec.as_ref())
                    .ok()
                    .map(|f| f.class);
                let feature = if descriptor.is_none() && inertial.is_none() {
                    None
                } else {
                    let row = join_features(&[
                        (descriptor.as_deref(), &m.descriptor_fill),
                        (inertial.map(Vec::as_slice), &m.inertial_fill),
                    ]);
                    let whole = inertial.is_some() && frames.len() == lengths[i];
                    let model = match &m.complete {
                        Some(complete) if whole => complete,
                        _ => &m.fused,
                    };
                    Some(argmax(&model.scores(&row)?))
                };
                Ok([
                    sd.as_ref().map(|d| argmax(&d.probabilities)),
                    id,
                    idec.as_ref().map(|d| argmax(&d.probabilities)),
                    decision,
                    feature,
                ])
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
