//! `carebridge bench portal`: a month of one person's stored results (postures, activities,
//! falls), then C concurrent HTTP clients on loopback asking for random days' timelines
//! (posture and activity episodes) and daily summaries for S seconds each; prints requests per
//! second and latency percentiles per endpoint. Server and load generator share the machine.

use clap::Args;

use crate::settings::Settings;
use anyhow::{bail, Context, Result};
use carebridge_portal::admin::actions;
use carebridge_proto::rest::{NewCaregiverRequest, Role};
use carebridge_proto::{AlertLevel, PostureLabel, Who};
use carebridge_store::{ActivityEpisodeWrite, NewAlert, NewRobot, PostureEpisodeWrite, Store};
use rand::{Rng, SeedableRng};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio_util::sync::CancellationToken;

#[derive(Debug, Args)]
pub struct BenchPortalArgs {
    /// Days of results to store first.
    #[arg(long, default_value_t = 30)]
    pub days: i64,
    /// Concurrent HTTP clients.
    #[arg(long, default_value_t = 16)]
    pub concurrency: usize,
    /// Seconds per endpoint.
    #[arg(long, default_value_t = 10.0)]
    pub seconds: f64,
    /// The store (default: a temporary SQLite file); a Postgres URL measures the cloud setup.
    #[arg(long)]
    pub database_url: Option<String>,
    #[arg(long, default_value_t = 10)]
    pub seed: u64,
}

const DAY_MS: i64 = 86_400_000;

/// An endpoint's path for day `d` of the seeded month.
type DayPath = Arc<dyn Fn(i64) -> String + Send + Sync>;
/// Midnight UTC, 2026-11-01: the first seeded day.
const FIRST_DAY: i64 = 1_793_491_200_000;
const ACTIVITIES: [&str; 8] = [
    "cooking (stirring)",
    "drinking water",
    "brushing teeth",
    "talking on the phone",
    "working on computer",
    "relaxing on couch",
    "writing on whiteboard",
    "opening pill container",
];
const PASSWORD: &str = "bench password 1";

/// Writes `days` days of results for one person; returns (postures, activities, falls).
async fn seed(
    store: &dyn Store,
    person: i64,
    robot: i64,
    days: i64,
    seed: u64,
) -> Result<(usize, usize, usize)> {
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
    let (mut np, mut na, mut nf) = (0, 0, 0);
    for d in 0..days {
        let day = FIRST_DAY + d * DAY_MS;
        let session = uuid::Uuid::now_v7();
        store
            .open_stream_session(session, robot, "kinect_v1_20", day)
            .await?;
        let mut postures = Vec::new();
        let mut t = day;
        while t < day + DAY_MS {
            let end = (t + rng.gen_range(2..40) * 60_000).min(day + DAY_MS);
            let posture = [
                PostureLabel::Standing,
                PostureLabel::Sitting,
                PostureLabel::Lying,
            ][rng.gen_range(0..3)];
            postures.push(PostureEpisodeWrite {
                session_id: session,
                person_id: person,
                body: 1,
                posture,
                start_at: t,
                end_at: end,
                model: "bench".into(),
                who: Who::Resident,
            });
            t = end;
        }
        let mut activities = Vec::new();
        let mut t = day;
        while t < day + DAY_MS {
            let end = (t + rng.gen_range(1..20) * 60_000).min(day + DAY_MS);
            let label = ACTIVITIES[rng.gen_range(0..ACTIVITIES.len())].to_string();
            activities.push(ActivityEpisodeWrite {
                session_id: session,
                person_id: person,
                body: 1,
                label,
                confidence: rng.gen_range(0.5..1.0),
                start_at: t,
                end_at: end,
                model: "bench".into(),
                modalities: "skeleton".into(),
                room: None,
                weighed_by_room: false,
                who: Who::Resident,
            });
            t = end;
        }
        for chunk in postures.chunks(500) {
            store.write_posture_episodes(chunk).await?;
        }
        for chunk in activities.chunks(500) {
            store.write_activity_episodes(chunk).await?;
        }
        np += postures.len();
        na += activities.len();
        if rng.gen_bool(0.3) {
            store
                .raise_alert(&NewAlert {
                    id: uuid::Uuid::new_v4(),
                    person_id: person,
                    robot_id: robot,
                    session_id: Some(session),
                    body: 1,
                    level: AlertLevel::Warning,
                    raised_at: day + rng.gen_range(0..DAY_MS),
                    model: "bench".into(),
                    cause: Some(carebridge_proto::FallCause::SuddenDescent),
                })
                .await?;
            nf += 1;
        }
        store
            .end_stream_session(session, Some(day + DAY_MS))
            .await?;
    }
    Ok((np, na, nf))
}

fn day_name(d: i64) -> String {
    let date = time::OffsetDateTime::from_unix_timestamp((FIRST_DAY + d * DAY_MS) / 1000)
        .map(|t| t.date())
        .unwrap_or(time::Date::MIN);
    format!(
        "{:04}-{:02}-{:02}",
        date.year(),
        u8::from(date.month()),
        date.day()
    )
}

pub async fn run(mut settings: Settings, args: &BenchPortalArgs) -> Result<()> {
    let dir = tempfile::tempdir()?;
    settings.database_url = match &args.database_url {
        Some(url) => url.clone(),
        None => format!("sqlite://{}", dir.path().join("bench.db").display()),
    };
    settings.http.listen = "127.0.0.1:0".parse()?;
    let store = carebridge_store::open(&settings.database_url, settings.database_max_connections)?;
    store.migrate().await?;
    let person = store.create_person("bench", 0).await?;
    let name = format!("bench-{}", uuid::Uuid::new_v4().simple());
    let c = actions::create_caregiver(
        store.as_ref(),
        &NewCaregiverRequest {
            username: name.clone(),
            display_name: "bench".into(),
            password: PASSWORD.into(),
            role: Role::Caregiver,
        },
    )
    .await?;
    store.assign(c.id, person.id).await?;
    let robot = store
        .create_robot(
            &NewRobot {
                name: name.clone(),
                person_id: Some(person.id),
                token_hash: "-".into(),
                allowed_ports: vec![],
            },
            0,
        )
        .await?;
    let t0 = Instant::now();
    let (np, na, nf) = seed(
        store.as_ref(),
        person.id,
        robot.robot.id,
        args.days,
        args.seed,
    )
    .await?;
    println!(
        "seeded {} days: {np} posture episodes, {na} activity episodes, {nf} falls in {:.1} s ({})",
        args.days,
        t0.elapsed().as_secs_f64(),
        carebridge_store::redact_url(&settings.database_url)
    );

    let shutdown = CancellationToken::new();
    let listener = crate::serve::bind(&settings).await?;
    let base = format!("http://{}", listener.local_addr()?);
    let server = {
        let (settings, store, shutdown) = (settings.clone(), store.clone(), shutdown.clone());
        tokio::spawn(async move {
            crate::serve::serve(
                &settings,
                Some(crate::serve::Role::Portal),
                store,
                listener,
                shutdown,
            )
            .await
        })
    };
    let client = reqwest::Client::new();
    let login: serde_json::Value = client
        .post(format!("{base}/v1/login"))
        .json(&serde_json::json!({"username": name, "password": PASSWORD}))
        .send()
        .await?
        .json()
        .await?;
    let token = login["token"].as_str().context("login failed")?.to_string();

    let p = person.id;
    let endpoints: [(&str, DayPath); 3] = [
        (
            "postures",
            Arc::new(move |d| {
                format!(
                    "/v1/persons/{p}/postures?from={}&to={}&limit=1000",
                    FIRST_DAY + d * DAY_MS,
                    FIRST_DAY + (d + 1) * DAY_MS
                )
            }),
        ),
        (
            "activities",
            Arc::new(move |d| {
                format!(
                    "/v1/persons/{p}/activities?from={}&to={}&limit=1000",
                    FIRST_DAY + d * DAY_MS,
                    FIRST_DAY + (d + 1) * DAY_MS
                )
            }),
        ),
        (
            "summary",
            Arc::new(move |d| format!("/v1/persons/{p}/summary?day={}", day_name(d))),
        ),
    ];
    for (label, path) in endpoints {
        let deadline = Instant::now() + Duration::from_secs_f64(args.seconds);
        let mut tasks = Vec::new();
        for w in 0..args.concurrency {
            let (client, base, token, path) =
                (client.clone(), base.clone(), token.clone(), path.clone());
            let days = args.days;
            let seed = args.seed + w as u64;
            tasks.push(tokio::spawn(async move {
                let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
                let mut lat = Vec::new();
                let mut errors = 0u64;
                while Instant::now() < deadline {
                    let url = format!("{base}{}", path(rng.gen_range(0..days)));
                    let t = Instant::now();
                    match client.get(&url).bearer_auth(&token).send().await {
                        Ok(r) if r.status().is_success() => {
                            let _ = r.bytes().await;
                            lat.push(t.elapsed().as_micros() as u64);
                        }
                        _ => errors += 1,
                    }
                }
                (lat, errors)
            }));
        }
        let started = Instant::now();
        let mut lat = Vec::new();
        let mut errors = 0;
        for t in tasks {
            let (l, e) = t.await?;
            lat.extend(l);
            errors += e;
        }
        let elapsed = started.elapsed().as_secs_f64();
        lat.sort_unstable();
        if lat.is_empty() {
            bail!("no request to {label} succeeded");
        }
        let pct = |q: f64| lat[((lat.len() - 1) as f64 * q).round() as usize] as f64 / 1000.0;
        println!(
            "bench portal: {label:<10} concurrency={} requests/s={:.0} p50={:.2}ms p99={:.2}ms max={:.2}ms errors={errors}",
            args.concurrency,
            lat.len() as f64 / elapsed,
            pct(0.5),
            pct(0.99),
            pct(1.0),
        );
    }
    shutdown.cancel();
    let _ = server.await;
    Ok(())
}
