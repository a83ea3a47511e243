//! `carebridge serve`: every role in one process (the embedded default), or one role per
//! process, until SIGTERM or Ctrl-C.

use crate::serve::{bind, open_store, serve, spawn_signal_handler, Role};
use crate::settings::Settings;
use anyhow::Result;
use carebridge_service_kit::Shutdown;
use clap::Args;

#[derive(Debug, Args)]
pub struct ServeArgs {
    /// Run only this role (on the store that `CAREBRIDGE_DATABASE_URL` names).
    #[arg(long, value_enum)]
    pub role: Option<Role>,
}

/// Opens the store, binds the listener and serves until a signal, then drains.
pub async fn run(settings: Settings, args: &ServeArgs) -> Result<()> {
    let store = open_store(&settings, args.role.is_none()).await?;
    let listener = bind(&settings).await?;
    let shutdown = Shutdown::new();
    spawn_signal_handler(shutdown.clone());
    serve(&settings, args.role, store, listener, shutdown).await
}
