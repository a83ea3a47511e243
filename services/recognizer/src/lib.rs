//! The recognizer: robots stream skeleton frames over `GET /v1/stream` and get postures, fall
//! alerts, activities and interactions back in real time; results and alerts go to the store.
//!
//! [`Recognizer::start`] loads the active models and starts the shared parts (inference pool,
//! result writer, model watcher); [`Recognizer::router`] is the HTTP side; each connection is a
//! small actor (`session`). [`Recognizer::drain`] waits for sessions and writes after shutdown.

pub mod config;
mod error;
pub mod metrics;
pub mod models;
pub mod pool;
pub mod protocol;
mod service;
pub mod session;
mod shared;
pub mod writer;

pub use config::RecognizerConfig;
pub use error::RecognizerError;
pub use service::Recognizer;
pub use shared::{SessionGuard, Shared};

/// The socket read buffer per connection.
pub const READ_BUFFER_BYTES: usize = 8 * 1024;

/// Seconds a disconnected session's state is kept for the robot to resume it.
pub const RESUME_GRACE_S: u64 = 60;
