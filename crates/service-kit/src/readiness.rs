//! What `/readyz` checks: the store answers, and every role's registered conditions (such as
//! "models loaded") are met.

use carebridge_store::Store;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// A condition a role must meet before it takes traffic, e.g. "models loaded".
#[derive(Debug, Clone)]
pub struct ReadyFlag {
    name: &'static str,
    ready: Arc<AtomicBool>,
}

impl ReadyFlag {
    /// Marks the condition met (or not).
    pub fn set(&self, ready: bool) {
        self.ready.store(ready, Ordering::SeqCst);
    }
}

/// What `/readyz` checks: the store answers, and every registered flag is set.
#[derive(Clone)]
pub struct Readiness {
    store: Arc<dyn Store>,
    flags: Arc<Mutex<Vec<ReadyFlag>>>,
}

impl std::fmt::Debug for Readiness {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Readiness")
            .field("flags", &self.flags)
            .finish_non_exhaustive()
    }
}

impl Readiness {
    /// Readiness on this store, with no flags yet.
    pub fn new(store: Arc<dyn Store>) -> Self {
        Self {
            store,
            flags: Arc::default(),
        }
    }

    /// A new condition, initially unmet.
    pub fn flag(&self, name: &'static str) -> ReadyFlag {
        let flag = ReadyFlag {
            name,
            ready: Arc::new(AtomicBool::new(false)),
        };
        if let Ok(mut flags) = self.flags.lock() {
            flags.push(flag.clone());
        }
        flag
    }

    /// Each check and whether it passes.
    pub async fn check(&self) -> Vec<(&'static str, bool)> {
        let store_ok = matches!(
            tokio::time::timeout(Duration::from_secs(2), self.store.ping()).await,
            Ok(Ok(()))
        );
        let mut checks = vec![("store", store_ok)];
        if let Ok(flags) = self.flags.lock() {
            checks.extend(
                flags
                    .iter()
                    .map(|f| (f.name, f.ready.load(Ordering::SeqCst))),
            );
        }
        checks
    }
}
