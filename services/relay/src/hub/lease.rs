//! The hub's side of the store's teleoperation lease: a relay takes a robot's lease in the
//! store before it grants it to anyone, renews it while anyone here holds it, and gives it up
//! when nobody does, so that two relay replicas never both grant it. Should a renewal fail
//! until the lease nearly runs out, the robot is stopped and the lease dropped here.

use super::Hub;
use crate::metrics::StopReason;
use carebridge_proto::ErrorCode;
use carebridge_store::LeaseGrant;
use std::time::Duration;
use tokio::time::Instant;

impl Hub {
    /// How long the store's lease lasts past its last renewal: a relay that dies holding it
    /// frees it this long after.
    pub(super) fn store_lease_ttl(&self) -> Duration {
        Duration::from_millis(self.config.lease_timeout_ms.max(1) * 3)
    }

    /// Takes (or renews) the store's lease for this relay, on behalf of `caregiver`.
    pub(super) async fn claim_store_lease(
        &mut self,
        caregiver: &str,
    ) -> Result<LeaseGrant, String> {
        let ttl = self.store_lease_ttl();
        let now = carebridge_service_kit::now_ms();
        let grant = self
            .store
            .acquire_teleop_lease(
                self.robot_id,
                &self.relay,
                caregiver,
                now,
                now + ttl.as_millis() as i64,
            )
            .await
            .map_err(|e| e.to_string())?;
        if grant == LeaseGrant::Granted {
            let at = Instant::now();
            // renewed three times per lifetime: one failed renewal never loses it
            self.store_lease = Some((at + ttl, at + ttl / 3));
        }
        Ok(grant)
    }

    pub(super) async fn renew_store_lease(&mut self) {
        let Some(h) = self.holder else {
            self.release_store_lease().await;
            return;
        };
        let caregiver = self.name_of(h);
        match self.claim_store_lease(&caregiver).await {
            Ok(LeaseGrant::Granted) => {}
            outcome => {
                let until = self.store_lease.map(|(until, _)| until);
                if until.is_some_and(|u| Instant::now() + Duration::from_millis(500) >= u) {
                    // it is about to be someone else's to take: stop driving now
                    tracing::warn!(
                        robot = self.robot,
                        ?outcome,
                        "teleop: the store's lease could not be renewed; stopping"
                    );
                    self.tell(
                        h,
                        ErrorCode::Unavailable,
                        "the lease could not be renewed (the store is unreachable); the robot was stopped".into(),
                    );
                    self.store_lease = None;
                    self.line.clear();
                    self.pass_lease(StopReason::Release, "store lease not renewed")
                        .await;
                } else if let Some((until, _)) = self.store_lease {
                    self.store_lease = Some((until, Instant::now() + Duration::from_millis(250)));
                }
            }
        }
    }

    pub(super) async fn release_store_lease(&mut self) {
        if self.store_lease.take().is_some() {
            if let Err(e) = self
                .store
                .release_teleop_lease(self.robot_id, &self.relay)
                .await
            {
                // it runs out by itself within the lease's lifetime
                tracing::warn!(error = %e, robot = self.robot, "teleop: cannot release the store's lease");
            }
        }
    }
}
