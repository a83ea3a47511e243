// Fall alerts and their events: SQL shared by both backends (included by postgres.rs and sqlite.rs).
// Every change appends to alert_events in the same transaction, then `notify_alert_event` tells
// listeners (Postgres: NOTIFY, delivered at commit; SQLite: in-process, after commit).

async fn fetch_alert(conn: &mut <Db as sqlx::Database>::Connection, id: Uuid) -> Result<Option<Alert>> {
    let sql = format!("SELECT {ALERT_COLUMNS} FROM alerts a WHERE a.id = $1");
    let row = sqlx::query_as::<Db, AlertRow>(&sql)
        .bind(id.to_string())
        .fetch_optional(&mut *conn)
        .await
        .map_err(|e| from_sqlx("alert", e))?;
    row.map(AlertRow::into_alert).transpose()
}

async fn append_alert_event(conn: &mut <Db as sqlx::Database>::Connection, id: Uuid, kind: &str, at: i64) -> Result<i64> {
    let (event_id,): (i64,) =
        sqlx::query_as::<Db, (i64,)>("INSERT INTO alert_events (alert_id, kind, at) VALUES ($1, $2, $3) RETURNING id")
            .bind(id.to_string())
            .bind(kind)
            .bind(at)
            .fetch_one(&mut *conn)
            .await
            .map_err(|e| from_sqlx("alert event", e))?;
    Ok(event_id)
}

#[async_trait]
impl Alerts for ThisStore {
    fn subscribe_alert_events(&self) -> broadcast::Receiver<i64> {
        self.subscribe_alert_events_impl()
    }

    async fn raise_alert(&self, new: &NewAlert) -> Result<Written> {
        let mut tx = self.pool.begin().await.map_err(|e| from_sqlx("alert", e))?;
        let done = sqlx::query::<Db>(
            "INSERT INTO alerts (id, person_id, robot_id, session_id, body, level, state, raised_at, updated_at, model, cause) \
             VALUES ($1, $2, $3, $4, $5, $6, 'open', $7, $7, $8, $9) ON CONFLICT (id) DO NOTHING",
        )
        .bind(new.id.to_string())
        .bind(new.person_id)
        .bind(new.robot_id)
        .bind(new.session_id.map(|s| s.to_string()))
        .bind(i64::from(new.body))
        .bind(new.level.as_str())
        .bind(new.raised_at)
        .bind(&new.model)
        .bind(new.cause.map(FallCause::as_str))
        .execute(&mut *tx)
        .await
        .map_err(|e| from_sqlx("alert", e))?
        .rows_affected();
        if done == 0 {
            return Ok(Written::AlreadyThere);
        }
        let event = append_alert_event(&mut tx, new.id, "raised", new.raised_at).await?;
        self.notify_alert_event(&mut tx, event).await?;
        tx.commit().await.map_err(|e| from_sqlx("alert", e))?;
        self.after_alert_commit(event);
        Ok(Written::Created)
    }

    async fn escalate_alert(&self, id: Uuid, level: AlertLevel, at: i64) -> Result<Written> {
        let mut tx = self.pool.begin().await.map_err(|e| from_sqlx("alert", e))?;
        let Some(alert) = fetch_alert(&mut tx, id).await? else {
            return Err(StoreError::NotFound(format!("alert {id}")));
        };
        let raises = alert.level == AlertLevel::Warning && level == AlertLevel::Emergency;
        if !raises || alert.state == AlertState::Resolved {
            return Ok(Written::AlreadyThere);
        }
        sqlx::query::<Db>("UPDATE alerts SET level = $2, updated_at = $3 WHERE id = $1")
            .bind(id.to_string())
            .bind(level.as_str())
            .bind(at)
            .execute(&mut *tx)
            .await
            .map_err(|e| from_sqlx("alert", e))?;
        let event = append_alert_event(&mut tx, id, "escalated", at).await?;
        self.notify_alert_event(&mut tx, event).await?;
        tx.commit().await.map_err(|e| from_sqlx("alert", e))?;
        self.after_alert_commit(event);
        Ok(Written::Created)
    }

    async fn note_alert_answer(&self, id: Uuid, note: &str, at: i64) -> Result<Written> {
        let mut tx = self.pool.begin().await.map_err(|e| from_sqlx("alert", e))?;
        let Some(alert) = fetch_alert(&mut tx, id).await? else {
            return Err(StoreError::NotFound(format!("alert {id}")));
        };
        if alert.state == AlertState::Resolved || alert.note.as_deref() == Some(note) {
            return Ok(Written::AlreadyThere);
        }
        sqlx::query::<Db>("UPDATE alerts SET note = $2 WHERE id = $1")
            .bind(id.to_string())
            .bind(note)
            .execute(&mut *tx)
            .await
            .map_err(|e| from_sqlx("alert", e))?;
        let event = append_alert_event(&mut tx, id, "answered", at).await?;
        self.notify_alert_event(&mut tx, event).await?;
        tx.commit().await.map_err(|e| from_sqlx("alert", e))?;
        self.after_alert_commit(event);
        Ok(Written::Created)
    }

    async fn alert(&self, id: Uuid) -> Result<Option<Alert>> {
        let mut conn = self.pool.acquire().await.map_err(|e| from_sqlx("alert", e))?;
        fetch_alert(&mut conn, id).await
    }

    async fn alerts(&self, filter: &AlertFilter) -> Result<Vec<Alert>> {
        let mut q = sqlx::QueryBuilder::<Db>::new(format!("SELECT {ALERT_COLUMNS} FROM alerts a WHERE 1 = 1"));
        if let Some(ids) = &filter.person_ids {
            if ids.is_empty() {
                return Ok(Vec::new());
            }
            q.push(" AND a.person_id IN (");
            let mut list = q.separated(", ");
            for id in ids {
                list.push_bind(*id);
            }
            list.push_unseparated(")");
        }
        if let Some(state) = filter.state {
            q.push(" AND a.state = ").push_bind(state.as_str());
        }
        if let Some(since) = filter.since {
            q.push(" AND a.raised_at >= ").push_bind(since);
        }
        if let Some(until) = filter.until {
            q.push(" AND a.raised_at < ").push_bind(until);
        }
        if let Some((raised_at, id)) = filter.after {
            q.push(" AND (a.raised_at < ").push_bind(raised_at);
            q.push(" OR (a.raised_at = ").push_bind(raised_at);
            q.push(" AND a.id > ").push_bind(id.to_string()).push("))");
        }
        q.push(" ORDER BY a.raised_at DESC, a.id LIMIT ").push_bind(filter.limit);
        let rows = q
            .build_query_as::<AlertRow>()
            .fetch_all(&self.pool)
            .await
            .map_err(|e| from_sqlx("alert", e))?;
        rows.into_iter().map(AlertRow::into_alert).collect()
    }

    async fn session_open_alerts(&self, session_id: Uuid) -> Result<Vec<SessionAlert>> {
        let rows: Vec<(String, i64, String, i64, Option<String>)> = sqlx::query_as(
            "SELECT id, body, level, raised_at, cause FROM alerts \
             WHERE session_id = $1 AND state <> 'resolved' ORDER BY raised_at, id",
        )
        .bind(session_id.to_string())
        .fetch_all(&self.pool)
        .await
        .map_err(|e| from_sqlx("alert", e))?;
        rows.into_iter()
            .map(|(id, body, level, raised_at, cause)| {
                Ok(SessionAlert {
                    id: parse_uuid("alert", &id)?,
                    body: u32::try_from(body)
                        .map_err(|_| StoreError::Corrupt(format!("alert body {body}")))?,
                    level: AlertLevel::parse(&level)
                        .ok_or_else(|| StoreError::Corrupt(format!("alert level {level:?}")))?,
                    raised_at,
                    cause: fall_cause(cause)?,
                })
            })
            .collect()
    }

    async fn acknowledge_alert(&self, id: Uuid, by: &str, at: i64) -> Result<Alert> {
        let mut tx = self.pool.begin().await.map_err(|e| from_sqlx("alert", e))?;
        let Some(alert) = fetch_alert(&mut tx, id).await? else {
            return Err(StoreError::NotFound(format!("alert {id}")));
        };
        match alert.state {
            AlertState::Resolved => return Err(StoreError::InvalidState(format!("alert {id} is already resolved"))),
            AlertState::Acknowledged => return Ok(alert),
            AlertState::Open => {}
        }
        sqlx::query::<Db>("UPDATE alerts SET state = 'acknowledged', acknowledged_by = $2, acknowledged_at = $3 WHERE id = $1")
            .bind(id.to_string())
            .bind(by)
            .bind(at)
            .execute(&mut *tx)
            .await
            .map_err(|e| from_sqlx("alert", e))?;
        let event = append_alert_event(&mut tx, id, "acknowledged", at).await?;
        self.notify_alert_event(&mut tx, event).await?;
        let alert = fetch_alert(&mut tx, id).await?.ok_or_else(|| StoreError::NotFound(format!("alert {id}")))?;
        tx.commit().await.map_err(|e| from_sqlx("alert", e))?;
        self.after_alert_commit(event);
        Ok(alert)
    }

    async fn resolve_alert(&self, id: Uuid, by: &str, note: &str, at: i64) -> Result<Alert> {
        let mut tx = self.pool.begin().await.map_err(|e| from_sqlx("alert", e))?;
        let Some(alert) = fetch_alert(&mut tx, id).await? else {
            return Err(StoreError::NotFound(format!("alert {id}")));
        };
        if alert.state == AlertState::Resolved {
            return Err(StoreError::InvalidState(format!("alert {id} is already resolved")));
        }
        sqlx::query::<Db>(
            "UPDATE alerts SET state = 'resolved', resolved_by = $2, resolved_at = $3, note = $4, \
             acknowledged_by = COALESCE(acknowledged_by, $2), acknowledged_at = COALESCE(acknowledged_at, $3) WHERE id = $1",
        )
        .bind(id.to_string())
        .bind(by)
        .bind(at)
        .bind(note)
        .execute(&mut *tx)
        .await
        .map_err(|e| from_sqlx("alert", e))?;
        let event = append_alert_event(&mut tx, id, "resolved", at).await?;
        self.notify_alert_event(&mut tx, event).await?;
        let alert = fetch_alert(&mut tx, id).await?.ok_or_else(|| StoreError::NotFound(format!("alert {id}")))?;
        tx.commit().await.map_err(|e| from_sqlx("alert", e))?;
        self.after_alert_commit(event);
        Ok(alert)
    }

    async fn last_alert_event_id(&self) -> Result<i64> {
        let (id,): (Option<i64>,) = sqlx::query_as::<Db, (Option<i64>,)>("SELECT MAX(id) FROM alert_events")
            .fetch_one(&self.pool)
            .await
            .map_err(|e| from_sqlx("alert event", e))?;
        Ok(id.unwrap_or(0))
    }

    async fn alert_events(&self, after: i64, limit: i64) -> Result<Vec<AlertEvent>> {
        let sql = format!(
            "SELECT e.id AS event_id, e.kind AS event_kind, e.at AS event_at, {ALERT_COLUMNS} \
             FROM alert_events e JOIN alerts a ON a.id = e.alert_id WHERE e.id > $1 ORDER BY e.id LIMIT $2"
        );
        let rows = sqlx::query_as::<Db, AlertEventRow>(&sql)
            .bind(after)
            .bind(limit)
            .fetch_all(&self.pool)
            .await
            .map_err(|e| from_sqlx("alert event", e))?;
        rows.into_iter().map(AlertEventRow::into_event).collect()
    }
}
