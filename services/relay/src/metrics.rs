//! The relay's Prometheus metrics (`carebridge_relay_*`): per robot and stream, the messages,
//! bytes and message sizes the thesis measured (messages per second and throughput are the
//! `rate()` of the counters), plus viewers, dropped video, zero-velocity stops and the time a
//! command spends inside the relay.

use carebridge_service_kit::Metrics;
use prometheus_client::encoding::EncodeLabelSet;
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::histogram::{exponential_buckets, Histogram};

/// What a message carries.
#[derive(Debug, Clone, Copy, Hash, PartialEq, Eq)]
pub enum Stream {
    /// Camera frames from the robot (counted once as received, not per viewer).
    Video,
    /// Velocity commands to the robot.
    Cmd,
    /// Odometry from the robot.
    Odom,
    /// Text messages from browsers (lease, cmd, heartbeat).
    Control,
}

impl Stream {
    fn label(self) -> &'static str {
        match self {
            Self::Video => "video",
            Self::Cmd => "cmd",
            Self::Odom => "odom",
            Self::Control => "control",
        }
    }
}

#[derive(Debug, Clone, Hash, PartialEq, Eq, EncodeLabelSet)]
pub struct StreamLabels {
    pub robot: String,
    pub stream: &'static str,
}

#[derive(Debug, Clone, Hash, PartialEq, Eq, EncodeLabelSet)]
pub struct RobotLabels {
    pub robot: String,
}

/// Why the relay sent zero velocity.
#[derive(Debug, Clone, Copy, Hash, PartialEq, Eq)]
pub enum StopReason {
    /// The holder was silent for `command_timeout_ms`.
    Watchdog,
    /// The holder disconnected.
    Disconnect,
    /// The holder released the lease (or lost it to `lease_timeout_ms`).
    Release,
    /// The holder sent a command that is not a number.
    Invalid,
}

impl StopReason {
    fn label(self) -> &'static str {
        match self {
            Self::Watchdog => "watchdog",
            Self::Disconnect => "disconnect",
            Self::Release => "release",
            Self::Invalid => "invalid",
        }
    }
}

#[derive(Debug, Clone, Hash, PartialEq, Eq, EncodeLabelSet)]
pub struct StopLabels {
    pub reason: &'static str,
}

type Sizes = Family<StreamLabels, Histogram, fn() -> Histogram>;

fn size_histogram() -> Histogram {
    Histogram::new(exponential_buckets(32.0, 4.0, 10))
}

/// The families, registered once per process.
#[derive(Debug, Clone)]
pub struct RelayMetrics {
    messages: Family<StreamLabels, Counter>,
    bytes: Family<StreamLabels, Counter>,
    message_bytes: Sizes,
    video_dropped: Family<RobotLabels, Counter>,
    viewers: Family<RobotLabels, Gauge>,
    stops: Family<StopLabels, Counter>,
    command_relay_seconds: Histogram,
}

impl RelayMetrics {
    pub fn register(metrics: &Metrics) -> Self {
        let m = Self {
            messages: Family::default(),
            bytes: Family::default(),
            message_bytes: Family::new_with_constructor(size_histogram),
            video_dropped: Family::default(),
            viewers: Family::default(),
            stops: Family::default(),
            command_relay_seconds: Histogram::new(exponential_buckets(1e-5, 2.0, 16)),
        };
        let c = m.clone();
        metrics.register(move |r| {
            let r = r.sub_registry_with_prefix("relay");
            r.register("messages", "Messages by robot and stream", c.messages);
            r.register("bytes", "Payload bytes by robot and stream", c.bytes);
            r.register(
                "message_bytes",
                "Message sizes by robot and stream",
                c.message_bytes,
            );
            r.register(
                "video_dropped",
                "Video frames a slow viewer missed (drop-oldest)",
                c.video_dropped,
            );
            r.register("viewers", "Browser connections per robot", c.viewers);
            r.register("stops", "Zero-velocity commands by reason", c.stops);
            r.register(
                "command_relay_seconds",
                "From a command read from the browser to it written to the robot",
                c.command_relay_seconds,
            );
        });
        m
    }

    /// The handles of one robot, looked up once.
    pub fn robot(&self, robot: &str) -> RobotMetrics {
        let stream = |stream| {
            let labels = StreamLabels {
                robot: robot.to_string(),
                stream: Stream::label(stream),
            };
            StreamMetrics {
                messages: self.messages.get_or_create(&labels).clone(),
                bytes: self.bytes.get_or_create(&labels).clone(),
                sizes: self.message_bytes.get_or_create(&labels).clone(),
            }
        };
        let labels = RobotLabels {
            robot: robot.to_string(),
        };
        RobotMetrics {
            video: stream(Stream::Video),
            cmd: stream(Stream::Cmd),
            odom: stream(Stream::Odom),
            control: stream(Stream::Control),
            video_dropped: self.video_dropped.get_or_create(&labels).clone(),
            viewers: self.viewers.get_or_create(&labels).clone(),
            stops: self.stops.clone(),
            command_relay_seconds: self.command_relay_seconds.clone(),
        }
    }
}

/// One stream's counters.
#[derive(Debug, Clone)]
pub struct StreamMetrics {
    messages: Counter,
    bytes: Counter,
    sizes: Histogram,
}

impl StreamMetrics {
    pub fn record(&self, bytes: usize) {
        self.messages.inc();
        self.bytes.inc_by(bytes as u64);
        self.sizes.observe(bytes as f64);
    }
}

/// One robot's handles.
#[derive(Debug, Clone)]
pub struct RobotMetrics {
    pub video: StreamMetrics,
    pub cmd: StreamMetrics,
    pub odom: StreamMetrics,
    pub control: StreamMetrics,
    pub video_dropped: Counter,
    pub viewers: Gauge,
    stops: Family<StopLabels, Counter>,
    pub command_relay_seconds: Histogram,
}

impl RobotMetrics {
    pub fn stopped(&self, reason: StopReason) {
        self.stops
            .get_or_create(&StopLabels {
                reason: reason.label(),
            })
            .inc();
    }
}
