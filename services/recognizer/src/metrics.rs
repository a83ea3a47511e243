//! The recognizer's Prometheus metrics.

use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::histogram::{exponential_buckets, Histogram};

type Labels = Vec<(&'static str, &'static str)>;

/// Counters and histograms, registered under `carebridge_recognizer_*`.
#[derive(Debug, Clone)]
pub struct RecognizerMetrics {
    pub frames_in: Counter,
    pub imu_samples_in: Counter,
    pub answers_out: Family<Labels, Counter>,
    pub inference_seconds: Family<Labels, Histogram>,
    pub pool_jobs: Family<Labels, Counter>,
    pub drops: Family<Labels, Counter>,
    pub errors_sent: Family<Labels, Counter>,
    pub alerts: Family<Labels, Counter>,
    /// Fall warnings by why they were raised: in the field, the rate of `still_down` is what
    /// its false alarms (people sitting on the floor on purpose) would show.
    pub fall_warnings: Family<Labels, Counter>,
    pub fall_checks: Family<Labels, Counter>,
    pub store_errors: Counter,
    pub store_dropped_rows: Counter,
    pub sessions: Gauge,
    pub session_ends: Family<Labels, Counter>,
    pub model_reloads: Counter,
    pub model_load_failures: Counter,
    /// Handles of the per-frame series, looked up once (a family lookup per frame takes a
    /// lock shared by every session).
    pub posture_answers: Counter,
    pub posture_inference_seconds: Histogram,
    pub posture_pool_jobs: Counter,
}

impl RecognizerMetrics {
    /// New metrics, registered in the process's registry.
    pub fn new(metrics: &carebridge_service_kit::Metrics) -> Self {
        let answers_out: Family<Labels, Counter> = Family::default();
        let inference_seconds: Family<Labels, Histogram> =
            Family::new_with_constructor(|| Histogram::new(exponential_buckets(1e-6, 2.5, 16)));
        let posture_answers = answers_out
            .get_or_create(&vec![("type", "posture")])
            .clone();
        let posture_inference_seconds = inference_seconds
            .get_or_create(&vec![("kind", "posture")])
            .clone();
        let pool_jobs: Family<Labels, Counter> = Family::default();
        let posture_pool_jobs = pool_jobs.get_or_create(&vec![("kind", "posture")]).clone();
        let m = Self {
            frames_in: Counter::default(),
            imu_samples_in: Counter::default(),
            posture_answers,
            posture_inference_seconds,
            answers_out,
            inference_seconds,
            pool_jobs,
            posture_pool_jobs,
            drops: Family::default(),
            errors_sent: Family::default(),
            alerts: Family::default(),
            fall_warnings: Family::default(),
            fall_checks: Family::default(),
            store_errors: Counter::default(),
            store_dropped_rows: Counter::default(),
            sessions: Gauge::default(),
            session_ends: Family::default(),
            model_reloads: Counter::default(),
            model_load_failures: Counter::default(),
        };
        let c = m.clone();
        metrics.register(move |r| {
            let r = r.sub_registry_with_prefix("recognizer");
            r.register("frames_in", "Frames received from robots", c.frames_in);
            r.register(
                "imu_samples_in",
                "Inertial samples accepted from robots' wearables",
                c.imu_samples_in,
            );
            r.register(
                "answers_out",
                "Answers sent to robots, by type",
                c.answers_out,
            );
            r.register(
                "inference_seconds",
                "Inference time, by kind",
                c.inference_seconds,
            );
            r.register(
                "pool_jobs",
                "Inference jobs handed to the inference pool, by kind",
                c.pool_jobs,
            );
            r.register("drops", "Data shed, by what and reason", c.drops);
            r.register("errors_sent", "error messages sent, by code", c.errors_sent);
            r.register("alerts", "Fall alerts stored, by level", c.alerts);
            r.register(
                "fall_warnings",
                "Fall warnings stored, by cause (sudden_descent, slow_descent, lost_from_view, \
                 still_down, lying_after_standing, unknown)",
                c.fall_warnings,
            );
            r.register(
                "fall_checks",
                "The person's answers to the robot's check after a warning, by answer",
                c.fall_checks,
            );
            r.register(
                "store_errors",
                "Failed store writes (retried)",
                c.store_errors,
            );
            r.register(
                "store_dropped_rows",
                "Result rows dropped because too many were waiting for the store",
                c.store_dropped_rows,
            );
            r.register("sessions", "Open robot sessions", c.sessions);
            r.register("session_ends", "Sessions ended, by reason", c.session_ends);
            r.register(
                "model_reloads",
                "Models loaded after an activation",
                c.model_reloads,
            );
            r.register(
                "model_load_failures",
                "Activated models that failed to load (the old one kept serving)",
                c.model_load_failures,
            );
        });
        m
    }
}
