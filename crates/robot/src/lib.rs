//! The robot side of the stream: connect with a token, say hello, send frames at their real
//! pace (or faster), hand every answer to the caller, and on a broken connection reconnect with
//! exponential backoff and jitter, resuming the session.

mod backoff;

pub use backoff::Backoff;
pub mod k4abt;
pub mod sim;
pub mod tunnel;

use carebridge_proto::stream::{
    Body, ClientMessage, EndOfStream, Frame, Hello, Imu, Location, Resident, ServerMessage,
    SUBPROTOCOL,
};
use carebridge_proto::SkeletonModelName;
use futures_util::{SinkExt, StreamExt};
use std::time::Duration;
use tokio::net::TcpStream;
use tokio::sync::mpsc;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::{MaybeTlsStream, WebSocketStream};
use tokio_util::sync::CancellationToken;
use uuid::Uuid;

/// A WebSocket to the recognizer.
pub type Socket = WebSocketStream<MaybeTlsStream<TcpStream>>;

/// What can go wrong on the robot side.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    #[error("bad stream URL {0}")]
    BadUrl(String),
    /// The server refused the upgrade (401 missing token, 403 wrong, 410 revoked, 409 no person,
    /// 429 too many sessions); retrying does not help except for 429 and 5xx.
    #[error("the server refused the connection with HTTP {status}: {body}")]
    Refused { status: u16, body: String },
    #[error("connection failed: {0}")]
    Connect(#[from] tokio_tungstenite::tungstenite::Error),
    #[error("the server closed the session: {0}")]
    Closed(String),
    #[error("gave up after {0} reconnection attempts")]
    GaveUp(u32),
    /// The direction of gravity given to level a K4ABT camera's frame cannot level it.
    #[error("cannot level the camera's frame with gravity {0}")]
    InvalidDown(String),
}

impl RobotError {
    /// Whether reconnecting may help.
    pub fn is_retryable(&self) -> bool {
        match self {
            Self::Refused { status, .. } => *status == 429 || *status >= 500,
            Self::BadUrl(_) | Self::GaveUp(_) | Self::InvalidDown(_) => false,
            Self::Connect(_) | Self::Closed(_) => true,
        }
    }
}

/// A recorded (or live) sequence: the skeleton model, the frame rate, per frame its bodies, and
/// the wearables' batches (sent, with the frames, in the order of their last sample's time).
#[derive(Debug, Clone)]
pub struct Sequence {
    pub skeleton: SkeletonModelName,
    pub fps: f64,
    /// Per frame: its time in seconds and its bodies.
    pub frames: Vec<(f64, Vec<Body>)>,
    /// Inertial batches, in time order (none for a skeleton-only recording).
    pub imu: Vec<Imu>,
    /// The room the person is in, from the robot's map: sent as `location` after every
    /// `welcome`, before the frames (`None`: the robot does not say).
    pub room: Option<String>,
    /// The body of the person the robot looks after: sent as `resident` after every `welcome`,
    /// before the frames (`None`: the robot does not say, and the service decides).
    pub resident: Option<u32>,
    /// Where the floor is on the skeleton frame's up axis, if the robot knows it from its own
    /// transforms: sent in every `hello` (`None`: the service learns it from the people it sees).
    pub floor_y: Option<f64>,
}

/// How far a stream has got: frames and inertial batches sent (kept across reconnects).
#[derive(Debug, Clone, Copy, Default)]
struct Position {
    frame: usize,
    imu: usize,
}

impl Sequence {
    /// The time of the next message to send from `at`, and whether it is a frame.
    fn next_at(&self, at: Position) -> Option<(f64, bool)> {
        let frame = self.frames.get(at.frame).map(|f| f.0);
        let imu = self
            .imu
            .get(at.imu)
            .and_then(|b| b.samples.last())
            .map(|s| s.t);
        match (frame, imu) {
            (Some(f), Some(i)) if i < f => Some((i, false)),
            (Some(f), _) => Some((f, true)),
            (None, Some(i)) => Some((i, false)),
            (None, None) => None,
        }
    }
}

/// How to stream.
#[derive(Debug, Clone)]
pub struct StreamOptions {
    /// `ws://host:port/v1/stream`.
    pub url: String,
    pub token: String,
    /// 1.0: the recording's real pace; 2.0 twice as fast; 0: as fast as possible.
    pub speed: f64,
    pub posture_every_frame: bool,
    /// Reconnection attempts in a row before giving up.
    pub max_retries: u32,
    pub backoff: Backoff,
    /// Seconds to stay after the last frame, answering fall checks, before the robot says
    /// `end` (and then reads the last answers until the server closes, at most [`END_WAIT`]).
    pub linger_s: f64,
    /// What the person answers when a `fall` warning asks the robot to check on them (`None`:
    /// the robot sends no `fall_check`, and the service's timeout applies).
    pub fall_answer: Option<carebridge_proto::stream::FallAnswer>,
}

/// Opens the native stream (subprotocol `carebridge.v1`) with the robot's token.
pub async fn connect(url: &str, token: &str) -> Result<Socket, RobotError> {
    let mut req = url
        .into_client_request()
        .map_err(|_| RobotError::BadUrl(url.to_string()))?;
    let auth = format!("Bearer {token}")
        .parse()
        .map_err(|_| RobotError::BadUrl("token is not a header value".into()))?;
    req.headers_mut().insert("authorization", auth);
    req.headers_mut().insert(
        "sec-websocket-protocol",
        SUBPROTOCOL
            .parse()
            .map_err(|_| RobotError::BadUrl(url.into()))?,
    );
    let config = tokio_tungstenite::tungstenite::protocol::WebSocketConfig::default()
        .read_buffer_size(8 * 1024);
    match tokio_tungstenite::connect_async_with_config(req, Some(config), true).await {
        Ok((ws, _)) => Ok(ws),
        Err(tokio_tungstenite::tungstenite::Error::Http(resp)) => {
            let status = resp.status().as_u16();
            let body = resp
                .body()
                .as_ref()
                .map(|b| String::from_utf8_lossy(b).into_owned())
                .unwrap_or_default();
            Err(RobotError::Refused { status, body })
        }
        Err(e) => Err(RobotError::Connect(e)),
    }
}

/// Serialises a message (our own types always serialise).
pub fn encode(msg: &ClientMessage) -> String {
    serde_json::to_string(msg).unwrap_or_default()
}

/// Streams a sequence to the end, sending every answer to `answers`, reconnecting (and resuming)
/// when the connection breaks. Returns the session id.
pub async fn stream(
    seq: &Sequence,
    opts: &StreamOptions,
    answers: mpsc::Sender<ServerMessage>,
    stop: CancellationToken,
) -> Result<Uuid, RobotError> {
    let mut next = Position::default();
    let mut session: Option<Uuid> = None;
    let mut backoff = opts.backoff.clone();
    let mut failures = 0u32;
    loop {
        match run_once(seq, opts, &answers, &stop, &mut next, &mut session).await {
            Ok(id) => return Ok(id),
            Err(e) if e.is_retryable() && failures < opts.max_retries && !stop.is_cancelled() => {
                failures += 1;
                let wait = backoff.next_delay();
                tracing::warn!(error = %e, attempt = failures, wait_ms = wait.as_millis() as u64, "stream broke; reconnecting");
                tokio::time::sleep(wait).await;
            }
            Err(e) if e.is_retryable() && failures >= opts.max_retries => {
                return Err(RobotError::GaveUp(failures))
            }
            Err(e) => return Err(e),
        }
    }
}

async fn run_once(
    seq: &Sequence,
    opts: &StreamOptions,
    answers: &mpsc::Sender<ServerMessage>,
    stop: &CancellationToken,
    next: &mut Position,
    session: &mut Option<Uuid>,
) -> Result<Uuid, RobotError> {
    let ws = connect(&opts.url, &opts.token).await?;
    let (mut sink, mut source) = ws.split();
    let hello = ClientMessage::Hello(Hello {
        skeleton: seq.skeleton,
        fps: seq.fps,
        resume: *session,
        posture_every_frame: opts.posture_every_frame,
        floor_y: seq.floor_y,
    });
    sink.send(Message::Text(encode(&hello).into())).await?;
    // Wait for welcome.
    let id = loop {
        match source.next().await {
            Some(Ok(Message::Text(t))) => match serde_json::from_str::<ServerMessage>(&t) {
                Ok(ServerMessage::Welcome(w)) => {
                    let _ = answers.send(ServerMessage::Welcome(w.clone())).await;
                    break w.session;
                }
                Ok(ServerMessage::Error(e)) => {
                    return Err(RobotError::Closed(format!(
                        "hello refused: {}",
                        e.error.message
                    )))
                }
                Ok(other) => {
                    let _ = answers.send(other).await;
                }
                Err(_) => {}
            },
            Some(Ok(Message::Close(c))) => return Err(RobotError::Closed(format!("{c:?}"))),
            Some(Ok(_)) => {}
            Some(Err(e)) => return Err(e.into()),
            None => return Err(RobotError::Closed("before welcome".into())),
        }
    };
    *session = Some(id);
    if let Some(room) = &seq.room {
        let location = ClientMessage::Location(Location {
            t: seq.frames.get(next.frame).map_or(0.0, |f| f.0),
            room: room.clone(),
            x: None,
            y: None,
            theta: None,
        });
        sink.send(Message::Text(encode(&location).into())).await?;
    }
    if let Some(body) = seq.resident {
        let resident = ClientMessage::Resident(Resident { body: Some(body) });
        sink.send(Message::Text(encode(&resident).into())).await?;
    }
    let reader_answers = answers.clone();
    // fall checks the reader asks the sending loop to send (the sink is the loop's)
    let (check_tx, mut checks) = mpsc::channel::<ClientMessage>(16);
    let fall_answer = opts.fall_answer;
    let mut reader = tokio::spawn(async move {
        while let Some(msg) = source.next().await {
            match msg {
                Ok(Message::Text(t)) => {
                    if let Ok(m) = serde_json::from_str::<ServerMessage>(&t) {
                        if let (ServerMessage::Fall(f), Some(answer)) = (&m, fall_answer) {
                            if f.ask {
                                let check =
                                    ClientMessage::FallCheck(carebridge_proto::stream::FallCheck {
                                        alert: f.alert,
                                        answer,
                                    });
                                let _ = check_tx.try_send(check);
                            }
                        }
                        if reader_answers.send(m).await.is_err() {
                            break;
                        }
                    }
                }
                Ok(Message::Close(c)) => return Some(format!("{c:?}")),
                Ok(_) => {}
                Err(e) => return Some(e.to_string()),
            }
        }
        None
    });
    let start = tokio::time::Instant::now();
    let t0 = seq.next_at(*next).map(|n| n.0).unwrap_or(0.0);
    while let Some((t, is_frame)) = seq.next_at(*next) {
        if stop.is_cancelled() {
            break;
        }
        if opts.speed > 0.0 {
            let due = start + Duration::from_secs_f64(((t - t0) / opts.speed).max(0.0));
            tokio::time::sleep_until(due).await;
        }
        while let Ok(check) = checks.try_recv() {
            sink.send(Message::Text(encode(&check).into())).await?;
        }
        let msg = if is_frame {
            ClientMessage::Frame(Frame {
                seq: next.frame as u64 + 1,
                t,
                bodies: seq.frames[next.frame].1.clone(),
                camera_frame: None,
            })
        } else {
            ClientMessage::Imu(seq.imu[next.imu].clone())
        };
        if let Err(e) = sink.send(Message::Text(encode(&msg).into())).await {
            reader.abort();
            return Err(e.into());
        }
        // counted as sent only once sent: a message the broken connection refused goes again
        if is_frame {
            next.frame += 1;
        } else {
            next.imu += 1;
        }
        if reader.is_finished() {
            let why = reader.await.ok().flatten().unwrap_or_default();
            return Err(RobotError::Closed(why));
        }
    }
    let linger = tokio::time::sleep(Duration::from_secs_f64(opts.linger_s));
    tokio::pin!(linger);
    loop {
        tokio::select! {
            _ = &mut linger => break,
            Some(check) = checks.recv() => {
                sink.send(Message::Text(encode(&check).into())).await?;
            }
        }
    }
    // the stream is over: say so, and read on until the server has sent what was still pending
    // (a window in flight, a body seen for less than a window) and closed, or END_WAIT passed
    let end = encode(&ClientMessage::End(EndOfStream {}));
    if sink.send(Message::Text(end.into())).await.is_ok() {
        let wait = tokio::time::sleep(END_WAIT);
        tokio::pin!(wait);
        tokio::select! {
            _ = &mut wait => {}
            _ = &mut reader => {}
        }
    }
    let _ = sink.send(Message::Close(None)).await;
    reader.abort();
    Ok(id)
}

/// The longest a robot waits after its `end` for the server's last answers and close (the
/// server gives windows in flight `shutdown_grace_s`, 10 s by default).
pub const END_WAIT: Duration = Duration::from_secs(15);
