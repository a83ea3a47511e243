//! A session's recognition state: everything that survives a reconnect (parked for resume).

use super::body::{BodyState, OpenEpisode};
use super::frames::StreamPosition;
use carebridge_har::{Skeleton, SkeletonModel};
use std::collections::{BTreeMap, VecDeque};
use uuid::Uuid;

/// One frame kept for windows: its time and its validated bodies.
pub type KeptFrame = (f64, Vec<(u32, Skeleton)>);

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
    pub position: StreamPosition,
    /// Our time (ms) minus the robot's (ms), fixed at the first frame.
    pub clock_offset_ms: Option<i64>,
    pub bodies: BTreeMap<u32, BodyState>,
    /// The latest frames (at most two windows' worth).
    pub frames: VecDeque<KeptFrame>,
    pub pair_frames_since_window: usize,
    pub interaction_episode: Option<(u32, u32, OpenEpisode)>,
}

impl SessionState {
    /// Our time in ms for a robot time in seconds.
    pub fn wall_ms(&self, t: f64) -> i64 {
        self.clock_offset_ms.unwrap_or(0) + (t * 1000.0).round() as i64
    }

    /// The last `n` skeletons of `body` with their times (fewer if there are fewer).
    pub fn last_frames_of(&self, body: u32, n: usize) -> Vec<(f64, Skeleton)> {
        let mut out: Vec<(f64, Skeleton)> = self
            .frames
            .iter()
            .rev()
            .filter_map(|(t, bodies)| {
                bodies
                    .iter()
                    .find(|(id, _)| *id == body)
                    .map(|(_, s)| (*t, s.clone()))
            })
            .take(n)
            .collect();
        out.reverse();
        out
    }

    /// The last `n` frames in which both bodies appear.
    pub fn last_pair_frames(&self, a: u32, b: u32, n: usize) -> Vec<(f64, Skeleton, Skeleton)> {
        let mut out: Vec<(f64, Skeleton, Skeleton)> = self
            .frames
            .iter()
            .rev()
            .filter_map(|(t, bodies)| {
                let sa = bodies.iter().find(|(id, _)| *id == a)?;
                let sb = bodies.iter().find(|(id, _)| *id == b)?;
                Some((*t, sa.1.clone(), sb.1.clone()))
            })
            .take(n)
            .collect();
        out.reverse();
        out
    }
}
