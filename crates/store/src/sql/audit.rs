// The audit log: SQL shared by both backends (included by postgres.rs and sqlite.rs).

#[async_trait]
impl Audit for ThisStore {
    async fn audit(&self, entry: &AuditEntry) -> Result<()> {
        sqlx::query::<Db>(
            "INSERT INTO audit_log (at, actor, action, target, detail, source) VALUES ($1, $2, $3, $4, $5, $6)",
        )
        .bind(entry.at)
        .bind(entry.actor.to_string())
        .bind(&entry.action)
        .bind(&entry.target)
        .bind(&entry.detail)
        .bind(&entry.source)
        .execute(&self.pool)
        .await
        .map_err(|e| from_sqlx("audit entry", e))?;
        Ok(())
    }

    async fn audit_log(&self, limit: i64) -> Result<Vec<AuditEntry>> {
        let rows = sqlx::query_as::<Db, AuditRow>(
            "SELECT at, actor, action, target, detail, source FROM audit_log ORDER BY id DESC LIMIT $1",
        )
        .bind(limit)
        .fetch_all(&self.pool)
        .await
        .map_err(|e| from_sqlx("audit entry", e))?;
        Ok(rows.into_iter().map(Into::into).collect())
    }
}
