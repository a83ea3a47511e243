//! Writing the portal's audit entries (built by `Caller::audit_entry` or `AuditEntry::new`):
//! a store failure is logged, never turned into the request's error.

use crate::Portal;
use carebridge_store::AuditEntry;

/// Appends an entry to the audit log.
pub async fn record(portal: &Portal, entry: AuditEntry) {
    if let Err(e) = portal.store().audit(&entry).await {
        tracing::warn!(error = %e, action = entry.action, target = entry.target, "cannot write the audit log");
    }
}
