//! The admin API (`/v1/admin/...`, admin role only): `people` (persons, caregivers,
//! assignments, models, the audit log) and `robots`, over `actions`, the validated operations
//! the admin API and the `carebridge admin` command share. Every change is audited.

pub mod actions;
mod people;
mod robots;

use crate::Portal;
use utoipa_axum::router::OpenApiRouter;

/// Every admin route.
pub fn routes(max_model_bytes: usize) -> OpenApiRouter<Portal> {
    people::routes(max_model_bytes).merge(robots::routes())
}
