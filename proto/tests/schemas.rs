//! The committed JSON Schemas match the types, and messages round-trip through them.
//! Regenerate with `CAREBRIDGE_WRITE_SCHEMAS=1 cargo test -p carebridge-proto --test schemas`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly on purpose

use carebridge_proto::stream::{ClientMessage, ServerMessage};
use carebridge_proto::{schemas, ErrorCode};
use std::path::PathBuf;

fn schema_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("schema")
}

#[test]
fn committed_schemas_match_the_types() {
    let write = std::env::var_os("CAREBRIDGE_WRITE_SCHEMAS").is_some();
    let mut drifted = Vec::new();
    for (name, schema) in schemas() {
        let path = schema_dir().join(name);
        let text = serde_json::to_string_pretty(&schema).unwrap() + "\n";
        if write {
            std::fs::write(&path, &text).unwrap();
            continue;
        }
        match std::fs::read_to_string(&path) {
            Ok(committed) if committed == text => {}
            _ => drifted.push(name),
        }
    }
    assert!(
        drifted.is_empty(),
        "proto/schema is out of date for {drifted:?}; regenerate with \
         CAREBRIDGE_WRITE_SCHEMAS=1 cargo test -p carebridge-proto --test schemas"
    );
}

#[test]
fn the_readme_example_session_parses() {
    let readme =
        std::fs::read_to_string(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("README.md"))
            .unwrap();
    let mut robot = 0;
    let mut server = 0;
    for line in readme.lines() {
        if let Some(json) = line.strip_prefix("→ ") {
            serde_json::from_str::<ClientMessage>(json).unwrap_or_else(|e| panic!("{json}: {e}"));
            robot += 1;
        } else if let Some(json) = line.strip_prefix("← ") {
            serde_json::from_str::<ServerMessage>(json).unwrap_or_else(|e| panic!("{json}: {e}"));
            server += 1;
        }
    }
    assert!(
        robot >= 4 && server >= 5,
        "example session too short: {robot} / {server}"
    );
}

#[test]
fn every_error_code_is_documented_and_spelled_as_serde_does() {
    let readme =
        std::fs::read_to_string(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("README.md"))
            .unwrap();
    let schema = schemas()
        .into_iter()
        .find(|(n, _)| *n == "error.json")
        .unwrap()
        .1;
    let text = schema.to_string();
    // every code that the schema lists must be in the README table and round-trip through as_str
    let listed: Vec<&str> = text
        .split('"')
        .filter(|w| w.chars().all(|c| c.is_ascii_lowercase() || c == '_') && w.len() > 3)
        .collect();
    let mut checked = 0;
    for word in listed {
        if let Ok(code) =
            serde_json::from_value::<ErrorCode>(serde_json::Value::String(word.to_string()))
        {
            assert_eq!(code.as_str(), word);
            assert!(
                readme.contains(&format!("`{word}`")),
                "README does not document `{word}`"
            );
            checked += 1;
        }
    }
    assert!(checked >= 20, "only {checked} codes found in the schema");
}

#[test]
fn tagged_messages_refuse_unknown_fields_and_types() {
    assert!(serde_json::from_str::<ClientMessage>(r#"{"type":"warp","speed":9}"#).is_err());
    assert!(serde_json::from_str::<ClientMessage>(
        r#"{"type":"hello","skeleton":"nite15","fps":30,"colour":"red"}"#
    )
    .is_err());
    let ok: ClientMessage = serde_json::from_str(
        r#"{"type":"frame","seq":1,"t":0.5,"bodies":[{"id":3,"joints":[[0,0,1,1]]}]}"#,
    )
    .unwrap();
    assert!(matches!(ok, ClientMessage::Frame(f) if f.bodies[0].id == 3));
}

#[test]
fn video_header_round_trips() {
    use carebridge_proto::teleop::VideoHeader;
    let h = VideoHeader {
        seq: 7,
        captured_ms: 1_700_000_000_123,
    };
    let frame = h.encode(b"\xff\xd8jpeg");
    let (back, jpeg) = VideoHeader::decode(&frame).unwrap();
    assert_eq!(back, h);
    assert_eq!(jpeg, b"\xff\xd8jpeg");
    assert!(VideoHeader::decode(&frame[..10]).is_none());
}
