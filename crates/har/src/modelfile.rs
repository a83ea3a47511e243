//! The model file: a versioned JSON envelope around a trained model, with the parameters, what
//! it was trained on, and its evaluation figures. Parsing only: reading and writing files is
//! the callers' (`carebridge-datasets` has `ModelFileIo`).

use crate::activity::{ActivityModel, InteractionModel};
use crate::fusion::MultimodalModel;
use crate::posture::PostureClassifier;
use crate::SkeletonModel;
use serde::{Deserialize, Serialize};

/// The format tag every model file starts with.
pub const FORMAT: &str = "carebridge-model";
/// The version of the envelope this build reads and writes.
pub const FORMAT_VERSION: u32 = 1;

/// The trained model inside.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind", content = "model")]
pub enum Payload {
    /// Daily activities (one body).
    Activity(ActivityModel),
    /// Two-person interactions.
    Interaction(InteractionModel),
    /// The posture net.
    Posture(PostureClassifier),
    /// Skeleton and wearable together (thesis ch. 7): decision-level fusion.
    Multimodal(Box<MultimodalModel>),
}

impl Payload {
    /// `activity`, `interaction`, `posture` or `multimodal`.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Activity(_) => "activity",
            Self::Interaction(_) => "interaction",
            Self::Posture(_) => "posture",
            Self::Multimodal(_) => "multimodal",
        }
    }
}

/// What a model was trained on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainedOn {
    /// Dataset name.
    pub dataset: String,
    /// Recordings (or samples) used.
    pub samples: usize,
    /// Subjects.
    pub subjects: Vec<String>,
    /// Classes.
    pub classes: Vec<String>,
}

/// A model file.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ModelFile {
    /// Always [`FORMAT`].
    pub format: String,
    /// Envelope version.
    pub format_version: u32,
    /// Model version (the registry's key), e.g. `activity-cad60-20261213-s10`.
    pub version: String,
    /// Skeleton model of the data it expects.
    pub skeleton_model: SkeletonModel,
    /// The command that made it.
    pub command: String,
    /// Training data.
    pub trained_on: TrainedOn,
    /// Evaluation figures (free-form JSON, e.g. a report summary).
    pub metrics: serde_json::Value,
    /// The model.
    pub payload: Payload,
}

impl ModelFile {
    /// The model file as JSON.
    pub fn to_json(&self) -> std::result::Result<String, String> {
        serde_json::to_string(self).map_err(|e| e.to_string())
    }

    /// Parse and check a model file's bytes: its JSON, or that JSON xz-compressed (as the
    /// committed default models are).
    pub fn from_bytes(bytes: &[u8]) -> std::result::Result<Self, String> {
        const XZ_MAGIC: &[u8] = &[0xFD, b'7', b'z', b'X', b'Z', 0x00];
        if bytes.starts_with(XZ_MAGIC) {
            let mut out = Vec::new();
            lzma_rs::xz_decompress(&mut std::io::Cursor::new(bytes), &mut out)
                .map_err(|e| format!("not a valid xz file: {e}"))?;
            let text = String::from_utf8(out)
                .map_err(|_| "the decompressed model is not UTF-8".to_string())?;
            Self::from_json(&text)
        } else {
            let text = std::str::from_utf8(bytes)
                .map_err(|_| "a model file is JSON (or xz-compressed JSON)".to_string())?;
            Self::from_json(text)
        }
    }

    /// Parse and check model-file JSON.
    pub fn from_json(text: &str) -> std::result::Result<Self, String> {
        let head: serde_json::Value =
            serde_json::from_str(text).map_err(|e| format!("not JSON: {e}"))?;
        if head.get("format").and_then(|f| f.as_str()) != Some(FORMAT) {
            return Err("not a carebridge model file".into());
        }
        let v = head
            .get("format_version")
            .and_then(|v| v.as_u64())
            .unwrap_or(0);
        if v != u64::from(FORMAT_VERSION) {
            return Err(format!(
                "format version {v}; this build reads version {FORMAT_VERSION}"
            ));
        }
        let file: ModelFile =
            serde_json::from_value(head).map_err(|e| format!("malformed model: {e}"))?;
        if let Payload::Posture(p) = &file.payload {
            p.validate().map_err(|e| e.to_string())?;
        }
        Ok(file)
    }

    /// Fail unless the model expects `model` skeletons.
    pub fn check_skeleton(&self, model: SkeletonModel) -> std::result::Result<(), String> {
        if self.skeleton_model == model {
            Ok(())
        } else {
            Err(format!(
                "model {} was trained for {} skeletons, the data is {}",
                self.version, self.skeleton_model, model
            ))
        }
    }
}
