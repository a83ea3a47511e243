//! What a session's actor is told and why it ends: the closed [`Event`] enum (from the socket
//! reader and from finished inference jobs), finished windows, [`End`], and the robot it serves.

/// Everything that reaches the actor.
#[derive(Debug)]
pub enum Event {
    /// A text message from the robot (the socket's buffer, not a copy).
    Text(axum::extract::ws::Utf8Bytes),
    /// A binary message (refused: the protocol is JSON text).
    Binary,
    /// A message over the size limit (the connection must close).
    TooLarge,
    /// Ping or pong traffic: the robot is alive.
    Alive,
    /// The robot closed the connection, or it broke.
    Closed,
    /// An activity or interaction window finished.
    Window(WindowDone),
}

/// The robot a session belongs to.
#[derive(Debug, Clone)]
pub struct RobotInfo {
    pub id: i64,
    pub name: String,
    pub person_id: i64,
    /// What the recognizer last found of its camera's up (a resumed session starts from it).
    pub camera: Option<carebridge_proto::rest::RobotCamera>,
}

/// Why a session ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum End {
    /// The robot said `end`: its pending answers go out, then the socket closes.
    Ended,
    Closed,
    Shutdown,
    TakenOver,
    Idle,
    SlowPeer,
    Violation,
    TooLarge,
    Revoked,
}

/// Which window finished.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WindowKind {
    /// One body's window, and whose that body's episodes were when it was cut.
    Activity {
        body: u32,
        who: carebridge_proto::Who,
    },
    Interaction {
        bodies: [u32; 2],
    },
}

/// What a window's classification says.
#[derive(Debug)]
pub struct WindowAnswer {
    /// The label (`unknown` when the window resembles no trained class).
    pub label: String,
    /// Its confidence.
    pub confidence: f64,
    /// Frames of the body (or of both bodies) the answer is based on.
    pub frames: u32,
    /// Inertial samples it is based on.
    pub samples: u32,
    /// The streams it rests on.
    pub modalities: carebridge_har::fusion::Modalities,
    /// The room the robot had reported when the window was started (activity windows).
    pub room: Option<String>,
    /// Whether that room weighed the answer (the model's room prior knows it).
    pub weighed_by_room: bool,
}

impl WindowAnswer {
    /// What a skeleton model said about a window of `frames` frames (`unknown` when it resembles
    /// no trained class), in `room` when the robot had reported one.
    pub fn from_skeleton(
        p: &carebridge_har::activity::Prediction,
        frames: u32,
        room: Option<String>,
    ) -> Self {
        let (label, confidence) = p.answer();
        Self {
            label,
            confidence,
            frames,
            samples: 0,
            // the skeleton models rest on the skeleton alone
            modalities: carebridge_har::fusion::Modalities {
                skeleton: true,
                inertial: false,
            },
            weighed_by_room: p.room.is_some(),
            room,
        }
    }
}

/// A window's classification, back from the pool.
#[derive(Debug)]
pub struct WindowDone {
    /// Its number among the connection's started windows (`actor::order`).
    pub seq: u64,
    pub kind: WindowKind,
    pub start_t: f64,
    pub end_t: f64,
    /// The answer, or why classification failed.
    pub result: Result<WindowAnswer, String>,
    pub model: String,
}
