//! What a session knows about one tracked body: its posture filter, its fall detector, its
//! current posture and activity episodes.

use carebridge_har::fall::{FallMonitor, FallSettings};
use carebridge_har::fusion::Modalities;
use carebridge_har::posture::filter::{FilterParams, PostureFilter};
use carebridge_har::posture::Posture;
use carebridge_proto::{FallCause, PostureLabel, Who};
use uuid::Uuid;

/// An episode being built: consecutive results with one label (and, for activities, in one
/// room), merged.
#[derive(Debug, Clone, PartialEq)]
pub struct OpenEpisode {
    pub label: String,
    pub confidence: f64,
    pub windows: u32,
    pub start_at: i64,
    pub end_at: i64,
    pub model: String,
    /// Where the robot said the person was (activities; `None` for postures and interactions).
    pub room: Option<String>,
    /// Whose it is (interactions: always `resident`, the pair is stored under the resident).
    pub who: Who,
}

impl OpenEpisode {
    /// Extends the episode with a result of the same label, or starts the next one (from the
    /// end of this one, so episodes never overlap). Returns the episode to write.
    pub fn merge(
        current: &mut Option<OpenEpisode>,
        label: &str,
        confidence: f64,
        start_at: i64,
        end_at: i64,
        model: &str,
    ) -> OpenEpisode {
        Self::merge_at(
            current,
            (label, confidence),
            (start_at, end_at),
            model,
            0,
            (None, Who::Resident),
        )
        .0
    }

    /// As [`OpenEpisode::merge`] for an activity answered in `room`: a result in another room
    /// (or with a room where there was none) starts the next episode, so that an episode says
    /// one place ("drinking water in the kitchen, then in the living room"); a result of
    /// someone else (`who`) starts the next one too.
    pub fn merge_in_room(
        current: &mut Option<OpenEpisode>,
        result: (&str, f64),
        span_ms: (i64, i64),
        model: &str,
        (room, who): (Option<&str>, Who),
    ) -> OpenEpisode {
        Self::merge_at(current, result, span_ms, model, 0, (room, who)).0
    }

    /// As [`OpenEpisode::merge`], and a result that starts at most `gap_ms` after the episode's
    /// end still extends it (frame-by-frame postures: each frame is a point, the next one a
    /// frame later; a tracking gap shorter than the tolerance does not split an episode). A
    /// result of someone else (`who`) starts the next episode. Returns the episode to write and
    /// the one it ended, if it started one (whose final extent is then to be written too).
    pub fn merge_within(
        current: &mut Option<OpenEpisode>,
        (label, confidence): (&str, f64),
        (start_at, end_at): (i64, i64),
        model: &str,
        gap_ms: i64,
        who: Who,
    ) -> (OpenEpisode, Option<OpenEpisode>) {
        Self::merge_at(
            current,
            (label, confidence),
            (start_at, end_at),
            model,
            gap_ms,
            (None, who),
        )
    }

    /// The merge itself: a result extends the episode when its label, model, room and person
    /// are the episode's and it starts at most `gap_ms` after the episode's end. Returns the
    /// episode and, when the result started a new one, the episode it ended.
    fn merge_at(
        current: &mut Option<OpenEpisode>,
        (label, confidence): (&str, f64),
        (start_at, end_at): (i64, i64),
        model: &str,
        gap_ms: i64,
        (room, who): (Option<&str>, Who),
    ) -> (OpenEpisode, Option<OpenEpisode>) {
        match current {
            Some(ep)
                if ep.label == label
                    && ep.model == model
                    && ep.room.as_deref() == room
                    && ep.who == who
                    && start_at <= ep.end_at.saturating_add(gap_ms.max(0)) =>
            {
                ep.confidence = (ep.confidence * f64::from(ep.windows) + confidence)
                    / f64::from(ep.windows + 1);
                ep.windows += 1;
                ep.end_at = ep.end_at.max(end_at);
                (ep.clone(), None)
            }
            _ => {
                let start_at = match current {
                    Some(prev) => start_at.max(prev.end_at),
                    None => start_at,
                };
                let ep = OpenEpisode {
                    label: label.to_string(),
                    confidence,
                    windows: 1,
                    start_at,
                    end_at: end_at.max(start_at),
                    model: model.to_string(),
                    room: room.map(str::to_string),
                    who,
                };
                let ended = current.replace(ep.clone());
                (ep, ended)
            }
        }
    }
}

/// A body's open fall alert.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OpenAlert {
    pub id: Uuid,
    /// Why its warning was raised (`None` for an alert stored before causes were).
    pub cause: Option<FallCause>,
}

/// One body's state.
#[derive(Debug)]
pub struct BodyState {
    /// The filtered posture over the frames.
    pub filter: PostureFilter,
    pub fall: FallMonitor,
    /// The open fall alert, while the person is down.
    pub alert: Option<OpenAlert>,
    /// The robot was told to ask the person; no answer by this robot time escalates.
    pub ask_deadline_t: Option<f64>,
    /// The alert's fate was decided by the person's answer (resolved or escalated): the
    /// detector's own escalation of it is not repeated.
    pub checked: bool,
    /// The alert has been escalated (by the detector or an answer): never announced twice.
    pub escalated: bool,
    pub posture_episode: Option<OpenEpisode>,
    pub activity_episode: Option<OpenEpisode>,
    /// The streams the open activity episode's answers came from, together.
    pub activity_modalities: Modalities,
    /// Whether the robot's room weighed any of the open activity episode's answers.
    pub activity_weighed_by_room: bool,
    /// Frames seen since the last activity window, and in all.
    pub frames_since_window: usize,
    pub frames_seen: usize,
    pub last_seen_t: f64,
}

impl BodyState {
    /// Whether the body may be answered a daily activity: a person on the floor after a fall is
    /// not doing one, so not while its fall is detected or its alert open.
    pub fn may_do_activity(&self) -> bool {
        self.alert.is_none() && self.fall.level().is_none()
    }

    pub fn new(t: f64, fall: &FallSettings, filter: FilterParams) -> Self {
        Self {
            filter: PostureFilter::new(filter),
            fall: FallMonitor::new(fall),
            alert: None,
            ask_deadline_t: None,
            checked: false,
            escalated: false,
            posture_episode: None,
            activity_episode: None,
            activity_modalities: Modalities {
                skeleton: false,
                inertial: false,
            },
            activity_weighed_by_room: false,
            frames_since_window: 0,
            frames_seen: 0,
            last_seen_t: t,
        }
    }
}

/// The wire label of a posture (`None`: unknown).
pub fn posture_label(p: Option<Posture>) -> PostureLabel {
    match p {
        Some(Posture::Standing) => PostureLabel::Standing,
        Some(Posture::Sitting) => PostureLabel::Sitting,
        Some(Posture::Lying) => PostureLabel::Lying,
        None => PostureLabel::Unknown,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const R: Who = Who::Resident;

    #[test]
    fn same_label_windows_merge_and_a_new_label_starts_where_the_last_ended() {
        let mut cur = None;
        let a = OpenEpisode::merge(&mut cur, "cooking", 0.8, 0, 4000, "m");
        let b = OpenEpisode::merge(&mut cur, "cooking", 0.6, 1000, 5000, "m");
        assert_eq!(
            (a.start_at, b.start_at, b.end_at, b.windows),
            (0, 0, 5000, 2)
        );
        assert!((b.confidence - 0.7).abs() < 1e-9);
        let c = OpenEpisode::merge(&mut cur, "drinking", 0.9, 2000, 6000, "m");
        assert_eq!(
            (c.start_at, c.end_at, c.windows),
            (5000, 6000, 1),
            "no overlap with the previous episode"
        );
        let d = OpenEpisode::merge(&mut cur, "drinking", 0.9, 3000, 7000, "other-model");
        assert_eq!(d.start_at, 6000, "a new model starts a new episode");
    }

    #[test]
    fn an_activity_in_another_room_starts_the_next_episode_where_the_last_ended() {
        let mut cur = None;
        let kitchen = Some("kitchen");
        let a =
            OpenEpisode::merge_in_room(&mut cur, ("drinking", 0.8), (0, 4000), "m", (kitchen, R));
        let b = OpenEpisode::merge_in_room(
            &mut cur,
            ("drinking", 0.6),
            (1000, 5000),
            "m",
            (kitchen, R),
        );
        assert_eq!((a.room.as_deref(), b.windows, b.start_at), (kitchen, 2, 0));
        let c = OpenEpisode::merge_in_room(
            &mut cur,
            ("drinking", 0.9),
            (2000, 6000),
            "m",
            (Some("living room"), R),
        );
        assert_eq!(
            (c.room.as_deref(), c.windows, c.start_at, c.end_at),
            (Some("living room"), 1, 5000, 6000),
            "the same activity in another room is another episode, after the first"
        );
        let d =
            OpenEpisode::merge_in_room(&mut cur, ("drinking", 0.9), (3000, 7000), "m", (None, R));
        assert_eq!((d.room, d.windows, d.start_at), (None, 1, 6000));
        let e =
            OpenEpisode::merge_in_room(&mut cur, ("drinking", 0.7), (4000, 8000), "m", (None, R));
        assert_eq!(
            (e.windows, e.start_at),
            (2, 6000),
            "no room twice is one place"
        );
    }

    #[test]
    fn frame_by_frame_postures_make_one_episode_until_a_gap_beyond_the_tolerance() {
        let mut cur = None;
        let mut last = None;
        for i in 0..300 {
            let t = i * 33;
            last =
                Some(OpenEpisode::merge_within(&mut cur, ("sitting", 0.9), (t, t), "m", 1000, R).0);
        }
        let ep = last.unwrap();
        assert_eq!((ep.start_at, ep.end_at, ep.windows), (0, 299 * 33, 300));
        // a tracking gap of 0.9 s joins; one of 1.5 s starts a new episode where the last ended
        let (joined, ended) = OpenEpisode::merge_within(
            &mut cur,
            ("sitting", 0.9),
            (299 * 33 + 900, 299 * 33 + 900),
            "m",
            1000,
            R,
        );
        assert_eq!(
            (joined.start_at, ended),
            (0, None),
            "extended, nothing ended"
        );
        let (split, ended) = OpenEpisode::merge_within(
            &mut cur,
            ("sitting", 0.9),
            (joined.end_at + 1500, joined.end_at + 1500),
            "m",
            1000,
            R,
        );
        assert_eq!(split.start_at, joined.end_at + 1500);
        assert_eq!(ended, Some(joined.clone()), "the episode it ended, whole");
        // the same posture of someone else (a visitor identified, say) is another episode
        let (theirs, ended) = OpenEpisode::merge_within(
            &mut cur,
            ("sitting", 0.9),
            (split.end_at + 33, split.end_at + 33),
            "m",
            1000,
            Who::Unknown,
        );
        assert_eq!(ended.map(|e| e.who), Some(R));
        assert_eq!(
            (theirs.who, theirs.start_at, theirs.windows),
            (Who::Unknown, split.end_at + 33, 1)
        );
        // without a tolerance (the old merge) every frame was its own point-episode
        let mut cur = None;
        OpenEpisode::merge(&mut cur, "sitting", 0.9, 0, 0, "m");
        assert_eq!(
            OpenEpisode::merge(&mut cur, "sitting", 0.9, 33, 33, "m").start_at,
            33
        );
    }
}
