//! Falls of every kind, built only from real frames. No real fall recordings are available, so
//! each fall joins real recorded poses with a synthetic transition:
//!
//! 1. **before**: real frames of the person standing, walking or sitting, as recorded.
//! 2. **the fall**: for falls from standing or walking (and those ending on the side, face
//!    down, with the legs lost or out of view), the last real pose rotates about the feet to
//!    horizontal with a constant angular acceleration (θ = 90°·(τ/d)², d in 0.8-1.4 s). From
//!    sitting, the last sitting pose moves joint by joint to the landing pose, accelerating
//!    (τ², 1.0-1.6 s). A slow collapse goes from standing to a real sitting pose lowered to the
//!    floor (the knees give way: the body crouches with no chair under it), then to the
//!    landing pose, each half eased (smoothstep), 3-5 s in all. A fall that ends seated goes
//!    from standing to a real sitting pose put on the floor (`seated`), accelerating (τ²,
//!    0.6-1.0 s: onto the buttocks), and stays there. A slide off a chair goes from the real
//!    chair pose to the same seated on the floor 0.3 m ahead, eased over 2-5 s: no sudden
//!    descent, and seated, not lying. A fall found on the floor falls as from standing, out of
//!    view, and is seen again only 20 s later, lying.
//! 3. **on the floor**: real lying frames (the end of a lie-down recording), turned so that the
//!    trunk lies flat along the fall direction, rolled about the trunk (0° on the back, 90° on
//!    the side, 180° face down), the pelvis put a body's thickness above the floor where the
//!    fall ended; joints that would sink into the floor rest on it. The floor is where the
//!    before frames' feet are. Seated on the floor, the real sitting frames follow instead, the
//!    trunk upright and the legs stretched out in front.
//!
//! With the legs lost from view, the knees, ankles and feet are untracked from the start of the
//! fall (reported at the hips, as a tracker inferring them would); with tracking lost, the body
//! vanishes once its head is 0.4-0.8 m above the floor and never comes back. Falls not seen as
//! falls ([`FallKind::seen_falling`]) stay on the floor 80 s rather than 15, long enough to be
//! warned for it. Every joint of every frame gets Gaussian tracker noise. All random choices
//! take the seed.

use super::landing::Landing;
use super::seated::{seat_shift, seated_on_floor};
use super::{feet_midpoint, rotate_about, FallSynthParams};
use crate::error::{HarError, Result};
use crate::floor::pelvis;
use crate::skeleton::{vec3, Joint, Point, Skeleton};
use rand::{Rng, SeedableRng};
use rand_distr::Distribution;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

/// The kinds of fall the benchmark covers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FallKind {
    /// Standing still, then falling over.
    FromStanding,
    /// Walking, then falling over.
    FromWalking,
    /// From a chair to the floor.
    FromSitting,
    /// A slide to the floor over 3 s or more.
    SlowCollapse,
    /// Ending on the side.
    OnSide,
    /// Ending face down.
    FaceDown,
    /// The legs out of view from the start of the fall.
    LegsLost,
    /// The body lost from view before it reaches the floor.
    LostTracking,
    /// Onto the buttocks, ending seated on the floor with the trunk upright.
    EndsSeated,
    /// Sliding slowly off a chair (2-5 s) to sitting on the floor, and staying there: no
    /// sudden descent, not lying.
    SlidesFromChair,
    /// Falling out of view, then found lying on the floor (the robot comes into the room): the
    /// fall itself is never seen.
    FoundOnFloor,
}

impl FallKind {
    /// Every kind, in table order.
    pub const ALL: [FallKind; 11] = [
        Self::FromStanding,
        Self::FromWalking,
        Self::FromSitting,
        Self::SlowCollapse,
        Self::OnSide,
        Self::FaceDown,
        Self::LegsLost,
        Self::LostTracking,
        Self::EndsSeated,
        Self::SlidesFromChair,
        Self::FoundOnFloor,
    ];

    /// A stable name.
    pub fn name(self) -> &'static str {
        match self {
            Self::FromStanding => "from_standing",
            Self::FromWalking => "from_walking",
            Self::FromSitting => "from_sitting",
            Self::SlowCollapse => "slow_collapse",
            Self::OnSide => "on_side",
            Self::FaceDown => "face_down",
            Self::LegsLost => "legs_lost",
            Self::LostTracking => "lost_tracking",
            Self::EndsSeated => "ends_seated",
            Self::SlidesFromChair => "slides_from_chair",
            Self::FoundOnFloor => "found_on_floor",
        }
    }

    /// Whether the fall is seen as one (sudden, or ending clearly lying on the floor, in view),
    /// so that it is to be warned within seconds of the impact. The others, a slow slide to
    /// sitting on the floor and someone found on the floor, are warned once the body has been
    /// down for `still_down_s`.
    pub fn seen_falling(self) -> bool {
        !matches!(self, Self::SlidesFromChair | Self::FoundOnFloor)
    }

    /// Which real frames the fall starts from.
    pub fn starts_from(self) -> Start {
        match self {
            Self::FromWalking | Self::LegsLost => Start::Walking,
            Self::FromSitting | Self::SlidesFromChair => Start::Sitting,
            _ => Start::Standing,
        }
    }
}

/// The real frames a fall begins with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Start {
    /// Standing still.
    Standing,
    /// Walking.
    Walking,
    /// Sitting.
    Sitting,
}

/// One frame of a synthesised fall.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthFrame {
    /// Seconds from the start.
    pub t: f64,
    /// The pose; `None` when the body is lost from view.
    pub skeleton: Option<Skeleton>,
    /// Whether the legs are tracked.
    pub legs_tracked: bool,
}

/// A synthesised fall of one kind.
#[derive(Debug, Clone)]
pub struct KindFall {
    /// Its kind.
    pub kind: FallKind,
    /// The frames.
    pub frames: Vec<SynthFrame>,
    /// When the body starts to fall.
    pub fall_start_s: f64,
    /// When it reaches the floor.
    pub impact_s: f64,
}

/// The real frames a fall is built from (one skeleton model).
#[derive(Debug, Clone, Copy)]
pub struct FallSources<'a> {
    /// The frames before the fall (standing, walking or sitting as the kind says), in order.
    pub before: &'a [Skeleton],
    /// Sitting frames: the slow collapse's crouch (the last), and the frames a fall that ends
    /// seated plays on the floor.
    pub sitting: &'a [Skeleton],
    /// Lying frames (the end of a lie-down), in order.
    pub lying: &'a [Skeleton],
}

/// How far ahead of where it sat the pelvis ends when sliding off a chair.
const SLIDE_AHEAD_M: f64 = 0.3;

const LEG_JOINTS: [Joint; 6] = [
    Joint::LeftKnee,
    Joint::LeftAnkle,
    Joint::LeftFoot,
    Joint::RightKnee,
    Joint::RightAnkle,
    Joint::RightFoot,
];

fn lerp_pose(a: &Skeleton, b: &Skeleton, w: f64) -> Skeleton {
    let bj = b.joints();
    let mut i = 0;
    a.map_points(|p| {
        let q = bj[i];
        i += 1;
        [
            p[0] + (q[0] - p[0]) * w,
            p[1] + (q[1] - p[1]) * w,
            p[2] + (q[2] - p[2]) * w,
        ]
    })
}

/// Index `i` of frames 0..len played forth and back.
fn ping_pong(i: usize, len: usize) -> usize {
    if len < 2 {
        return 0;
    }
    let period = 2 * (len - 1);
    let m = i % period;
    if m < len {
        m
    } else {
        period - m
    }
}

fn smoothstep(x: f64) -> f64 {
    x * x * (3.0 - 2.0 * x)
}

/// Legs untracked: reported at the hip of their side.
fn without_legs(s: &Skeleton) -> Skeleton {
    let model = s.model();
    let lh = s.joint_or_closest(Joint::LeftHip);
    let rh = s.joint_or_closest(Joint::RightHip);
    let joints = model.joints();
    let mut i = 0;
    s.map_points(|p| {
        let j = joints[i];
        i += 1;
        if LEG_JOINTS.contains(&j) {
            if j.name().starts_with("left") {
                lh
            } else {
                rh
            }
        } else {
            p
        }
    })
}

/// Build one fall of `kind` from real frames.
pub fn synthesize_kind(
    kind: FallKind,
    sources: FallSources<'_>,
    params: &FallSynthParams,
    seed: u64,
) -> Result<KindFall> {
    let (Some(last_before), Some(first_lying)) = (sources.before.last(), sources.lying.first())
    else {
        return Err(HarError::NotEnoughData(
            "a fall needs frames before it and lying frames".into(),
        ));
    };
    if matches!(
        kind,
        FallKind::SlowCollapse | FallKind::EndsSeated | FallKind::SlidesFromChair
    ) && sources.sitting.is_empty()
    {
        return Err(HarError::NotEnoughData(format!(
            "a fall of kind {} needs a sitting frame",
            kind.name()
        )));
    }
    let model = last_before.model();
    if sources
        .lying
        .iter()
        .chain(sources.sitting)
        .chain(sources.before)
        .any(|s| s.model() != model)
    {
        return Err(HarError::SkeletonModelMismatch {
            expected: model.name(),
            got: first_lying.model().name(),
        });
    }
    let noise = params.checked_noise()?;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let draw = |rng: &mut Xoshiro256PlusPlus, (lo, hi): (f64, f64)| {
        if hi > lo {
            rng.gen_range(lo..hi)
        } else {
            lo
        }
    };
    let duration = match kind {
        FallKind::SlowCollapse => draw(&mut rng, params.slow_collapse_s),
        FallKind::FromSitting => draw(&mut rng, params.from_sitting_s),
        FallKind::EndsSeated => draw(&mut rng, params.seated_fall_s),
        FallKind::SlidesFromChair => draw(&mut rng, params.slide_s),
        _ => draw(&mut rng, params.fall_duration_s),
    };
    let heading: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
    let dir = [heading.cos(), 0.0, heading.sin()];
    let vanish_below_m = rng.gen_range(0.4..0.8);
    let dt = 1.0 / params.fps;
    // the lower foot of every frame before the fall, lowest first: the floor is the lowest
    let mut feet_y: Vec<f64> = sources
        .before
        .iter()
        .map(|s| {
            s.joint_or_closest(Joint::LeftFoot)[1].min(s.joint_or_closest(Joint::RightFoot)[1])
        })
        .collect();
    feet_y.sort_by(f64::total_cmp);
    let floor_y = feet_y.first().copied().unwrap_or(f64::INFINITY);

    let mut poses: Vec<(Skeleton, bool)> = Vec::new();
    let n_before = (params.standing_s * params.fps).round().max(1.0) as usize;
    let len = sources.before.len();
    for i in 0..n_before {
        // the real frames played forth and back, ending on the last one (the fall starts there)
        let back = ping_pong(n_before - 1 - i, len);
        poses.push((sources.before[len - 1 - back].clone(), true));
    }
    let fall_start = poses.len();
    let n_fall = (duration * params.fps).ceil().max(1.0) as usize;
    let feet = feet_midpoint(last_before);
    let rotates = !matches!(
        kind,
        FallKind::FromSitting
            | FallKind::SlowCollapse
            | FallKind::EndsSeated
            | FallKind::SlidesFromChair
    );
    let seated_end = matches!(kind, FallKind::EndsSeated | FallKind::SlidesFromChair);
    // seated on the floor where the standing pelvis was (one shift for the sitting clip), the
    // pelvis as high above the floor as the standing feet joints' median plus a little
    let feet_median = feet_y.get(feet_y.len() / 2).copied().unwrap_or(floor_y);
    // (sliding off a chair, the pelvis ends a little ahead of where it sat)
    let seat_at = if kind == FallKind::SlidesFromChair {
        let p = pelvis(last_before);
        [
            p[0] + dir[0] * SLIDE_AHEAD_M,
            p[1],
            p[2] + dir[2] * SLIDE_AHEAD_M,
        ]
    } else {
        pelvis(last_before)
    };
    let seat = sources
        .sitting
        .first()
        .map_or([0.0; 3], |sit| seat_shift(sit, seat_at, feet_median));
    let landing_pelvis: Point;
    if rotates {
        let axis = [dir[2], 0.0, -dir[0]];
        let mut landed = last_before.clone();
        for i in 1..=n_fall {
            let tau = i as f64 / n_fall as f64;
            let theta = std::f64::consts::FRAC_PI_2 * tau * tau;
            // feet stay on the floor: nothing sinks below it
            landed = last_before.map_points(|p| {
                let q = rotate_about(p, feet, axis, theta);
                [q[0], q[1].max(floor_y), q[2]]
            });
            poses.push((landed.clone(), kind != FallKind::LegsLost));
        }
        landing_pelvis = pelvis(&landed);
    } else {
        let p = pelvis(last_before);
        let ahead = if kind == FallKind::FromSitting {
            0.35
        } else {
            0.5
        };
        landing_pelvis = [feet[0] + dir[0] * ahead, p[1], feet[2] + dir[2] * ahead];
    }
    let roll = match kind {
        FallKind::OnSide => std::f64::consts::FRAC_PI_2,
        FallKind::FaceDown => std::f64::consts::PI,
        _ => 0.0,
    };
    let landing = Landing {
        trunk: vec3::sub(
            first_lying.joint_or_closest(Joint::Neck),
            pelvis(first_lying),
        ),
        pivot: pelvis(first_lying),
        // the trunk lies from the pelvis towards the head, which fell along `dir`
        dir,
        roll,
        target: landing_pelvis,
        floor_y,
    };
    let first_landed = landing.place(first_lying);
    if !rotates {
        let start = last_before.clone();
        if seated_end {
            let seated = seated_on_floor(&sources.sitting[0], seat, floor_y);
            for i in 1..=n_fall {
                let tau = i as f64 / n_fall as f64;
                // onto the buttocks, accelerating; off a chair, eased (slow throughout)
                let w = if kind == FallKind::EndsSeated {
                    tau * tau
                } else {
                    smoothstep(tau)
                };
                poses.push((lerp_pose(&start, &seated, w), true));
            }
        } else if kind == FallKind::SlowCollapse {
            // a real sitting pose, feet where the standing feet were: crouching, no chair
            let sit = &sources.sitting[sources.sitting.len() - 1];
            let sf = feet_midpoint(sit);
            let sit_low = sit.map_points(|p| {
                [
                    p[0] - sf[0] + feet[0],
                    p[1] - sf[1] + feet[1],
                    p[2] - sf[2] + feet[2],
                ]
            });
            let half = n_fall / 2;
            for i in 1..=n_fall {
                let pose = if i <= half {
                    lerp_pose(&start, &sit_low, smoothstep(i as f64 / half.max(1) as f64))
                } else {
                    let w = (i - half) as f64 / (n_fall - half).max(1) as f64;
                    lerp_pose(&sit_low, &first_landed, smoothstep(w))
                };
                poses.push((pose, true));
            }
        } else {
            for i in 1..=n_fall {
                let tau = i as f64 / n_fall as f64;
                poses.push((lerp_pose(&start, &first_landed, tau * tau), true));
            }
        }
    }
    let mut impact = poses.len() - 1;
    // fallen out of view: the fall and a while after it unseen, then found on the floor
    let mut hidden = 0..0;
    if kind == FallKind::FoundOnFloor {
        let n_unseen = (params.found_after_s * params.fps).round() as usize;
        poses.extend((0..n_unseen).map(|_| (first_landed.clone(), true)));
        hidden = fall_start..poses.len();
        impact = poses.len();
    }
    let on_floor_s = if kind.seen_falling() {
        params.lying_s
    } else {
        params.still_floor_s
    };
    let n_lying = (on_floor_s * params.fps).round() as usize;
    for i in 0..n_lying {
        if seated_end {
            let k = ping_pong(i, sources.sitting.len());
            poses.push((seated_on_floor(&sources.sitting[k], seat, floor_y), true));
            continue;
        }
        let k = ping_pong(i, sources.lying.len());
        poses.push((landing.place(&sources.lying[k]), kind != FallKind::LegsLost));
    }
    let vanish = (fall_start..poses.len())
        .find(|&i| poses[i].0.joint_or_closest(Joint::Head)[1] - floor_y < vanish_below_m)
        .unwrap_or(impact);
    let mut frames = Vec::with_capacity(poses.len());
    for (i, (pose, legs)) in poses.into_iter().enumerate() {
        let t = i as f64 * dt;
        if (kind == FallKind::LostTracking && i >= vanish) || hidden.contains(&i) {
            frames.push(SynthFrame {
                t,
                skeleton: None,
                legs_tracked: false,
            });
            continue;
        }
        let pose = if legs { pose } else { without_legs(&pose) };
        let noisy = pose.map_points(|p| {
            [
                p[0] + noise.sample(&mut rng),
                p[1] + noise.sample(&mut rng),
                p[2] + noise.sample(&mut rng),
            ]
        });
        frames.push(SynthFrame {
            t,
            skeleton: Some(noisy),
            legs_tracked: legs,
        });
    }
    Ok(KindFall {
        kind,
        frames,
        fall_start_s: fall_start as f64 * dt,
        impact_s: impact as f64 * dt,
    })
}
