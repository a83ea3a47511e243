//! Two people who are not interacting: pairs made from single-person recordings, placed apart in
//! one room, for the `no interaction` class an interaction model needs to say that two people
//! are each doing their own thing (SBU has eight interactions and nothing else).
//!
//! Each pair is two windows of two different people's recordings, each person kept as recorded
//! (their own movement, from their own camera), the second moved so that the two stand
//! [`StrangerSettings::apart_m`] apart on one floor, beside each other across the camera's view,
//! and each turned about the vertical by a random angle. Windows in which a person travels more than
//! [`StrangerSettings::max_travel_m`] are not used: one person walking up to another is
//! `approaching`, not two people each doing their own thing. Every random choice comes from the
//! seed.

use crate::dataset::{Dataset, Recording};
use crate::error::{DatasetError, Result};
use carebridge_har::skeleton::{Joint, Point, Skeleton, SkeletonModel};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use std::collections::BTreeMap;

/// The class of two people who are not interacting.
pub const NO_INTERACTION: &str = "no interaction";

/// How stranger pairs are made.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StrangerSettings {
    /// Frames per window (at the recordings' rate).
    pub window_frames: usize,
    /// Distance between the two persons' torsos, metres: from, to.
    pub apart_m: (f64, f64),
    /// Largest turn of each person about the vertical, degrees (either way).
    pub max_turn_deg: f64,
    /// Largest angle between the line joining the two and the camera's x axis, degrees.
    pub max_off_axis_deg: f64,
    /// Largest horizontal distance a person's torso may travel from where the window starts.
    pub max_travel_m: f64,
    /// Seed of every random choice.
    pub seed: u64,
}

impl Default for StrangerSettings {
    fn default() -> Self {
        Self {
            // 3 s at the models' 30 fps: SBU's interactions last 1 to 3 s
            window_frames: 90,
            // from side by side at a counter (shoulders about 0.25 m apart) to across a room
            apart_m: (0.7, 3.0),
            max_turn_deg: 90.0,
            max_off_axis_deg: 35.0,
            max_travel_m: 0.5,
            seed: 10,
        }
    }
}

/// Stranger pairs from `sources` (single-person datasets, in any skeleton model), in
/// `target`'s joints, spread over `folds` (their names): the sources' people are shared out
/// over the folds, and a pair is two people of the same fold, so that no person is on both the
/// training and the test side of a fold. `per_fold` pairs per fold (fewer when a fold's people
/// have fewer usable windows). Each pair's `column` is its fold's name, its subject the two
/// people's.
pub fn strangers(
    sources: &[Dataset],
    target: SkeletonModel,
    folds: &[String],
    column: &str,
    per_fold: usize,
    settings: &StrangerSettings,
) -> Result<Vec<Recording>> {
    if folds.is_empty() {
        return Err(DatasetError::Protocol(
            "stranger pairs need at least one fold".into(),
        ));
    }
    // every usable window, per person (dataset and subject), in a fixed order
    let mut people: BTreeMap<String, Vec<Vec<Skeleton>>> = BTreeMap::new();
    for d in sources {
        if d.bodies != 1 {
            return Err(DatasetError::Protocol(format!(
                "stranger pairs are made from single-person recordings; {} has {} bodies",
                d.name, d.bodies
            )));
        }
        for r in &d.recordings {
            let Some(frames) = r.bodies.first() else {
                continue;
            };
            for w in frames.chunks_exact(settings.window_frames.max(1)) {
                if travel(w) <= settings.max_travel_m {
                    let person = format!("{}/{}", d.name, r.subject);
                    let converted = w.iter().map(|s| s.convert(target)).collect();
                    people.entry(person).or_default().push(converted);
                }
            }
        }
    }
    let people: Vec<(String, Vec<Vec<Skeleton>>)> = people.into_iter().collect();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(settings.seed);
    let mut out = Vec::new();
    for (f, fold) in folds.iter().enumerate() {
        // people f, f + folds, f + 2 folds, ...: every dataset's people spread over the folds
        let members: Vec<&(String, Vec<Vec<Skeleton>>)> =
            people.iter().skip(f).step_by(folds.len()).collect();
        if members.len() < 2 {
            continue;
        }
        for n in 0..per_fold {
            let a = rng.gen_range(0..members.len());
            let b = (a + rng.gen_range(1..members.len())) % members.len();
            let (who_a, windows_a) = members[a];
            let (who_b, windows_b) = members[b];
            let wa = &windows_a[rng.gen_range(0..windows_a.len())];
            let wb = &windows_b[rng.gen_range(0..windows_b.len())];
            let (first, second) = place(wa, wb, settings, &mut rng);
            out.push(Recording {
                id: format!("strangers-{fold}-{n}"),
                label: NO_INTERACTION.into(),
                subject: format!("{who_a} + {who_b}"),
                extra: BTreeMap::from([(column.to_string(), fold.clone())]),
                bodies: vec![first, second],
                wearables: Vec::new(),
            });
        }
    }
    Ok(out)
}

/// The largest horizontal distance of the torso from where the window starts.
fn travel(window: &[Skeleton]) -> f64 {
    let Some(start) = window.first().map(|s| s.joint_or_closest(Joint::Torso)) else {
        return 0.0;
    };
    window
        .iter()
        .map(|s| {
            let t = s.joint_or_closest(Joint::Torso);
            (t[0] - start[0]).hypot(t[2] - start[2])
        })
        .fold(0.0, f64::max)
}

/// The mean torso position of a window.
pub fn mean_torso(window: &[Skeleton]) -> Point {
    let n = window.len().max(1) as f64;
    let mut m = [0.0; 3];
    for s in window {
        let t = s.joint_or_closest(Joint::Torso);
        for (a, b) in m.iter_mut().zip(t) {
            *a += b / n;
        }
    }
    m
}

/// The lowest foot of a window (its floor).
pub fn floor(window: &[Skeleton]) -> f64 {
    window
        .iter()
        .flat_map(|s| [Joint::LeftFoot, Joint::RightFoot].map(|j| s.joint_or_closest(j)[1]))
        .fold(f64::INFINITY, f64::min)
}

/// The two windows in one room: each turned about the vertical through its own mean torso, the
/// second on the first's floor, its torso `apart_m` from the first's in a random direction. The
/// shorter window sets the length.
fn place(
    a: &[Skeleton],
    b: &[Skeleton],
    settings: &StrangerSettings,
    rng: &mut Xoshiro256PlusPlus,
) -> (Vec<Skeleton>, Vec<Skeleton>) {
    let n = a.len().min(b.len());
    let max_turn = settings.max_turn_deg.to_radians();
    let turn_a = rng.gen_range(-max_turn..=max_turn);
    let turn_b = rng.gen_range(-max_turn..=max_turn);
    let (near, far) = settings.apart_m;
    let apart = if far > near {
        rng.gen_range(near..far)
    } else {
        near
    };
    // beside the first across the camera's view, to its left or right: two people a camera
    // tracks both are seldom one behind the other (the nearer hides the farther)
    let max_off_axis = settings.max_off_axis_deg.to_radians();
    let side = if rng.gen_bool(0.5) {
        0.0
    } else {
        std::f64::consts::PI
    };
    let direction = side + rng.gen_range(-max_off_axis..=max_off_axis);
    let (ca, cb) = (mean_torso(&a[..n]), mean_torso(&b[..n]));
    let lift = floor(&a[..n]) - floor(&b[..n]);
    let target = [
        ca[0] + apart * direction.cos(),
        cb[1] + lift,
        ca[2] + apart * direction.sin(),
    ];
    let turned = |window: &[Skeleton], centre: Point, angle: f64, to: Point| -> Vec<Skeleton> {
        let (sin, cos) = angle.sin_cos();
        window[..n]
            .iter()
            .map(|s| {
                s.map_points(|p| {
                    let (x, z) = (p[0] - centre[0], p[2] - centre[2]);
                    [
                        to[0] + cos * x - sin * z,
                        to[1] + p[1] - centre[1],
                        to[2] + sin * x + cos * z,
                    ]
                })
            })
            .collect()
    };
    (turned(a, ca, turn_a, ca), turned(b, cb, turn_b, target))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A standing body whose torso is at (x, 1, z), feet at y = 0.1.
    fn body(x: f64, z: f64) -> Skeleton {
        let m = SkeletonModel::Nite15;
        let joints = m
            .joints()
            .iter()
            .enumerate()
            .map(|(i, j)| match j {
                Joint::LeftFoot | Joint::RightFoot => [x, 0.1, z],
                Joint::Torso => [x, 1.0, z],
                _ => [x + 0.02 * i as f64, 0.5 + 0.06 * i as f64, z],
            })
            .collect();
        Skeleton::new(m, joints).expect("15 joints")
    }

    fn person(subject: &str, walk_m: f64) -> Recording {
        Recording {
            id: subject.into(),
            label: "reading".into(),
            subject: subject.into(),
            extra: BTreeMap::new(),
            bodies: vec![(0..180)
                .map(|i| body(walk_m * i as f64 / 180.0, 3.0))
                .collect()],
            wearables: Vec::new(),
        }
    }

    fn source(people: Vec<Recording>) -> Dataset {
        Dataset {
            name: "people".into(),
            skeleton_model: SkeletonModel::Nite15,
            fps: 30.0,
            bodies: 1,
            recordings: people,
        }
    }

    #[test]
    fn a_pair_stands_apart_on_one_floor_and_never_mixes_folds() {
        let d = source((0..6).map(|i| person(&format!("s{i}"), 0.0)).collect());
        let folds = vec!["1".to_string(), "2".to_string()];
        let settings = StrangerSettings::default();
        let pairs =
            strangers(&[d], SkeletonModel::Nite15, &folds, "fold", 5, &settings).expect("pairs");
        assert_eq!(pairs.len(), 10);
        for p in &pairs {
            assert_eq!(p.label, NO_INTERACTION);
            assert_eq!(p.bodies.len(), 2);
            assert_eq!(p.frames(), 90);
            let (a, b) = (mean_torso(&p.bodies[0]), mean_torso(&p.bodies[1]));
            let apart = (a[0] - b[0]).hypot(a[2] - b[2]);
            assert!((0.7..=3.0).contains(&apart), "{apart} m apart");
            assert!((floor(&p.bodies[0]) - floor(&p.bodies[1])).abs() < 1e-9);
            // fold 1 holds people s0, s2, s4; fold 2 s1, s3, s5
            let fold = &p.extra["fold"];
            let (x, y) = p.subject.split_once(" + ").expect("two people");
            assert_ne!(x, y);
            for who in [x, y] {
                let n: usize = who.trim_start_matches("people/s").parse().expect("s<n>");
                assert_eq!(
                    n % 2 + 1,
                    fold.parse::<usize>().expect("fold number"),
                    "{who}"
                );
            }
        }
        // the same seed, the same pairs
        let again = strangers(
            &[source(
                (0..6).map(|i| person(&format!("s{i}"), 0.0)).collect(),
            )],
            SkeletonModel::Nite15,
            &folds,
            "fold",
            5,
            &settings,
        )
        .expect("pairs");
        assert_eq!(format!("{pairs:?}"), format!("{again:?}"));
    }

    #[test]
    fn a_person_walking_across_the_room_is_not_used() {
        let walking = source(vec![person("s0", 3.0), person("s1", 3.0)]);
        let folds = vec!["1".to_string()];
        let settings = StrangerSettings::default();
        let pairs = strangers(
            &[walking],
            SkeletonModel::Nite15,
            &folds,
            "fold",
            4,
            &settings,
        )
        .expect("runs");
        assert!(pairs.is_empty(), "{} pairs of walkers", pairs.len());
    }

    #[test]
    fn two_body_recordings_are_refused() {
        let mut d = source(vec![person("s0", 0.0)]);
        d.bodies = 2;
        let err = strangers(
            &[d],
            SkeletonModel::Nite15,
            &["1".to_string()],
            "fold",
            1,
            &StrangerSettings::default(),
        )
        .expect_err("two bodies");
        assert!(err.to_string().contains("single-person"), "{err}");
    }
}
