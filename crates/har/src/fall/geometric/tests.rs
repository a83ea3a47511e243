//! The geometric fall detector's tests: hand-built bodies on a known floor and synthesised
//! falls of every kind.

use super::*;
use crate::skeleton::{vec3, Point, SkeletonModel};
use crate::synth::{synthesize_kind, FallKind, FallSources, FallSynthParams};

/// A NiTE body from named joint positions (metres, floor at y = -1, camera 2.5 m away).
fn body(f: impl Fn(Joint) -> Point) -> Skeleton {
    let m = SkeletonModel::Nite15;
    let joints = m
        .joints()
        .iter()
        .map(|&j| {
            let [x, y, z] = f(j);
            [x, y - 1.0, z + 2.5]
        })
        .collect();
    Skeleton::new(m, joints).unwrap()
}

fn standing() -> Skeleton {
    body(|j| match j {
        Joint::Head => [0.0, 1.65, 0.0],
        Joint::Neck => [0.0, 1.45, 0.0],
        Joint::Torso => [0.0, 1.2, 0.0],
        Joint::LeftShoulder => [0.18, 1.45, 0.0],
        Joint::RightShoulder => [-0.18, 1.45, 0.0],
        Joint::LeftElbow | Joint::LeftHand => [0.22, 1.1, 0.0],
        Joint::RightElbow | Joint::RightHand => [-0.22, 1.1, 0.0],
        Joint::LeftHip => [0.1, 0.95, 0.0],
        Joint::RightHip => [-0.1, 0.95, 0.0],
        Joint::LeftKnee => [0.1, 0.5, 0.0],
        Joint::RightKnee => [-0.1, 0.5, 0.0],
        Joint::LeftFoot => [0.1, 0.05, 0.0],
        _ => [-0.1, 0.05, 0.0],
    })
}

/// Seated on a chair (seat 0.45 m): thighs forward, trunk upright.
fn sitting() -> Skeleton {
    body(|j| match j {
        Joint::Head => [0.0, 1.2, 0.0],
        Joint::Neck => [0.0, 1.0, 0.0],
        Joint::Torso => [0.0, 0.75, 0.0],
        Joint::LeftShoulder => [0.18, 1.0, 0.0],
        Joint::RightShoulder => [-0.18, 1.0, 0.0],
        Joint::LeftElbow | Joint::LeftHand => [0.22, 0.7, -0.2],
        Joint::RightElbow | Joint::RightHand => [-0.22, 0.7, -0.2],
        Joint::LeftHip => [0.1, 0.5, 0.0],
        Joint::RightHip => [-0.1, 0.5, 0.0],
        Joint::LeftKnee => [0.1, 0.5, -0.45],
        Joint::RightKnee => [-0.1, 0.5, -0.45],
        Joint::LeftFoot => [0.1, 0.05, -0.45],
        _ => [-0.1, 0.05, -0.45],
    })
}

/// Lying on a sofa (seat 0.45 m), head on the armrest.
fn on_sofa() -> Skeleton {
    body(|j| match j {
        Joint::Head => [-0.75, 0.65, 0.0],
        Joint::Neck => [-0.55, 0.6, 0.0],
        Joint::Torso => [-0.3, 0.55, 0.0],
        Joint::LeftShoulder => [-0.55, 0.6, 0.18],
        Joint::RightShoulder => [-0.55, 0.6, -0.18],
        Joint::LeftElbow | Joint::LeftHand => [-0.3, 0.6, 0.25],
        Joint::RightElbow | Joint::RightHand => [-0.3, 0.6, -0.25],
        Joint::LeftHip => [0.0, 0.5, 0.1],
        Joint::RightHip => [0.0, 0.5, -0.1],
        Joint::LeftKnee => [0.45, 0.52, 0.1],
        Joint::RightKnee => [0.45, 0.52, -0.1],
        Joint::LeftFoot => [0.9, 0.5, 0.1],
        _ => [0.9, 0.5, -0.1],
    })
}

fn posture_of(s: &Skeleton) -> Posture {
    let head = s.joint(Joint::Head).unwrap()[1] + 1.0;
    let trunk = vec3::sub(s.joint(Joint::Neck).unwrap(), pelvis(s));
    if trunk[1].abs() < 0.5 * vec3::norm(trunk) {
        Posture::Lying
    } else if head > 1.4 {
        Posture::Standing
    } else {
        Posture::Sitting
    }
}

/// Frames (t, pose) through a geometric detector with the floor learnt as it goes; the
/// events with the time they came out.
fn run(params: GeometricParams, frames: &[(f64, Option<Skeleton>)]) -> Vec<(f64, FallEvent)> {
    let mut floor = FloorEstimate::default();
    let mut d = GeometricDetector::new(params);
    let mut out = vec![];
    for (t, s) in frames {
        let p = s.as_ref().map(posture_of);
        if let Some(s) = s {
            floor.observe(s, p, true);
        }
        out.extend(d.update(*t, s.as_ref(), p, &floor).map(|e| (*t, e)));
    }
    out
}

fn timeline(spans: &[(f64, Option<Skeleton>)]) -> Vec<(f64, Option<Skeleton>)> {
    // each span lasts the given seconds at 30 fps
    let mut t = 0.0;
    let mut out = vec![];
    for (secs, s) in spans {
        for _ in 0..(secs * 30.0).round() as usize {
            out.push((t, s.clone()));
            t += 1.0 / 30.0;
        }
    }
    out
}

#[test]
fn every_kind_of_fall_warns_within_two_seconds_of_the_impact_or_of_being_still_down() {
    let params = GeometricParams::default();
    let (stand, sit, lie) = ([standing()], [sitting()], [on_sofa()]);
    for kind in FallKind::ALL {
        for seed in 0..5 {
            let before: &[Skeleton] = match kind.starts_from() {
                crate::synth::Start::Sitting => &sit,
                _ => &stand,
            };
            let fall = synthesize_kind(
                kind,
                FallSources {
                    before,
                    sitting: &sit,
                    lying: &lie,
                },
                &FallSynthParams::default(),
                seed,
            )
            .unwrap();
            let frames: Vec<_> = fall
                .frames
                .iter()
                .map(|f| (f.t, f.skeleton.clone()))
                .collect();
            let events = run(params, &frames);
            let warned = events
                .iter()
                .find(|(_, e)| matches!(e, FallEvent::Warning { .. }));
            let Some((at, FallEvent::Warning { cause, .. })) = warned else {
                panic!("{kind:?} seed {seed}: no warning ({events:?})");
            };
            let latency = at - fall.impact_s;
            if kind.seen_falling() {
                assert!(
                    latency <= 2.0,
                    "{kind:?} seed {seed}: warned {latency:.2} s after the impact"
                );
                assert!(
                    !matches!(cause, WarningCause::StillDown { .. }),
                    "{kind:?} seed {seed}: a fall seen is warned as one ({cause:?})"
                );
            } else {
                // a slide off a chair and a fall out of view: warned for being still down,
                // `still_down_s` after the body is down (seen on the floor, when found; the
                // pelvis below the seat height partway through a slide), not before (the slide
                // is slow: nothing about it is sudden)
                let slide = FallSynthParams::default().slide_s.1;
                assert!(
                    (params.still_down_s - slide..=params.still_down_s + 2.0).contains(&latency),
                    "{kind:?} seed {seed}: warned {latency:.2} s after reaching the floor"
                );
                let WarningCause::StillDown { down_s } = cause else {
                    panic!("{kind:?} seed {seed}: {cause:?}");
                };
                assert!((down_s - params.still_down_s).abs() < 0.1, "{down_s}");
            }
            if kind == FallKind::FromStanding {
                assert_eq!(*cause, WarningCause::SuddenDescent, "{kind:?}");
            }
            assert!(
                events
                    .iter()
                    .any(|(_, e)| matches!(e, FallEvent::Emergency { .. })),
                "{kind:?}: staying down escalates"
            );
            // with the still-down rule off, the falls not seen as falls raise nothing
            if !kind.seen_falling() {
                let off = GeometricParams {
                    still_down_s: 0.0,
                    ..params
                };
                let ev = run(off, &frames);
                assert!(ev.is_empty(), "{kind:?} seed {seed}: {ev:?}");
            }
        }
    }
}

#[test]
fn lying_down_on_a_sofa_sitting_down_on_the_floor_and_flicker_are_not_falls() {
    let cases = [
        (
            "sofa",
            vec![
                (3.0, Some(standing())),
                (1.0, Some(sitting())),
                (20.0, Some(on_sofa())),
            ],
        ),
        (
            "straight onto the sofa",
            vec![(3.0, Some(standing())), (20.0, Some(on_sofa()))],
        ),
    ];
    for (name, spans) in cases {
        let ev = run(GeometricParams::default(), &timeline(&spans));
        assert!(ev.is_empty(), "{name}: {ev:?}");
    }
    // sitting down on the floor on purpose: 2.5 s from standing to seated on it, eased
    let ev = run(
        GeometricParams::default(),
        &eased(standing(), on_the_floor(&sitting()), 3.0, 2.5, 20.0),
    );
    assert!(ev.is_empty(), "sitting down on the floor slowly: {ev:?}");
    // ...but staying there a minute is asked about: a warning once down `still_down_s`, an
    // emergency `emergency_after_s` after the warning, not after the onset
    let p = GeometricParams::default();
    let ev = run(
        p,
        &eased(standing(), on_the_floor(&sitting()), 3.0, 2.5, 80.0),
    );
    let [(warned_at, FallEvent::Warning { t: onset, cause }), (escalated_at, FallEvent::Emergency { lying_s, .. })] =
        ev.as_slice()
    else {
        panic!("a minute seated on the floor: {ev:?}");
    };
    assert!(matches!(cause, WarningCause::StillDown { .. }), "{cause:?}");
    assert!(
        (warned_at - onset - p.still_down_s).abs() < 0.1,
        "{warned_at} {onset}"
    );
    assert!(
        (escalated_at - warned_at - p.emergency_after_s).abs() < 0.1,
        "{escalated_at} {warned_at}"
    );
    assert!((lying_s - p.still_down_s - p.emergency_after_s).abs() < 0.1);
    // one frame in ten of a body on the floor while standing
    let down = on_sofa().map_points(|p| [p[0], p[1] - 0.4, p[2]]);
    let frames: Vec<_> = (0..600)
        .map(|i| {
            let s = if i > 60 && i % 10 == 5 {
                down.clone()
            } else {
                standing()
            };
            (i as f64 / 30.0, Some(s))
        })
        .collect();
    assert!(run(GeometricParams::default(), &frames).is_empty());
}

/// `sit` seated on the floor (y = −1), the legs in front, as a fall onto the buttocks ends.
fn on_the_floor(sit: &Skeleton) -> Skeleton {
    use crate::synth::seated::{seat_shift, seated_on_floor};
    // the standing feet joints are 0.05 m above the floor
    seated_on_floor(sit, seat_shift(sit, pelvis(sit), -0.95), -1.0)
}

/// `from` for `before_s`, then `to` reached over `over_s` (smoothstep), then `to` for `after_s`,
/// at 30 fps.
fn eased(
    from: Skeleton,
    to: Skeleton,
    before_s: f64,
    over_s: f64,
    after_s: f64,
) -> Vec<(f64, Option<Skeleton>)> {
    let mut frames = timeline(&[(before_s, Some(from.clone()))]);
    let n = (over_s * 30.0).round() as usize;
    let t0 = frames.len() as f64 / 30.0;
    for i in 1..=n {
        let x = i as f64 / n as f64;
        let w = x * x * (3.0 - 2.0 * x);
        let bj = to.joints().to_vec();
        let mut k = 0;
        let pose = from.map_points(|p| {
            let q = bj[k];
            k += 1;
            [
                p[0] + (q[0] - p[0]) * w,
                p[1] + (q[1] - p[1]) * w,
                p[2] + (q[2] - p[2]) * w,
            ]
        });
        frames.push((t0 + (i - 1) as f64 / 30.0, Some(pose)));
    }
    let t1 = t0 + n as f64 / 30.0;
    frames.extend(
        timeline(&[(after_s, Some(to))])
            .into_iter()
            .map(|(t, s)| (t + t1, s)),
    );
    frames
}

/// Falling onto the buttocks and staying seated on the floor, the trunk upright (head 0.8 m
/// above the floor: never down as a lying body is), warns within a second of landing, escalates
/// if the person stays there, and clears once they are up again.
#[test]
fn a_sudden_drop_to_sitting_on_the_floor_is_a_fall() {
    let floor_sitting = on_the_floor(&sitting());
    // 0.7 s from standing to the floor: onto the buttocks
    let mut frames = eased(standing(), floor_sitting, 3.0, 0.7, 14.0);
    let t_end = frames.last().unwrap().0;
    frames.extend(
        timeline(&[(2.0, Some(standing()))])
            .into_iter()
            .map(|(t, s)| (t + t_end + 1.0 / 30.0, s)),
    );
    let ev = run(GeometricParams::default(), &frames);
    let Some((at, FallEvent::Warning { cause, .. })) = ev.first() else {
        panic!("{ev:?}")
    };
    assert_eq!(*cause, WarningCause::SuddenDescent);
    assert!((3.7..=4.7).contains(at), "warned at {at:.2} s: {ev:?}");
    assert!(
        matches!(ev.get(1), Some((_, FallEvent::Emergency { .. }))),
        "{ev:?}"
    );
    assert!(
        matches!(ev.last(), Some((_, FallEvent::Cleared { .. }))),
        "{ev:?}"
    );
    // with the seat threshold below the seated pelvis (0.1 m above the floor, 0.05 above the
    // feet joints the floor is learnt from) it is not a fall: the threshold is what tells it
    let blind = GeometricParams {
        floor_seat_m: 0.03,
        ..GeometricParams::default()
    };
    let blind_events = run(blind, &frames);
    assert!(blind_events.is_empty(), "{blind_events:?}");
}

#[test]
fn getting_up_clears_and_lost_tracking_keeps_a_fall_escalating() {
    let floor = on_sofa().map_points(|p| [p[0], p[1] - 0.4, p[2]]);
    let ev = run(
        GeometricParams::default(),
        &timeline(&[
            (3.0, Some(standing())),
            (0.3, Some(sitting())),
            (2.0, Some(floor.clone())),
            (12.0, None),
            (2.0, Some(standing())),
        ]),
    );
    let kinds: Vec<_> = ev.iter().map(|(_, e)| std::mem::discriminant(e)).collect();
    assert_eq!(kinds.len(), 3, "{ev:?}");
    assert!(matches!(ev[0].1, FallEvent::Warning { .. }));
    assert!(matches!(ev[1].1, FallEvent::Emergency { .. }));
    assert!(matches!(ev[2].1, FallEvent::Cleared { .. }));
    // a body that vanishes while merely standing raises nothing
    let ev = run(
        GeometricParams::default(),
        &timeline(&[(3.0, Some(standing())), (20.0, None)]),
    );
    assert!(ev.is_empty(), "{ev:?}");
}

/// A detector taking over a warning (a session resumed on another replica) knows no
/// floor yet and saw no fall: a body still down escalates `emergency_after_s` after the
/// warning's onset, one that gets up clears it; a fresh detector says nothing of either.
#[test]
fn a_resumed_warning_escalates_on_time_or_clears_when_the_person_gets_up() {
    let down = on_sofa().map_points(|p| [p[0], p[1] - 0.4, p[2]]);
    let params = GeometricParams::default();
    let feed = |d: &mut GeometricDetector, spans: &[(f64, Option<Skeleton>)]| {
        let mut floor = FloorEstimate::default();
        let mut out = vec![];
        for (t, s) in timeline(spans) {
            let t = t + 5.0; // the stream goes on at robot time 5 s
            let p = s.as_ref().map(posture_of);
            if let Some(s) = &s {
                floor.observe(s, p, true);
            }
            out.extend(d.update(t, s.as_ref(), p, &floor).map(|e| (t, e)));
        }
        out
    };
    let mut resumed = GeometricDetector::resumed_warning(params, 4.5);
    let ev = feed(&mut resumed, &[(12.0, Some(down.clone()))]);
    assert_eq!(ev.len(), 1, "{ev:?}");
    let (t, FallEvent::Emergency { lying_s, .. }) = ev[0] else {
        panic!("{ev:?}")
    };
    assert!((t - (4.5 + params.emergency_after_s)).abs() < 0.1, "{t}");
    assert!(lying_s > params.emergency_after_s);
    let mut fresh = GeometricDetector::new(params);
    assert!(feed(&mut fresh, &[(12.0, Some(down.clone()))]).is_empty());
    let mut resumed = GeometricDetector::resumed_warning(params, 4.5);
    let ev = feed(&mut resumed, &[(1.0, Some(down)), (8.0, Some(standing()))]);
    assert!(
        matches!(ev.last(), Some((_, FallEvent::Cleared { .. }))),
        "{ev:?}"
    );
    assert!(
        !ev.iter()
            .any(|(_, e)| matches!(e, FallEvent::Emergency { .. })),
        "{ev:?}"
    );
}

#[test]
fn until_the_floor_is_known_the_thesis_rule_decides() {
    // the body is never seen standing with its legs: no floor; standing → lying is a fall
    let mut d = GeometricDetector::new(GeometricParams::default());
    let floor = FloorEstimate::default();
    let mut events = vec![];
    for i in 0..600 {
        let t = i as f64 / 30.0;
        let (s, p) = if i < 90 {
            (standing(), Posture::Standing)
        } else {
            (on_sofa(), Posture::Lying)
        };
        events.extend(d.update(t, Some(&s), Some(p), &floor));
    }
    assert!(
        matches!(
            events.first(),
            Some(FallEvent::Warning {
                cause: WarningCause::AfterStanding { .. },
                ..
            })
        ),
        "{events:?}"
    );
}
