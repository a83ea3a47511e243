// Persons, caregivers, assignments and login sessions: SQL shared by both backends.
// Included (not a module) by postgres.rs and sqlite.rs, where `Db` and `ThisStore` name the driver
// and the store type; the SQL text is the same for both.

#[async_trait]
impl People for ThisStore {
    async fn create_person(&self, name: &str, at: i64) -> Result<Person> {
        let row: PersonRow = sqlx::query_as::<Db, PersonRow>(
            "INSERT INTO persons (name, created_at) VALUES ($1, $2) RETURNING id, name, created_at",
        )
        .bind(name)
        .bind(at)
        .fetch_one(&self.pool)
        .await
        .map_err(|e| from_sqlx("person", e))?;
        Ok(row.into())
    }

    async fn person(&self, id: i64) -> Result<Option<Person>> {
        let row = sqlx::query_as::<Db, PersonRow>("SELECT id, name, created_at FROM persons WHERE id = $1")
            .bind(id)
            .fetch_optional(&self.pool)
            .await
            .map_err(|e| from_sqlx("person", e))?;
        Ok(row.map(Into::into))
    }

    async fn persons(&self) -> Result<Vec<Person>> {
        let rows = sqlx::query_as::<Db, PersonRow>("SELECT id, name, created_at FROM persons ORDER BY id")
            .fetch_all(&self.pool)
            .await
            .map_err(|e| from_sqlx("person", e))?;
        Ok(rows.into_iter().map(Into::into).collect())
    }

    async fn create_caregiver(&self, new: &NewCaregiver, at: i64) -> Result<Caregiver> {
        let row = sqlx::query_as::<Db, CaregiverRow>(
            "INSERT INTO caregivers (username, display_name, password_hash, role, created_at) \
             VALUES ($1, $2, $3, $4, $5) RETURNING id, username, display_name, password_hash, role",
        )
        .bind(&new.username)
        .bind(&new.display_name)
        .bind(&new.password_hash)
        .bind(role_name(new.role))
        .bind(at)
        .fetch_one(&self.pool)
        .await
        .map_err(|e| from_sqlx(&format!("caregiver {:?}", new.username), e))?;
        Ok(row.into_record()?.caregiver)
    }

    async fn caregiver_by_username(&self, username: &str) -> Result<Option<CaregiverRecord>> {
        let row = sqlx::query_as::<Db, CaregiverRow>(
            "SELECT id, username, display_name, password_hash, role FROM caregivers WHERE username = $1",
        )
        .bind(username)
        .fetch_optional(&self.pool)
        .await
        .map_err(|e| from_sqlx("caregiver", e))?;
        row.map(CaregiverRow::into_record).transpose()
    }

    async fn caregivers(&self) -> Result<Vec<Caregiver>> {
        let rows = sqlx::query_as::<Db, CaregiverRow>(
            "SELECT id, username, display_name, password_hash, role FROM caregivers ORDER BY id",
        )
        .fetch_all(&self.pool)
        .await
        .map_err(|e| from_sqlx("caregiver", e))?;
        rows.into_iter().map(|r| Ok(r.into_record()?.caregiver)).collect()
    }

    async fn assign(&self, caregiver_id: i64, person_id: i64) -> Result<()> {
        sqlx::query::<Db>(
            "INSERT INTO caregiver_assignments (caregiver_id, person_id) VALUES ($1, $2) ON CONFLICT DO NOTHING",
        )
        .bind(caregiver_id)
        .bind(person_id)
        .execute(&self.pool)
        .await
        .map_err(|e| match e {
            sqlx::Error::Database(d) if d.is_foreign_key_violation() => {
                StoreError::NotFound(format!("caregiver {caregiver_id} or person {person_id}"))
            }
            e => from_sqlx("assignment", e),
        })?;
        Ok(())
    }

    async fn unassign(&self, caregiver_id: i64, person_id: i64) -> Result<()> {
        sqlx::query::<Db>("DELETE FROM caregiver_assignments WHERE caregiver_id = $1 AND person_id = $2")
            .bind(caregiver_id)
            .bind(person_id)
            .execute(&self.pool)
            .await
            .map_err(|e| from_sqlx("assignment", e))?;
        Ok(())
    }

    async fn persons_of(&self, caregiver_id: i64) -> Result<Vec<Person>> {
        let rows = sqlx::query_as::<Db, PersonRow>(
            "SELECT p.id, p.name, p.created_at FROM persons p \
             JOIN caregiver_assignments a ON a.person_id = p.id WHERE a.caregiver_id = $1 ORDER BY p.id",
        )
        .bind(caregiver_id)
        .fetch_all(&self.pool)
        .await
        .map_err(|e| from_sqlx("person", e))?;
        Ok(rows.into_iter().map(Into::into).collect())
    }

    async fn caregivers_of(&self, person_id: i64) -> Result<Vec<Caregiver>> {
        let rows = sqlx::query_as::<Db, CaregiverRow>(
            "SELECT c.id, c.username, c.display_name, c.password_hash, c.role FROM caregivers c \
             JOIN caregiver_assignments a ON a.caregiver_id = c.id WHERE a.person_id = $1 ORDER BY c.id",
        )
        .bind(person_id)
        .fetch_all(&self.pool)
        .await
        .map_err(|e| from_sqlx("caregiver", e))?;
        rows.into_iter().map(|r| Ok(r.into_record()?.caregiver)).collect()
    }

    async fn create_login_session(&self, token_hash: &str, caregiver_id: i64, at: i64, expires_at: i64) -> Result<()> {
        sqlx::query::<Db>(
            "INSERT INTO login_sessions (token_hash, caregiver_id, created_at, expires_at) VALUES ($1, $2, $3, $4)",
        )
        .bind(token_hash)
        .bind(caregiver_id)
        .bind(at)
        .bind(expires_at)
        .execute(&self.pool)
        .await
        .map_err(|e| from_sqlx("login session", e))?;
        Ok(())
    }

    async fn login_session(&self, token_hash: &str, now: i64) -> Result<Option<Caregiver>> {
        let row = sqlx::query_as::<Db, CaregiverRow>(
            "SELECT c.id, c.username, c.display_name, c.password_hash, c.role FROM login_sessions s \
             JOIN caregivers c ON c.id = s.caregiver_id \
             WHERE s.token_hash = $1 AND s.revoked_at IS NULL AND s.expires_at > $2",
        )
        .bind(token_hash)
        .bind(now)
        .fetch_optional(&self.pool)
        .await
        .map_err(|e| from_sqlx("login session", e))?;
        row.map(|r| Ok(r.into_record()?.caregiver)).transpose()
    }

    async fn revoke_login_session(&self, token_hash: &str, at: i64) -> Result<()> {
        sqlx::query::<Db>("UPDATE login_sessions SET revoked_at = $2 WHERE token_hash = $1 AND revoked_at IS NULL")
            .bind(token_hash)
            .bind(at)
            .execute(&self.pool)
            .await
            .map_err(|e| from_sqlx("login session", e))?;
        Ok(())
    }
}
