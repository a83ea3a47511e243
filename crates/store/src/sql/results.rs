// Stream sessions and episodes: SQL shared by both backends (included by postgres.rs and sqlite.rs).

#[async_trait]
impl Results for ThisStore {
    async fn open_stream_session(&self, id: Uuid, robot_id: i64, skeleton: &str, at: i64) -> Result<StreamSession> {
        let row = sqlx::query_as::<Db, SessionRow>(
            "INSERT INTO stream_sessions (id, robot_id, skeleton, started_at) VALUES ($1, $2, $3, $4) \
             RETURNING id, robot_id, skeleton, started_at, ended_at, clock_offset_ms",
        )
        .bind(id.to_string())
        .bind(robot_id)
        .bind(skeleton)
        .bind(at)
        .fetch_one(&self.pool)
        .await
        .map_err(|e| from_sqlx(&format!("session {id}"), e))?;
        row.into_session()
    }

    async fn stream_session(&self, id: Uuid) -> Result<Option<StreamSession>> {
        let row = sqlx::query_as::<Db, SessionRow>(
            "SELECT id, robot_id, skeleton, started_at, ended_at, clock_offset_ms FROM stream_sessions WHERE id = $1",
        )
        .bind(id.to_string())
        .fetch_optional(&self.pool)
        .await
        .map_err(|e| from_sqlx("session", e))?;
        row.map(SessionRow::into_session).transpose()
    }

    async fn end_stream_session(&self, id: Uuid, at: Option<i64>) -> Result<()> {
        sqlx::query::<Db>("UPDATE stream_sessions SET ended_at = $2 WHERE id = $1")
            .bind(id.to_string())
            .bind(at)
            .execute(&self.pool)
            .await
            .map_err(|e| from_sqlx("session", e))?;
        Ok(())
    }

    async fn set_session_clocks(&self, clocks: &[(Uuid, i64)]) -> Result<()> {
        let mut tx = self.pool.begin().await.map_err(|e| from_sqlx("session", e))?;
        for (id, clock_offset_ms) in clocks {
            sqlx::query::<Db>("UPDATE stream_sessions SET clock_offset_ms = $2 WHERE id = $1 AND clock_offset_ms IS NULL")
                .bind(id.to_string())
                .bind(clock_offset_ms)
                .execute(&mut *tx)
                .await
                .map_err(|e| from_sqlx("session", e))?;
        }
        tx.commit().await.map_err(|e| from_sqlx("session", e))
    }

    async fn write_activity_episodes(&self, rows: &[ActivityEpisodeWrite]) -> Result<()> {
        let mut tx = self.pool.begin().await.map_err(|e| from_sqlx("activity episode", e))?;
        for r in rows {
            sqlx::query::<Db>(
                "INSERT INTO activity_episodes (session_id, person_id, body, label, confidence, start_at, end_at, model, modalities, room, weighed_by_room, who) \
                 VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12) \
                 ON CONFLICT (session_id, body, start_at) DO UPDATE SET \
                 label = excluded.label, confidence = excluded.confidence, end_at = excluded.end_at, model = excluded.model, \
                 modalities = excluded.modalities, room = excluded.room, weighed_by_room = excluded.weighed_by_room, who = excluded.who",
            )
            .bind(r.session_id.to_string())
            .bind(r.person_id)
            .bind(i64::from(r.body))
            .bind(&r.label)
            .bind(r.confidence)
            .bind(r.start_at)
            .bind(r.end_at)
            .bind(&r.model)
            .bind(&r.modalities)
            .bind(&r.room)
            .bind(r.weighed_by_room)
            .bind(r.who.as_str())
            .execute(&mut *tx)
            .await
            .map_err(|e| from_sqlx("activity episode", e))?;
        }
        tx.commit().await.map_err(|e| from_sqlx("activity episode", e))
    }

    async fn write_posture_episodes(&self, rows: &[PostureEpisodeWrite]) -> Result<()> {
        let mut tx = self.pool.begin().await.map_err(|e| from_sqlx("posture episode", e))?;
        for r in rows {
            sqlx::query::<Db>(
                "INSERT INTO posture_episodes (session_id, person_id, body, posture, start_at, end_at, model, who) \
                 VALUES ($1, $2, $3, $4, $5, $6, $7, $8) \
                 ON CONFLICT (session_id, body, start_at) DO UPDATE SET \
                 posture = excluded.posture, end_at = excluded.end_at, model = excluded.model, who = excluded.who",
            )
            .bind(r.session_id.to_string())
            .bind(r.person_id)
            .bind(i64::from(r.body))
            .bind(r.posture.as_str())
            .bind(r.start_at)
            .bind(r.end_at)
            .bind(&r.model)
            .bind(r.who.as_str())
            .execute(&mut *tx)
            .await
            .map_err(|e| from_sqlx("posture episode", e))?;
        }
        tx.commit().await.map_err(|e| from_sqlx("posture episode", e))
    }

    async fn write_interaction_episodes(&self, rows: &[InteractionEpisodeWrite]) -> Result<()> {
        let mut tx = self.pool.begin().await.map_err(|e| from_sqlx("interaction episode", e))?;
        for r in rows {
            sqlx::query::<Db>(
                "INSERT INTO interaction_episodes (session_id, person_id, bodies, label, confidence, start_at, end_at, model) \
                 VALUES ($1, $2, $3, $4, $5, $6, $7, $8) \
                 ON CONFLICT (session_id, bodies, start_at) DO UPDATE SET \
                 label = excluded.label, confidence = excluded.confidence, end_at = excluded.end_at, model = excluded.model",
            )
            .bind(r.session_id.to_string())
            .bind(r.person_id)
            .bind(format!("{},{}", r.bodies[0], r.bodies[1]))
            .bind(&r.label)
            .bind(r.confidence)
            .bind(r.start_at)
            .bind(r.end_at)
            .bind(&r.model)
            .execute(&mut *tx)
            .await
            .map_err(|e| from_sqlx("interaction episode", e))?;
        }
        tx.commit().await.map_err(|e| from_sqlx("interaction episode", e))
    }

    async fn activity_episodes(&self, q: &RangeQuery) -> Result<Vec<ActivityEpisode>> {
        let rows = sqlx::query_as::<Db, ActivityRow>(
            "SELECT id, person_id, label, confidence, start_at, end_at, model, modalities, room, weighed_by_room, who FROM activity_episodes \
             WHERE person_id = $1 AND end_at >= $2 AND start_at < $3 AND id > $4 ORDER BY id LIMIT $5",
        )
        .bind(q.person_id)
        .bind(q.from)
        .bind(q.to)
        .bind(q.after_id)
        .bind(q.limit)
        .fetch_all(&self.pool)
        .await
        .map_err(|e| from_sqlx("activity episode", e))?;
        rows.into_iter().map(ActivityRow::into_activity).collect()
    }

    async fn posture_episodes(&self, q: &RangeQuery) -> Result<Vec<PostureEpisode>> {
        let rows = sqlx::query_as::<Db, PostureRow>(
            "SELECT id, person_id, posture, start_at, end_at, model, who FROM posture_episodes \
             WHERE person_id = $1 AND end_at >= $2 AND start_at < $3 AND id > $4 ORDER BY id LIMIT $5",
        )
        .bind(q.person_id)
        .bind(q.from)
        .bind(q.to)
        .bind(q.after_id)
        .bind(q.limit)
        .fetch_all(&self.pool)
        .await
        .map_err(|e| from_sqlx("posture episode", e))?;
        rows.into_iter().map(PostureRow::into_episode).collect()
    }

    async fn interaction_episodes(&self, q: &RangeQuery) -> Result<Vec<InteractionEpisode>> {
        let rows = sqlx::query_as::<Db, ActivityRow>(
            "SELECT id, person_id, label, confidence, start_at, end_at, model, 'skeleton' AS modalities, NULL AS room, FALSE AS weighed_by_room, 'resident' AS who FROM interaction_episodes \
             WHERE person_id = $1 AND end_at >= $2 AND start_at < $3 AND id > $4 ORDER BY id LIMIT $5",
        )
        .bind(q.person_id)
        .bind(q.from)
        .bind(q.to)
        .bind(q.after_id)
        .bind(q.limit)
        .fetch_all(&self.pool)
        .await
        .map_err(|e| from_sqlx("interaction episode", e))?;
        Ok(rows.into_iter().map(Into::into).collect())
    }
}
