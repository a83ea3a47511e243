//! A session's recognition state: everything that survives a reconnect (parked for resume).

use super::body::{BodyState, OpenEpisode};
use super::frames::StreamPosition;
use super::wearables::Wearables;
use crate::RecognizerConfig;
use carebridge_har::floor::{FloorEstimate, FloorParams};
use carebridge_har::level::{LevelParams, UpDecision, UpEstimate};
use carebridge_har::{Skeleton, SkeletonModel};
use carebridge_proto::stream::Hello;
use std::collections::{BTreeMap, VecDeque};
use std::sync::Arc;
use uuid::Uuid;

/// The validated bodies of one frame, shared (not copied) between the session and the window
/// jobs that read it: 1,000 robots' windows falling due together once copied 120 skeletons each
/// and put page faults on the async workers (BENCHMARKS.md, "The robot stream").
pub type FrameBodies = Arc<[(u32, Skeleton)]>;

/// One frame kept for windows: its time and its bodies.
pub type KeptFrame = (f64, FrameBodies);

/// The skeleton of body `id` in a frame, if it is there.
pub fn body_in(bodies: &[(u32, Skeleton)], id: u32) -> Option<&Skeleton> {
    bodies.iter().find(|(b, _)| *b == id).map(|(_, s)| s)
}

/// What a session knows after `hello`.
#[derive(Debug)]
pub struct SessionState {
    pub id: Uuid,
    pub skeleton: SkeletonModel,
    pub posture_every_frame: bool,
    /// N: frames per activity window; and the hop between windows, in frames.
    pub window_frames: usize,
    pub hop_frames: usize,
    /// Frames per interaction window.
    pub pair_window_frames: usize,
    /// Frames a body must have been seen in since its last activity window for a short track
    /// to be answered once the camera loses it (`short_track_s`; at most N).
    pub short_track_frames: usize,
    /// Frames beyond N before a body's first activity window, in [0, hop), from the session id:
    /// sessions that start together (every robot reconnecting after a restart, say) then
    /// spread their windows over the hop instead of all falling due in the same instant.
    pub window_phase_frames: usize,
    pub position: StreamPosition,
    /// Our time (ms) minus the robot's (ms), fixed at the first frame.
    pub clock_offset_ms: Option<i64>,
    pub bodies: BTreeMap<u32, BodyState>,
    /// Which way is up in the robot's frames, learnt from the bodies it sees standing straight
    /// (trusted level when the robot says where its floor is; a resumed session starts from the
    /// robot's record, [`SessionState::start_from_camera`]).
    pub up: UpEstimate,
    /// A levelling taken from the robot's record that the robot has not been told of yet (it
    /// is, with the first frame).
    pub up_untold: bool,
    /// The floor under the robot's camera, learnt from every body it sees.
    pub floor: FloorEstimate,
    /// The latest frames (at most two windows' worth).
    pub frames: VecDeque<KeptFrame>,
    pub pair_frames_since_window: usize,
    pub interaction_episode: Option<(u32, u32, OpenEpisode)>,
    /// The wearables, their samples and the bodies wearing them.
    pub wearables: Wearables,
    /// The room of the latest `location`.
    pub room: Option<String>,
    /// The body the robot named the resident (`resident`), until it is forgotten.
    pub resident: Option<u32>,
    /// The session's monotonic clock, for the skew between the streams.
    pub epoch: tokio::time::Instant,
}

impl SessionState {
    /// A new session's state after `hello`: its windows in frames at the robot's rate, and the
    /// floor the robot says (or one to learn).
    pub fn new(id: Uuid, skeleton: SkeletonModel, hello: &Hello, c: &RecognizerConfig) -> Self {
        let window_frames = (hello.fps * c.window_s).ceil().max(2.0) as usize;
        let hop_frames = (hello.fps * c.hop_s).ceil().max(1.0) as usize;
        let pair_window_frames = (hello.fps * c.interaction_window_s).ceil().max(2.0) as usize;
        let short_track_frames =
            ((hello.fps * c.short_track_s).ceil().max(2.0) as usize).min(window_frames);
        Self {
            pair_window_frames,
            short_track_frames,
            window_phase_frames: Self::window_phase(id, hop_frames),
            id,
            skeleton,
            posture_every_frame: hello.posture_every_frame,
            window_frames,
            hop_frames,
            position: StreamPosition::default(),
            clock_offset_ms: None,
            bodies: BTreeMap::new(),
            // a robot that knows its floor knows its transforms: its frame is level
            up: if hello.floor_y.is_some() {
                UpEstimate::trusted_level(LevelParams::default())
            } else {
                UpEstimate::default()
            },
            up_untold: false,
            // the robot's own word for the floor, or learnt from the people it sees
            floor: hello.floor_y.map_or_else(FloorEstimate::default, |y| {
                FloorEstimate::known_at(FloorParams::default(), y)
            }),
            frames: VecDeque::new(),
            pair_frames_since_window: 0,
            interaction_episode: None,
            wearables: Default::default(),
            room: None,
            resident: None,
            epoch: tokio::time::Instant::now(),
        }
    }

    /// Starts the up estimate from the robot's record of its camera, for a session resumed
    /// after a restart (the caller does not for a new session, whose robot may have been set
    /// up anew, nor for a robot that vouches for its frame with `hello.floor_y`): its first
    /// frames are levelled, not judged tilted until people have stood in view again
    /// (EVALUATION.md, "A camera found off level").
    pub fn start_from_camera(&mut self, camera: &carebridge_proto::rest::RobotCamera) {
        self.up = UpEstimate::resumed(LevelParams::default(), camera.up);
        self.up_untold = matches!(self.up.decision(), UpDecision::Levelled(_));
    }

    /// The phase of a session's windows: `hop` frames spread by its id (a random UUID).
    pub fn window_phase(id: Uuid, hop_frames: usize) -> usize {
        (id.as_u128() % hop_frames.max(1) as u128) as usize
    }

    /// Seconds since the session started, on the server's monotonic clock.
    pub fn now_s(&self) -> f64 {
        self.epoch.elapsed().as_secs_f64()
    }

    /// Our time in ms for a robot time in seconds.
    pub fn wall_ms(&self, t: f64) -> i64 {
        self.clock_offset_ms.unwrap_or(0) + (t * 1000.0).round() as i64
    }

    /// The last `n` frames in which every body of `ids` appears (fewer if there are fewer), in
    /// order.
    pub fn last_frames_with(&self, ids: &[u32], n: usize) -> Vec<KeptFrame> {
        let mut out: Vec<KeptFrame> = self
            .frames
            .iter()
            .rev()
            .filter(|(_, bodies)| ids.iter().all(|id| body_in(bodies, *id).is_some()))
            .take(n)
            .cloned()
            .collect();
        out.reverse();
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_phases_spread_sessions_over_the_hop_and_stay_fixed_per_session() {
        let hop = 30;
        let mut seen = [0usize; 30];
        // Random (v4) session ids, from a seeded generator.
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        for _ in 0..3000 {
            let mut bytes = [0u8; 16];
            for b in bytes.iter_mut() {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                *b = x as u8;
            }
            let id = uuid::Builder::from_random_bytes(bytes).into_uuid();
            let phase = SessionState::window_phase(id, hop);
            assert!(phase < hop);
            assert_eq!(
                phase,
                SessionState::window_phase(id, hop),
                "fixed per session"
            );
            seen[phase] += 1;
        }
        // 3000 sessions over 30 phases: about 100 each, none empty, none a crowd.
        assert!(seen.iter().all(|&n| (50..=150).contains(&n)), "{seen:?}");
        assert_eq!(
            SessionState::window_phase(Uuid::nil(), 0),
            0,
            "no hop, no phase"
        );
    }
}
