//! What a session knows about one tracked body: its posture, its fall detector, its current
//! posture and activity episodes.

use carebridge_har::fall::{FallDetector, FallParams};
use carebridge_har::posture::Posture;
use carebridge_proto::PostureLabel;
use uuid::Uuid;

/// An episode being built: consecutive results with one label, merged.
#[derive(Debug, Clone, PartialEq)]
pub struct OpenEpisode {
    pub label: String,
    pub confidence: f64,
    pub windows: u32,
    pub start_at: i64,
    pub end_at: i64,
    pub model: String,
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
        match current {
            Some(ep) if ep.label == label && ep.model == model && start_at <= ep.end_at => {
                ep.confidence = (ep.confidence * f64::from(ep.windows) + confidence)
                    / f64::from(ep.windows + 1);
                ep.windows += 1;
                ep.end_at = ep.end_at.max(end_at);
                ep.clone()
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
                };
                *current = Some(ep.clone());
                ep
            }
        }
    }
}

/// One body's state.
#[derive(Debug)]
pub struct BodyState {
    /// The posture last sent to the robot.
    pub sent_posture: Option<Posture>,
    pub fall: FallDetector,
    /// The open fall alert and its level, while the person is down.
    pub alert: Option<Uuid>,
    pub posture_episode: Option<OpenEpisode>,
    pub activity_episode: Option<OpenEpisode>,
    /// Frames seen since the last activity window, and in all.
    pub frames_since_window: usize,
    pub frames_seen: usize,
    pub last_seen_t: f64,
}

impl BodyState {
    pub fn new(t: f64) -> Self {
        Self {
            sent_posture: None,
            fall: FallDetector::new(FallParams::default()),
            alert: None,
            posture_episode: None,
            activity_episode: None,
            frames_since_window: 0,
            frames_seen: 0,
            last_seen_t: t,
        }
    }
}

/// The wire label of a posture.
pub fn posture_label(p: Posture) -> PostureLabel {
    match p {
        Posture::Standing => PostureLabel::Standing,
        Posture::Sitting => PostureLabel::Sitting,
        Posture::Lying => PostureLabel::Lying,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
