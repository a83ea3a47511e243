//! Activity recognition with key poses (thesis ch. 3) and two-person interactions (ch. 4).

pub mod features;
mod interaction;
mod model;

pub use interaction::{FusionScheme, InteractionModel};
pub use model::{ActivityModel, ActivityParams, ClusterChoice, Prediction, SampleRef};
