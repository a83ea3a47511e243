//! The fall synthesiser: no real fall recordings are available, so falls are built from real
//! frames ([`kinds`]: eleven kinds). For a fall from standing or walking, a real sequence plays
//! for a while; then its last pose rotates about the feet (a horizontal axis through their
//! midpoint, perpendicular to a random fall direction) from upright to horizontal over the fall
//! duration with a constant angular acceleration (θ(τ) = 90°·(τ/d)²); then real lying frames
//! follow, laid flat on the floor where the body landed. Every joint of every frame gets
//! Gaussian tracker-like noise. All random choices take the seed. [`synthesize_fall`] is the
//! fall from walking with every frame tracked.

pub mod kinds;
mod landing;
pub mod seated;

pub use kinds::{synthesize_kind, FallKind, FallSources, KindFall, Start, SynthFrame};

use crate::error::{HarError, Result};
use crate::skeleton::{vec3, Joint, Point, Skeleton};
use rand_distr::Normal;
use serde::{Deserialize, Serialize};

/// Shape of a synthesised fall.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FallSynthParams {
    /// Frames per second of the output.
    pub fps: f64,
    /// Seconds of standing before the fall.
    pub standing_s: f64,
    /// Shortest and longest fall duration, seconds (drawn uniformly).
    pub fall_duration_s: (f64, f64),
    /// The same for a slow collapse ([`FallKind::SlowCollapse`]).
    pub slow_collapse_s: (f64, f64),
    /// The same for a fall from a chair ([`FallKind::FromSitting`]).
    pub from_sitting_s: (f64, f64),
    /// The same for a fall onto the buttocks ([`FallKind::EndsSeated`]).
    pub seated_fall_s: (f64, f64),
    /// The same for a slow slide off a chair ([`FallKind::SlidesFromChair`]).
    pub slide_s: (f64, f64),
    /// Seconds of lying after the fall.
    pub lying_s: f64,
    /// Seconds on the floor after a fall not seen as one ([`FallKind::seen_falling`]): long
    /// enough to be warned for being still down, and to escalate.
    pub still_floor_s: f64,
    /// Seconds a fall out of view stays unseen before the body is found on the floor.
    pub found_after_s: f64,
    /// Standard deviation of the per-joint noise, metres.
    pub noise_m: f64,
}

impl Default for FallSynthParams {
    fn default() -> Self {
        Self {
            fps: 30.0,
            standing_s: 3.0,
            fall_duration_s: (0.8, 1.4),
            slow_collapse_s: (3.0, 5.0),
            from_sitting_s: (1.0, 1.6),
            seated_fall_s: (0.6, 1.0),
            slide_s: (2.0, 5.0),
            lying_s: 15.0,
            still_floor_s: 80.0,
            found_after_s: 20.0,
            noise_m: 0.015,
        }
    }
}

impl FallSynthParams {
    /// The tracker noise, once the frame rate and durations are checked to be positive.
    pub(crate) fn checked_noise(&self) -> Result<Normal<f64>> {
        if self.fps.is_nan() || self.fps <= 0.0 || self.fall_duration_s.0 <= 0.0 {
            return Err(HarError::InvalidParameter {
                name: "fall synthesis",
                reason: "fps and fall duration must be positive".into(),
            });
        }
        Normal::new(0.0, self.noise_m.max(0.0)).map_err(|e| HarError::InvalidParameter {
            name: "noise_m",
            reason: e.to_string(),
        })
    }
}

/// A synthesised sequence with the times at which its phases begin.
#[derive(Debug, Clone)]
pub struct SynthFall {
    /// (time in seconds, pose) per frame.
    pub frames: Vec<(f64, Skeleton)>,
    /// When the body starts to fall.
    pub fall_start_s: f64,
    /// When it reaches the floor.
    pub impact_s: f64,
}

/// A fall from walking ([`FallKind::FromWalking`]) built from real walking (or standing)
/// frames and real lying frames of one skeleton model, every frame tracked: the fall the demo,
/// `robot replay --fall` and the posture net's fall checks stream. The lying frames are laid
/// flat on the floor where the body landed, as for every kind (until session 32 this was a
/// synthesiser of its own that moved them there unturned, so that lying frames a tracker had
/// lost could leave the head 1.4 m up after the "impact").
pub fn synthesize_fall(
    standing: &[Skeleton],
    lying: &[Skeleton],
    params: &FallSynthParams,
    seed: u64,
) -> Result<SynthFall> {
    let fall = synthesize_kind(
        FallKind::FromWalking,
        FallSources {
            before: standing,
            sitting: &[],
            lying,
        },
        params,
        seed,
    )?;
    Ok(SynthFall {
        frames: fall
            .frames
            .into_iter()
            .filter_map(|f| f.skeleton.map(|s| (f.t, s)))
            .collect(),
        fall_start_s: fall.fall_start_s,
        impact_s: fall.impact_s,
    })
}

pub(crate) fn feet_midpoint(s: &Skeleton) -> Point {
    vec3::mid(
        s.joint_or_closest(Joint::LeftFoot),
        s.joint_or_closest(Joint::RightFoot),
    )
}

/// Rodrigues' rotation of `p` about the axis through `pivot` along unit vector `axis`.
pub(crate) fn rotate_about(p: Point, pivot: Point, axis: Point, theta: f64) -> Point {
    let v = vec3::sub(p, pivot);
    let (s, c) = theta.sin_cos();
    let k = axis;
    let kxv = [
        k[1] * v[2] - k[2] * v[1],
        k[2] * v[0] - k[0] * v[2],
        k[0] * v[1] - k[1] * v[0],
    ];
    let kdv = k[0] * v[0] + k[1] * v[1] + k[2] * v[2];
    let mut out = [0.0; 3];
    for i in 0..3 {
        out[i] = pivot[i] + v[i] * c + kxv[i] * s + k[i] * kdv * (1.0 - c);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::SkeletonModel;

    fn upright() -> Skeleton {
        // a crude standing body: joints spread along y from the feet (y = 0) up
        let m = SkeletonModel::Nite15;
        let joints = m
            .joints()
            .iter()
            .map(|j| match j {
                Joint::LeftFoot => [0.1, 0.0, 2.0],
                Joint::RightFoot => [-0.1, 0.0, 2.0],
                Joint::Head => [0.0, 1.7, 2.0],
                _ => [0.0, 1.0, 2.0],
            })
            .collect();
        Skeleton::new(m, joints).unwrap()
    }

    #[test]
    fn the_body_ends_horizontal_at_floor_level() {
        let s = upright();
        let params = FallSynthParams {
            noise_m: 0.0,
            ..FallSynthParams::default()
        };
        let fall = synthesize_fall(
            std::slice::from_ref(&s),
            std::slice::from_ref(&s),
            &params,
            3,
        )
        .unwrap();
        assert!((fall.fall_start_s - 3.0).abs() < 1e-9);
        // from the first turned frame to the last, at 30 fps: 0.8 to 1.4 s less one frame
        let d = fall.impact_s - fall.fall_start_s;
        assert!(
            (0.8 - 1.0 / 30.0 - 1e-9..=1.4).contains(&d),
            "fall took {d}"
        );
        // at impact the head is at the feet's height and 1.7 m from them
        let (_, at_impact) = fall
            .frames
            .iter()
            .find(|(t, _)| (*t - fall.impact_s).abs() < 1e-9)
            .unwrap();
        let head = at_impact.joint(Joint::Head).unwrap();
        assert!(head[1].abs() < 1e-9, "head height {}", head[1]);
        assert!((vec3::dist(head, [0.0, 0.0, 2.0]) - 1.7).abs() < 1e-9);
        // same seed, same fall; another seed, another direction
        let again = synthesize_fall(
            std::slice::from_ref(&s),
            std::slice::from_ref(&s),
            &params,
            3,
        )
        .unwrap();
        assert_eq!(again.frames.len(), fall.frames.len());
        assert_eq!(again.frames[120].1, fall.frames[120].1);
        let other = synthesize_fall(
            std::slice::from_ref(&s),
            std::slice::from_ref(&s),
            &params,
            4,
        )
        .unwrap();
        assert_ne!(other.frames[120].1, fall.frames[120].1);
    }

    #[test]
    fn no_frames_is_an_error() {
        assert!(synthesize_fall(&[], &[upright()], &FallSynthParams::default(), 1).is_err());
    }
}
