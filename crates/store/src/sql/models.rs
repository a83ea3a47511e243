// The model registry: SQL shared by both backends (included by postgres.rs and sqlite.rs).

const MODEL_COLUMNS: &str = "kind, version, active, CAST(LENGTH(artifact) AS BIGINT) AS size_bytes, metrics, created_at";

#[async_trait]
impl Models for ThisStore {
    async fn push_model(&self, new: &NewModel, at: i64) -> Result<ModelInfo> {
        let sql = format!(
            "INSERT INTO models (kind, version, artifact, metrics, created_at) VALUES ($1, $2, $3, $4, $5) \
             RETURNING {MODEL_COLUMNS}"
        );
        let row = sqlx::query_as::<Db, ModelRow>(&sql)
            .bind(&new.kind)
            .bind(&new.version)
            .bind(&new.artifact)
            .bind(new.metrics.to_string())
            .bind(at)
            .fetch_one(&self.pool)
            .await
            .map_err(|e| from_sqlx(&format!("model {} {}", new.kind, new.version), e))?;
        row.into_info()
    }

    async fn models(&self) -> Result<Vec<ModelInfo>> {
        let sql = format!("SELECT {MODEL_COLUMNS} FROM models ORDER BY kind, created_at, version");
        let rows = sqlx::query_as::<Db, ModelRow>(&sql)
            .fetch_all(&self.pool)
            .await
            .map_err(|e| from_sqlx("model", e))?;
        rows.into_iter().map(ModelRow::into_info).collect()
    }

    async fn activate_model(&self, kind: &str, version: &str) -> Result<ModelInfo> {
        let mut tx = self.pool.begin().await.map_err(|e| from_sqlx("model", e))?;
        sqlx::query::<Db>("UPDATE models SET active = FALSE WHERE kind = $1 AND active")
            .bind(kind)
            .execute(&mut *tx)
            .await
            .map_err(|e| from_sqlx("model", e))?;
        let sql = format!("UPDATE models SET active = TRUE WHERE kind = $1 AND version = $2 RETURNING {MODEL_COLUMNS}");
        let row = sqlx::query_as::<Db, ModelRow>(&sql)
            .bind(kind)
            .bind(version)
            .fetch_optional(&mut *tx)
            .await
            .map_err(|e| from_sqlx("model", e))?
            .ok_or_else(|| StoreError::NotFound(format!("{kind} model {version}")))?;
        tx.commit().await.map_err(|e| from_sqlx("model", e))?;
        row.into_info()
    }

    async fn active_model(&self, kind: &str) -> Result<Option<ModelRecord>> {
        let sql = format!("SELECT {MODEL_COLUMNS}, artifact FROM models WHERE kind = $1 AND active");
        let row = sqlx::query_as::<Db, ModelWithArtifactRow>(&sql)
            .bind(kind)
            .fetch_optional(&self.pool)
            .await
            .map_err(|e| from_sqlx("model", e))?;
        row.map(ModelWithArtifactRow::into_record).transpose()
    }

    async fn model(&self, kind: &str, version: &str) -> Result<Option<ModelRecord>> {
        let sql = format!("SELECT {MODEL_COLUMNS}, artifact FROM models WHERE kind = $1 AND version = $2");
        let row = sqlx::query_as::<Db, ModelWithArtifactRow>(&sql)
            .bind(kind)
            .bind(version)
            .fetch_optional(&self.pool)
            .await
            .map_err(|e| from_sqlx("model", e))?;
        row.map(ModelWithArtifactRow::into_record).transpose()
    }
}
