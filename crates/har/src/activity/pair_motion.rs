//! Whether an interaction answer fits how the two people move relative to each other:
//! `approaching` between two people whose distance does not shrink is nonsense, whatever the
//! poses look like.
//!
//! Learned from the training samples alone: per class, the rate at which the two torsos part
//! (metres per second, negative when they close) over each sample. A class whose every training
//! sample parts (or every one closes) faster than [`STILL_RATE`] is defined by it; a window of it
//! must part (close) at least [`MARGIN`] times as fast as the slowest training sample did. Every
//! other class (SBU: all but approaching and departing) is unconstrained.

use super::model::Prediction;
use crate::classify::argmax;
use crate::skeleton::{vec3, Joint, Skeleton};
use crate::timebase::MODEL_FPS;
use serde::{Deserialize, Serialize};

/// The share of a class's slowest training rate a window must reach.
pub const MARGIN: f64 = 0.5;

/// A class is defined by parting (closing) only when every training sample parts (closes)
/// faster than this, metres per second: two people standing still drift less (tracker jitter),
/// and a class whose samples barely move (hugging: −0.3 to 0.1 m/s on SBU) could have every
/// sample of one training fold on one side of zero by chance.
pub const STILL_RATE: f64 = 0.1;

/// Frames averaged at each end of a sample for its start and end distance (jitter).
const END_FRAMES: usize = 3;

/// Per class, the least parting rate its windows must show (negative: the least closing rate),
/// or `None` when the class is not defined by one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PairMotion {
    /// Per class index.
    pub least_rate: Vec<Option<f64>>,
}

/// How fast the two bodies' torsos part, metres per second at [`MODEL_FPS`] (negative when they
/// close); `None` for fewer than two frames.
pub fn parting_rate(a: &[Skeleton], b: &[Skeleton]) -> Option<f64> {
    let n = a.len().min(b.len());
    if n < 2 {
        return None;
    }
    let distance = |i: usize| {
        vec3::dist(
            a[i].joint_or_closest(Joint::Torso),
            b[i].joint_or_closest(Joint::Torso),
        )
    };
    let ends = END_FRAMES.min(n / 2).max(1);
    let mean = |range: std::ops::Range<usize>| {
        let len = range.len().max(1) as f64;
        range.map(distance).sum::<f64>() / len
    };
    let (start, end) = (mean(0..ends), mean(n - ends..n));
    // the two means are `n - ends` frames apart
    Some((end - start) / ((n - ends) as f64 / MODEL_FPS))
}

impl PairMotion {
    /// Fit on training samples: per sample its two bodies and class index.
    pub fn fit<'a>(
        samples: impl IntoIterator<Item = (&'a [Skeleton], &'a [Skeleton], usize)>,
        classes: usize,
    ) -> Self {
        let mut rates: Vec<Vec<f64>> = vec![Vec::new(); classes];
        for (a, b, class) in samples {
            if let (Some(r), Some(list)) = (parting_rate(a, b), rates.get_mut(class)) {
                if r.is_finite() {
                    list.push(r);
                }
            }
        }
        let least_rate = rates
            .iter()
            .map(|r| {
                let min = r.iter().copied().fold(f64::INFINITY, f64::min);
                let max = r.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                if r.is_empty() {
                    None
                } else if min > STILL_RATE {
                    Some(MARGIN * min)
                } else if max < -STILL_RATE {
                    Some(MARGIN * max)
                } else {
                    None
                }
            })
            .collect();
        Self { least_rate }
    }

    /// Whether a window that parts at `rate` can be `class`.
    pub fn allows(&self, class: usize, rate: f64) -> bool {
        match self.least_rate.get(class).copied().flatten() {
            Some(least) if least > 0.0 => rate >= least,
            Some(least) => rate <= least,
            None => true,
        }
    }

    /// `p` with the classes the window's motion rules out taken away: when its class is one,
    /// the best remaining class by score, with its share of the remaining scores as the
    /// confidence. When no remaining class has a score: `unknown` (confidence 0) if
    /// `can_be_unknown` (a model with an open set), else unchanged. Unchanged too when its class
    /// is not ruled out, when the motion is not known, or when it is `unknown`.
    pub fn apply(
        &self,
        mut p: Prediction,
        rate: Option<f64>,
        classes: &[String],
        can_be_unknown: bool,
    ) -> Prediction {
        let Some(rate) = rate else {
            return p;
        };
        if p.unknown || self.allows(p.class, rate) {
            return p;
        }
        let kept: Vec<f64> = p
            .scores
            .iter()
            .enumerate()
            .map(|(c, &s)| if self.allows(c, rate) { s } else { 0.0 })
            .collect();
        let total: f64 = kept.iter().sum();
        if total <= 0.0 {
            // the poses point only to classes the motion rules out: a model that can say
            // `unknown` says it; one that cannot keeps its answer
            if can_be_unknown {
                p.unknown = true;
                p.confidence = 0.0;
            }
            return p;
        }
        let class = argmax(&kept);
        p.class = class;
        p.label = classes.get(class).cloned().unwrap_or_default();
        p.confidence = kept[class] / total;
        p
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::SkeletonModel;

    fn at(x: f64) -> Skeleton {
        let m = SkeletonModel::Nite15;
        Skeleton::new(m, vec![[x, 1.0, 3.0]; m.joint_count()]).expect("15 joints")
    }

    /// Two bodies, the second moving from `from` to `to` metres from the first over `frames`.
    fn pair(from: f64, to: f64, frames: usize) -> (Vec<Skeleton>, Vec<Skeleton>) {
        let a = vec![at(0.0); frames];
        let b = (0..frames)
            .map(|i| at(from + (to - from) * i as f64 / (frames - 1) as f64))
            .collect();
        (a, b)
    }

    fn prediction(class: usize, scores: Vec<f64>, classes: &[String]) -> Prediction {
        let mut p = Prediction::from_scores(scores, classes, 4);
        p.class = class;
        p.label = classes[class].clone();
        p
    }

    #[test]
    fn the_rate_is_metres_per_second() {
        // 1 m further apart over 61 frames (2 s at 30 fps)
        let (a, b) = pair(0.5, 1.5, 61);
        let r = parting_rate(&a, &b).expect("a rate");
        assert!((r - 0.5).abs() < 1e-9, "{r}");
        let (a, b) = pair(1.5, 0.5, 61);
        assert!((parting_rate(&a, &b).expect("a rate") + 0.5).abs() < 1e-9);
        assert_eq!(parting_rate(&a[..1], &b[..1]), None);
    }

    #[test]
    fn only_classes_that_always_part_or_close_are_constrained() {
        let departing = [pair(0.6, 1.6, 40), pair(0.5, 1.2, 30)];
        let approaching = [pair(1.6, 0.6, 40)];
        let shaking = [pair(1.0, 0.9, 40), pair(0.9, 1.0, 40)];
        let samples = departing
            .iter()
            .map(|(a, b)| (a.as_slice(), b.as_slice(), 0))
            .chain(
                approaching
                    .iter()
                    .map(|(a, b)| (a.as_slice(), b.as_slice(), 1)),
            )
            .chain(shaking.iter().map(|(a, b)| (a.as_slice(), b.as_slice(), 2)));
        let m = PairMotion::fit(samples, 4);
        // departing's slowest sample parts 0.7 m over 29 frame steps: 0.72 m/s
        let least = m.least_rate[0].expect("departing is constrained");
        assert!((least - MARGIN * 0.7 * 30.0 / 29.0).abs() < 1e-9, "{least}");
        assert!(m.least_rate[1].expect("approaching is constrained") < 0.0);
        assert_eq!(m.least_rate[2], None, "shaking hands both parts and closes");
        // every sample closing, but slower than people standing still drift: not defined by it
        let (a, b) = pair(1.0, 0.95, 40);
        let hugging = PairMotion::fit([(a.as_slice(), b.as_slice(), 0)], 1);
        assert_eq!(hugging.least_rate[0], None);
        assert_eq!(m.least_rate[3], None, "no samples");
        assert!(m.allows(0, 0.5) && !m.allows(0, 0.1) && !m.allows(0, -0.5));
        assert!(m.allows(1, -0.5) && !m.allows(1, 0.0));
        assert!(m.allows(2, 0.0) && m.allows(3, 5.0));
    }

    #[test]
    fn a_ruled_out_answer_gives_way_to_the_best_allowed_class() {
        let classes: Vec<String> = ["departing", "approaching", "no interaction"]
            .map(String::from)
            .to_vec();
        let m = PairMotion {
            least_rate: vec![Some(0.2), Some(-0.2), None],
        };
        let p = prediction(0, vec![0.7, 0.1, 0.2], &classes);
        // two people standing still: not departing
        let q = m.apply(p.clone(), Some(0.0), &classes, false);
        assert_eq!(q.label, "no interaction");
        assert!((q.confidence - 1.0).abs() < 1e-12, "{}", q.confidence);
        // moving apart: departing stays
        let q = m.apply(p.clone(), Some(0.6), &classes, true);
        assert_eq!(
            (q.label.as_str(), q.confidence),
            ("departing", p.confidence)
        );
        // every vote on ruled-out classes: unknown, from a model that can say it
        let p = prediction(0, vec![0.8, 0.2, 0.0], &classes);
        let q = m.apply(p.clone(), Some(0.0), &classes, true);
        assert!(q.unknown);
        assert_eq!(q.answer(), ("unknown".to_string(), 0.0));
        let q = m.apply(p.clone(), Some(0.0), &classes, false);
        assert_eq!((q.label, q.unknown), (p.label, false));
    }
}
