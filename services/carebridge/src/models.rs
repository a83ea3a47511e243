//! The model registry from the binary's side: the committed default model set, pushing model
//! files (`carebridge admin model ...`), and loading the active models at start.

use anyhow::{bail, Context, Result};
use carebridge_datasets::modelfile::ModelFile;
use carebridge_store::{NewModel, Store, StoreError};
use std::path::Path;

/// The default model set, built by this project's own `train` command (README, "Default
/// models", gives the commands) and compiled into the binary so that a fresh install needs no
/// training.
///
/// A `static`, not a `const`: a `const` is copied into every place that names it, and the binary
/// held the models (8 MB compressed) four times over.
static DEFAULT_MODELS: [(&str, &[u8]); 4] = [
    ("posture", include_bytes!("../../../models/posture.json.xz")),
    (
        "activity",
        include_bytes!("../../../models/activity.json.xz"),
    ),
    (
        "interaction",
        include_bytes!("../../../models/interaction.json.xz"),
    ),
    // skeleton and wearable (UTD-MHAD, thesis ch. 7): answers bodies that wear a wrist sensor
    (
        "multimodal",
        include_bytes!("../../../models/multimodal.json.xz"),
    ),
];

/// Parses a model file's bytes: its JSON, or that JSON xz-compressed.
pub fn parse_model(bytes: &[u8]) -> Result<ModelFile> {
    ModelFile::from_bytes(bytes).map_err(|e| anyhow::anyhow!(e))
}

/// The built-in model of a kind, parsed.
pub fn default_model(kind: &str) -> Result<ModelFile> {
    let (_, bytes) = DEFAULT_MODELS
        .iter()
        .find(|(k, _)| *k == kind)
        .with_context(|| format!("no built-in {kind} model"))?;
    parse_model(bytes)
}

/// Checks a model file and describes it for the registry.
pub fn new_model(bytes: Vec<u8>) -> Result<NewModel> {
    let file = parse_model(&bytes)?;
    let metrics = serde_json::json!({
        "evaluation": file.metrics,
        "trained_on": file.trained_on,
        "skeleton_model": file.skeleton_model.to_string(),
        "command": file.command,
    });
    Ok(NewModel {
        kind: file.payload.kind().to_string(),
        version: file.version,
        artifact: bytes,
        metrics,
    })
}

/// Gives every kind with no active model the built-in one: pushed if the registry lacks it,
/// then activated. Each step is idempotent, so a start that died between the two (a lost
/// connection, a kill) is completed by the next start instead of leaving the kind without an
/// active model, which no recognizer could ever start from. A kind with an active model, the
/// operator's or the default, is left alone; an operator's pushed but inactive model is not
/// activated (it was not chosen) but does not keep the default from being.
pub async fn ensure_default_models(store: &dyn Store) -> Result<()> {
    let present = store.models().await?;
    for &(kind, bytes) in &DEFAULT_MODELS {
        if present.iter().any(|m| m.kind == kind && m.active) {
            continue;
        }
        let new =
            new_model(bytes.to_vec()).with_context(|| format!("the built-in {kind} model"))?;
        let pushed = present
            .iter()
            .any(|m| m.kind == kind && m.version == new.version);
        if !pushed {
            match store
                .push_model(&new, carebridge_service_kit::now_ms())
                .await
            {
                // Another replica starting at the same time pushed it first.
                Ok(_) | Err(StoreError::Conflict(_)) => {}
                Err(e) => return Err(e.into()),
            }
        }
        if store.active_model(kind).await?.is_none() {
            store.activate_model(kind, &new.version).await?;
        }
        tracing::info!(
            kind,
            version = new.version,
            pushed = !pushed,
            "no active model of this kind: activated the built-in one"
        );
    }
    Ok(())
}

/// `carebridge admin model push FILE [--activate]`.
pub async fn push(store: &dyn Store, path: &Path, activate: bool) -> Result<()> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let new = new_model(bytes)
        .with_context(|| format!("{} is not a carebridge model file", path.display()))?;
    let info = store
        .push_model(&new, carebridge_service_kit::now_ms())
        .await?;
    println!(
        "pushed {} model {} ({} bytes)",
        info.kind, info.version, info.size_bytes
    );
    if activate {
        store.activate_model(&info.kind, &info.version).await?;
        println!("activated {} model {}", info.kind, info.version);
    }
    Ok(())
}

/// `carebridge admin model list`.
pub async fn list(store: &dyn Store) -> Result<()> {
    let models = store.models().await?;
    if models.is_empty() {
        println!("no models (serve installs the default set on first start)");
    }
    println!(
        "{:<12} {:<40} {:>6} {:>10}  accuracy",
        "kind", "version", "active", "bytes"
    );
    for m in models {
        let acc = m.metrics["evaluation"]["accuracy"]
            .as_f64()
            .map(|a| format!("{:.3}", a))
            .unwrap_or_else(|| "-".into());
        println!(
            "{:<12} {:<40} {:>6} {:>10}  {acc}",
            m.kind,
            m.version,
            if m.active { "yes" } else { "" },
            m.size_bytes
        );
    }
    Ok(())
}

/// `carebridge admin model activate VERSION`.
pub async fn activate(store: &dyn Store, version: &str) -> Result<()> {
    let models = store.models().await?;
    let matching: Vec<_> = models.iter().filter(|m| m.version == version).collect();
    let kind = match matching.as_slice() {
        [] => bail!("no model with version {version} (see `carebridge admin model list`)"),
        [one] => one.kind.clone(),
        _ => bail!("version {version} exists for several kinds"),
    };
    store.activate_model(&kind, version).await?;
    println!("activated {kind} model {version}");
    Ok(())
}
