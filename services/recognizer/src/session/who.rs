//! Whose episodes a tracked body's are: the resident's (the person the robot looks after), a
//! visitor's, or unknown (several people in view and none identified). In order: the body the
//! robot named (`resident`) is the resident and every other a visitor; else the one body
//! wearing a wearable is, and every other a visitor; else a body alone in view is taken to be
//! the resident; else nobody can tell.

use super::state::SessionState;
use carebridge_proto::Who;
use std::collections::BTreeSet;

impl SessionState {
    /// Whose episodes `body`'s are now. `present` are the bodies of the latest frame; the
    /// session's other bodies (seen within `body_timeout_s`) count as in view too, so that a
    /// visitor hidden for a moment does not make the resident's episodes anyone's.
    pub fn who(&self, body: u32, present: impl IntoIterator<Item = u32>) -> Who {
        if let Some(named) = self.resident {
            return if named == body {
                Who::Resident
            } else {
                Who::Visitor
            };
        }
        let in_view: BTreeSet<u32> = self
            .bodies
            .keys()
            .copied()
            .chain(present)
            .chain([body])
            .collect();
        let wearing: Vec<u32> = in_view
            .iter()
            .copied()
            .filter(|id| self.wearables.worn_by(*id).is_some())
            .collect();
        match (wearing.as_slice(), in_view.len()) {
            ([wearer], _) if *wearer == body => Who::Resident,
            ([_], _) => Who::Visitor,
            (_, 1) => Who::Resident,
            _ => Who::Unknown,
        }
    }

    /// [`SessionState::who`] with the bodies of the latest frame: whose a window cut now is.
    pub fn who_now(&self, body: u32) -> Who {
        let present: Vec<u32> = self
            .frames
            .back()
            .map(|(_, bodies)| bodies.iter().map(|(id, _)| *id).collect())
            .unwrap_or_default();
        self.who(body, present)
    }
}
