//! Activity recognition with key poses (thesis ch. 3) and two-person interactions (ch. 4).

pub mod features;
mod interaction;
mod model;
pub mod openset;
pub mod pair_motion;
mod params;
pub mod sequence;
mod sequence_head;
mod views;

pub use interaction::{FusionScheme, InteractionModel};
pub use model::{ActivityModel, Prediction, SampleRef};
pub use openset::{Evidence, OpenSet, UNKNOWN};
pub use params::{
    ActivityParams, ClusterChoice, HeadChoice, OpenSetChoice, SEQUENCE_HEAD_C, SEQUENCE_SVM_C,
};
