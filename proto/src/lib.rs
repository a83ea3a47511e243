//! carebridge's wire contract: every message that crosses a socket, as serde types.
//!
//! - [`stream`]: the robot stream (`GET /v1/stream`, WebSocket, subprotocol `carebridge.v1`).
//! - [`rosbridge`]: the subset of the rosbridge v2 protocol that the stream and the relay speak.
//! - [`teleop`]: the teleoperation channel between a browser and the relay.
//! - [`rest`]: the portal's REST bodies.
//! - [`error`]: the one error body and its stable codes, shared by all of them.
//!
//! `proto/README.md` documents the protocols; `proto/schema/` holds the JSON Schemas generated
//! from these types by [`schemas`] (a test fails when they drift).

pub mod error;
pub mod labels;
pub mod rest;
pub mod rosbridge;
pub mod stream;
pub mod teleop;

pub use error::{ErrorBody, ErrorCode};
pub use labels::{AlertLevel, AlertState, FallCause, PostureLabel, SkeletonModelName, Who};

/// Every committed JSON Schema: its file name under `proto/schema/` and its content.
pub fn schemas() -> Vec<(&'static str, serde_json::Value)> {
    fn of<T: schemars::JsonSchema>() -> serde_json::Value {
        serde_json::Value::from(schemars::schema_for!(T))
    }
    vec![
        ("stream-client.json", of::<stream::ClientMessage>()),
        ("stream-server.json", of::<stream::ServerMessage>()),
        ("teleop-client.json", of::<teleop::ClientMessage>()),
        ("teleop-server.json", of::<teleop::ServerMessage>()),
        ("rosbridge.json", of::<rosbridge::RosbridgeMessage>()),
        ("error.json", of::<ErrorBody>()),
        ("rest.json", of::<rest::RestBodies>()),
    ]
}
