// Robots, SSH keys and tunnels: SQL shared by both backends (included by postgres.rs and sqlite.rs).

const ROBOT_COLUMNS: &str =
    "id, name, person_id, token_hash, revoked, allowed_ports, last_seen_at, max_linear_mps, max_angular_rps, camera";

fn expect_one(done: u64, what: impl FnOnce() -> String) -> Result<()> {
    if done == 0 {
        Err(StoreError::NotFound(what()))
    } else {
        Ok(())
    }
}

#[async_trait]
impl Robots for ThisStore {
    async fn create_robot(&self, new: &NewRobot, at: i64) -> Result<RobotRecord> {
        let sql = format!(
            "INSERT INTO robots (name, person_id, token_hash, allowed_ports, created_at) \
             VALUES ($1, $2, $3, $4, $5) RETURNING {ROBOT_COLUMNS}"
        );
        let row = sqlx::query_as::<Db, RobotRow>(&sql)
            .bind(&new.name)
            .bind(new.person_id)
            .bind(&new.token_hash)
            .bind(ports_json(&new.allowed_ports))
            .bind(at)
            .fetch_one(&self.pool)
            .await
            .map_err(|e| match e {
                sqlx::Error::Database(d) if d.is_foreign_key_violation() => {
                    StoreError::NotFound(format!("person {:?}", new.person_id))
                }
                e => from_sqlx(&format!("robot {:?}", new.name), e),
            })?;
        row.into_record()
    }

    async fn robot(&self, id: i64) -> Result<Option<RobotRecord>> {
        let sql = format!("SELECT {ROBOT_COLUMNS} FROM robots WHERE id = $1");
        let row = sqlx::query_as::<Db, RobotRow>(&sql)
            .bind(id)
            .fetch_optional(&self.pool)
            .await
            .map_err(|e| from_sqlx("robot", e))?;
        row.map(RobotRow::into_record).transpose()
    }

    async fn robot_by_name(&self, name: &str) -> Result<Option<RobotRecord>> {
        let sql = format!("SELECT {ROBOT_COLUMNS} FROM robots WHERE name = $1");
        let row = sqlx::query_as::<Db, RobotRow>(&sql)
            .bind(name)
            .fetch_optional(&self.pool)
            .await
            .map_err(|e| from_sqlx("robot", e))?;
        row.map(RobotRow::into_record).transpose()
    }

    async fn robots(&self) -> Result<Vec<RobotRecord>> {
        let sql = format!("SELECT {ROBOT_COLUMNS} FROM robots ORDER BY id");
        let rows = sqlx::query_as::<Db, RobotRow>(&sql)
            .fetch_all(&self.pool)
            .await
            .map_err(|e| from_sqlx("robot", e))?;
        rows.into_iter().map(RobotRow::into_record).collect()
    }

    async fn set_robot_token(&self, robot_id: i64, token_hash: &str) -> Result<()> {
        let done = sqlx::query::<Db>("UPDATE robots SET token_hash = $2, revoked = FALSE WHERE id = $1")
            .bind(robot_id)
            .bind(token_hash)
            .execute(&self.pool)
            .await
            .map_err(|e| from_sqlx("robot", e))?
            .rows_affected();
        expect_one(done, || format!("robot {robot_id}"))
    }

    async fn revoke_robot(&self, robot_id: i64) -> Result<()> {
        let done = sqlx::query::<Db>("UPDATE robots SET revoked = TRUE WHERE id = $1")
            .bind(robot_id)
            .execute(&self.pool)
            .await
            .map_err(|e| from_sqlx("robot", e))?
            .rows_affected();
        expect_one(done, || format!("robot {robot_id}"))
    }

    async fn set_allowed_ports(&self, robot_id: i64, ports: &[u16]) -> Result<()> {
        let done = sqlx::query::<Db>("UPDATE robots SET allowed_ports = $2 WHERE id = $1")
            .bind(robot_id)
            .bind(ports_json(ports))
            .execute(&self.pool)
            .await
            .map_err(|e| from_sqlx("robot", e))?
            .rows_affected();
        expect_one(done, || format!("robot {robot_id}"))
    }

    async fn set_speed_limits(&self, robot_id: i64, limits: &SpeedLimits) -> Result<()> {
        let done = sqlx::query::<Db>(
            "UPDATE robots SET max_linear_mps = $2, max_angular_rps = $3 WHERE id = $1",
        )
        .bind(robot_id)
        .bind(limits.linear_mps)
        .bind(limits.angular_rps)
        .execute(&self.pool)
        .await
        .map_err(|e| from_sqlx("robot", e))?
        .rows_affected();
        expect_one(done, || format!("robot {robot_id}"))
    }

    async fn set_robot_camera(&self, robot_id: i64, camera: &RobotCamera) -> Result<()> {
        let json = serde_json::to_string(camera)
            .map_err(|e| StoreError::Corrupt(format!("robot {robot_id} camera: {e}")))?;
        let done = sqlx::query::<Db>("UPDATE robots SET camera = $2 WHERE id = $1")
            .bind(robot_id)
            .bind(json)
            .execute(&self.pool)
            .await
            .map_err(|e| from_sqlx("robot", e))?
            .rows_affected();
        expect_one(done, || format!("robot {robot_id}"))
    }

    async fn set_robot_person(&self, robot_id: i64, person_id: Option<i64>) -> Result<()> {
        let done = sqlx::query::<Db>("UPDATE robots SET person_id = $2 WHERE id = $1")
            .bind(robot_id)
            .bind(person_id)
            .execute(&self.pool)
            .await
            .map_err(|e| match e {
                sqlx::Error::Database(d) if d.is_foreign_key_violation() => {
                    StoreError::NotFound(format!("person {person_id:?}"))
                }
                e => from_sqlx("robot", e),
            })?
            .rows_affected();
        expect_one(done, || format!("robot {robot_id}"))
    }

    async fn touch_robot(&self, robot_id: i64, at: i64) -> Result<()> {
        sqlx::query::<Db>("UPDATE robots SET last_seen_at = $2 WHERE id = $1 AND (last_seen_at IS NULL OR last_seen_at < $2)")
            .bind(robot_id)
            .bind(at)
            .execute(&self.pool)
            .await
            .map_err(|e| from_sqlx("robot", e))?;
        Ok(())
    }

    async fn add_robot_key(&self, robot_id: i64, public_key: &str, fingerprint: &str, at: i64) -> Result<RobotKey> {
        let row = sqlx::query_as::<Db, RobotKeyRow>(
            "INSERT INTO robot_keys (robot_id, public_key, fingerprint, created_at) VALUES ($1, $2, $3, $4) \
             RETURNING id, robot_id, public_key, fingerprint, created_at",
        )
        .bind(robot_id)
        .bind(public_key)
        .bind(fingerprint)
        .bind(at)
        .fetch_one(&self.pool)
        .await
        .map_err(|e| match e {
            sqlx::Error::Database(d) if d.is_foreign_key_violation() => StoreError::NotFound(format!("robot {robot_id}")),
            e => from_sqlx(&format!("key {fingerprint}"), e),
        })?;
        Ok(row.into())
    }

    async fn robot_keys(&self, robot_id: i64) -> Result<Vec<RobotKey>> {
        let rows = sqlx::query_as::<Db, RobotKeyRow>(
            "SELECT id, robot_id, public_key, fingerprint, created_at FROM robot_keys WHERE robot_id = $1 ORDER BY id",
        )
        .bind(robot_id)
        .fetch_all(&self.pool)
        .await
        .map_err(|e| from_sqlx("robot key", e))?;
        Ok(rows.into_iter().map(Into::into).collect())
    }

    async fn delete_robot_key(&self, key_id: i64) -> Result<()> {
        let done = sqlx::query::<Db>("DELETE FROM robot_keys WHERE id = $1")
            .bind(key_id)
            .execute(&self.pool)
            .await
            .map_err(|e| from_sqlx("robot key", e))?
            .rows_affected();
        expect_one(done, || format!("robot key {key_id}"))
    }

    async fn open_tunnel(&self, robot_id: i64, port: u16, endpoint: &str, gateway: &str, at: i64) -> Result<Tunnel> {
        let mut tx = self.pool.begin().await.map_err(|e| from_sqlx("tunnel", e))?;
        sqlx::query::<Db>("DELETE FROM tunnels WHERE robot_id = $1 AND port = $2")
            .bind(robot_id)
            .bind(i64::from(port))
            .execute(&mut *tx)
            .await
            .map_err(|e| from_sqlx("tunnel", e))?;
        let row = sqlx::query_as::<Db, TunnelRow>(
            "INSERT INTO tunnels (robot_id, port, endpoint, gateway, opened_at) VALUES ($1, $2, $3, $4, $5) \
             RETURNING id, robot_id, port, endpoint, gateway, opened_at",
        )
        .bind(robot_id)
        .bind(i64::from(port))
        .bind(endpoint)
        .bind(gateway)
        .bind(at)
        .fetch_one(&mut *tx)
        .await
        .map_err(|e| from_sqlx("tunnel", e))?;
        tx.commit().await.map_err(|e| from_sqlx("tunnel", e))?;
        row.into_tunnel()
    }

    async fn close_tunnel(&self, tunnel_id: i64) -> Result<()> {
        sqlx::query::<Db>("DELETE FROM tunnels WHERE id = $1")
            .bind(tunnel_id)
            .execute(&self.pool)
            .await
            .map_err(|e| from_sqlx("tunnel", e))?;
        Ok(())
    }

    async fn close_tunnels_of_gateway(&self, gateway: &str) -> Result<u64> {
        let done = sqlx::query::<Db>("DELETE FROM tunnels WHERE gateway = $1")
            .bind(gateway)
            .execute(&self.pool)
            .await
            .map_err(|e| from_sqlx("tunnel", e))?
            .rows_affected();
        Ok(done)
    }

    async fn acquire_teleop_lease(
        &self,
        robot_id: i64,
        holder: &str,
        caregiver: &str,
        now: i64,
        expires_at: i64,
    ) -> Result<LeaseGrant> {
        // the row is taken, renewed or left as it is in one statement, atomically; if it was
        // left, whoever holds it is read (and if they let go in between, asked once more)
        for _ in 0..2 {
            let row: Option<(String,)> = sqlx::query_as(
                "INSERT INTO teleop_leases (robot_id, holder, caregiver, expires_at) VALUES ($1, $2, $3, $4) \
                 ON CONFLICT (robot_id) DO UPDATE SET holder = excluded.holder, \
                 caregiver = excluded.caregiver, expires_at = excluded.expires_at \
                 WHERE teleop_leases.holder = excluded.holder OR teleop_leases.expires_at <= $5 \
                 RETURNING holder",
            )
            .bind(robot_id)
            .bind(holder)
            .bind(caregiver)
            .bind(expires_at)
            .bind(now)
            .fetch_optional(&self.pool)
            .await
            .map_err(|e| match e {
                sqlx::Error::Database(d) if d.is_foreign_key_violation() => {
                    StoreError::NotFound(format!("robot {robot_id}"))
                }
                e => from_sqlx("teleop lease", e),
            })?;
            if row.is_some() {
                return Ok(LeaseGrant::Granted);
            }
            let other: Option<(String, i64)> = sqlx::query_as(
                "SELECT caregiver, expires_at FROM teleop_leases WHERE robot_id = $1",
            )
            .bind(robot_id)
            .fetch_optional(&self.pool)
            .await
            .map_err(|e| from_sqlx("teleop lease", e))?;
            if let Some((caregiver, expires_at)) = other {
                return Ok(LeaseGrant::HeldElsewhere {
                    caregiver,
                    expires_at,
                });
            }
        }
        Err(StoreError::Conflict(format!(
            "the teleop lease of robot {robot_id} (changing hands)"
        )))
    }

    async fn release_teleop_lease(&self, robot_id: i64, holder: &str) -> Result<()> {
        sqlx::query("DELETE FROM teleop_leases WHERE robot_id = $1 AND holder = $2")
            .bind(robot_id)
            .bind(holder)
            .execute(&self.pool)
            .await
            .map_err(|e| from_sqlx("teleop lease", e))?;
        Ok(())
    }

    async fn tunnels(&self, robot_id: i64) -> Result<Vec<Tunnel>> {
        let rows = sqlx::query_as::<Db, TunnelRow>(
            "SELECT id, robot_id, port, endpoint, gateway, opened_at FROM tunnels WHERE robot_id = $1 ORDER BY port",
        )
        .bind(robot_id)
        .fetch_all(&self.pool)
        .await
        .map_err(|e| from_sqlx("tunnel", e))?;
        rows.into_iter().map(TunnelRow::into_tunnel).collect()
    }

    async fn online_robot_ids(&self, seen_since: i64) -> Result<Vec<i64>> {
        let rows: Vec<(i64,)> = sqlx::query_as::<Db, (i64,)>(
            "SELECT r.id FROM robots r WHERE \
             (r.last_seen_at >= $1 AND EXISTS (SELECT 1 FROM stream_sessions s WHERE s.robot_id = r.id AND s.ended_at IS NULL)) \
             OR EXISTS (SELECT 1 FROM tunnels t WHERE t.robot_id = r.id) ORDER BY r.id",
        )
        .bind(seen_since)
        .fetch_all(&self.pool)
        .await
        .map_err(|e| from_sqlx("robot", e))?;
        Ok(rows.into_iter().map(|(id,)| id).collect())
    }

    async fn robot_key_by_fingerprint(&self, fingerprint: &str) -> Result<Option<RobotKey>> {
        let row = sqlx::query_as::<Db, RobotKeyRow>(
            "SELECT id, robot_id, public_key, fingerprint, created_at FROM robot_keys WHERE fingerprint = $1",
        )
        .bind(fingerprint)
        .fetch_optional(&self.pool)
        .await
        .map_err(|e| from_sqlx("key", e))?;
        Ok(row.map(Into::into))
    }
}
