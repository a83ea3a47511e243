//! The arguments of `carebridge eval`.

use crate::commands::method::{DataArgs, MethodArgs, Task};
use clap::Args;
use std::path::PathBuf;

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
    /// Also compute the frames-needed curves (fixed K and dynamic K) at these frame counts
    /// (comma-separated; frames at the models' 30 fps).
    #[arg(long, value_delimiter = ',')]
    pub frames_curve: Vec<usize>,
    /// Keep every recording at its own frame rate instead of bringing it to the models' 30 fps
    /// (an ablation: frame-counted settings then mean other times on other sensors).
    #[arg(long)]
    pub native_rate: bool,
    /// `--task multimodal`: what decision-level fusion's two models are trained on: the
    /// training subjects' whole recordings, or those and their live windows (trials back to back,
    /// cut into 4 s windows every 0.5 s, as a robot's stream is).
    #[arg(long, value_enum, default_value = "recordings")]
    pub train_on: crate::commands::train::TrainOn,
    /// `--task multimodal`: whether feature-level fusion may answer recordings with both streams
    /// whole from a model trained on whole recordings alone (each fold chooses on its training
    /// subjects), or always from its dropout-trained model.
    #[arg(long, value_enum, default_value = "chosen")]
    pub complete_expert: CompleteExpertArg,
    #[command(flatten)]
    pub method: MethodArgs,
}

/// `--complete-expert`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum CompleteExpertArg {
    /// Each fold chooses on its training subjects.
    Chosen,
    /// The dropout-trained model answers every recording.
    Never,
}

impl CompleteExpertArg {
    /// The settings' value.
    pub fn setting(self) -> carebridge_datasets::multimodal::CompleteExpert {
        use carebridge_datasets::multimodal::CompleteExpert;
        match self {
            Self::Chosen => CompleteExpert::Chosen,
            Self::Never => CompleteExpert::Never,
        }
    }
}
