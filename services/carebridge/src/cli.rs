//! Command-line arguments.

use carebridge_har::activity::{ActivityParams, ClusterChoice, FusionScheme, OpenSetChoice};
use carebridge_har::classify::ClassifierKind;
use carebridge_har::normalize::JointSubset;
use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

/// carebridge: activity, posture and fall recognition for assistive robots.
#[derive(Debug, Parser)]
#[command(name = "carebridge", version)]
pub struct Cli {
    /// A TOML settings file (layered over the defaults, under the `CAREBRIDGE_*` environment).
    #[arg(long, global = true, env = "CAREBRIDGE_CONFIG")]
    pub config: Option<PathBuf>,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Evaluate a method on a dataset with a protocol, and write a report folder.
    Eval(EvalArgs),
    /// Train a model on a dataset and write a model file.
    Train(TrainArgs),
    /// Run the service: every role in one process, or one role.
    Serve(ServeArgs),
    /// Apply the store's missing migrations.
    Migrate,
    /// Print the effective settings (defaults, file, environment), secrets redacted.
    PrintConfig,
    /// The robot side: replay recordings to a recognizer.
    Robot {
        #[command(subcommand)]
        command: RobotCommand,
    },
    /// Start everything on a temporary store, stream real recordings and a fall through a robot,
    /// print what is recognised, then keep serving.
    Demo(DemoArgs),
    /// Load and speed measurements.
    Bench {
        #[command(subcommand)]
        command: BenchCommand,
    },
    /// Operator commands on the store.
    Admin {
        #[command(subcommand)]
        command: crate::admin_cmd::AdminCommand,
    },
}

#[derive(Debug, Args)]
pub struct ServeArgs {
    /// Run only this role (on the store that `CAREBRIDGE_DATABASE_URL` names).
    #[arg(long, value_enum)]
    pub role: Option<crate::serve_cmd::Role>,
}

#[derive(Debug, Subcommand)]
pub enum RobotCommand {
    /// Stream a recorded sequence at its real pace (or faster) and print the answers.
    Replay(ReplayArgs),
    /// Keep a reverse tunnel open to the gateway (no OpenSSH needed), reconnecting on breaks.
    Tunnel(TunnelArgs),
    /// A simulated robot: a rosbridge v2 server with a camera, odometry and `/cmd_vel`.
    Sim(SimArgs),
}

#[derive(Debug, Args)]
pub struct SimArgs {
    /// Where its rosbridge server listens (the port `robot tunnel` forwards).
    #[arg(long, default_value = "127.0.0.1:9090")]
    pub listen: std::net::SocketAddr,
    /// Camera frames per second.
    #[arg(long, default_value_t = 15.0)]
    pub fps: f64,
    /// Camera image size.
    #[arg(long, default_value_t = 320)]
    pub width: u16,
    #[arg(long, default_value_t = 240)]
    pub height: u16,
    /// The robot stops by itself after this long without a command.
    #[arg(long, default_value_t = 500)]
    pub watchdog_ms: u64,
    /// Also stream to this recognizer (e.g. ws://127.0.0.1:8080/v1/stream) a person who falls (a
    /// fall synthesised from real MSRDailyActivity3D frames), as a robot at home would.
    #[arg(long)]
    pub recognizer: Option<String>,
    /// The robot's token for `--recognizer`.
    #[arg(long, env = "CAREBRIDGE_ROBOT_TOKEN")]
    pub token: Option<String>,
    /// What the person answers when the service asks the robot to check after the fall
    /// warning (`ok`, `help`, `none`); without it the robot sends no answer.
    #[arg(long, value_enum)]
    pub answer: Option<AnswerArg>,
    /// Folder holding the named datasets (for the fall's frames).
    #[arg(long, env = "CAREBRIDGE_DATA", default_value = "../shared/data")]
    pub data: PathBuf,
}

#[derive(Debug, Args)]
pub struct TunnelArgs {
    /// The gateway, `host:port`.
    #[arg(long)]
    pub gateway: String,
    /// The robot's name (its SSH user).
    #[arg(long)]
    pub name: String,
    /// The robot's private key (OpenSSH format, unencrypted).
    #[arg(long)]
    pub key: PathBuf,
    /// `PORT:HOST:HOSTPORT`, as `ssh -R` takes it: the gateway's PORT to the robot's HOST:HOSTPORT.
    #[arg(long, default_value = "9090:127.0.0.1:9090")]
    pub forward: String,
    /// Where the gateway's host key is pinned on first use.
    #[arg(long, default_value = "carebridge_known_hosts")]
    pub known_hosts: PathBuf,
}

#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The recognizer's stream endpoint.
    #[arg(long, default_value = "ws://127.0.0.1:8080/v1/stream")]
    pub url: String,
    /// The robot's token.
    #[arg(long, env = "CAREBRIDGE_ROBOT_TOKEN", hide_env_values = true)]
    pub token: String,
    /// cad60, msr, sbu or generic:PATH.
    #[arg(long)]
    pub dataset: Option<String>,
    /// Folder holding the named datasets.
    #[arg(long, env = "CAREBRIDGE_DATA", default_value = "../shared/data")]
    pub data: PathBuf,
    /// A recording id ...
    #[arg(long)]
    pub recording: Option<String>,
    /// ... or the first recording with this label.
    #[arg(long)]
    pub label: Option<String>,
    /// Stream a fall synthesised from real MSRDailyActivity3D frames instead.
    #[arg(long)]
    pub fall: bool,
    /// What the person answers when the service asks the robot to check after a fall warning
    /// (`ok`, `help`, or `none`: the robot asked and nobody answered); without it the robot
    /// sends no answer and the service's timeout decides.
    #[arg(long, value_enum)]
    pub answer: Option<AnswerArg>,
    /// Which synthesised fall.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// 1: real pace; 4: four times faster; 0: as fast as possible.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Ask for the posture on every frame.
    #[arg(long)]
    pub every_frame: bool,
}

#[derive(Debug, Args)]
pub struct DemoArgs {
    /// How much faster than real time the recordings are streamed.
    #[arg(long, default_value_t = 3.0)]
    pub speed: f64,
    /// Folder holding the named datasets. Default: `../shared/data` when it is there, else the
    /// committed sample of seven recordings (data/sample/SOURCE.md), built into the binary.
    #[arg(long, env = "CAREBRIDGE_DATA")]
    pub data: Option<PathBuf>,
    /// Stop after the replays instead of serving on.
    #[arg(long)]
    pub exit: bool,
}

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// N simulated robots over real WebSockets on loopback, each asking for the posture on
    /// every frame; prints sustained frames/s, latency percentiles, shed and lost.
    Stream(BenchStreamArgs),
    /// A month of stored results, then concurrent clients asking for day timelines and daily
    /// summaries; prints requests/s and latency percentiles per endpoint.
    Portal(BenchPortalArgs),
    /// Throughput through a reverse tunnel: our gateway against OpenSSH's sshd, same run.
    Tunnel(BenchTunnelArgs),
    /// The latency the teleoperation relay adds to a command, and video to 10 viewers.
    Teleop(BenchTeleopArgs),
}

#[derive(Debug, Args)]
pub struct BenchTeleopArgs {
    /// Commands to time (20 Hz), each through the relay and directly; video is counted for as
    /// long as they take.
    #[arg(long, default_value_t = 600)]
    pub commands: usize,
    /// Viewers watching the camera.
    #[arg(long, default_value_t = 10)]
    pub viewers: usize,
    /// The simulated camera's rate and size.
    #[arg(long, default_value_t = 30.0)]
    pub fps: f64,
    #[arg(long, default_value_t = 640)]
    pub width: u16,
    #[arg(long, default_value_t = 480)]
    pub height: u16,
}

#[derive(Debug, Args)]
pub struct BenchTunnelArgs {
    /// Megabytes per run.
    #[arg(long, default_value_t = 200)]
    pub megabytes: u64,
    /// Runs through each (interleaved); the medians are compared.
    #[arg(long, default_value_t = 5)]
    pub runs: usize,
}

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

#[derive(Debug, Args)]
pub struct BenchStreamArgs {
    #[arg(long, default_value_t = 100)]
    pub robots: usize,
    #[arg(long, default_value_t = 30.0)]
    pub fps: f64,
    #[arg(long, default_value_t = 10.0)]
    pub seconds: f64,
    /// Folder holding the named datasets (frames come from a real CAD-60 recording).
    #[arg(long, env = "CAREBRIDGE_DATA", default_value = "../shared/data")]
    pub data: PathBuf,
    /// Also draw the latency over time (p50, p99, max per 100 ms) as an SVG file.
    #[arg(long)]
    pub timeline: Option<PathBuf>,
}

/// The person's answer to the robot's check after a fall warning.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum AnswerArg {
    /// "I'm fine": the alert is resolved, by the person.
    Ok,
    /// "Help!": an emergency at once.
    Help,
    /// Nobody answered: an emergency.
    None,
}

impl AnswerArg {
    pub fn wire(self) -> carebridge_proto::stream::FallAnswer {
        use carebridge_proto::stream::FallAnswer;
        match self {
            Self::Ok => FallAnswer::Ok,
            Self::Help => FallAnswer::Help,
            Self::None => FallAnswer::NoAnswer,
        }
    }
}

/// What to learn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Task {
    /// Daily activities (one body) or interactions (two bodies), by the dataset.
    Activity,
    /// The posture net (standing / sitting / lying).
    Posture,
    /// Fall detection: synthesised falls of every kind and real recordings with no fall
    /// (`eval` only; it uses the built-in posture model).
    Falls,
    /// Activities that can say "I don't know": leave each class out of training in turn and
    /// measure how often it comes back `unknown` (`eval` only, one-body datasets).
    OpenSet,
}

/// The starting configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Preset {
    /// The thesis's pipeline as published (ch. 3.1).
    Thesis,
    /// Ours: the thesis plus mirroring, run debouncing, hand-to-head features, L = 5, 1-NN.
    Improved,
}

/// How two persons are combined.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Fusion {
    Independent,
    Decision,
    Feature,
}

impl From<Fusion> for FusionScheme {
    fn from(f: Fusion) -> Self {
        match f {
            Fusion::Independent => FusionScheme::Independent,
            Fusion::Decision => FusionScheme::DecisionLevel,
            Fusion::Feature => FusionScheme::FeatureLevel,
        }
    }
}

/// Settings of the activity method shared by `train` and `eval`.
#[derive(Debug, Clone, Args)]
pub struct MethodArgs {
    /// Starting configuration.
    #[arg(long, value_enum, default_value = "improved")]
    pub preset: Preset,
    /// Instance classifier: svm[:C], knn[:K], forest[:TREES].
    #[arg(long)]
    pub classifier: Option<String>,
    /// Key poses per sample: a number, or `dynamic` (X-means, 2 to 4).
    #[arg(long)]
    pub k: Option<String>,
    /// Window length L (key poses per instance); default 5 (thesis: 11, or 6 for two persons).
    #[arg(long)]
    pub window: Option<usize>,
    /// Joints: j7, j11 or j15; default j15 (thesis: j11 for two persons).
    #[arg(long)]
    pub joints: Option<String>,
    /// Use only the first N frames of each sample.
    #[arg(long)]
    pub first_frames: Option<usize>,
    /// Mirror augmentation on or off (overrides the preset).
    #[arg(long)]
    pub mirror: Option<bool>,
    /// Heading alignment on or off (overrides the preset).
    #[arg(long)]
    pub align: Option<bool>,
    /// Moving average over this many frames before the features.
    #[arg(long)]
    pub smooth: Option<usize>,
    /// Absorb key-pose runs shorter than this many frames.
    #[arg(long)]
    pub min_run: Option<usize>,
    /// Append each key pose's dwell class to the instances.
    #[arg(long)]
    pub dwell: Option<bool>,
    /// Append the hands' positions relative to the head to the features.
    #[arg(long)]
    pub hand_to_head: Option<bool>,
    /// Also classify the mirrored test sample and add the votes.
    #[arg(long)]
    pub test_mirror: Option<bool>,
    /// The open set (calibrated confidence and `unknown`): off, samples (fitted on held-out
    /// subjects' whole recordings) or segments:N (on segments of N frames, as a live window).
    /// Default: the preset's; for `eval --task open-set`, segments of one live window (4 s of
    /// the dataset's frames, `segments:120` at 30 fps).
    #[arg(long)]
    pub open_set: Option<String>,
    /// Two persons: how to combine them.
    #[arg(long, value_enum, default_value = "feature")]
    pub fusion: Fusion,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 10)]
    pub seed: u64,
}

impl MethodArgs {
    /// The activity settings for a dataset with `bodies` bodies per sample.
    pub fn params(&self, bodies: usize) -> anyhow::Result<ActivityParams> {
        let mut p = match self.preset {
            Preset::Thesis => ActivityParams::thesis(),
            Preset::Improved => ActivityParams::improved(),
        };
        if bodies == 2 && self.preset == Preset::Thesis {
            // the thesis's two-person settings (ch. 4)
            p.window = 6;
            p.joints = JointSubset::J11;
        }
        if let Some(c) = &self.classifier {
            p.classifier = ClassifierKind::parse(c).ok_or_else(|| {
                anyhow::anyhow!("--classifier '{c}': expected svm[:C], knn[:K] or forest[:TREES]")
            })?;
        }
        if let Some(k) = &self.k {
            p.clusters = if k == "dynamic" {
                ClusterChoice::Dynamic { min_k: 2, max_k: 4 }
            } else {
                ClusterChoice::Fixed {
                    k: k.parse()
                        .map_err(|_| anyhow::anyhow!("--k '{k}': expected a number or dynamic"))?,
                }
            };
        }
        if let Some(w) = self.window {
            p.window = w;
        }
        if let Some(j) = &self.joints {
            p.joints = JointSubset::parse(j)
                .ok_or_else(|| anyhow::anyhow!("--joints '{j}': expected j7, j11 or j15"))?;
        }
        if let Some(m) = self.mirror {
            p.mirror_augment = m;
        }
        if let Some(a) = self.align {
            p.align_heading = a;
        }
        if let Some(n) = self.smooth {
            p.smooth_frames = n;
        }
        if let Some(m) = self.min_run {
            p.min_run = m;
        }
        if let Some(d) = self.dwell {
            p.dwell = d;
        }
        if let Some(h) = self.hand_to_head {
            p.hand_to_head = h;
        }
        if let Some(t) = self.test_mirror {
            p.test_mirror = t;
        }
        if let Some(o) = &self.open_set {
            p.open_set = parse_open_set(o)?;
        }
        p.first_frames = self.first_frames;
        p.seed = self.seed;
        Ok(p)
    }
}

/// `off`, `samples` or `segments:N`.
fn parse_open_set(s: &str) -> anyhow::Result<OpenSetChoice> {
    let bad = || anyhow::anyhow!("--open-set '{s}': expected off, samples or segments:N");
    Ok(match s.split_once(':') {
        None if s == "off" => OpenSetChoice::Off,
        None if s == "samples" => OpenSetChoice::Samples,
        Some(("segments", n)) => OpenSetChoice::Segments {
            frames: n.parse().ok().filter(|&n: &usize| n > 0).ok_or_else(bad)?,
        },
        _ => return Err(bad()),
    })
}

#[derive(Debug, Clone, Args)]
pub struct DataArgs {
    /// cad60, msr, sbu (optionally NAME:PATH) or generic:PATH.
    #[arg(long)]
    pub dataset: String,
    /// Folder holding the named datasets.
    #[arg(long, env = "CAREBRIDGE_DATA", default_value = "../shared/data")]
    pub data: PathBuf,
}

#[derive(Debug, Clone, Args)]
pub struct EvalArgs {
    /// What to evaluate.
    #[arg(long, value_enum, default_value = "activity")]
    pub task: Task,
    #[command(flatten)]
    pub data: DataArgs,
    /// loso | new-person | have-seen | cross-subject | kfold:K | split:COLUMN | folds:COLUMN.
    /// Default: new-person (CAD-60), cross-subject (MSR), folds:fold (SBU), loso (generic).
    #[arg(long)]
    pub protocol: Option<String>,
    /// Test this trained model file on every recording instead of running a protocol.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Average the figures over the groups of this column (CAD-60: environment by default;
    /// `none` to pool everything).
    #[arg(long)]
    pub group: Option<String>,
    /// Report folder.
    #[arg(long)]
    pub report: PathBuf,
    /// Use the method's settings as given instead of choosing them by an inner cross-validation
    /// inside each training fold.
    #[arg(long)]
    pub no_select: bool,
    /// Also compute the frames-needed curve at these frame counts (comma-separated).
    #[arg(long, value_delimiter = ',')]
    pub frames_curve: Vec<usize>,
    #[command(flatten)]
    pub method: MethodArgs,
}

#[derive(Debug, Clone, Args)]
pub struct TrainArgs {
    /// What to train.
    #[arg(long, value_enum, default_value = "activity")]
    pub task: Task,
    #[command(flatten)]
    pub data: DataArgs,
    /// Model file to write.
    #[arg(long)]
    pub out: PathBuf,
    /// A report.json whose top-level figures are stored in the model file as its metrics.
    #[arg(long)]
    pub metrics: Option<PathBuf>,
    /// Only recordings whose `environment` lists this value (CAD-60).
    #[arg(long)]
    pub environment: Option<String>,
    #[command(flatten)]
    pub method: MethodArgs,
}
