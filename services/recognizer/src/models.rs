//! The models a recognizer serves, and the watcher that swaps in newly activated ones.
//!
//! Sessions read the current set at each inference (an `ArcSwap`, no lock); a model activated in
//! the registry is loaded off the async workers and swapped in; one that fails to load leaves
//! the old one serving, and the failure is logged and counted.

use crate::metrics::RecognizerMetrics;
use crate::RecognizerError;
use arc_swap::ArcSwap;
use carebridge_har::activity::{ActivityModel, InteractionModel};
use carebridge_har::fusion::MultimodalModel;
use carebridge_har::modelfile::{ModelFile, Payload};
use carebridge_har::posture::PostureClassifier;
use carebridge_har::SkeletonModel;
use carebridge_store::Store;
use std::collections::HashSet;
use std::sync::Arc;
use std::time::Duration;
use tokio_util::sync::CancellationToken;

/// One model with the version and skeleton model it came with.
#[derive(Debug)]
pub struct Versioned<M> {
    pub version: String,
    pub skeleton: SkeletonModel,
    pub model: M,
}

/// The models that answer a session: three always, and the skeleton-and-wearable model when
/// the registry has one active (a deployment without wearables need not).
#[derive(Debug)]
pub struct LoadedModels {
    pub posture: Arc<Versioned<PostureClassifier>>,
    pub activity: Arc<Versioned<ActivityModel>>,
    pub interaction: Arc<Versioned<InteractionModel>>,
    pub multimodal: Option<Arc<Versioned<MultimodalModel>>>,
}

impl LoadedModels {
    /// The versions, as `welcome` announces them.
    pub fn versions(&self) -> carebridge_proto::stream::ModelVersions {
        carebridge_proto::stream::ModelVersions {
            posture: self.posture.version.clone(),
            activity: self.activity.version.clone(),
            interaction: self.interaction.version.clone(),
            multimodal: self.multimodal.as_ref().map(|m| m.version.clone()),
        }
    }
}

/// The current models, shared by every session of the process.
pub type ModelHandle = Arc<ArcSwap<LoadedModels>>;

enum AnyModel {
    Posture(Versioned<PostureClassifier>),
    Activity(Versioned<ActivityModel>),
    Interaction(Versioned<InteractionModel>),
    Multimodal(Box<Versioned<MultimodalModel>>),
}

fn parse(kind: &str, version: &str, bytes: &[u8]) -> Result<AnyModel, RecognizerError> {
    let bad = |reason: String| RecognizerError::BadModel {
        kind: kind.to_string(),
        version: version.to_string(),
        reason,
    };
    let file = ModelFile::from_bytes(bytes).map_err(bad)?;
    let skeleton = file.skeleton_model;
    let version = file.version;
    match (kind, file.payload) {
        ("posture", Payload::Posture(model)) => Ok(AnyModel::Posture(Versioned {
            version,
            skeleton,
            model,
        })),
        ("activity", Payload::Activity(model)) => Ok(AnyModel::Activity(Versioned {
            version,
            skeleton,
            model,
        })),
        ("interaction", Payload::Interaction(model)) => Ok(AnyModel::Interaction(Versioned {
            version,
            skeleton,
            model,
        })),
        ("multimodal", Payload::Multimodal(model)) => {
            Ok(AnyModel::Multimodal(Box::new(Versioned {
                version,
                skeleton,
                model: *model,
            })))
        }
        (_, payload) => Err(bad(format!("the file holds a {} model", payload.kind()))),
    }
}

async fn load_kind(store: &dyn Store, kind: &'static str) -> Result<AnyModel, RecognizerError> {
    let record = store
        .active_model(kind)
        .await?
        .ok_or(RecognizerError::NoActiveModel(kind))?;
    let version = record.info.version.clone();
    tokio::task::spawn_blocking(move || parse(kind, &version, &record.artifact))
        .await
        .map_err(|e| RecognizerError::BadModel {
            kind: kind.into(),
            version: String::new(),
            reason: e.to_string(),
        })?
}

/// The kinds a recognizer serves; the last is optional.
const KINDS: [&str; 4] = ["posture", "activity", "interaction", "multimodal"];

/// Loads the active model of every kind (the multimodal one if there is one).
pub async fn load_active(store: &dyn Store) -> Result<LoadedModels, RecognizerError> {
    let (AnyModel::Posture(p), AnyModel::Activity(a), AnyModel::Interaction(i)) = (
        load_kind(store, "posture").await?,
        load_kind(store, "activity").await?,
        load_kind(store, "interaction").await?,
    ) else {
        // load_kind(kind) only ever returns a model of that kind (parse checks it).
        return Err(RecognizerError::NoActiveModel("posture"));
    };
    let multimodal = match load_kind(store, "multimodal").await {
        Ok(AnyModel::Multimodal(m)) => Some(Arc::from(m)),
        Err(RecognizerError::NoActiveModel(_)) => None,
        Err(e) => return Err(e),
        // load_kind("multimodal") only ever returns a multimodal model (parse checks it).
        Ok(_) => None,
    };
    Ok(LoadedModels {
        posture: Arc::new(p),
        activity: Arc::new(a),
        interaction: Arc::new(i),
        multimodal,
    })
}

/// Polls the registry and swaps in newly activated models until `shutdown`.
pub async fn watch(
    store: Arc<dyn Store>,
    handle: ModelHandle,
    every: Duration,
    metrics: RecognizerMetrics,
    shutdown: CancellationToken,
) {
    let mut failed: HashSet<(String, String)> = HashSet::new();
    loop {
        tokio::select! {
            _ = shutdown.cancelled() => return,
            _ = tokio::time::sleep(every) => {}
        }
        // One read of the registry per poll, for every kind.
        let registry = match store.models().await {
            Ok(models) => models,
            Err(e) => {
                tracing::warn!(error = %e, "model watcher: cannot read the registry");
                metrics.store_errors.inc();
                continue;
            }
        };
        for kind in KINDS {
            let current = handle.load();
            let serving = match kind {
                "posture" => Some(&current.posture.version),
                "activity" => Some(&current.activity.version),
                "interaction" => Some(&current.interaction.version),
                _ => current.multimodal.as_ref().map(|m| &m.version),
            };
            let active = registry
                .iter()
                .find(|m| m.kind == kind && m.active)
                .map(|m| m.version.clone());
            let Some(active) = active else { continue };
            if Some(&active) == serving || failed.contains(&(kind.to_string(), active.clone())) {
                continue;
            }
            match load_kind(store.as_ref(), kind).await {
                Ok(model) => {
                    let mut next = LoadedModels {
                        posture: current.posture.clone(),
                        activity: current.activity.clone(),
                        interaction: current.interaction.clone(),
                        multimodal: current.multimodal.clone(),
                    };
                    match model {
                        AnyModel::Posture(m) => next.posture = Arc::new(m),
                        AnyModel::Activity(m) => next.activity = Arc::new(m),
                        AnyModel::Interaction(m) => next.interaction = Arc::new(m),
                        AnyModel::Multimodal(m) => next.multimodal = Some(Arc::from(m)),
                    }
                    handle.store(Arc::new(next));
                    metrics.model_reloads.inc();
                    tracing::info!(
                        kind,
                        version = active,
                        previous = serving.map(String::as_str).unwrap_or("none"),
                        "model activated: now serving it"
                    );
                }
                Err(e) => {
                    metrics.model_load_failures.inc();
                    tracing::error!(kind, version = active, serving = serving.map(String::as_str).unwrap_or("none"), error = %e, "activated model failed to load: still serving the previous one");
                    failed.insert((kind.to_string(), active));
                }
            }
        }
    }
}
