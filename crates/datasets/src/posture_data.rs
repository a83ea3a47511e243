//! Posture samples by documented rules, and the posture net's evaluation.
//!
//! MSRDailyActivity3D rule (the thesis drew 120 samples from it; ours is explicit):
//! - standing: frames of `walk` (a13), evenly spaced between 20 % and 80 % of the sequence;
//! - sitting: frames of `sit still` (a09), the same positions;
//! - lying: frames of `lie down on sofa` (a12) between 85 % and 100 % (the person ends lying).
//!
//! `per_sequence` frames from each of the 20 sequences (10 subjects × 2) per posture: 2 gives the
//! thesis's 120 samples. Split by subject, never by frame: s01–s05 train, s06–s07 validation,
//! s08–s10 test (60 / 24 / 36 with 2 per sequence; the thesis had 63 / 21 / 36).
//!
//! CAD-60 mapping, where the activity leaves no doubt about the posture: standing for brushing
//! teeth, rinsing mouth, wearing contact lenses, cooking (chopping / stirring) and writing on
//! whiteboard; sitting for talking on couch and working on computer. Other activities are left
//! out (people may stand or sit for them, and "relaxing on couch" mixes sitting and reclining).

use crate::dataset::{Dataset, Recording};
use carebridge_har::normalize::rotate_yaw;
use carebridge_har::posture::{Posture, PostureSample};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// Posture samples split by subject.
#[derive(Debug, Clone, Default)]
pub struct PostureSplit {
    /// Training samples.
    pub train: Vec<PostureSample>,
    /// Validation samples (early stopping).
    pub validation: Vec<PostureSample>,
    /// Test samples.
    pub test: Vec<PostureSample>,
}

fn pick(r: &Recording, from: f64, to: f64, n: usize) -> Vec<usize> {
    let len = r.frames();
    if len == 0 || n == 0 {
        return vec![];
    }
    (0..n)
        .map(|i| {
            let f = if n == 1 {
                (from + to) / 2.0
            } else {
                from + (to - from) * i as f64 / (n - 1) as f64
            };
            ((f * (len - 1) as f64).round() as usize).min(len - 1)
        })
        .collect()
}

/// The MSRDailyActivity3D posture samples.
pub fn msr_split(msr: &Dataset, per_sequence: usize) -> PostureSplit {
    let mut split = PostureSplit::default();
    for r in &msr.recordings {
        let (posture, from, to) = match r.label.as_str() {
            "walk" => (Posture::Standing, 0.2, 0.8),
            "sit still" => (Posture::Sitting, 0.2, 0.8),
            "lie down on sofa" => (Posture::Lying, 0.85, 1.0),
            _ => continue,
        };
        let subject: u32 = r.subject.trim_start_matches('s').parse().unwrap_or(0);
        let target = match subject {
            1..=5 => &mut split.train,
            6..=7 => &mut split.validation,
            _ => &mut split.test,
        };
        for f in pick(r, from, to, per_sequence) {
            target.push(PostureSample {
                skeleton: r.bodies[0][f].clone(),
                posture,
            });
        }
    }
    split
}

/// CAD-60 posture of an activity, where it is unambiguous.
pub fn cad60_posture(activity: &str) -> Option<Posture> {
    match activity {
        "brushing teeth"
        | "rinsing mouth with water"
        | "wearing contact lenses"
        | "cooking (chopping)"
        | "cooking (stirring)"
        | "writing on whiteboard" => Some(Posture::Standing),
        "talking on couch" | "working on computer" => Some(Posture::Sitting),
        _ => None,
    }
}

/// CAD-60 posture test samples: `per_sequence` frames evenly between 10 % and 90 % of each
/// recording whose activity maps to a posture.
pub fn cad60_samples(cad: &Dataset, per_sequence: usize) -> Vec<PostureSample> {
    let mut out = Vec::new();
    for r in &cad.recordings {
        if let Some(posture) = cad60_posture(&r.label) {
            for f in pick(r, 0.1, 0.9, per_sequence) {
                out.push(PostureSample {
                    skeleton: r.bodies[0][f].clone(),
                    posture,
                });
            }
        }
    }
    out
}

/// Training augmentation: `copies` extra copies of each sample turned about the vertical axis by
/// a random angle (a posture does not change when the person turns).
pub fn yaw_augment(samples: &[PostureSample], copies: usize, seed: u64) -> Vec<PostureSample> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut out = samples.to_vec();
    for s in samples {
        for _ in 0..copies {
            let a: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
            out.push(PostureSample {
                skeleton: rotate_yaw(&s.skeleton, a),
                posture: s.posture,
            });
        }
    }
    out
}
