//! Posture probabilities a caregiver can read: the net's three outputs turned into
//! probabilities that sum to one (a softmax of its logits) and calibrated by one temperature
//! fitted on held-out subjects (temperature scaling: the T minimising the negative
//! log-likelihood of the validation samples), and an `unknown` posture when the body is
//! implausible or the top probability is below a threshold chosen on the same validation data.

use crate::skeleton::{vec3, Joint, Skeleton};
use serde::{Deserialize, Serialize};

/// The calibration of a posture net (identity for a net trained before calibration existed).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Calibration {
    /// Softmax temperature applied to the logits.
    pub temperature: f64,
    /// A top probability below this is `unknown`.
    pub unknown_below: f64,
}

impl Default for Calibration {
    fn default() -> Self {
        Self {
            temperature: 1.0,
            unknown_below: 0.0,
        }
    }
}

/// Softmax of `logits / temperature`.
pub fn softmax(logits: &[f32; 3], temperature: f64) -> [f32; 3] {
    let t = if temperature.is_finite() && temperature > 1e-6 {
        temperature
    } else {
        1.0
    };
    let m = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let mut e = [0f64; 3];
    let mut sum = 0.0;
    for k in 0..3 {
        e[k] = ((f64::from(logits[k]) - f64::from(m)) / t).exp();
        sum += e[k];
    }
    let mut out = [0f32; 3];
    for k in 0..3 {
        out[k] = (e[k] / sum) as f32;
    }
    out
}

fn nll(logits: &[[f32; 3]], labels: &[usize], t: f64) -> f64 {
    logits
        .iter()
        .zip(labels)
        .map(|(l, &y)| -(f64::from(softmax(l, t)[y.min(2)]).max(1e-12)).ln())
        .sum::<f64>()
}

/// The temperature that minimises the negative log-likelihood (golden-section search over
/// log T in [ln 0.05, ln 50]).
pub fn fit_temperature(logits: &[[f32; 3]], labels: &[usize]) -> f64 {
    if logits.is_empty() {
        return 1.0;
    }
    let (mut a, mut b) = ((0.05f64).ln(), (50.0f64).ln());
    let g = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..60 {
        let c = b - g * (b - a);
        let d = a + g * (b - a);
        if nll(logits, labels, c.exp()) < nll(logits, labels, d.exp()) {
            b = d;
        } else {
            a = c;
        }
    }
    ((a + b) / 2.0).exp()
}

/// Expected calibration error: the sample-weighted gap between mean confidence and accuracy
/// over `bins` equal-width bins of the top probability.
pub fn expected_calibration_error(probs: &[[f32; 3]], labels: &[usize], bins: usize) -> f64 {
    let bins = bins.max(1);
    let mut count = vec![0usize; bins];
    let mut conf = vec![0f64; bins];
    let mut hit = vec![0f64; bins];
    for (p, &y) in probs.iter().zip(labels) {
        let (best, top) = argmax(p);
        let b = ((f64::from(top) * bins as f64) as usize).min(bins - 1);
        count[b] += 1;
        conf[b] += f64::from(top);
        hit[b] += f64::from(u8::from(best == y));
    }
    let n = probs.len().max(1) as f64;
    (0..bins)
        .filter(|&b| count[b] > 0)
        .map(|b| (conf[b] - hit[b]).abs() / n)
        .sum()
}

/// The index and value of the largest probability.
pub fn argmax(p: &[f32; 3]) -> (usize, f32) {
    let mut best = 0;
    for k in 1..3 {
        if p[k] > p[best] {
            best = k;
        }
    }
    (best, p[best])
}

/// The unknown threshold: the `quantile` of the top probability over the validation samples the
/// net gets right (so that about that share of right answers would be withheld), never above
/// 0.5.
pub fn unknown_threshold(probs: &[[f32; 3]], labels: &[usize], quantile: f64) -> f64 {
    let mut tops: Vec<f64> = probs
        .iter()
        .zip(labels)
        .filter_map(|(p, &y)| {
            let (best, top) = argmax(p);
            (best == y).then_some(f64::from(top))
        })
        .collect();
    if tops.is_empty() {
        return 0.0;
    }
    tops.sort_by(f64::total_cmp);
    let i = ((quantile.clamp(0.0, 1.0) * tops.len() as f64) as usize).min(tops.len() - 1);
    tops[i].min(0.5)
}

/// A head this far below both feet (metres) is upside down: someone lying with their feet up on
/// a bed or a sofa's arm has their head at most about 0.5 m below them. No frame of CAD-60,
/// MSRDailyActivity3D, SBU or UTD-MHAD is (213,599 frames).
pub const HEAD_BELOW_FEET_M: f64 = 0.6;

/// Whether a pose's head is [`HEAD_BELOW_FEET_M`] below both its feet: on a frame whose y points
/// down (the Azure Kinect SDK's, a ROS optical frame), everyone is.
pub fn upside_down(s: &Skeleton) -> bool {
    let head = s.joint_or_closest(Joint::Head)[1];
    let feet = s.joint_or_closest(Joint::LeftFoot)[1].min(s.joint_or_closest(Joint::RightFoot)[1]);
    head < feet - HEAD_BELOW_FEET_M
}

/// Whether a pose could be a person: a trunk (neck to pelvis) of 0.1-1.2 m, the head within
/// 0.8 m of the neck, shoulders at most 1 m apart, no joint more than 2 m from the pelvis (wide
/// enough for the trackers' own noise on real recordings), and not [`upside_down`].
/// Trackers sometimes fit a skeleton to a chair or a coat; those are not postures. An upside-down
/// body read by the net was "lying" at 1.00 (session 34): the net never saw one.
pub fn plausible(s: &Skeleton) -> bool {
    let pelvis = vec3::mid(
        s.joint_or_closest(Joint::LeftHip),
        s.joint_or_closest(Joint::RightHip),
    );
    let neck = s.joint_or_closest(Joint::Neck);
    let trunk = vec3::dist(neck, pelvis);
    let head = vec3::dist(s.joint_or_closest(Joint::Head), neck);
    let shoulders = vec3::dist(
        s.joint_or_closest(Joint::LeftShoulder),
        s.joint_or_closest(Joint::RightShoulder),
    );
    (0.1..=1.2).contains(&trunk)
        && head <= 0.8
        && shoulders <= 1.0
        && s.joints().iter().all(|&p| vec3::dist(p, pelvis) <= 2.0)
        && !upside_down(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn softmax_sums_to_one_and_temperature_flattens_it() {
        let l = [4.0, 1.0, -2.0];
        let p = softmax(&l, 1.0);
        assert!((p.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        let flat = softmax(&l, 10.0);
        assert!(flat[0] < p[0] && flat[0] > flat[1]);
    }

    #[test]
    fn the_fitted_temperature_undoes_overconfidence() {
        // logits three times too confident: class 0 is right 80 % of the time, which a logit
        // gap of ln 8 over the other two says exactly; the net says 3·ln 8
        let gap = 3.0 * 8f32.ln();
        let mut logits = vec![];
        let mut labels = vec![];
        for i in 0..1000 {
            logits.push([gap, 0.0, 0.0]);
            labels.push(if i % 10 < 8 { 0 } else { 1 + i % 2 });
        }
        let t = fit_temperature(&logits, &labels);
        assert!((t - 3.0).abs() < 0.2, "temperature {t}");
        let raw: Vec<[f32; 3]> = logits.iter().map(|l| softmax(l, 1.0)).collect();
        let cal: Vec<[f32; 3]> = logits.iter().map(|l| softmax(l, t)).collect();
        let (e_raw, e_cal) = (
            expected_calibration_error(&raw, &labels, 10),
            expected_calibration_error(&cal, &labels, 10),
        );
        assert!(e_cal < 0.02 && e_raw > 0.15, "ECE {e_raw} → {e_cal}");
    }

    #[test]
    fn a_threshold_from_the_right_answers_and_implausible_bodies() {
        let probs = [
            [0.9, 0.05, 0.05],
            [0.6, 0.3, 0.1],
            [0.2, 0.7, 0.1],
            [0.4, 0.5, 0.1],
        ];
        let labels = [0, 0, 1, 0];
        // right answers' tops: 0.6, 0.7, 0.9; the 0th quantile is 0.6, capped at 0.5
        assert_eq!(unknown_threshold(&probs, &labels, 0.0), 0.5);
        assert!(unknown_threshold(&[], &[], 0.1) == 0.0);
        let m = crate::SkeletonModel::Nite15;
        let body: Vec<_> = m
            .joints()
            .iter()
            .map(|j| match j {
                Joint::Head => [0.0, 1.65, 2.0],
                Joint::Neck | Joint::LeftShoulder | Joint::RightShoulder => match j {
                    Joint::LeftShoulder => [0.18, 1.45, 2.0],
                    Joint::RightShoulder => [-0.18, 1.45, 2.0],
                    _ => [0.0, 1.45, 2.0],
                },
                Joint::LeftHip => [0.1, 0.95, 2.0],
                Joint::RightHip => [-0.1, 0.95, 2.0],
                _ => [0.0, 0.8, 2.0],
            })
            .collect();
        let s = Skeleton::new(m, body.clone()).unwrap();
        assert!(plausible(&s));
        let squashed = s.map_points(|p| [p[0] * 0.1, p[1] * 0.1, p[2]]);
        assert!(!plausible(&squashed), "a body a tenth the size");
        let mut far = body;
        far[0] = [0.0, 5.0, 2.0];
        assert!(
            !plausible(&Skeleton::new(m, far).unwrap()),
            "a head 4 m off"
        );
        let y_down = s.map_points(|[x, y, z]| [-x, -y, z]);
        assert!(
            upside_down(&y_down) && !plausible(&y_down),
            "y pointing down"
        );
        assert!(!upside_down(&s));
    }
}
