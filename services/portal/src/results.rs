//! A caregiver's persons and their results: episodes and falls over a time range, paginated,
//! and the daily summary.

use crate::auth::Caller;
use crate::error::{ApiResult, PortalError};
use crate::extract::{ApiPath, ApiQuery};
use crate::summary::{day_start_ms, minutes_covered, minutes_per_label, DAY_MS};
use crate::Portal;
use axum::extract::State;
use axum::Json;
use carebridge_proto::rest::{
    ActivityEpisode, Alert, DailySummary, InteractionEpisode, Page, Person, PostureEpisode,
};
use carebridge_proto::Who;
use carebridge_store::{AlertFilter, RangeQuery};
use serde::Deserialize;
use utoipa::IntoParams;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

pub fn routes() -> OpenApiRouter<Portal> {
    OpenApiRouter::new()
        .routes(routes!(persons))
        .routes(routes!(person))
        .routes(routes!(activities))
        .routes(routes!(postures))
        .routes(routes!(interactions))
        .routes(routes!(falls))
        .routes(routes!(summary))
}

/// The latest time the API accepts (year 9999), so that arithmetic on times cannot overflow.
pub const MAX_TIME_MS: i64 = 253_402_300_799_999;

/// A time range and a page. Times are ms since the Unix epoch (UTC).
#[derive(Debug, Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct RangeParams {
    /// Start of the range (default: 24 h before `to`).
    #[param(minimum = 0, maximum = 253402300799999_i64)]
    pub from: Option<i64>,
    /// End of the range, exclusive (default: now).
    #[param(minimum = 0, maximum = 253402300799999_i64)]
    pub to: Option<i64>,
    /// The `next_cursor` of the previous page.
    pub cursor: Option<String>,
    /// Items per page, 1 to `max_page` (1000 by default); default 100.
    #[param(minimum = 1, maximum = 1000)]
    pub limit: Option<i64>,
}

/// A page size: 1 to `max_page`, 100 when not given.
pub fn page_limit(portal: &Portal, limit: Option<i64>) -> ApiResult<i64> {
    let max = portal.config().max_page;
    let limit = limit.unwrap_or(100);
    if (1..=max).contains(&limit) {
        Ok(limit)
    } else {
        Err(PortalError::validation(
            "limit",
            format!("limit must be 1 to {max}"),
        ))
    }
}

/// A validated range.
#[derive(Debug, Clone, Copy)]
pub struct Range {
    pub from: i64,
    pub to: i64,
    pub limit: i64,
}

impl RangeParams {
    pub fn validate(&self, portal: &Portal) -> ApiResult<Range> {
        let c = portal.config();
        for (name, v) in [("from", self.from), ("to", self.to)] {
            if let Some(v) = v {
                if !(0..=MAX_TIME_MS).contains(&v) {
                    return Err(PortalError::validation(
                        name,
                        format!("{v} is not a time (ms since 1970, up to year 9999)"),
                    ));
                }
            }
        }
        let to = self.to.unwrap_or_else(carebridge_service_kit::now_ms);
        let from = self.from.unwrap_or((to - DAY_MS).max(0));
        if from >= to {
            return Err(PortalError::validation(
                "from",
                format!("`from` ({from}) must be before `to` ({to})"),
            ));
        }
        let max = c.max_range_days * DAY_MS;
        if to - from > max {
            return Err(PortalError::validation(
                "to",
                format!("the range is longer than {} days", c.max_range_days),
            ));
        }
        let limit = page_limit(portal, self.limit)?;
        Ok(Range { from, to, limit })
    }

    /// The episode cursor: the last id of the previous page.
    fn after_id(&self) -> ApiResult<i64> {
        match &self.cursor {
            None => Ok(0),
            Some(c) => c
                .parse::<i64>()
                .ok()
                .filter(|v| *v >= 0)
                .ok_or_else(|| PortalError::validation("cursor", "not a cursor this API gave")),
        }
    }
}

/// The persons I look after.
#[utoipa::path(get, path = "/v1/persons", tag = "persons",
    responses((status = 200, description = "My persons", body = Vec<Person>)))]
pub async fn persons(State(portal): State<Portal>, caller: Caller) -> ApiResult<Json<Vec<Person>>> {
    Ok(Json(portal.store().persons_of(caller.caregiver.id).await?))
}

/// One of my persons.
#[utoipa::path(get, path = "/v1/persons/{person_id}", tag = "persons",
    params(("person_id" = i64, Path, description = "A person I look after")),
    responses((status = 200, description = "The person", body = Person)))]
pub async fn person(
    State(portal): State<Portal>,
    caller: Caller,
    ApiPath(person_id): ApiPath<i64>,
) -> ApiResult<Json<Person>> {
    Ok(Json(caller.person(&portal, person_id).await?))
}

async fn range_query(
    portal: &Portal,
    caller: &Caller,
    person_id: i64,
    params: &RangeParams,
) -> ApiResult<RangeQuery> {
    let range = params.validate(portal)?;
    let after_id = params.after_id()?;
    caller.person(portal, person_id).await?;
    Ok(RangeQuery {
        person_id,
        from: range.from,
        to: range.to,
        after_id,
        limit: range.limit,
    })
}

fn page<T>(items: Vec<T>, limit: i64, id: impl Fn(&T) -> String) -> Page<T> {
    let next_cursor = if items.len() as i64 >= limit {
        items.last().map(id)
    } else {
        None
    };
    Page { items, next_cursor }
}

/// A person's activity episodes that overlap a time range, oldest first.
#[utoipa::path(get, path = "/v1/persons/{person_id}/activities", tag = "results",
    params(("person_id" = i64, Path, description = "A person I look after"), RangeParams),
    responses((status = 200, description = "One page of activity episodes", body = Page<ActivityEpisode>)))]
pub async fn activities(
    State(portal): State<Portal>,
    caller: Caller,
    ApiPath(person_id): ApiPath<i64>,
    ApiQuery(params): ApiQuery<RangeParams>,
) -> ApiResult<Json<Page<ActivityEpisode>>> {
    let q = range_query(&portal, &caller, person_id, &params).await?;
    let items = portal.store().activity_episodes(&q).await?;
    Ok(Json(page(items, q.limit, |e| e.id.to_string())))
}

/// A person's posture episodes that overlap a time range.
#[utoipa::path(get, path = "/v1/persons/{person_id}/postures", tag = "results",
    params(("person_id" = i64, Path, description = "A person I look after"), RangeParams),
    responses((status = 200, description = "One page of posture episodes", body = Page<PostureEpisode>)))]
pub async fn postures(
    State(portal): State<Portal>,
    caller: Caller,
    ApiPath(person_id): ApiPath<i64>,
    ApiQuery(params): ApiQuery<RangeParams>,
) -> ApiResult<Json<Page<PostureEpisode>>> {
    let q = range_query(&portal, &caller, person_id, &params).await?;
    let items = portal.store().posture_episodes(&q).await?;
    Ok(Json(page(items, q.limit, |e| e.id.to_string())))
}

/// A person's two-person interaction episodes that overlap a time range.
#[utoipa::path(get, path = "/v1/persons/{person_id}/interactions", tag = "results",
    params(("person_id" = i64, Path, description = "A person I look after"), RangeParams),
    responses((status = 200, description = "One page of interaction episodes", body = Page<InteractionEpisode>)))]
pub async fn interactions(
    State(portal): State<Portal>,
    caller: Caller,
    ApiPath(person_id): ApiPath<i64>,
    ApiQuery(params): ApiQuery<RangeParams>,
) -> ApiResult<Json<Page<InteractionEpisode>>> {
    let q = range_query(&portal, &caller, person_id, &params).await?;
    let items = portal.store().interaction_episodes(&q).await?;
    Ok(Json(page(items, q.limit, |e| e.id.to_string())))
}

/// The alert cursor: `<raised_at>_<id>` of the last alert of the previous page.
pub fn alert_cursor(a: &Alert) -> String {
    format!("{}_{}", a.raised_at, a.id)
}

/// Parses an alert cursor.
pub fn parse_alert_cursor(cursor: Option<&str>) -> ApiResult<Option<(i64, uuid::Uuid)>> {
    let Some(c) = cursor else { return Ok(None) };
    let bad = || PortalError::validation("cursor", "not a cursor this API gave");
    let (at, id) = c.split_once('_').ok_or_else(bad)?;
    Ok(Some((
        at.parse().map_err(|_| bad())?,
        id.parse().map_err(|_| bad())?,
    )))
}

/// A person's falls (fall alerts, any state) raised in a time range, newest first.
#[utoipa::path(get, path = "/v1/persons/{person_id}/falls", tag = "results",
    params(("person_id" = i64, Path, description = "A person I look after"), RangeParams),
    responses((status = 200, description = "One page of falls", body = Page<Alert>)))]
pub async fn falls(
    State(portal): State<Portal>,
    caller: Caller,
    ApiPath(person_id): ApiPath<i64>,
    ApiQuery(params): ApiQuery<RangeParams>,
) -> ApiResult<Json<Page<Alert>>> {
    let range = params.validate(&portal)?;
    let after = parse_alert_cursor(params.cursor.as_deref())?;
    caller.person(&portal, person_id).await?;
    let items = portal
        .store()
        .alerts(&AlertFilter {
            person_ids: Some(vec![person_id]),
            since: Some(range.from),
            until: Some(range.to),
            after,
            limit: range.limit,
            ..Default::default()
        })
        .await?;
    Ok(Json(page(items, range.limit, alert_cursor)))
}

/// Which day to summarise.
#[derive(Debug, Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct SummaryParams {
    /// The day, `YYYY-MM-DD`.
    #[param(example = "2026-12-13")]
    pub day: String,
    /// The caller's zone, minutes east of UTC (−840 to 840; default 0, UTC).
    #[param(minimum = -840, maximum = 840)]
    pub utc_offset_minutes: Option<i32>,
}

/// The most episodes of a kind one summary reads; a day has far fewer (one per change of
/// posture, activity or interaction), so reaching it means the summary is partial, and the log
/// says so.
pub const SUMMARY_MAX_EPISODES: usize = 100_000;

/// Every page of one kind of episode over `q`'s range (`fetch` reads one page after
/// `q.after_id`, `id` is an episode's id), up to [`SUMMARY_MAX_EPISODES`] and a page more.
async fn every_page<T, PageRead>(
    mut q: RangeQuery,
    id: fn(&T) -> i64,
    fetch: impl Fn(RangeQuery) -> PageRead,
) -> ApiResult<Vec<T>>
where
    PageRead: std::future::Future<Output = carebridge_store::Result<Vec<T>>>,
{
    let mut episodes = Vec::new();
    loop {
        let page = fetch(q).await?;
        let done = (page.len() as i64) < q.limit || episodes.len() >= SUMMARY_MAX_EPISODES;
        q.after_id = page.last().map_or(q.after_id, id);
        episodes.extend(page);
        if done {
            return Ok(episodes);
        }
    }
}

/// Minutes per activity and per posture of the resident over one day (the minutes of episodes
/// that may be someone else's apart), per interaction, the minutes someone else was there, and
/// the day's falls.
#[utoipa::path(get, path = "/v1/persons/{person_id}/summary", tag = "results",
    params(("person_id" = i64, Path, description = "A person I look after"), SummaryParams),
    responses((status = 200, description = "The day's summary", body = DailySummary)))]
pub async fn summary(
    State(portal): State<Portal>,
    caller: Caller,
    ApiPath(person_id): ApiPath<i64>,
    ApiQuery(params): ApiQuery<SummaryParams>,
) -> ApiResult<Json<DailySummary>> {
    let from = day_start_ms(&params.day, params.utc_offset_minutes.unwrap_or(0)).map_err(|m| {
        let field = if m.contains("utc_offset") {
            "utc_offset_minutes"
        } else {
            "day"
        };
        PortalError::validation(field, m)
    })?;
    let to = from + DAY_MS;
    caller.person(&portal, person_id).await?;
    let store = portal.store();
    let q = RangeQuery {
        person_id,
        from,
        to,
        after_id: 0,
        limit: 1000,
    };
    let activities = every_page(
        q,
        |e: &ActivityEpisode| e.id,
        |q| async move { store.activity_episodes(&q).await },
    )
    .await?;
    let postures = every_page(
        q,
        |e: &PostureEpisode| e.id,
        |q| async move { store.posture_episodes(&q).await },
    )
    .await?;
    let interactions = every_page(
        q,
        |e: &InteractionEpisode| e.id,
        |q| async move { store.interaction_episodes(&q).await },
    )
    .await?;
    if activities.len() >= SUMMARY_MAX_EPISODES
        || postures.len() >= SUMMARY_MAX_EPISODES
        || interactions.len() >= SUMMARY_MAX_EPISODES
    {
        tracing::warn!(
            person_id,
            day = params.day,
            "summary hit SUMMARY_MAX_EPISODES"
        );
    }
    let falls = store
        .alerts(&AlertFilter {
            person_ids: Some(vec![person_id]),
            since: Some(from),
            until: Some(to),
            limit: 10_000,
            ..Default::default()
        })
        .await?
        .len();
    // minutes of the day when `who`'s activity episodes cover it (two at once count once)
    let activity_time = |who: Who| {
        minutes_covered(
            activities
                .iter()
                .filter(|e| e.who == who)
                .map(|e| (e.start_at, e.end_at)),
            from,
            to,
        )
    };
    Ok(Json(DailySummary {
        person_id,
        day: params.day,
        activity_minutes: minutes_per_label(
            activities
                .iter()
                .filter(|e| e.who == Who::Resident)
                .map(|e| (e.label.as_str(), e.start_at, e.end_at)),
            from,
            to,
        ),
        posture_minutes: minutes_per_label(
            postures
                .iter()
                .filter(|e| e.who == Who::Resident)
                .map(|e| (e.posture.as_str(), e.start_at, e.end_at)),
            from,
            to,
        ),
        unidentified_minutes: activity_time(Who::Unknown),
        visitor_minutes: activity_time(Who::Visitor),
        interaction_minutes: minutes_per_label(
            interactions
                .iter()
                .map(|e| (e.label.as_str(), e.start_at, e.end_at)),
            from,
            to,
        ),
        minutes_with_someone: minutes_covered(
            interactions.iter().map(|e| (e.start_at, e.end_at)),
            from,
            to,
        ),
        falls: u32::try_from(falls).unwrap_or(u32::MAX),
    }))
}
