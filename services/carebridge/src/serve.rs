//! `carebridge serve`: every role in one process (the embedded default), or one role per process.

use crate::models::ensure_default_models;
use crate::settings::Settings;
use anyhow::{Context, Result};
use carebridge_recognizer::Recognizer;
use carebridge_service_kit::{ops_router, serve_http, Metrics, Readiness, Shutdown};
use carebridge_store::{Backend, Store, StoreError};
use clap::ValueEnum;
use std::sync::Arc;
use tokio::net::TcpListener;

/// A part of the service that can run in its own process.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Role {
    /// Robots' WebSocket stream and the recognition.
    Recognizer,
    /// Caregivers' REST API, live alerts and dashboard.
    Portal,
    /// The teleoperation relay.
    Relay,
    /// The SSH gateway for robots' reverse tunnels.
    Gateway,
}

/// Opens the store the settings name and checks its schema: the embedded all-in-one mode
/// migrates its own SQLite file; every other mode refuses a schema that is not current.
pub async fn open_store(settings: &Settings, migrate_embedded: bool) -> Result<Arc<dyn Store>> {
    let store = carebridge_store::open(&settings.database_url, settings.database_max_connections)?;
    if migrate_embedded && store.backend() == Backend::Sqlite {
        let applied = store
            .migrate()
            .await
            .context("migrating the embedded store")?;
        if applied > 0 {
            tracing::info!(applied, "migrated the embedded store");
        }
    } else {
        let wait = std::time::Duration::from_secs(settings.database_wait_s);
        wait_for_store(settings, || store.require_current_schema(), wait).await?;
    }
    Ok(store)
}

/// Runs `check` until it succeeds, retrying each second for up to `wait` while the database is
/// unreachable or its schema behind (the migrate step has not finished yet); any other error,
/// or the last one once `wait` is over, is returned.
pub async fn wait_for_store<F, Fut>(
    settings: &Settings,
    mut check: F,
    wait: std::time::Duration,
) -> Result<()>
where
    F: FnMut() -> Fut,
    Fut: std::future::Future<Output = carebridge_store::Result<()>>,
{
    let deadline = tokio::time::Instant::now() + wait;
    loop {
        match check().await {
            Ok(()) => return Ok(()),
            Err(e @ (StoreError::Unavailable(_) | StoreError::SchemaBehind { .. }))
                if tokio::time::Instant::now() < deadline =>
            {
                tracing::warn!(
                    error = %e,
                    store = %carebridge_store::redact_url(&settings.database_url),
                    "waiting for the store (database_wait_s)"
                );
                tokio::time::sleep(std::time::Duration::from_secs(1)).await;
            }
            Err(e) => return Err(e.into()),
        }
    }
}

/// Runs until SIGTERM or Ctrl-C, then shuts down gracefully.
pub async fn run(settings: Settings, role: Option<Role>) -> Result<()> {
    let store = open_store(&settings, role.is_none()).await?;
    let listener = bind(&settings).await?;
    let shutdown = Shutdown::new();
    spawn_signal_handler(shutdown.clone());
    serve(&settings, role, store, listener, shutdown).await
}

/// Binds the HTTP listener the settings name.
pub async fn bind(settings: &Settings) -> Result<TcpListener> {
    TcpListener::bind(settings.http.listen)
        .await
        .with_context(|| format!("cannot listen on {}", settings.http.listen))
}

/// Serves the roles on a bound listener and store until `shutdown`, then drains.
pub async fn serve(
    settings: &Settings,
    role: Option<Role>,
    store: Arc<dyn Store>,
    listener: TcpListener,
    shutdown: Shutdown,
) -> Result<()> {
    let addr = listener.local_addr().context("reading the bound address")?;

    let metrics = Metrics::default();
    let readiness = Readiness::new(store.clone());
    let runs = |r: Role| role.is_none() || role == Some(r);
    let mut app = ops_router(readiness.clone(), metrics.clone());
    let mut recognizer = None;
    if runs(Role::Recognizer) {
        let models_ready = readiness.flag("models");
        ensure_default_models(store.as_ref()).await?;
        let r = Recognizer::start(
            store.clone(),
            settings.recognizer.clone(),
            &metrics,
            shutdown.clone(),
        )
        .await?;
        let v = r.model_versions();
        tracing::info!(
            posture = v.posture,
            activity = v.activity,
            interaction = v.interaction,
            multimodal = v.multimodal.as_deref().unwrap_or("none"),
            "models loaded"
        );
        models_ready.set(true);
        app = app.merge(r.router());
        recognizer = Some(r);
    }
    if runs(Role::Portal) {
        let inspect: carebridge_portal::ModelInspector =
            Arc::new(|bytes| crate::models::new_model(bytes).map_err(|e| format!("{e:#}")));
        let portal = carebridge_portal::Portal::new(
            store.clone(),
            settings.portal.clone(),
            &metrics,
            shutdown.clone(),
            Some(inspect),
        );
        app = app.merge(portal.router());
    }
    if runs(Role::Relay) {
        let relay = carebridge_relay::Relay::new(
            store.clone(),
            settings.relay.clone(),
            &metrics,
            shutdown.clone(),
        );
        app = app.merge(relay.router());
    }
    let mut gateway = None;
    let mut ssh_note = String::new();
    if runs(Role::Gateway) {
        let key = carebridge_gateway::load_or_create_host_key(&settings.gateway.host_key_path)?;
        let ssh = TcpListener::bind(settings.gateway.listen)
            .await
            .with_context(|| format!("cannot listen on {} (SSH)", settings.gateway.listen))?;
        ssh_note = format!("SSH gateway on {}; ", ssh.local_addr()?);
        let gw = carebridge_gateway::Gateway::new(
            store.clone(),
            settings.gateway.ssh.clone(),
            key,
            &metrics,
            shutdown.clone(),
        );
        gateway = Some(tokio::spawn(gw.serve(ssh)));
    }
    let roles = match role {
        Some(r) => format!("{r:?}").to_lowercase(),
        None => "all roles".to_string(),
    };
    println!(
        "carebridge serving {roles} on http://{addr} ({ssh_note}store: {})",
        carebridge_store::redact_url(&settings.database_url)
    );
    serve_http(listener, app, shutdown).await?;
    if let Some(g) = gateway {
        g.await.context("gateway task")??;
    }
    if let Some(r) = recognizer {
        r.drain().await;
    }
    tracing::info!("stopped");
    Ok(())
}

pub fn spawn_signal_handler(shutdown: Shutdown) {
    tokio::spawn(async move {
        let ctrl_c = tokio::signal::ctrl_c();
        #[cfg(unix)]
        {
            match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
                Ok(mut term) => {
                    tokio::select! {
                        _ = ctrl_c => {}
                        _ = term.recv() => {}
                    }
                }
                Err(_) => {
                    let _ = ctrl_c.await;
                }
            }
        }
        #[cfg(not(unix))]
        let _ = ctrl_c.await;
        tracing::info!("shutting down");
        shutdown.cancel();
    });
}
