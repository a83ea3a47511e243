//! `carebridge migrate`: apply the store's missing migrations (waiting up to `database_wait_s`
//! for the database to answer).

use crate::serve::wait_for_store;
use crate::settings::Settings;
use anyhow::Result;

/// Applies the migrations and prints the schema version.
pub async fn run(settings: &Settings) -> Result<()> {
    let store = carebridge_store::open(&settings.database_url, 2)?;
    // the database may be starting beside this step (compose, Kubernetes)
    let wait = std::time::Duration::from_secs(settings.database_wait_s);
    wait_for_store(
        settings,
        || async { store.schema_status().await.map(|_| ()) },
        wait,
    )
    .await?;
    let applied = store.migrate().await?;
    let status = store.schema_status().await?;
    println!(
        "applied {applied} migration(s); schema at version {}",
        status.applied
    );
    Ok(())
}
