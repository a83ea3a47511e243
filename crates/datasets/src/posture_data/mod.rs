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
//!
//! Since session 18 the net learns from four set-ups, not one ([`pooled_split`]):
//! MSRDailyActivity3D's own split above, CAD-60's person `data1` (training) and `data2`
//! (validation), UTD-MHAD's subjects 1, 3 and 5 (training) and 7 (validation), and SBU Kinect
//! Interaction's standard fold 1 (training) and 2 (validation). It is tested on
//! MSRDailyActivity3D s08-s10, CAD-60 `data3` and `data4`, UTD-MHAD 2, 4, 6 and 8 (the dataset's
//! own cross-subject test side) and SBU's folds 3 to 5 (other pairs; SBU's seven people appear
//! in several pairs, so its test people are not all new). Why: MSRDailyActivity3D's tracker
//! gives its seated people straight legs (the thighs point down as a walker's do), so a net
//! trained on it alone learns sitting from where the camera is and what the arms do; and SBU's
//! camera stands higher than the others', which a net that reads the camera's placement gets
//! wrong (EVALUATION.md "Posture across sensors").
//!
//! UTD-MHAD rule (another sensor set-up and eight people; no lying): standing
//! for the actions done upright in place (1-11, 13-20, 22, 23: swipes, waves, claps, throws,
//! drawing, boxing, swings, curls, pushes, knocking, catching, jogging and walking in place),
//! frames between 10 % and 90 %; for "sit to stand" (24) sitting in the first 5 % and standing in
//! the last 5 %, for "stand to sit" (25) the other way round. Bowling, picking up, lunges and
//! squats bend the body and are left out.

use crate::dataset::{Dataset, Recording};
use carebridge_har::normalize::rotate_yaw;
use carebridge_har::posture::{Posture, PostureSample};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

mod pooled;
pub use pooled::*;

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

/// The MSRDailyActivity3D posture samples: walkers standing, "sit still" people sitting (its
/// first repetition; see [`msr_sits`]) or standing (the second), and the end of "lie down on
/// sofa" lying.
pub fn msr_split(msr: &Dataset, per_sequence: usize) -> PostureSplit {
    let mut split = PostureSplit::default();
    for r in &msr.recordings {
        let (posture, from, to) = match r.label.as_str() {
            "walk" => (Posture::Standing, 0.2, 0.8),
            "sit still" if msr_sits(&r.id) => (Posture::Sitting, 0.2, 0.8),
            "sit still" => (Posture::Standing, 0.2, 0.8),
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

/// Whether an MSRDailyActivity3D recording is its activity's seated repetition: every subject
/// does each activity twice, once sitting on the sofa (`e01`) and once standing (`e02`). Measured
/// on "sit still" (the medians of every subject's frames): the `e02` heads are 0.52 m higher
/// (0.58 against 0.06 m in the camera's frame), their pelvises 0.43 m higher and 0.55 m nearer
/// the camera (in front of the sofa), and their thighs point straight down (cosine 0.99 to the
/// vertical, against 0.1 to 0.4 for `e01`). Until session 27 both were labelled sitting.
pub fn msr_sits(id: &str) -> bool {
    !id.contains("_e02")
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

/// UTD-MHAD posture test samples by the rule above: `per_sequence` frames per recording and
/// part.
pub fn utd_samples(utd: &Dataset, per_sequence: usize) -> Vec<PostureSample> {
    let mut out = Vec::new();
    let mut take = |r: &Recording, from: f64, to: f64, posture: Posture| {
        for f in pick(r, from, to, per_sequence) {
            out.push(PostureSample {
                skeleton: r.bodies[0][f].clone(),
                posture,
            });
        }
    };
    for r in &utd.recordings {
        let action: u32 = r
            .extra
            .get("action_id")
            .and_then(|a| a.parse().ok())
            .unwrap_or(0);
        match action {
            1..=11 | 13..=20 | 22 | 23 => take(r, 0.1, 0.9, Posture::Standing),
            24 => {
                take(r, 0.0, 0.05, Posture::Sitting);
                take(r, 0.95, 1.0, Posture::Standing);
            }
            25 => {
                take(r, 0.0, 0.05, Posture::Standing);
                take(r, 0.95, 1.0, Posture::Sitting);
            }
            _ => {}
        }
    }
    out
}

/// SBU Kinect Interaction posture test samples: everyone in it stands (two people approaching,
/// pushing, hugging, kicking, ...), so `per_sequence` frames of each person between 10 % and
/// 90 % of each recording, all standing. Its camera stands about at head height, 2 m from the
/// people: a placement none of the training recordings has.
pub fn sbu_samples(sbu: &Dataset, per_sequence: usize) -> Vec<PostureSample> {
    let mut out = Vec::new();
    for r in &sbu.recordings {
        for f in pick(r, 0.1, 0.9, per_sequence) {
            for body in &r.bodies {
                if let Some(s) = body.get(f) {
                    out.push(PostureSample {
                        skeleton: s.clone(),
                        posture: Posture::Standing,
                    });
                }
            }
        }
    }
    out
}

/// Training augmentation: `copies` extra copies of each sample turned about the vertical axis by
/// a random angle (a posture does not change when the person turns).
pub fn yaw_augment(samples: &[PostureSample], copies: usize, seed: u64) -> Vec<PostureSample> {
    augment(samples, copies, seed, |s, rng| {
        rotate_yaw(s, rng.gen_range(0.0..std::f64::consts::TAU))
    })
}

/// `samples`, then `copies` copies of each made by `copy` with one seeded generator (drawn from
/// in sample order, so a seed gives the same copies).
fn augment(
    samples: &[PostureSample],
    copies: usize,
    seed: u64,
    mut copy: impl FnMut(&carebridge_har::Skeleton, &mut Xoshiro256PlusPlus) -> carebridge_har::Skeleton,
) -> Vec<PostureSample> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut out = samples.to_vec();
    for s in samples {
        for _ in 0..copies {
            out.push(PostureSample {
                skeleton: copy(&s.skeleton, &mut rng),
                posture: s.posture,
            });
        }
    }
    out
}

/// Training augmentation for camera placement: `copies` extra copies of each sample turned about
/// the vertical axis by a random angle (as [`yaw_augment`]) and then seen from another camera:
/// the camera moved by up to ±0.8 m sideways, ±0.6 m up or down and ±1 m nearer or farther
/// (the body's torso kept between 1.2 and 4.5 m away) and pitched by up to ±15° about its own
/// horizontal axis. A posture does not change when the robot's camera stands elsewhere; the
/// thesis's encoding (each joint's direction from the camera) does, which SBU Kinect
/// Interaction's camera, higher than MSRDailyActivity3D's, showed (EVALUATION.md, "Posture
/// across sensors").
pub fn camera_augment(samples: &[PostureSample], copies: usize, seed: u64) -> Vec<PostureSample> {
    use carebridge_har::skeleton::Joint;
    augment(samples, copies, seed, |s, rng| {
        let yaw: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
        let dx: f64 = rng.gen_range(-0.8..0.8);
        let dy: f64 = rng.gen_range(-0.6..0.6);
        let dz: f64 = rng.gen_range(-1.0..1.0);
        let pitch: f64 = rng.gen_range(-15f64..15.0).to_radians();
        let turned = rotate_yaw(s, yaw);
        let torso_z = turned.joint_or_closest(Joint::Torso)[2];
        let dz = (torso_z + dz).clamp(1.2, 4.5) - torso_z;
        let (sin, cos) = pitch.sin_cos();
        turned.map_points(|p| {
            let (x, y, z) = (p[0] + dx, p[1] + dy, p[2] + dz);
            [x, cos * y - sin * z, sin * y + cos * z]
        })
    })
}

/// Calibration of a posture net on held-out samples.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CalibrationReport {
    /// Expected calibration error (10 bins) of the uncalibrated softmax...
    pub ece_raw: f64,
    /// ...and of the calibrated probabilities.
    pub ece_calibrated: f64,
    /// Share of the samples the calibrated net calls unknown.
    pub unknown_share: f64,
    /// Samples.
    pub samples: usize,
}

/// Expected calibration error of `clf` on `samples`, before (temperature 1) and after its
/// calibration, and how many it calls unknown.
pub fn calibration_report(
    clf: &carebridge_har::posture::PostureClassifier,
    samples: &[PostureSample],
) -> CalibrationReport {
    use carebridge_har::posture::calibrate::expected_calibration_error;
    let labels: Vec<usize> = samples.iter().map(|s| s.posture.index()).collect();
    let mut raw = clf.clone();
    raw.calibration = Default::default();
    let probs = |c: &carebridge_har::posture::PostureClassifier| -> Vec<[f32; 3]> {
        samples
            .iter()
            .map(|s| c.probabilities(&s.skeleton))
            .collect()
    };
    CalibrationReport {
        ece_raw: expected_calibration_error(&probs(&raw), &labels, 10),
        ece_calibrated: expected_calibration_error(&probs(clf), &labels, 10),
        unknown_share: samples
            .iter()
            .filter(|s| clf.read(&s.skeleton).posture.is_none())
            .count() as f64
            / samples.len().max(1) as f64,
        samples: samples.len(),
    }
}

/// Postures over whole recordings: per-frame accuracy and changes per minute, frame by frame
/// (the argmax, as the stream answered before the filter) and filtered.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StabilityReport {
    /// Recordings.
    pub recordings: usize,
    /// Minutes of recording.
    pub minutes: f64,
    /// Per-frame accuracy of the argmax.
    pub raw_accuracy: f64,
    /// Per-frame accuracy of the filtered posture (unknown counts as wrong).
    pub filtered_accuracy: f64,
    /// Share of frames the filter reports unknown.
    pub filtered_unknown: f64,
    /// Changes of the argmax per minute.
    pub raw_changes_per_min: f64,
    /// Reported changes per minute after the filter.
    pub filtered_changes_per_min: f64,
}

/// Run every CAD-60 recording whose posture is unambiguous ([`cad60_posture`]) through the net
/// and a [`carebridge_har::posture::filter::PostureFilter`], at the dataset's frame rate.
pub fn cad60_stability(
    cad: &Dataset,
    clf: &carebridge_har::posture::PostureClassifier,
    net_model: carebridge_har::SkeletonModel,
    params: carebridge_har::posture::filter::FilterParams,
) -> StabilityReport {
    use carebridge_har::posture::filter::PostureFilter;
    let (mut frames, mut raw_ok, mut filt_ok, mut unknown) = (0usize, 0usize, 0usize, 0usize);
    let (mut raw_changes, mut filt_changes, mut recordings) = (0usize, 0usize, 0usize);
    for r in &cad.recordings {
        let Some(truth) = cad60_posture(&r.label) else {
            continue;
        };
        recordings += 1;
        let fps = r.fps(cad.fps);
        let mut filter = PostureFilter::new(params);
        let mut last_raw = None;
        let mut reported = false;
        for (i, s) in r.bodies[0].iter().enumerate() {
            let s = s.convert(net_model);
            let reading = clf.read(&s);
            let raw =
                Posture::ALL[carebridge_har::posture::calibrate::argmax(&reading.probabilities).0];
            if last_raw.is_some_and(|l| l != raw) {
                raw_changes += 1;
            }
            last_raw = Some(raw);
            let f = filter.update(
                i as f64 / fps,
                reading.posture.map(|_| reading.probabilities),
            );
            // the first report is not a change
            if f.changed && reported {
                filt_changes += 1;
            }
            reported |= f.posture.is_some();
            frames += 1;
            raw_ok += usize::from(raw == truth);
            filt_ok += usize::from(f.posture == Some(truth));
            unknown += usize::from(f.posture.is_none());
        }
    }
    let minutes = frames as f64 / cad.fps / 60.0;
    let n = frames.max(1) as f64;
    StabilityReport {
        recordings,
        minutes,
        raw_accuracy: raw_ok as f64 / n,
        filtered_accuracy: filt_ok as f64 / n,
        filtered_unknown: unknown as f64 / n,
        raw_changes_per_min: raw_changes as f64 / minutes.max(1e-9),
        filtered_changes_per_min: filt_changes as f64 / minutes.max(1e-9),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use carebridge_har::skeleton::{vec3, Joint, SkeletonModel};
    use carebridge_har::Skeleton;

    fn standing() -> PostureSample {
        let m = SkeletonModel::Nite15;
        let joints = m
            .joints()
            .iter()
            .enumerate()
            .map(|(i, _)| {
                [
                    0.1 * (i as f64).sin(),
                    0.8 - 0.12 * i as f64,
                    2.5 + 0.02 * i as f64,
                ]
            })
            .collect();
        PostureSample {
            skeleton: Skeleton::new(m, joints).unwrap(),
            posture: Posture::Standing,
        }
    }

    #[test]
    fn camera_copies_are_the_same_body_seen_from_elsewhere() {
        let s = standing();
        let out = camera_augment(std::slice::from_ref(&s), 20, 7);
        assert_eq!(out.len(), 21, "the original and 20 copies");
        assert_eq!(out[0].skeleton, s.skeleton);
        let dist = |k: &Skeleton, a: usize, b: usize| vec3::dist(k.joints()[a], k.joints()[b]);
        let n = s.skeleton.joints().len();
        let mut moved = 0;
        for c in &out[1..] {
            assert_eq!(c.posture, Posture::Standing);
            // a rigid motion: every distance between joints is kept
            for a in 0..n {
                for b in a + 1..n {
                    assert!((dist(&c.skeleton, a, b) - dist(&s.skeleton, a, b)).abs() < 1e-9);
                }
            }
            let z = c.skeleton.joint_or_closest(Joint::Torso)[2];
            // the pitch moves the torso off the clamped distance by at most a few centimetres
            assert!((0.9..=4.8).contains(&z), "{z}");
            if vec3::dist(
                c.skeleton.joint_or_closest(Joint::Torso),
                s.skeleton.joint_or_closest(Joint::Torso),
            ) > 0.1
            {
                moved += 1;
            }
        }
        assert!(moved >= 15, "the camera moves: {moved} of 20");
        let again = camera_augment(&[s], 20, 7);
        assert!(
            out.iter()
                .zip(&again)
                .all(|(a, b)| a.skeleton == b.skeleton),
            "seeded"
        );
    }
}
