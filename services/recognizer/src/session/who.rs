//! Whose episodes a tracked body's are: the resident's (the person the robot looks after), a
//! visitor's, or unknown (several people in view and none identified). In order: the body the
//! robot named (`resident`) is the resident and every other a visitor; else the one body
//! wearing a wearable is, and every other a visitor; else a body alone in view is taken to be
//! the resident; else nobody can tell.

use super::state::SessionState;
use carebridge_har::Skeleton;
use carebridge_proto::Who;

impl SessionState {
    /// Whose episodes `body`'s are now. `frame` is the latest frame's bodies; the session's
    /// other bodies (seen within `body_timeout_s`) count as in view too, so that a visitor
    /// hidden for a moment does not make the resident's episodes anyone's. Runs for every body
    /// of every frame: it allocates nothing.
    pub fn who(&self, body: u32, frame: &[(u32, Skeleton)]) -> Who {
        if let Some(named) = self.resident {
            return if named == body {
                Who::Resident
            } else {
                Who::Visitor
            };
        }
        let in_view = |id: u32| {
            id == body || self.bodies.contains_key(&id) || frame.iter().any(|(b, _)| *b == id)
        };
        let mut wearers = self
            .wearables
            .by_sensor
            .values()
            .filter_map(|w| w.body)
            .filter(|id| in_view(*id));
        if let Some(wearer) = wearers.next() {
            if wearers.all(|other| other == wearer) {
                return if wearer == body {
                    Who::Resident
                } else {
                    Who::Visitor
                };
            }
        }
        let others = self
            .bodies
            .keys()
            .copied()
            .chain(frame.iter().map(|(b, _)| *b))
            .any(|id| id != body);
        if others {
            Who::Unknown
        } else {
            Who::Resident
        }
    }

    /// [`SessionState::who`] with the bodies of the latest frame: whose a window cut now is.
    pub fn who_now(&self, body: u32) -> Who {
        let frame = self.frames.back().map(|(_, bodies)| bodies.as_ref());
        self.who(body, frame.unwrap_or_default())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::session::body::BodyState;
    use crate::session::wearables::Wearable;
    use carebridge_proto::stream::WornAt;
    use std::collections::VecDeque;

    fn session(bodies: &[u32]) -> SessionState {
        let c = crate::RecognizerConfig::default();
        let hello = carebridge_proto::stream::Hello {
            skeleton: carebridge_proto::SkeletonModelName::Nite15,
            fps: 30.0,
            resume: None,
            posture_every_frame: false,
            floor_y: None,
        };
        let mut s = SessionState::new(
            uuid::Uuid::nil(),
            carebridge_har::SkeletonModel::Nite15,
            &hello,
            &c,
        );
        s.bodies = bodies
            .iter()
            .map(|&id| (id, BodyState::new(0.0, &c.fall, c.posture_filter)))
            .collect();
        s
    }

    fn wear(s: &mut SessionState, sensor: &str, body: u32) {
        s.wearables.by_sensor.insert(
            sensor.into(),
            Wearable {
                worn: WornAt::RightWrist,
                body: Some(body),
                samples: VecDeque::new(),
                last_window_t: 0.0,
            },
        );
    }

    #[test]
    fn the_named_body_then_the_wearer_then_a_body_alone_is_the_resident() {
        // alone in view: the resident; with someone else in view (tracked or in the frame): unknown
        assert_eq!(session(&[1]).who(1, &[]), Who::Resident);
        assert_eq!(session(&[1, 2]).who(1, &[]), Who::Unknown);
        assert_eq!(session(&[]).who(1, &[]), Who::Resident);
        // the one body in view wearing a wearable is the resident, every other a visitor
        let mut s = session(&[1, 2]);
        wear(&mut s, "wrist", 2);
        assert_eq!(
            (s.who(2, &[]), s.who(1, &[])),
            (Who::Resident, Who::Visitor)
        );
        // a wearer out of view (forgotten) says nothing; two wearers say nothing
        let mut gone = session(&[1, 2]);
        wear(&mut gone, "wrist", 7);
        assert_eq!(gone.who(1, &[]), Who::Unknown);
        wear(&mut s, "ankle", 1);
        assert_eq!(s.who(1, &[]), Who::Unknown);
        // the robot's naming comes first
        s.resident = Some(1);
        assert_eq!(
            (s.who(1, &[]), s.who(2, &[])),
            (Who::Resident, Who::Visitor)
        );
    }
}
