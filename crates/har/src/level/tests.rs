//! Tests of the up estimate: tilted, level and upside-down cameras, and bodies that teach nothing.

use super::*;
use crate::SkeletonModel;

/// A person standing straight at depth `z`, leaning `lean_deg` forward (towards the camera).
fn standing(z: f64, lean_deg: f64) -> Skeleton {
    let m = SkeletonModel::Nite15;
    let (s, c) = lean_deg.to_radians().sin_cos();
    // heights above the feet, leaning about the feet
    let at = |x: f64, h: f64| [x, -0.9 + h * c, z - h * s];
    let joints = m
        .joints()
        .iter()
        .map(|j| match j {
            Joint::Head => at(0.0, 1.65),
            Joint::Neck => at(0.0, 1.45),
            Joint::Torso => at(0.0, 1.2),
            Joint::LeftShoulder => at(0.2, 1.45),
            Joint::RightShoulder => at(-0.2, 1.45),
            Joint::LeftElbow => at(0.25, 1.15),
            Joint::RightElbow => at(-0.25, 1.15),
            Joint::LeftHand => at(0.25, 0.85),
            Joint::RightHand => at(-0.25, 0.85),
            Joint::LeftHip => at(0.1, 0.95),
            Joint::RightHip => at(-0.1, 0.95),
            Joint::LeftKnee => at(0.1, 0.5),
            Joint::RightKnee => at(-0.1, 0.5),
            Joint::LeftFoot => at(0.1, 0.05),
            Joint::RightFoot => at(-0.1, 0.05),
            _ => at(0.0, 1.0),
        })
        .collect();
    Skeleton::new(m, joints).unwrap()
}

/// The pose as a camera pitched `deg` further down sees it, its frame not levelled.
fn pitched(s: &Skeleton, deg: f64) -> Skeleton {
    crate::normalize::pitch_down(s, deg.to_radians())
}

fn max_gap(a: &Skeleton, b: &Skeleton) -> f64 {
    a.joints()
        .iter()
        .zip(b.joints())
        .map(|(p, q)| vec3::dist(*p, *q))
        .fold(0.0, f64::max)
}

/// Feeds `frames` poses; returns each frame (counted from 1) on which a levelling was adopted,
/// with it.
fn feed(up: &mut UpEstimate, poses: impl Iterator<Item = Skeleton>) -> Vec<(usize, Levelling)> {
    let mut adopted = Vec::new();
    for (i, s) in poses.enumerate() {
        if let Some(change) = up.observe(&s, true) {
            let UpDecision::Levelled(l) = change else {
                panic!("{change:?}")
            };
            adopted.push((i + 1, l));
        }
    }
    adopted
}

/// [`feed`], for poses that are levelled once: that frame and levelling.
fn feed_once(up: &mut UpEstimate, poses: impl Iterator<Item = Skeleton>) -> (usize, Levelling) {
    let adopted = feed(up, poses);
    let [once] = adopted.as_slice() else {
        panic!("levelled {} times", adopted.len())
    };
    *once
}

#[test]
fn a_camera_pitched_20_degrees_is_levelled_after_a_first_look() {
    let mut up = UpEstimate::default();
    let p = LevelParams::default();
    let (first, n) = (p.first_decision_frames as usize, p.evidence_frames as usize);
    assert!(first < n);
    // people lean either way by a few degrees; their mean is upright
    let truth: Vec<Skeleton> = (0..n + 50)
        .map(|i| standing(2.0 + (i % 7) as f64 * 0.2, [-4.0, 3.0, -1.0, 2.0][i % 4]))
        .collect();
    let seen: Vec<Skeleton> = truth.iter().map(|s| pitched(s, 20.0)).collect();
    let before = up.level(&seen[0]).into_owned();
    assert_eq!(before, seen[0], "nothing changes while it learns");
    let (at, l) = feed_once(&mut up, seen.iter().cloned());
    assert_eq!(at, first, "decided on the frame the first look is complete");
    assert!((l.tilt_deg - 20.0).abs() < 0.5, "{}", l.tilt_deg);
    assert!(matches!(up.decision(), UpDecision::Levelled(_)));
    assert!(
        !up.is_provisional(),
        "the full block agreed within a degree: the first look stands, and nothing is told again"
    );
    // levelled, the pose is the person as a level camera sees them (to the mean lean's error)
    for (t, s) in truth.iter().zip(&seen).skip(first) {
        let gap = max_gap(&up.level(s), t);
        assert!(gap < 0.05, "{gap}");
    }
}

#[test]
fn a_first_look_the_full_block_disagrees_with_is_overturned_by_it() {
    let p = LevelParams::default();
    let (first, n) = (p.first_decision_frames as usize, p.evidence_frames as usize);
    // a level camera, and one person who leans 15° forward for the first second
    let leaning = standing(2.5, 15.0);
    let upright = standing(2.5, 0.0);
    let mut up = UpEstimate::default();
    let poses = std::iter::repeat_n(leaning, first).chain(std::iter::repeat_n(upright.clone(), n));
    let mut changes = vec![];
    for (i, s) in poses.enumerate() {
        changes.extend(up.observe(&s, true).map(|c| (i + 1, c)));
    }
    let [(at_look, UpDecision::Levelled(look)), (at_block, UpDecision::Level(block))] =
        changes.as_slice()
    else {
        panic!("{changes:?}")
    };
    assert_eq!((*at_look, *at_block), (first, n));
    assert!((look.tilt_deg - 15.0).abs() < 0.5, "{}", look.tilt_deg);
    assert!(block.tilt_deg < 4.0, "{}", block.tilt_deg);
    assert!(
        matches!(up.level(&upright), Cow::Borrowed(_)),
        "passed as sent again"
    );
    // and a camera turned 20° whose first look was a degree and a half off is turned anew
    let mut up = UpEstimate::default();
    let poses = std::iter::repeat_n(pitched(&standing(2.5, 7.5), 20.0), first)
        .chain(std::iter::repeat_n(pitched(&upright, 20.0), n));
    let adopted = feed(&mut up, poses);
    let [(_, look), (_, block)] = adopted.as_slice() else {
        panic!("{adopted:?}")
    };
    assert!((look.tilt_deg - 27.5).abs() < 0.5, "{}", look.tilt_deg);
    assert!(
        (block.tilt_deg - 20.0 - 7.5 * first as f64 / n as f64).abs() < 0.5,
        "{}",
        block.tilt_deg
    );
}

#[test]
fn a_level_camera_and_one_within_the_margin_are_left_exactly_as_they_are() {
    for deg in [0.0, 5.0] {
        let mut up = UpEstimate::default();
        let poses: Vec<Skeleton> = (0..400)
            .map(|i| pitched(&standing(3.0, (i % 5) as f64 - 2.0), deg))
            .collect();
        assert!(feed(&mut up, poses.iter().cloned()).is_empty());
        match up.decision() {
            UpDecision::Level(l) => {
                assert!((l.tilt_deg - deg).abs() < 0.5, "{} for {deg}", l.tilt_deg)
            }
            other => panic!("{other:?}"),
        }
        assert!(matches!(up.level(&poses[399]), Cow::Borrowed(_)));
    }
}

#[test]
fn a_frame_with_y_down_is_turned_back_and_left_stays_left() {
    let mut up = UpEstimate::default();
    let truth = standing(2.5, 0.0);
    let y_down = truth.map_points(|[x, y, z]| [-x, -y, z]);
    let (_, l) = feed_once(&mut up, std::iter::repeat_n(y_down.clone(), 200));
    assert!(l.tilt_deg > 170.0, "{}", l.tilt_deg);
    let back = up.level(&y_down);
    assert!(max_gap(&back, &truth) < 1e-9, "{}", max_gap(&back, &truth));
    assert!(
        max_gap(&up.unlevel(&back), &y_down) < 1e-9,
        "and back again"
    );
}

#[test]
fn seated_lying_bent_and_untracked_bodies_teach_nothing() {
    let p = LevelParams::default();
    let upright = standing(3.0, 0.0);
    assert!(body_line(&upright, &p).is_some());
    // knees bent (seated): the feet come forward of the knees
    let seated = upright.map_points(|q| q);
    let mut joints = seated.joints().to_vec();
    let m = seated.model();
    for foot in [Joint::LeftFoot, Joint::RightFoot] {
        let i = m.index_of(foot).unwrap();
        joints[i][2] -= 0.4;
        joints[i][1] += 0.3;
    }
    let seated = Skeleton::new(m, joints).unwrap();
    assert!(body_line(&seated, &p).is_none(), "seated");
    // lying along x: the line is 90° off the axis
    let lying = upright.map_points(|[x, y, z]| [y, -x, z]);
    assert!(body_line(&lying, &p).is_none(), "lying");
    // bent over at the hips by 45°: the trunk is out of line with the legs
    let hip_y = upright.joint(Joint::LeftHip).unwrap()[1];
    let bent = upright.map_points(|[x, y, z]| {
        if y > hip_y + 1e-9 {
            let h = y - hip_y;
            [x, hip_y + h * 0.707, z - h * 0.707]
        } else {
            [x, y, z]
        }
    });
    assert!(body_line(&bent, &p).is_none(), "bent over");
    // legs not tracked: not counted
    let mut up = UpEstimate::default();
    for _ in 0..1000 {
        assert!(up.observe(&pitched(&upright, 20.0), false).is_none());
    }
    assert_eq!(up.evidence(), 0);
    assert_eq!(up.decision(), UpDecision::Learning);
}

#[test]
fn a_robot_that_knows_its_floor_is_trusted_to_be_level() {
    let mut up = UpEstimate::trusted_level(LevelParams::default());
    let tilted = pitched(&standing(3.0, 0.0), 25.0);
    assert!(feed(&mut up, std::iter::repeat_n(tilted.clone(), 500)).is_empty());
    assert!(matches!(up.level(&tilted), Cow::Borrowed(_)));
}

#[test]
fn the_levelling_is_a_rotation() {
    for up in [
        [0.0, 1.0, 0.0],
        [0.1, 0.9, -0.3],
        [0.0, -1.0, 0.0],
        [0.2, -0.8, 0.4],
    ] {
        let l = Levelling::taking_to_y(up);
        let r = l.rotation;
        let rt_r = matmul(
            &[
                [r[0][0], r[1][0], r[2][0]],
                [r[0][1], r[1][1], r[2][1]],
                [r[0][2], r[1][2], r[2][2]],
            ],
            &r,
        );
        for (i, row) in rt_r.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                assert!((v - IDENTITY[i][j]).abs() < 1e-12, "{up:?}");
            }
        }
        let det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
            - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
            + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
        assert!((det - 1.0).abs() < 1e-12, "a turn, not a mirror: {det}");
        let n = vec3::norm(up);
        let y = l.point([up[0] / n, up[1] / n, up[2] / n]);
        assert!(vec3::dist(y, [0.0, 1.0, 0.0]) < 1e-12, "{up:?} → {y:?}");
    }
}

#[test]
fn a_camera_that_tilts_back_is_decided_again_after_two_blocks_that_agree() {
    let n = LevelParams::default().evidence_frames as usize;
    let person = standing(2.5, 0.0);
    let mut up = UpEstimate::default();
    let at_20 = pitched(&person, 20.0);
    feed_once(&mut up, std::iter::repeat_n(at_20.clone(), n));
    // one block from a level camera (or one person's odd block) changes nothing
    for _ in 0..n {
        assert_eq!(up.observe(&person, true), None);
    }
    assert!(matches!(up.decision(), UpDecision::Levelled(_)));
    // ...and a block that agrees with the decision forgets it
    for _ in 0..n {
        assert_eq!(up.observe(&at_20, true), None);
    }
    for _ in 0..n {
        assert_eq!(up.observe(&person, true), None);
    }
    assert!(
        matches!(up.decision(), UpDecision::Levelled(_)),
        "not two in a row"
    );
    // the robot raised its head: two level blocks in a row, and frames pass as sent again
    let mut changes = vec![];
    for _ in 0..n {
        changes.extend(up.observe(&person, true));
    }
    let [UpDecision::Level(l)] = changes.as_slice() else {
        panic!("{changes:?}")
    };
    assert!(l.tilt_deg < 0.5, "{}", l.tilt_deg);
    assert!(matches!(up.level(&person), Cow::Borrowed(_)));
    // and lowered it to 30°: turned by 30° after two blocks
    let at_30 = pitched(&person, 30.0);
    let mut changes = vec![];
    for _ in 0..2 * n {
        changes.extend(up.observe(&at_30, true));
    }
    let [UpDecision::Levelled(l)] = changes.as_slice() else {
        panic!("{changes:?}")
    };
    assert!((l.tilt_deg - 30.0).abs() < 0.5, "{}", l.tilt_deg);
    assert!(max_gap(&up.level(&at_30), &person) < 1e-9);
}

#[test]
fn a_camera_resumed_from_an_earlier_session_is_levelled_from_its_first_frame() {
    let n = LevelParams::default().evidence_frames as usize;
    let person = standing(2.5, 0.0);
    let at_20 = pitched(&person, 20.0);
    // what an earlier session of this camera found
    let mut first = UpEstimate::default();
    let (_, found) = feed_once(&mut first, std::iter::repeat_n(at_20.clone(), n));
    let mut up = UpEstimate::resumed(LevelParams::default(), found.up);
    assert_eq!(up.decision(), first.decision(), "the same decision");
    assert!(
        max_gap(&up.level(&at_20), &person) < 1e-9,
        "its first frame is level"
    );
    // a camera within the margin, resumed, passes as sent
    let near = UpEstimate::resumed(LevelParams::default(), [0.0, 0.999, 0.0436]);
    assert!(matches!(near.decision(), UpDecision::Level(_)));
    assert!(matches!(near.level(&at_20), Cow::Borrowed(_)));
    // a block that agrees keeps it, and from then on it takes two blocks to change
    let mut kept = up.clone();
    for _ in 0..n {
        assert_eq!(kept.observe(&at_20, true), None);
    }
    for _ in 0..n {
        assert_eq!(
            kept.observe(&person, true),
            None,
            "one block no longer decides"
        );
    }
    // levelled since (someone read that it was off): one block of this session decides, as a
    // fresh camera's first block does
    let mut changes = vec![];
    for _ in 0..n {
        changes.extend(up.observe(&person, true));
    }
    let [UpDecision::Level(l)] = changes.as_slice() else {
        panic!("{changes:?}")
    };
    assert!(l.tilt_deg < 0.5, "{}", l.tilt_deg);
    assert!(matches!(up.level(&person), Cow::Borrowed(_)));
}
